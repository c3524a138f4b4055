//! A corpus of broken inputs against the real `dipolar` binary (issue 9): every file a
//! user or a stranger can hand it (capture manifest and frames, scene, face bundle and
//! maps, light rig, rig file, capture journal), damaged by class: truncated,
//! bit-flipped, wrong types, non-finite or negative pixels, absurd header sizes,
//! missing or duplicate frames, paths leaving the directory. Each run is bounded
//! (4 GiB of address space through `prlimit`, 120 s) and must end cleanly: exit 0, or
//! exit 1 with an `error:` line naming the damaged file; an earlier output it would
//! replace stays intact. `docs/robustness.md` lists the classes and what held.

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
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/scenes/default.toml"))
            .unwrap()
            .replace("resolution = [640, 480]", "resolution = [128, 96]");
    let text = format!("{}[effects]\n{effects}\n", text.split("[effects]").next().unwrap());
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let capture = dir.join("capture");
    let o = Command::new(BIN).args(["simulate", s(&scene), "--out", s(&capture), "-q"]).output().unwrap();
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

#[test]
fn a_corpus_of_broken_captures_ends_cleanly_and_keeps_earlier_faces() {
    let root = scratch("captures");
    let exr_capture = simulate(&root, "subsurface = true");
    let png_root = root.join("png");
    std::fs::create_dir_all(&png_root).unwrap();
    let png_capture = simulate(&png_root, "subsurface = true\nsaturation = true");
    let face = root.join("face");
    let o = Command::new(BIN).args(["fit", s(&exr_capture), "--out", s(&face), "-q"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut face_before = snapshot(&face);
    let mut lines = Vec::new();
    let mut n = 0;
    // Each case: damage a copy, then `check` and `fit` (into the existing face).
    // `must_fail`: for `check` and `fit` (pixel values are the fit's business, not the
    // format's).
    let mut case =
        |class: &str, name: &str, base: &Path, damage: &dyn Fn(&Path) -> String, must_fail: (bool, bool)| {
            n += 1;
            let dir = root.join(format!("case-{n}"));
            copy_dir(base, &dir);
            let names = damage(&dir);
            lines.push(check(class, &format!("{name} (check)"), &["check", s(&dir)], &names, must_fail.0).0);
            let (line, code) = check(
                class,
                &format!("{name} (fit)"),
                &["fit", s(&dir), "--out", s(&face), "-q"],
                &names,
                must_fail.1,
            );
            lines.push(line);
            let now = snapshot(&face);
            if code == Some(0) {
                face_before = now; // a fit that succeeds replaces the face, as it should
            } else {
                assert!(now == face_before, "{name}: a failed fit changed the earlier face");
            }
            let _ = std::fs::remove_dir_all(&dir);
        };
    let manifest = |d: &Path| d.join("capture.json");
    for cut in [0.0, 0.1, 0.5, 0.99] {
        case(
            "manifest",
            &format!("truncated to {:.0} %", cut * 100.0),
            &exr_capture,
            &|d| {
                let bytes = std::fs::read(manifest(d)).unwrap();
                std::fs::write(manifest(d), &bytes[..(bytes.len() as f64 * cut) as usize]).unwrap();
                "capture.json".into()
            },
            (true, true),
        );
    }
    for seed in 1..=6 {
        case(
            "manifest",
            &format!("8 bits flipped (seed {seed})"),
            &exr_capture,
            &|d| {
                let mut bytes = std::fs::read(manifest(d)).unwrap();
                flip_bits(&mut bytes, seed, 8);
                std::fs::write(manifest(d), bytes).unwrap();
                "capture".into()
            },
            (false, false),
        );
    }
    type Edit<'a> = &'a dyn Fn(&mut serde_json::Value);
    let edits: [(&str, Edit, &str); 9] = [
        ("exposures of the wrong type", &|m| m["exposures"] = "one".into(), "capture.json"),
        ("unknown field", &|m| m["colour"] = "blue".into(), "capture.json"),
        (
            "camera 100000 x 100000",
            &|m| m["camera"]["resolution"] = serde_json::json!([100000, 100000]),
            "capture",
        ),
        ("negative focal length", &|m| m["camera"]["focal_px"] = (-5.0).into(), "capture"),
        (
            "frame outside the directory",
            &|m| m["frames"][3]["file"] = "../../etc/passwd".into(),
            "etc/passwd",
        ),
        ("absolute frame path", &|m| m["frames"][3]["file"] = "/etc/passwd".into(), "/etc/passwd"),
        (
            "duplicate frame",
            &|m| {
                let f = m["frames"][2].clone();
                m["frames"][3] = f;
            },
            "capture",
        ),
        (
            "missing frame entry",
            &|m| {
                m["frames"].as_array_mut().unwrap().remove(4);
            },
            "capture",
        ),
        ("zero exposures", &|m| m["exposures"] = serde_json::json!([]), "capture"),
    ];
    for (name, edit, names) in edits {
        case(
            "manifest",
            name,
            &exr_capture,
            &|d| {
                let mut m = json(&manifest(d));
                edit(&mut m);
                write_json(&manifest(d), &m);
                names.into()
            },
            (true, true),
        );
    }
    case(
        "frames",
        "frame file deleted",
        &exr_capture,
        &|d| {
            let m = json(&manifest(d));
            let file = m["frames"][7]["file"].as_str().unwrap().to_string();
            std::fs::remove_file(d.join(&file)).unwrap();
            file
        },
        (true, true),
    );
    case(
        "frames",
        "frame changed after the manifest",
        &exr_capture,
        &|d| {
            let m = json(&manifest(d));
            let file = m["frames"][7]["file"].as_str().unwrap().to_string();
            let mut bytes = std::fs::read(d.join(&file)).unwrap();
            flip_bits(&mut bytes, 7, 1);
            std::fs::write(d.join(&file), bytes).unwrap();
            file
        },
        (true, true),
    );
    for (name, value) in
        [("NaN pixels", f32::NAN), ("infinite pixels", f32::INFINITY), ("negative pixels", -0.5)]
    {
        case(
            "frames",
            name,
            &exr_capture,
            &|d| replace_frame(d, 5, &exr(128, 96, value)),
            (false, !value.is_sign_negative()),
        );
    }
    case(
        "frames",
        "frame of the wrong size",
        &exr_capture,
        &|d| replace_frame(d, 5, &exr(10, 10, 0.1)),
        (true, true),
    );
    case(
        "frames",
        "EXR declaring 100000 x 100000",
        &exr_capture,
        &|d| replace_frame(d, 5, &exr_declaring(exr(128, 96, 0.1), 100_000, 100_000)),
        (true, true),
    );
    case(
        "frames",
        "EXR truncated",
        &exr_capture,
        &|d| {
            let bytes = exr(128, 96, 0.1);
            replace_frame(d, 5, &bytes[..bytes.len() / 2])
        },
        (true, true),
    );
    case(
        "frames",
        "EXR bit-flipped",
        &exr_capture,
        &|d| {
            let mut bytes = exr(128, 96, 0.1);
            flip_bits(&mut bytes, 3, 16);
            replace_frame(d, 5, &bytes)
        },
        (false, false),
    );
    case(
        "frames",
        "PNG declaring 100000 x 100000",
        &png_capture,
        &|d| replace_frame(d, 5, &png_declaring(100_000, 100_000)),
        (true, true),
    );
    case(
        "frames",
        "PNG truncated",
        &png_capture,
        &|d| {
            let m = json(&manifest(d));
            let file = m["frames"][5]["file"].as_str().unwrap().to_string();
            let bytes = std::fs::read(d.join(&file)).unwrap();
            replace_frame(d, 5, &bytes[..bytes.len() / 3])
        },
        (true, true),
    );
    case(
        "frames",
        "not an image",
        &png_capture,
        &|d| replace_frame(d, 5, b"GIF89a, or rather not"),
        (true, true),
    );
    eprintln!("{}", lines.join("\n"));
    let _ = std::fs::remove_dir_all(&root);
}

/// Damages a copy of `file` by each text class and runs `args` (with `{}` standing for
/// the damaged copy); returns the summary lines.
fn text_corpus(
    class: &str,
    file: &Path,
    dir: &Path,
    args: &[&str],
    edits: &[(&str, &str, &str)],
) -> Vec<String> {
    let original = std::fs::read(file).unwrap();
    let name = file.file_name().unwrap().to_str().unwrap();
    let mut variants: Vec<(String, Vec<u8>, bool)> = Vec::new();
    for cut in [0.0, 0.3, 0.7] {
        variants.push((
            format!("truncated to {:.0} %", cut * 100.0),
            original[..(original.len() as f64 * cut) as usize].to_vec(),
            false,
        ));
    }
    for seed in 1..=4 {
        let mut bytes = original.clone();
        flip_bits(&mut bytes, seed, 6);
        variants.push((format!("6 bits flipped (seed {seed})"), bytes, false));
    }
    variants.push(("not UTF-8".into(), [&[0xff, 0xfe, 0x00][..], &original].concat(), true));
    let text = String::from_utf8(original.clone()).unwrap();
    for (what, from, to) in edits {
        assert!(text.contains(from), "{class}: `{from}` not in {name}");
        variants.push((what.to_string(), text.replacen(from, to, 1).into_bytes(), true));
    }
    let mut lines = Vec::new();
    for (i, (what, bytes, must_fail)) in variants.into_iter().enumerate() {
        let damaged = dir.join(format!("{i}-{name}"));
        std::fs::write(&damaged, bytes).unwrap();
        let args: Vec<String> = args.iter().map(|a| a.replace("{}", s(&damaged))).collect();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        lines.push(check(class, &what, &args, &format!("{i}-{name}"), must_fail).0);
    }
    lines
}

#[test]
fn a_corpus_of_broken_scenes_rigs_faces_and_journals_ends_cleanly() {
    let root = scratch("files");
    let capture = simulate(&root, "subsurface = true");
    let face = root.join("face");
    let o = Command::new(BIN).args(["fit", s(&capture), "--out", s(&face), "-q"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut lines = Vec::new();
    // Scene files: `dipolar scene`.
    lines.extend(text_corpus(
        "scene",
        &root.join("scene.toml"),
        &root,
        &["scene", "{}"],
        &[
            ("camera 100000 x 100000", "resolution = [128, 96]", "resolution = [100000, 100000]"),
            ("NaN field of view", "fov_deg = 26.0", "fov_deg = nan"),
            ("infinite position", "position_mm = [0.0, 0.0, 600.0]", "position_mm = [0.0, 0.0, inf]"),
            ("wrong type", "fov_deg = 26.0", "fov_deg = \"wide\""),
            ("zero exposure", "exposures = [1.0, 0.25]", "exposures = [0.0]"),
            ("unknown key", "[camera]", "[camera]\nzoom = 3"),
            ("mesh outside the scene", "[head]", "[head]\nmesh = \"../../../etc/passwd\"\n[unused]"),
        ],
    ));
    // Light rigs: `dipolar render` (CPU).
    let lights = root.join("lights.toml");
    std::fs::copy(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/lights/stripes-and-spots.toml"), &lights)
        .unwrap();
    let out = root.join("relit.png");
    let from = "intensity = 0.8".to_string();
    let (nan, inf, neg) =
        ("intensity = nan".to_string(), "intensity = inf".to_string(), "intensity = -1e308".to_string());
    lines.extend(text_corpus(
        "lights",
        &lights,
        &root,
        &["render", s(&face), "--lights", "{}", "--backend", "cpu", "--out", s(&out)],
        &[
            ("NaN value", &from, &nan),
            ("infinite value", &from, &inf),
            ("huge negative value", &from, &neg),
            ("unknown key", &from, &format!("{from}\nglow = 1")),
            ("NaN cone", "cone_deg = 9.0", "cone_deg = nan"),
            (
                "a million projector pixels a side",
                "resolution = [1024, 768]",
                "resolution = [1000000, 1000000]",
            ),
        ],
    ));
    // Rig files: `dipolar capture --rig` (refused before any camera is opened).
    let rig = root.join("rig.json");
    let o =
        Command::new(BIN).args(["scene", s(&root.join("scene.toml")), "--rig", s(&rig)]).output().unwrap();
    assert!(o.status.success());
    let capture_args = [
        "capture",
        "--rig",
        "{}",
        "--projector",
        "headless",
        "--patterns",
        "nowhere",
        "--out",
        "nowhere-capture",
    ];
    lines.extend(text_corpus(
        "rig",
        &rig,
        &root,
        &capture_args,
        &[
            ("absurd resolution", "\"resolution\": [\n      128,", "\"resolution\": [\n      100000000,"),
            ("zero reflectance", "\"reflectance_standard\": 0.99", "\"reflectance_standard\": 0.0"),
            ("number out of range", "\"focal_px\": ", "\"focal_px\": 1e999, \"x\": "),
        ],
    ));
    // Capture journals: `dipolar capture --resume` (refused before any camera is opened).
    let journal_dir = root.join("journal");
    std::fs::create_dir_all(&journal_dir).unwrap();
    let mut manifest = json(&capture.join("capture.json"));
    manifest["frames"] = serde_json::json!([]);
    let journal = serde_json::json!({ "format": "dipolar-capture-journal/1", "base_exposure_us": 1000.0, "manifest": manifest });
    let journal_file = journal_dir.join("capture.partial.json");
    std::fs::write(&journal_file, serde_json::to_string_pretty(&journal).unwrap()).unwrap();
    let original = std::fs::read(&journal_file).unwrap();
    for (i, cut) in [0.0, 0.5, 0.9].into_iter().enumerate() {
        std::fs::write(&journal_file, &original[..(original.len() as f64 * cut) as usize]).unwrap();
        let args =
            ["capture", "--resume", s(&journal_dir), "--projector", "headless", "--patterns", "nowhere"];
        lines.push(
            check(
                "journal",
                &format!("truncated to {:.0} % ({i})", cut * 100.0),
                &args,
                "capture.partial.json",
                true,
            )
            .0,
        );
    }
    // Face directories: `dipolar render` on damaged maps and reports.
    for (what, file, bytes) in [
        ("sigma_a map truncated", "maps/sigma_a.exr", {
            let b = std::fs::read(face.join("maps/sigma_a.exr")).unwrap();
            b[..b.len() / 2].to_vec()
        }),
        (
            "depth map declaring 100000 x 100000",
            "maps/depth.exr",
            exr_declaring(std::fs::read(face.join("maps/depth.exr")).unwrap(), 100_000, 100_000),
        ),
        ("sigma_a map of NaN", "maps/sigma_a.exr", exr(128, 96, f32::NAN)),
        ("report truncated", "report.json", {
            let b = std::fs::read(face.join("report.json")).unwrap();
            b[..b.len() / 3].to_vec()
        }),
    ] {
        let damaged = root.join(format!("face-{}", what.replace(' ', "-")));
        copy_dir(&face, &damaged);
        std::fs::write(damaged.join(file), bytes).unwrap();
        let args = ["render", s(&damaged), "--lights", s(&lights), "--backend", "cpu", "--out", s(&out)];
        lines.push(check("face", what, &args, file, true).0);
    }
    // Face bundles: `dipolar site` reads each with the viewer's own reader.
    let glb = std::fs::read(face.join("face.glb")).unwrap();
    let mut bundles: Vec<(String, Vec<u8>)> = vec![
        ("empty".into(), Vec::new()),
        ("truncated header".into(), glb[..7].to_vec()),
        ("truncated to half".into(), glb[..glb.len() / 2].to_vec()),
        ("wrong magic".into(), [b"glTX".as_slice(), &glb[4..]].concat()),
    ];
    for seed in 1..=4 {
        let mut b = glb.clone();
        flip_bits(&mut b[..2000.min(glb.len())], seed, 4);
        bundles.push((format!("4 bits flipped in the JSON (seed {seed})"), b));
    }
    let mut declared = glb.clone();
    declared[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
    bundles.push(("length field 4 GiB".into(), declared));
    for (i, (what, bytes)) in bundles.into_iter().enumerate() {
        let file = root.join(format!("bundle-{i}.glb"));
        std::fs::write(&file, bytes).unwrap();
        let site = root.join(format!("site-{i}"));
        lines.push(
            check("bundle", &what, &["site", s(&file), "--out", s(&site)], &format!("bundle-{i}.glb"), false)
                .0,
        );
    }
    eprintln!("{}", lines.join("\n"));
    let _ = std::fs::remove_dir_all(&root);
}

/// The channels of an EXR file, by name.
fn read_exr(path: &Path) -> (usize, usize, Vec<(String, Vec<f32>)>) {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .unwrap();
    let size = image.layer_data.size;
    let channels = image
        .layer_data
        .channel_data
        .list
        .into_iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
        .collect();
    (size.0, size.1, channels)
}

fn write_exr(w: usize, h: usize, channels: Vec<(String, Vec<f32>)>) -> Vec<u8> {
    use exr::prelude::*;
    let list: Vec<AnyChannel<FlatSamples>> =
        channels.into_iter().map(|(n, v)| AnyChannel::new(n.as_str(), FlatSamples::F32(v))).collect();
    let image = Image::from_channels((w, h), AnyChannels::sort(list.into()));
    let mut out = std::io::Cursor::new(Vec::new());
    image.write().to_buffered(&mut out).unwrap();
    out.into_inner()
}

#[test]
fn a_fit_over_every_hard_case_at_once_flags_pixels_and_writes_no_nan() {
    let root = scratch("hard");
    let capture = simulate(&root, "subsurface = true");
    let mut m = json(&capture.join("capture.json"));
    // Bands of columns, in every frame: zero, full scale, flat (no modulation), huge,
    // tiny, negative; the rest of the face as simulated.
    let band = |column: usize, row: usize, v: f32, frame: usize| -> f32 {
        match column {
            0..=15 => 0.0,
            16..=31 => 1.0,
            32..=47 => 0.3,
            48..=55 => 1e30,
            56..=63 => 1e-30,
            64..=71 => -0.2,
            72..=79 => {
                if (row + frame) % 2 == 0 {
                    f32::MAX
                } else {
                    f32::MIN_POSITIVE
                }
            }
            _ => v,
        }
    };
    let frames: Vec<serde_json::Value> = m["frames"]
        .as_array()
        .unwrap()
        .iter()
        .chain(m["standard_frames"].as_array().unwrap())
        .cloned()
        .collect();
    let mut sums = std::collections::BTreeMap::new();
    for (k, f) in frames.iter().enumerate() {
        let file = f["file"].as_str().unwrap();
        let path = capture.join(file);
        let (w, h, channels) = read_exr(&path);
        let channels = channels
            .into_iter()
            .map(|(name, v)| {
                let v = v.iter().enumerate().map(|(i, &x)| band(i % w, i / w, x, k)).collect();
                (name, v)
            })
            .collect();
        let bytes = write_exr(w, h, channels);
        std::fs::write(&path, &bytes).unwrap();
        sums.insert(file.to_string(), sha256(&bytes));
    }
    for list in ["frames", "standard_frames"] {
        for f in m[list].as_array_mut().unwrap() {
            f["sha256"] = sums[f["file"].as_str().unwrap()].clone().into();
        }
    }
    write_json(&capture.join("capture.json"), &m);
    let face = root.join("face");
    let run = bounded(&["fit", s(&capture), "--out", s(&face), "-q"]);
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let mut maps = 0;
    for e in std::fs::read_dir(face.join("maps")).unwrap().flatten() {
        let (w, _, channels) = read_exr(&e.path());
        for (name, v) in channels {
            let nan = v.iter().position(|x| x.is_nan());
            assert!(
                nan.is_none(),
                "{:?} channel {name}: NaN at pixel {:?}",
                e.path(),
                nan.map(|i| (i % w, i / w))
            );
        }
        maps += 1;
    }
    assert!(maps >= 10, "{maps} maps");
    // The bands are flagged, not fitted: mask code 0 is "fitted".
    let (w, _, mask) = read_exr(&face.join("maps/mask.exr"));
    let mask = &mask[0].1;
    for column in [0, 20, 40, 50, 60, 66, 75] {
        let fitted = (0..mask.len() / w).filter(|r| mask[r * w + column] == 0.0).count();
        assert_eq!(fitted, 0, "column {column}: {fitted} pixels fitted from hard-case readings");
    }
    let report = json(&face.join("report.json"));
    assert!(report["pixels"]["fitted"].as_u64().unwrap() > 500, "the rest still fits: {}", report["pixels"]);
    let _ = std::fs::remove_dir_all(&root);
}
