//! Lookup tables kept on disk between fits (`docs/table-cache-format.md`): the three
//! default tables take ~0.5 s to build on two cores and about a third of that to read back.
//!
//! Only dipole tables are kept (a Monte Carlo table's entries come from a walk with its
//! own cache, `model.rs`). A file is only ever read by the binary that wrote it (its
//! name starts with that binary's identity), carries a SHA-256 of its contents, and is
//! written through a temporary file: any fault in reading one means a rebuild, never a
//! failure or a wrong table.

use super::{build, fill_rows};
use crate::files::{sha256_hex, write_atomic};
use anyhow::{Context, Result, bail};
use dipolar_core::{Model, ScatterTable, TableSpec};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The first bytes of every cache file.
const MAGIC: &[u8] = b"dipolar-table-cache/1\n";

/// After the magic: the two arrays' lengths (u64 LE each) and the payload's SHA-256.
const HEADER_BYTES: usize = 8 + 8 + 32;

/// Where the payload starts.
const PAYLOAD_AT: usize = MAGIC.len() + HEADER_BYTES;

/// The table of `spec`, read from `dir` when this binary kept it there, else built (on
/// all cores) and kept for the next fit. Tables other than the dipole's are built.
pub fn build_cached(spec: TableSpec, dir: &Path) -> Result<ScatterTable> {
    let Some(path) = file_for(&spec, dir) else { return build(spec) };
    let kept = Kept::read(&path).ok();
    // On a miss, the file's bytes as `build_by` fills the entries, then their forms.
    let file = Mutex::new(FileBytes::new());
    let call = AtomicUsize::new(0);
    let table = ScatterTable::build_by(spec, |data, row_len, fill_row| {
        let k = call.fetch_add(1, Ordering::Relaxed);
        match kept.as_ref().and_then(|kept| kept.array(k)).filter(|bytes| bytes.len() == 4 * data.len()) {
            Some(bytes) => {
                for (v, b) in data.iter_mut().zip(bytes.chunks_exact(4)) {
                    *v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                }
            }
            None => fill_rows(data, row_len, fill_row),
        }
        if kept.is_none() {
            file.lock().unwrap_or_else(|e| e.into_inner()).push(data);
        }
    })
    .context("building the lookup table")?;
    if kept.is_none()
        && let Some(bytes) = file.into_inner().unwrap_or_else(|e| e.into_inner()).finish()
    {
        // A cache that cannot be written costs the next fit its time, nothing more.
        let written = std::fs::create_dir_all(dir)
            .with_context(|| format!("creating {}", dir.display()))
            .and_then(|()| write_atomic(&path, &bytes));
        if let Err(e) = written {
            eprintln!("note: lookup table not cached ({e:#})");
        }
        prune(dir, &path);
    }
    Ok(table)
}

/// The directory the tables are kept in, under the cache directory `model::cache_dir`.
pub fn default_dir() -> PathBuf {
    crate::model::cache_dir().join("tables")
}

/// `dir/BUILD-SPEC.bin`: `BUILD` this binary's identity, `SPEC` a digest of `spec`.
/// `None` for a model whose tables are not kept.
fn file_for(spec: &TableSpec, dir: &Path) -> Option<PathBuf> {
    if !matches!(spec.model, Model::Dipole) {
        return None;
    }
    // Debug prints every field, floats to the shortest exact digits.
    let spec = &sha256_hex(format!("{spec:?}").as_bytes())[..24];
    Some(dir.join(format!("{}-{spec}.bin", build_identity())))
}

/// The binary that builds the tables: its version, length and modification time. A
/// rebuilt binary has a new one, so it never reads an older build's tables.
fn build_identity() -> String {
    let exe = std::env::current_exe().ok().and_then(|p| std::fs::metadata(p).ok());
    let stamp = exe.map(|m| {
        let modified = m.modified().ok().and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok());
        (m.len(), modified.map_or(0, |d| d.as_nanos()))
    });
    sha256_hex(format!("{} {stamp:?}", env!("CARGO_PKG_VERSION")).as_bytes())[..16].to_string()
}

/// A cache file read back and checked: its bytes and its two arrays' lengths.
struct Kept {
    bytes: Vec<u8>,
    lengths: [usize; 2],
}

impl Kept {
    /// The file at `path`, or why it cannot be used.
    fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path)?;
        if !bytes.starts_with(MAGIC) {
            bail!("not a table cache file");
        }
        if bytes.len() < PAYLOAD_AT {
            bail!("truncated header");
        }
        let (header, payload) = bytes[MAGIC.len()..].split_at(HEADER_BYTES);
        let length = |at: usize| {
            let mut le = [0u8; 8];
            le.copy_from_slice(&header[at..at + 8]);
            usize::try_from(u64::from_le_bytes(le)).unwrap_or(usize::MAX)
        };
        let lengths = [length(0), length(8)];
        let expected = lengths.iter().try_fold(0usize, |n, l| n.checked_add(l.checked_mul(4)?));
        if expected != Some(payload.len()) {
            bail!("{} payload bytes, the header declares {lengths:?} values", payload.len());
        }
        if Sha256::digest(payload).as_slice() != &header[16..] {
            bail!("checksum mismatch");
        }
        Ok(Self { bytes, lengths })
    }

    /// Array `k`'s values as little-endian bytes (`None` past the second).
    fn array(&self, k: usize) -> Option<&[u8]> {
        let start = PAYLOAD_AT + 4 * self.lengths[..k.min(2)].iter().sum::<usize>();
        self.lengths.get(k).map(|n| &self.bytes[start..start + 4 * n])
    }
}

/// A cache file's bytes as its arrays are built: the magic, room for the header, then
/// each array as it comes.
struct FileBytes {
    bytes: Vec<u8>,
    lengths: Vec<usize>,
}

impl FileBytes {
    fn new() -> Self {
        let mut bytes = MAGIC.to_vec();
        bytes.resize(PAYLOAD_AT, 0);
        Self { bytes, lengths: Vec::new() }
    }

    fn push(&mut self, array: &[f32]) {
        self.lengths.push(array.len());
        self.bytes.reserve(4 * array.len());
        for v in array {
            self.bytes.extend_from_slice(&v.to_le_bytes());
        }
    }

    /// The whole file, header filled in; `None` unless both arrays came.
    fn finish(mut self) -> Option<Vec<u8>> {
        if self.lengths.len() != 2 {
            return None;
        }
        let digest = Sha256::digest(&self.bytes[PAYLOAD_AT..]);
        let header = &mut self.bytes[MAGIC.len()..PAYLOAD_AT];
        for (at, n) in [0, 8].into_iter().zip(&self.lengths) {
            header[at..at + 8].copy_from_slice(&(*n as u64).to_le_bytes());
        }
        header[16..].copy_from_slice(&digest);
        Some(self.bytes)
    }
}

/// Removes the tables other builds of the binary kept in `dir` (`keep`'s prefix is this
/// build's): each is tens of MB, and no other build reads them.
fn prune(dir: &Path, keep: &Path) {
    let Some(prefix) = keep.file_name().and_then(|n| n.to_str()).and_then(|n| n.split('-').next()) else {
        return;
    };
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if name.ends_with(".bin") && !name.starts_with(&format!("{prefix}-")) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dipolar_core::synth::synthesize_profile;
    use dipolar_core::{Channel, FitOptions, Medium, ProfileInput, StripePattern, fit_profile};

    /// A small dipole table (the default's shape at a tenth of its size).
    fn spec() -> TableSpec {
        let mut spec = TableSpec::for_channel(Channel::G, StripePattern::default(), 1.3);
        (spec.rd_steps, spec.ld_steps) = (20, 24);
        spec
    }

    /// The same entries to the bit, and the same fits (which read the forms too).
    fn same(a: &ScatterTable, b: &ScatterTable) -> bool {
        let s = a.spec();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let entries =
            (0..s.rd_steps).all(|i| (0..s.ld_steps).all(|j| bits(a.entry(i, j)) == bits(b.entry(i, j))));
        let fits = (0..20).all(|k| {
            let medium =
                Medium::from_rd_ld(0.2 + 0.02 * f64::from(k), 0.6 + 0.1 * f64::from(k), 1.3).unwrap();
            let profile = synthesize_profile(&medium, &StripePattern::default(), 3.0, 0.3).unwrap();
            let input = ProfileInput {
                pixel: dipolar_core::camera::pixel_area::PixelFootprint::POINT,
                rd: medium.rd(),
                pitch_mm: 0.3,
                profile: &profile,
                column_px: Some(3.0),
                blur_px: 0.0,
            };
            let fit = |t: &ScatterTable| format!("{:?}", fit_profile(t, &input, &FitOptions::default()));
            fit(a) == fit(b)
        });
        entries && fits
    }

    #[test]
    fn a_kept_table_reads_back_bit_for_bit_and_a_damaged_file_is_rebuilt() {
        let dir = std::env::temp_dir().join(format!("dipolar-table-cache-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let fresh = build(spec()).unwrap();
        let first = build_cached(spec(), &dir).unwrap();
        let path = file_for(&spec(), &dir).unwrap();
        assert!(path.is_file(), "the first fit keeps its table");
        assert!(Kept::read(&path).is_ok());
        let second = build_cached(spec(), &dir).unwrap();
        assert!(same(&fresh, &first) && same(&fresh, &second));
        // Damaged in the payload, truncated, or not a cache file at all: rebuilt alike
        // and kept again.
        let bytes = std::fs::read(&path).unwrap();
        let mut flipped = bytes.clone();
        let last = flipped.len() - 1;
        flipped[last] ^= 1;
        for damaged in [flipped, bytes[..bytes.len() / 2].to_vec(), b"hello".to_vec()] {
            std::fs::write(&path, &damaged).unwrap();
            assert!(Kept::read(&path).is_err());
            let again = build_cached(spec(), &dir).unwrap();
            assert!(same(&fresh, &again));
            assert_eq!(std::fs::read(&path).unwrap(), bytes, "kept again, as first written");
        }
        // Another build's file is removed when this one keeps a table.
        let other = dir.join("0123456789abcdef-000000000000000000000000.bin");
        std::fs::write(&other, b"x").unwrap();
        std::fs::remove_file(&path).unwrap();
        build_cached(spec(), &dir).unwrap();
        assert!(!other.exists() && path.is_file());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn only_dipole_tables_are_kept_and_specs_get_their_own_files() {
        let dir = Path::new("/nonexistent");
        let a = file_for(&spec(), dir).unwrap();
        let mut other = spec();
        other.eta = 1.4;
        assert_ne!(a, file_for(&other, dir).unwrap());
        assert_eq!(a, file_for(&spec(), dir).unwrap());
    }
}
