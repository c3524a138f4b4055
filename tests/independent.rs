//! Captures rendered by a renderer no one on this project wrote (Mitsuba 3's volumetric
//! path tracer, `tools/independent/render_capture.py`), fitted by the real binary: the
//! fit must recover the medium the renderer was given. Our own simulator shares the
//! fit's assumptions; this does not.
//!
//! `cargo xtask setup` installs Mitsuba into `tools/independent/.venv`; outside CI the
//! test is skipped with a note when it is missing.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The Python of the independent renderer's environment, if installed.
fn python() -> Option<PathBuf> {
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/independent/.venv/bin/python");
    if python.is_file() {
        return Some(python);
    }
    assert!(std::env::var("CI").is_err(), "CI must have the independent renderer: run cargo xtask setup");
    eprintln!("skipped: Mitsuba not installed (cargo xtask setup installs it)");
    None
}

/// Renders `case` into a fresh capture directory under the test's temporary folder.
fn render(python: &Path, case: &str, spp: u32) -> PathBuf {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("independent");
    std::fs::create_dir_all(&root).unwrap();
    let capture = root.join(case);
    let _ = std::fs::remove_dir_all(&capture);
    let _ = std::fs::remove_dir_all(root.join(format!("{case}.partial")));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/independent/render_capture.py");
    let o = Command::new(python)
        .arg(script)
        .arg(case)
        .arg("--out")
        .arg(&capture)
        .args(["--spp", &spp.to_string()])
        .output()
        .expect("the renderer runs");
    assert!(o.status.success(), "render {case}: {}", String::from_utf8_lossy(&o.stderr));
    capture
}

fn dipolar(args: &[&str]) -> std::process::Output {
    let o = Command::new(env!("CARGO_BIN_EXE_dipolar")).args(args).output().expect("dipolar runs");
    assert!(o.status.success(), "dipolar {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr));
    o
}

/// Median fitted `ld` over the face's fitted pixels, R G B, from its report.
fn fitted_ld(capture: &Path, face: &str, extra: &[&str]) -> [f64; 3] {
    let out = capture.with_file_name(face);
    let (capture, out) = (capture.to_str().unwrap(), out.to_str().unwrap());
    dipolar(&[&["fit", capture, "--out", out, "--eta", "1.0", "--model", "mc", "--quiet"], extra].concat());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(Path::new(out).join("report.json")).unwrap()).unwrap();
    assert!(report["pixels"]["fitted"].as_u64().unwrap() > 900, "fitted pixels: {}", report["pixels"]);
    ["R", "G", "B"].map(|c| report["statistics"]["ld"][c]["median"].as_f64().unwrap())
}

/// Skin1 (Jensen et al. 2001) under the default stripes, index-matched (eta 1.0): the
/// medium's `ld` per channel, mm.
const SKIN1_LD_MM: [f64; 3] = [3.6733, 1.3665, 0.6827];

#[test]
fn an_index_matched_plane_of_skin1_rendered_by_mitsuba() {
    let Some(python) = python() else { return };
    let capture = render(&python, "plane0-skin1", 256);
    let check = dipolar(&["check", capture.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&check.stdout).contains("valid dipolar-capture/3"));

    let ld = fitted_ld(&capture, "plane0-skin1-face", &[]);
    let bias = |c: usize, ld: &[f64; 3]| ld[c] / SKIN1_LD_MM[c] - 1.0;
    // Measured at 256 samples per pixel (docs/accuracy.md, "An independent renderer"),
    // 2026-12-25, toward each pixel's exact angle: R / G / B -23.6 / -3.4 / +2.1 % (before
    // it, toward the last exit band's mean: -36 / -9 / -2.5 %). At 1024 samples -14.3 /
    // -0.6 / +2.5 %: red's shortfall is mostly Mitsuba's noise (23 % per reading in red
    // at 1024 samples) taken as indirect light by each pixel's free offset; without the
    // offset red reads -11 % (256) and -7 % (1024). The 5 % is met in green and
    // blue, not in red.
    assert!(bias(2, &ld).abs() < 0.05, "blue ld {ld:?}");
    assert!(bias(1, &ld).abs() < 0.06, "green ld {ld:?}");
    assert!(bias(0, &ld).abs() < 0.30, "red ld {ld:?}");

    // The indirect light pooled over 5 mm of skin: noise averages out of it instead of
    // each pixel's clamped offset keeping it (red -17.5 % measured).
    let pooled = fitted_ld(&capture, "plane0-skin1-pooled", &["--indirect-pool-mm", "5"]);
    assert!(bias(0, &pooled).abs() < bias(0, &ld).abs() - 0.03, "red ld pooled {pooled:?} vs {ld:?}");
    assert!(bias(1, &pooled).abs() < 0.05 && bias(2, &pooled).abs() < 0.05, "pooled {pooled:?}");

    // What a camera records: each pixel integrates over its area (3.2 projector pixels
    // across the stripes here). Taken for a point, the same capture reads blue ld half
    // as long again.
    let point = fitted_ld(&capture, "plane0-skin1-point", &["--point-pixels"]);
    assert!(bias(2, &point) > 0.3, "blue ld as points {point:?}");
}
