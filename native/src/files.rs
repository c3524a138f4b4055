//! Writing files so that a fault never leaves a half-written file under its real name.

use anyhow::{Context, Result};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// Writes `bytes` to `path` through a temporary sibling (`.NAME.PID.N.tmp`), synced and
/// then renamed: readers see the old file or the complete new one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let name = path.file_name().and_then(|n| n.to_str()).context("output path has no file name")?;
    // The process id and a count of this process's writes keep concurrent writers of
    // one path (processes, or threads of one: the fit's table cache) off each other's file.
    let n = WRITES.fetch_add(1, Ordering::Relaxed);
    let tmp = path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        #[expect(
            clippy::disallowed_methods,
            reason = "the one file creation: the temporary file renamed into place"
        )]
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("writing {}", path.display()))
}

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Threads of one process writing one path at once: the file ends up as one
    /// writer's whole bytes, and no temporary file is left.
    #[test]
    fn concurrent_writers_of_one_path_never_leave_a_mixed_file() {
        let dir = std::env::temp_dir().join(format!("dipolar-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("table.bin");
        let contents: Vec<Vec<u8>> = (0..8u8).map(|k| vec![k; 1 << 20]).collect();
        std::thread::scope(|s| {
            for bytes in &contents {
                let path = &path;
                s.spawn(move || write_atomic(path, bytes).unwrap());
            }
        });
        let written = std::fs::read(&path).unwrap();
        assert!(contents.contains(&written), "one writer's bytes, whole");
        let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, ["table.bin"], "no temporary file left");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
