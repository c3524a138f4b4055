//! A corpus of broken inputs against the real `dipolar` binary (docs/robustness.md): every file a
//! user or a stranger can hand it (capture manifest and frames, scene, face bundle and
//! maps, light rig, rig file, capture journal), damaged by class: truncated,
//! bit-flipped, wrong types, non-finite or negative pixels, absurd header sizes,
//! missing or duplicate frames, paths leaving the directory. Each run is bounded
//! (4 GiB of address space through `prlimit`, 120 s) and must end cleanly: exit 0, or
//! exit 1 with an `error:` line naming the damaged file; an earlier output it would
//! replace stays intact. `docs/robustness.md` lists the classes and what held.
#![expect(clippy::disallowed_methods, reason = "tests write their fixtures (and broken files) directly")]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_dipolar");

struct Run {
    code: Option<i32>,
    stderr: String,
    seconds: f64,
}

/// `dipolar args` under 4 GiB of address space, killed after 120 s.
fn bounded(args: &[&str]) -> Run {
    let start = Instant::now();
    let mut child = Command::new("prlimit")
        .arg(format!("--as={}", 4u64 << 30))
        .arg("--")
        .arg(BIN)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("prlimit (util-linux) runs");
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    Run { code: status.and_then(|s| s.code()), stderr, seconds: start.elapsed().as_secs_f64() }
}

/// Checks one case; returns a line for the summary.
fn check(class: &str, case: &str, args: &[&str], names: &str, must_fail: bool) -> (String, Option<i32>) {
    let run = bounded(args);
    let line = format!("{class:10} {case:44} exit {:?} in {:.2} s", run.code, run.seconds);
    match run.code {
        Some(0) if !must_fail => {}
        Some(1) => {
            let first = run.stderr.lines().find(|l| l.starts_with("error:")).unwrap_or("");
            assert!(!first.is_empty(), "{line}: no error line:\n{}", run.stderr);
            assert!(
                run.stderr.contains(names),
                "{line}: the message does not name `{names}`:\n{}",
                run.stderr
            );
        }
        _ => panic!("{line}: not a clean end (0 or 1; 1 where it must fail):\n{}", run.stderr),
    }
    (line, run.code)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dipolar-robust-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let target = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

fn sha256(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// Everything under `dir`, as (path, contents), to tell that nothing changed.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                out.push((e.path(), std::fs::read(e.path()).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn simulate(dir: &Path, effects: &str) -> PathBuf {
    simulate_with(dir, effects, &[])
}

/// [`simulate`] with more options of `dipolar simulate` (`--frames png`).
fn simulate_with(dir: &Path, effects: &str, options: &[&str]) -> PathBuf {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/scenes/default.toml"))
            .unwrap()
            .replace("resolution = [640, 480]", "resolution = [128, 96]");
    let text = format!("{}[effects]\n{effects}\n", text.split("[effects]").next().unwrap());
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let capture = dir.join("capture");
    let o = Command::new(BIN)
        .args(["simulate", s(&scene), "--out", s(&capture), "-q"])
        .args(options)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    capture
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Deterministic damage: `flips` single-bit flips spread over `bytes` from `seed`.
fn flip_bits(bytes: &mut [u8], seed: u64, flips: usize) {
    let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    for _ in 0..flips {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let i = (x % bytes.len() as u64) as usize;
        bytes[i] ^= 1 << (x >> 60 & 7);
    }
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn write_json(path: &Path, v: &serde_json::Value) {
    std::fs::write(path, serde_json::to_string_pretty(v).unwrap()).unwrap();
}

/// Replaces frame `index`'s file by `bytes` and updates its checksum (so only the
/// content is wrong).
fn replace_frame(dir: &Path, index: usize, bytes: &[u8]) -> String {
    let mut m = json(&dir.join("capture.json"));
    let file = m["frames"][index]["file"].as_str().unwrap().to_string();
    std::fs::write(dir.join(&file), bytes).unwrap();
    m["frames"][index]["sha256"] = sha256(bytes).into();
    write_json(&dir.join("capture.json"), &m);
    file
}

/// An EXR of `w x h` with channels R, G, B of `value`.
fn exr(w: usize, h: usize, value: f32) -> Vec<u8> {
    use exr::prelude::*;
    let channels: Vec<AnyChannel<FlatSamples>> =
        ["R", "G", "B"].iter().map(|c| AnyChannel::new(*c, FlatSamples::F32(vec![value; w * h]))).collect();
    let image = Image::from_channels((w, h), AnyChannels::sort(channels.into()));
    let mut out = std::io::Cursor::new(Vec::new());
    image.write().to_buffered(&mut out).unwrap();
    out.into_inner()
}

/// `bytes` (an EXR) with its data and display windows declaring `w x h`.
fn exr_declaring(mut bytes: Vec<u8>, w: i32, h: i32) -> Vec<u8> {
    for name in [&b"dataWindow\0box2i\0"[..], &b"displayWindow\0box2i\0"[..]] {
        let at = bytes.windows(name.len()).position(|x| x == name).unwrap() + name.len() + 4;
        bytes[at + 8..at + 12].copy_from_slice(&(w - 1).to_le_bytes());
        bytes[at + 12..at + 16].copy_from_slice(&(h - 1).to_le_bytes());
    }
    bytes
}

/// A PNG whose header declares `w x h` (checksum of the header chunk fixed) and no data.
fn png_declaring(w: u32, h: u32) -> Vec<u8> {
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([16, 2, 0, 0, 0]); // 16-bit RGB
    let crc = crc32(&ihdr);
    let mut out = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    out.extend(13u32.to_be_bytes());
    out.extend(&ihdr);
    out.extend(crc.to_be_bytes());
    out.extend([0, 0, 0, 0]);
    out.extend(b"IEND");
    out.extend(crc32(b"IEND").to_be_bytes());
    out
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

mod captures;
mod files;
mod hard_cases;
