//! `cargo test --workspace`, its test binaries run by this runner.
//!
//! `cargo test` runs one test binary after another, and each binary's run is as long as
//! its slowest test: the native library's (GigE Vision captures, serialised on one
//! port) and the CLI's (the quick report, headless Chromium) are each about two minutes
//! on two cores, mostly one long test beside idle threads. Run side by side they overlap
//! (about 50 s saved, docs/performance.md "CI from nothing"): [`JOBS`] = 2;
//! `XTASK_TEST_JOBS=1` one at a time, as cargo. cargo-nextest does this
//! and more, but building it from source would cost CI more than it saves. Here: build
//! with cargo, run every test binary as cargo would (in its package's directory), with
//! its own output as cargo test prints it and its time, every failure named at the end;
//! the doc tests after, by cargo.

use super::{Result, cargo, run};
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Instant;

/// Test binaries run at once by default (each runs its tests on every core): two, which
/// saves about 50 s on 2 cores. Under that load the GigE Vision calibration test once
/// missed its 1.5 s frame timeouts while its fake camera traced a 640 x 480 board in the
/// frame callback (now traced when the operator moves the board), and once read the
/// previous pattern's late frame (now dropped by `dipolar_camera::Camera::grab`); it
/// passed beside two busy cores since. `XTASK_TEST_JOBS=1` runs them one at a time.
const JOBS: usize = 2;

fn jobs() -> usize {
    std::env::var("XTASK_TEST_JOBS").ok().and_then(|j| j.parse().ok()).filter(|&j| j >= 1).unwrap_or(JOBS)
}

/// A test binary cargo built, and the package directory it runs in.
struct Binary {
    executable: PathBuf,
    package_dir: PathBuf,
}

/// Builds the workspace's tests, runs every test binary, then the doc tests. `env`:
/// variables the tests see.
pub fn workspace(env: &[(&str, &str)]) -> Result {
    let mut build = cargo();
    build.args(["test", "--workspace", "--no-run", "--message-format=json-render-diagnostics"]);
    build.stdout(Stdio::piped()).stderr(Stdio::inherit());
    let start = Instant::now();
    eprintln!("\n==> cargo test --workspace --no-run");
    let out = build.output().map_err(|e| format!("cargo test --no-run: cannot start: {e}"))?;
    if !out.status.success() {
        return Err(format!("building the tests failed ({})", out.status));
    }
    let binaries = binaries(&String::from_utf8_lossy(&out.stdout));
    if binaries.is_empty() {
        return Err("cargo test --no-run reported no test binaries".into());
    }
    eprintln!("    (built {} test binaries in {:.1} s)", binaries.len(), start.elapsed().as_secs_f64());
    run_all(binaries, env)?;
    let mut doc = cargo();
    doc.args(["test", "--workspace", "--doc"]);
    for (k, v) in env {
        doc.env(k, v);
    }
    run(doc, "cargo test --workspace --doc")
}

/// The test executables of cargo's JSON messages (`compiler-artifact` with an
/// `executable` and `"test":true` in its profile), largest first: the largest hold the
/// most tests and start first.
fn binaries(messages: &str) -> Vec<Binary> {
    let mut found: Vec<(u64, Binary)> = messages
        .lines()
        .filter(|l| l.contains("\"reason\":\"compiler-artifact\"") && profile_is_test(l))
        .filter_map(|l| {
            let executable = PathBuf::from(string_field(l, "executable")?);
            let manifest = PathBuf::from(string_field(l, "manifest_path")?);
            let package_dir = manifest.parent()?.to_path_buf();
            let size = std::fs::metadata(&executable).map(|m| m.len()).unwrap_or(0);
            Some((size, Binary { executable, package_dir }))
        })
        .collect();
    found.sort_by_key(|b| std::cmp::Reverse(b.0));
    found.dedup_by(|a, b| a.1.executable == b.1.executable);
    found.into_iter().map(|(_, b)| b).collect()
}

/// Whether the artifact was compiled as a test harness: `"test":true` in its `profile`
/// object (its `target` has a `"test"` key of its own, whether tests are enabled).
fn profile_is_test(line: &str) -> bool {
    let Some(start) = line.find("\"profile\":{") else { return false };
    let profile = &line[start..];
    let profile = &profile[..profile.find('}').unwrap_or(profile.len())];
    profile.contains("\"test\":true")
}

/// The string value of `"key":"..."` in one JSON line (cargo escapes only `"` and `\`
/// in paths, which ours do not contain; a line with them is skipped).
fn string_field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let tag = format!("\"{key}\":\"");
    let start = line.find(&tag)? + tag.len();
    let rest = &line[start..];
    let end = rest.find('"')?;
    let value = &rest[..end];
    (!value.contains('\\')).then_some(value)
}

/// Runs every binary, `JOBS` at a time. Each one's output is cargo test's own (`running N
/// tests`, a line per test, `test result: ...`), under cargo's `Running` header: streamed
/// as it comes when one runs at a time, printed whole when it ends otherwise.
fn run_all(binaries: Vec<Binary>, env: &[(&str, &str)]) -> Result {
    let start = Instant::now();
    let total = binaries.len();
    let jobs = jobs();
    eprintln!("\n==> {total} test binaries, {jobs} at a time");
    let (tx, rx) = mpsc::channel::<(String, f64, std::io::Result<Output>)>();
    let mut queue = binaries.into_iter();
    let mut running = 0;
    let mut failed = Vec::new();
    let spawn = |b: Binary, tx: mpsc::Sender<_>| {
        let env: Vec<(String, String)> = env.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        std::thread::spawn(move || {
            let name = format!(
                "{} ({})",
                b.executable.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                b.package_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
            );
            let mut cmd = Command::new(&b.executable);
            cmd.current_dir(&b.package_dir).envs(env);
            let began = Instant::now();
            let out = if jobs == 1 {
                println!("     Running {}", b.executable.display());
                cmd.stdout(Stdio::inherit()).stderr(Stdio::inherit());
                cmd.status().map(|status| Output { status, stdout: Vec::new(), stderr: Vec::new() })
            } else {
                cmd.output()
            };
            let _ = tx.send((name, began.elapsed().as_secs_f64(), out));
        });
    };
    for b in queue.by_ref().take(jobs) {
        spawn(b, tx.clone());
        running += 1;
    }
    while running > 0 {
        let (name, seconds, out) = rx.recv().map_err(|e| format!("test runner: {e}"))?;
        running -= 1;
        match out {
            Ok(o) => {
                if jobs > 1 {
                    println!("     Running {name}");
                    print!("{}", String::from_utf8_lossy(&o.stdout));
                    eprint!("{}", String::from_utf8_lossy(&o.stderr));
                }
                if o.status.success() {
                    eprintln!("    ({name}: {seconds:.1} s)");
                } else {
                    eprintln!("    ({name}: FAILED, {}, {seconds:.1} s)", o.status);
                    failed.push(name);
                }
            }
            Err(e) => {
                eprintln!("    {name}: cannot start: {e}");
                failed.push(name);
            }
        }
        if let Some(b) = queue.next() {
            spawn(b, tx.clone());
            running += 1;
        }
    }
    eprintln!("    ({total} test binaries: {:.1} s)", start.elapsed().as_secs_f64());
    if failed.is_empty() { Ok(()) } else { Err(format!("tests failed in: {}", failed.join(", "))) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_executables_are_read_from_cargo_messages() {
        let messages = concat!(
            r#"{"reason":"compiler-artifact","package_id":"a","manifest_path":"/w/native/Cargo.toml","target":{"kind":["lib"]},"profile":{"opt_level":"2","test":true},"executable":"/w/target/debug/deps/dipolar-1"}"#,
            "\n",
            r#"{"reason":"compiler-artifact","manifest_path":"/w/native/Cargo.toml","target":{"kind":["bin"],"test":true},"profile":{"opt_level":"2","test":false},"executable":"/w/target/debug/dipolar"}"#,
            "\n",
            r#"{"reason":"compiler-artifact","manifest_path":"/w/shared/Cargo.toml","profile":{"test":true},"executable":null}"#,
            "\n",
            r#"{"reason":"build-finished","success":true}"#,
        );
        let found = binaries(messages);
        assert_eq!(found.len(), 1, "only test executables");
        assert_eq!(found[0].executable, PathBuf::from("/w/target/debug/deps/dipolar-1"));
        assert_eq!(found[0].package_dir, PathBuf::from("/w/native"));
        assert_eq!(string_field(r#"{"a":"x\"y"}"#, "a"), None, "escaped values are not guessed at");
    }
}
