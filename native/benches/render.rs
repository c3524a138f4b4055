//! Benchmark of the renderers: simulate and fit the default capture
//! (640 x 480), then relight the face under `examples/lights/stripes-and-spots.toml`
//! on the GPU (at full and half texture resolution, 7 and 3 Gaussians) and on the CPU
//! reference, each with and without shadows and subsurface, printing the time of each
//! and the work it reports. Targets on a 2-core machine without a GPU (lavapipe): the
//! GPU render under 5 s, the CPU reference under 60 s.
//!
//! `cargo bench -p dipolar --bench render` (harness-free, one run each). Exits non-zero
//! when a target is missed.
#![expect(
    clippy::disallowed_macros,
    clippy::disallowed_methods,
    reason = "a bench harness: prints its verdicts, writes its scratch scene, and fails the run by its exit code"
)]

use std::path::Path;
use std::process::Command;
use std::time::Instant;

fn dipolar(args: &[&str]) -> (f64, String) {
    let start = Instant::now();
    let out =
        Command::new(env!("CARGO_BIN_EXE_dipolar")).args(args).output().expect("the dipolar binary runs");
    let seconds = start.elapsed().as_secs_f64();
    assert!(out.status.success(), "dipolar {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
    (seconds, String::from_utf8_lossy(&out.stdout).into_owned())
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::temp_dir().join(format!("dipolar-bench-render-{}", std::process::id()));
    let (capture, face) = (dir.join("capture"), dir.join("face"));
    let s = |p: &Path| p.display().to_string();
    let scene = s(&root.join("examples/scenes/default.toml"));
    dipolar(&["simulate", &scene, "--out", &s(&capture), "-q"]);
    dipolar(&["fit", &s(&capture), "--out", &s(&face), "-q"]);
    let rig_text =
        std::fs::read_to_string(root.join("examples/lights/stripes-and-spots.toml")).expect("the rig");
    let plain = dir.join("plain.toml");
    std::fs::write(
        &plain,
        rig_text
            .replace("shadows = true", "shadows = false")
            .replace("subsurface = true", "subsurface = false"),
    )
    .expect("writable temp");
    let rig = s(&root.join("examples/lights/stripes-and-spots.toml"));
    let mut failed = false;
    let image = s(&dir.join("out.exr"));
    for (label, args, target) in [
        ("gpu, 7 Gaussians", vec!["--backend", "gpu"], 5.0),
        ("gpu, texture 1/2", vec!["--backend", "gpu", "--texture-scale", "2"], 5.0),
        ("gpu, 3 Gaussians", vec!["--backend", "gpu", "--gaussians", "3"], 5.0),
        ("cpu reference", vec!["--backend", "cpu"], 60.0),
    ] {
        for (rig_label, rig) in [("demo rig", rig.as_str()), ("no shadows, no subsurface", &s(&plain))] {
            let mut all =
                vec!["render", face.to_str().expect("utf-8 temp"), "--lights", rig, "--out", &image, "-q"];
            all.extend(&args);
            let (seconds, text) = dipolar(&all);
            let verdict = if seconds < target { "ok" } else { "MISSED" };
            failed |= seconds >= target;
            let work = text.lines().nth(1).unwrap_or("");
            println!("{label}, {rig_label}: {seconds:.2} s (target < {target} s: {verdict})\n  {work}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    if failed {
        std::process::exit(1);
    }
}
