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
    // Port 3956 is shared with every other fake camera on this machine.
    let _port = dipolar_camera::PortLock::acquire().expect("the fake camera's port lock");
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
    let run = |command: &str, out: &Path, extra: &[&str]| {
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
        let mut args = vec![command, "--no-gray-rows", "--no-prompt", "--quiet"];
        for (k, v) in options.iter().filter(|(k, _)| !extra.contains(k)) {
            args.extend([*k, *v]);
        }
        args.extend(extra);
        dipolar(&args)
    };
    let capture = |out: &Path, extra: &[&str]| run("capture", out, extra);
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
    let o = Command::new(env!("CARGO_BIN_EXE_dipolar"))
        .args(["capture", "--camera", "127.0.0.1", "--rig", s(&rig), "--projector", "HDMI-1", "--out"])
        .arg(dir.join("c5"))
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("projector window"), "{}", text(&o.stderr));
    // The rig's camera is 320 x 240: another region is refused before frames land.
    let o = capture(&dir.join("c6"), &["--region", "0,0,256,256"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("calibration is for 320x240"), "{}", text(&o.stderr));
    // `dipolar calibrate` needs the board in view: the fake camera shows none.
    let rows_patterns = dir.join("patterns-rows");
    let o = dipolar(&["patterns", "--projector", "1024x768", "--out", s(&rows_patterns)]);
    assert!(o.status.success());
    let o = dipolar(&[
        "calibrate",
        "--camera",
        "127.0.0.1",
        "--projector",
        "headless",
        "--patterns",
        s(&rows_patterns),
        "--settle-ms",
        "0",
        "--latency-ms",
        "0",
        "--region",
        "0,0,320,240",
        "--exposure-us",
        "1000",
        "--views",
        "3",
        "--no-prompt",
        "--out",
        s(&dir.join("rig-out.json")),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("corners of the board are not all visible"), "{}", text(&o.stderr));
    assert!(!dir.join("rig-out.json").exists());
    let o = dipolar(&["calibrate", "--projector", "headless", "--patterns", s(&patterns), "--out", "x.json"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("Gray codes of the rows"), "{}", text(&o.stderr));
    // `dipolar scan` chains capture and fit: the fake camera does not see the rig, so
    // the fit refuses its frames, and the capture stays.
    let scan_dir = dir.join("scan");
    let _ = std::fs::remove_dir_all(&scan_dir);
    let o = run("scan", &scan_dir, &["--no-view", "--face", s(&dir.join("face"))]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("reflectance standard"), "{}", text(&o.stderr));
    assert!(scan_dir.join("capture.json").is_file(), "the capture is kept");
    assert!(!dir.join("face").exists());
    drop(fake);
    let o = capture(&dir.join("c7"), &[]);
    assert_eq!(o.status.code(), Some(1), "no camera any more");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A screenshot of the X root window (`xwd -root`), as RGB bytes.
fn screenshot(display: &str) -> (u32, u32, Vec<[u8; 3]>) {
    let o = Command::new("xwd")
        .args(["-root", "-silent", "-display", display])
        .output()
        .expect("xwd runs (x11-apps)");
    assert!(o.status.success(), "xwd: {}", text(&o.stderr));
    let b = &o.stdout;
    let field = |i: usize| u32::from_be_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]]);
    let (header, width, height) = (field(0) as usize, field(4), field(5));
    let (byte_order, bits_per_pixel, bytes_per_line) = (field(7), field(11), field(12) as usize);
    let (red, green, blue, colours) = (field(14), field(15), field(16), field(19) as usize);
    assert_eq!(bits_per_pixel, 32, "a 24-bit Xvfb screen");
    let data = &b[header + 12 * colours..];
    let channel = |v: u32, mask: u32| ((v & mask) >> mask.trailing_zeros()) as u8;
    let mut rgb = Vec::with_capacity((width * height) as usize);
    for row in 0..height as usize {
        for column in 0..width as usize {
            let p = &data[row * bytes_per_line + 4 * column..][..4];
            let v = if byte_order == 0 {
                u32::from_le_bytes([p[0], p[1], p[2], p[3]])
            } else {
                u32::from_be_bytes([p[0], p[1], p[2], p[3]])
            };
            rgb.push([channel(v, red), channel(v, green), channel(v, blue)]);
        }
    }
    (width, height, rgb)
}

/// Xvfb on a free display of its own (it picks one and says which), stopped when
/// dropped.
struct Xvfb(Child, String);

impl Xvfb {
    fn start(size: &str) -> Xvfb {
        use std::io::BufRead;
        let mut child = Command::new("Xvfb")
            .args(["-displayfd", "1", "-screen", "0", &format!("{size}x24"), "-nolisten", "tcp"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb runs (Debian's xvfb; `cargo xtask test` installs it)");
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let number: u32 = line.trim().parse().expect("Xvfb names its display");
        Xvfb(child, format!(":{number}"))
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        // SIGTERM, so that Xvfb removes its lock and socket.
        let _ = Command::new("kill").arg(self.0.id().to_string()).status();
        let _ = self.0.wait();
    }
}

#[test]
fn the_projector_window_shows_each_pattern_pixel_for_pixel_under_xvfb() {
    use std::io::{BufRead, BufReader, Write};
    let x = Xvfb::start("1024x768");
    let o = Command::new(env!("CARGO_BIN_EXE_dipolar"))
        .args(["capture", "--projector-list"])
        .env("DISPLAY", &x.1)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).starts_with("0  ") && text(&o.stdout).contains("1024x768"),
        "{}",
        text(&o.stdout)
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_dipolar"))
        .args(["project", "--projector", "0", "--stripe-width", "8", "--stripe-gap", "32"])
        .env("DISPLAY", &x.1)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    let mut output = BufReader::new(child.stdout.take().unwrap());
    // What each pattern lights (docs/pattern-sequence.md), checked against the screen.
    let gray = |v: u32| v ^ (v >> 1);
    type Lit<'a> = &'a dyn Fn(u32, u32) -> bool;
    let cases: [(&str, Option<usize>, Lit); 5] = [
        ("stripe-03", None, &|c, _| (c + 40 - 3) % 40 < 8),
        ("gray-col-02", Some(1), &|c, _| (gray(c) >> (9 - 2)) & 1 == 1),
        ("gray-col-09-inv", Some(0), &|c, _| (gray(c) & 1) == 0),
        ("full", Some(2), &|_, _| true),
        ("black", None, &|_, _| false),
    ];
    for (name, primary, lit) in cases {
        let line = match primary {
            None => name.to_string(),
            Some(p) => format!("{name} {}", ["red", "green", "blue"][p]),
        };
        writeln!(input, "{line}").unwrap();
        input.flush().unwrap();
        let mut answer = String::new();
        output.read_line(&mut answer).unwrap();
        assert_eq!(answer.trim(), format!("shown {line}"), "{line}");
        let (w, h, screen) = screenshot(&x.1);
        assert_eq!((w, h), (1024, 768));
        let mut wrong = 0;
        for row in 0..h {
            for column in 0..w {
                let want: [u8; 3] = if lit(column, row) {
                    match primary {
                        None => [255; 3],
                        Some(p) => {
                            let mut c = [0; 3];
                            c[p] = 255;
                            c
                        }
                    }
                } else {
                    [0; 3]
                };
                if screen[(row * w + column) as usize] != want {
                    wrong += 1;
                }
            }
        }
        assert_eq!(wrong, 0, "{line}: {wrong} screen pixels differ from the pattern");
    }
    drop(input);
    let status = child.wait().unwrap();
    assert!(status.success());
    // A monitor that does not exist, and a pattern name that does not: messages.
    let o = Command::new(env!("CARGO_BIN_EXE_dipolar"))
        .args(["project", "--projector", "HDMI-7"])
        .env("DISPLAY", &x.1)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("no monitor `HDMI-7`"), "{}", text(&o.stderr));
    let o = Command::new("sh")
        .args(["-c", &format!("echo stripe-99 | DISPLAY={} {} project", x.1, env!("CARGO_BIN_EXE_dipolar"))])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("not a pattern"), "{}", text(&o.stderr));
}
