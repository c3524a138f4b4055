//! `dipolar cameras` and `dipolar capture` against aravis' GigE Vision fake camera run
//! as a separate process (`arv-fake-gv-camera-0.8`, from aravis-tools): listing, opening
//! and a headless capture over the network path, and the refusals around it. (The
//! in-process fake camera, with simulated frames, an unplug and a resume, is tested in
//! `native/src/capture/tests.rs`.) One test: the camera's port 3956 is shared.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn dipolar(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dipolar"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the dipolar binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The fake camera process, killed when dropped.
struct FakeCamera(Child);

impl FakeCamera {
    fn start() -> FakeCamera {
        let child = Command::new("arv-fake-gv-camera-0.8")
            .args(["-i", "127.0.0.1"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("arv-fake-gv-camera-0.8 runs (Debian's aravis-tools; `cargo xtask test` installs it)");
        FakeCamera(child)
    }
}

impl Drop for FakeCamera {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dipolar-capture-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn cameras_and_capture_work_over_gige_vision_with_a_separate_fake_camera() {
    let fake = FakeCamera::start();
    // Discovery: the camera appears within a few seconds.
    let start = Instant::now();
    let listed = loop {
        let o = dipolar(&["cameras", "--json"]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        if v.as_array().is_some_and(|a| !a.is_empty()) || start.elapsed() > Duration::from_secs(10) {
            break v;
        }
    };
    let camera = &listed[0];
    assert_eq!(camera["address"], "127.0.0.1", "{listed}");
    assert_eq!(camera["vendor"], "Aravis");
    assert_eq!(camera["protocol"], "GigEVision");
    let formats = camera["features"]["PixelFormat"].as_str().unwrap();
    assert!(formats.contains("Mono16"), "{formats}");
    assert!(camera["features"]["TriggerSoftware"] == "available", "{camera}");
    let o = dipolar(&["cameras"]);
    assert!(text(&o.stdout).contains("Aravis-Fake-GV01") && text(&o.stdout).contains("ExposureTime"));

    let dir = scratch("gv");
    let (rig, patterns, out) = (dir.join("rig.json"), dir.join("patterns"), dir.join("capture"));
    let o = dipolar(&["scene", "../examples/scenes/flat-slab.toml", "--rig", s(&rig)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stripes = ["--stripe-width", "4", "--stripe-gap", "4"];
    let o = dipolar(
        &[&["patterns", "--projector", "1024x768", "--no-gray-rows", "--out", s(&patterns)][..], &stripes]
            .concat(),
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    // `extra` may replace any of the options given here (clap refuses one twice).
    let capture = |out: &Path, extra: &[&str]| {
        let (rig, patterns) = (s(&rig), s(&patterns));
        let options = [
            ("--camera", "127.0.0.1"),
            ("--projector", "headless"),
            ("--rig", rig),
            ("--patterns", patterns),
            ("--settle-ms", "0"),
            ("--latency-ms", "0"),
            ("--region", "0,0,320,240"),
            ("--exposure-us", "1000"),
            ("--brackets", "1"),
            ("--frame-rate", "100"),
            ("--stripe-width", "4"),
            ("--stripe-gap", "4"),
            ("--out", s(out)),
        ];
        let mut args = vec!["capture", "--no-gray-rows", "--no-prompt", "--quiet"];
        for (k, v) in options.iter().filter(|(k, _)| !extra.contains(k)) {
            args.extend([*k, *v]);
        }
        args.extend(extra);
        dipolar(&args)
    };
    let o = capture(&out, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // Headless cues: each pattern in each primary (the camera is mono), then the manifest.
    let stdout = text(&o.stdout);
    let cues: Vec<&str> = stdout.lines().filter(|l| l.starts_with("show ")).collect();
    let images = 2 + 8 + 2 * 10; // black, full, 8 stripes, 10 Gray-code bits of 1024 columns and inverses
    assert_eq!(cues.len(), 3 * (images + 1), "{stdout}");
    for cue in &cues {
        let file = cue.trim_start_matches("show ").rsplit_once(' ').unwrap().0;
        assert!(Path::new(file).is_file(), "{cue}");
    }
    assert!(stdout.trim_end().ends_with("capture.json"));
    let stderr = text(&o.stderr);
    assert!(stderr.contains("patterns/s") && stderr.contains("published"), "{stderr}");
    let check = dipolar(&["check", s(&out)]);
    assert!(check.status.success(), "{}", text(&check.stderr));
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("capture.json")).unwrap()).unwrap();
    assert_eq!(manifest["source"]["kind"], "camera");
    assert_eq!(manifest["camera"]["bit_depth"], 16);
    assert_eq!(manifest["frames"].as_array().unwrap().len(), images);
    assert!(!out.join("capture.partial.json").exists());

    // A complete capture is never overwritten, nor resumed.
    let before = std::fs::read(out.join("capture.json")).unwrap();
    let o = capture(&out, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("already holds a complete capture"), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(out.join("capture.json")).unwrap(), before);
    let o = dipolar(&["capture", "--resume", s(&out), "--projector", "headless", "--patterns", s(&patterns)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("nothing to resume"), "{}", text(&o.stderr));

    // What the camera cannot do, or a camera that is not there: a message, exit 1.
    let o = capture(&dir.join("c2"), &["--pixel-format", "BayerRG16"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("camera offers"), "{}", text(&o.stderr));
    let o = capture(&dir.join("c3"), &["--camera", "no-such-camera"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("no camera `no-such-camera`"), "{}", text(&o.stderr));
    let o = capture(&dir.join("c4"), &["--region", "0,0,4000,240"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("outside"), "{}", text(&o.stderr));
    let o = capture(&dir.join("c5"), &["--projector", "hdmi-1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("headless"), "{}", text(&o.stderr));
    // The rig's camera is 320 x 240: another region is refused before frames land.
    let o = capture(&dir.join("c6"), &["--region", "0,0,256,256"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("calibration is for 320x240"), "{}", text(&o.stderr));
    drop(fake);
    let o = capture(&dir.join("c7"), &[]);
    assert_eq!(o.status.code(), Some(1), "no camera any more");
    let _ = std::fs::remove_dir_all(&dir);
}
