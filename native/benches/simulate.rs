//! Benchmark of the simulator against its target: a 640 x 480 capture of the full
//! sequence (40 stripes, Gray codes of columns and rows, fully lit, black, two
//! exposures, the reflectance standard) with every effect on must take under 2 minutes
//! on a 2-core machine, and near-instantly with none. Runs the release binary on the
//! bundled scenes and prints the per-stage split from each capture's manifest.
//!
//! `cargo bench -p dipolar --bench simulate` (harness-free: one run per scene, since a
//! run is long; rerun for spread). Exits non-zero when a target is missed.
#![expect(
    clippy::disallowed_macros,
    clippy::disallowed_methods,
    reason = "a bench harness: prints its verdicts and fails the run by its exit code"
)]

use std::process::Command;
use std::time::Instant;

fn main() {
    let exe = env!("CARGO_BIN_EXE_dipolar");
    let scenes = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/scenes");
    let out = std::env::temp_dir().join(format!("dipolar-bench-simulate-{}", std::process::id()));
    let mut failed = false;
    for (scene, target_s) in
        [("no-effects.toml", 15.0), ("default.toml", 120.0), ("every-effect.toml", 120.0)]
    {
        let dir = out.join(scene.trim_end_matches(".toml"));
        let start = Instant::now();
        let status = Command::new(exe)
            .args(["simulate", &format!("{scenes}/{scene}"), "--out"])
            .arg(&dir)
            .arg("--quiet")
            .stdout(std::process::Stdio::null())
            .status()
            .expect("the dipolar binary runs");
        let seconds = start.elapsed().as_secs_f64();
        assert!(status.success(), "dipolar simulate {scene} failed");
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("capture.json")).expect("a manifest"))
                .expect("JSON");
        let frames = manifest["frames"].as_array().map_or(0, Vec::len);
        let verdict = if seconds < target_s { "ok" } else { "MISSED" };
        failed |= seconds >= target_s;
        println!("simulate {scene}: {seconds:.1} s for {frames} frames (target < {target_s} s: {verdict})");
        for t in manifest["timings_s"].as_array().into_iter().flatten() {
            println!(
                "  {:38} {:7.2} s",
                t["stage"].as_str().unwrap_or("?"),
                t["seconds"].as_f64().unwrap_or(0.0)
            );
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    if failed {
        std::process::exit(1);
    }
}
