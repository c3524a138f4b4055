//! Integration tests of the `dipolar` binary: they run the real executable, as a user would.
#![expect(clippy::disallowed_methods, reason = "tests write their fixtures (and broken files) directly")]

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn dipolar(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dipolar"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the dipolar binary runs");
    child.stdin.take().unwrap().write_all(stdin.as_bytes()).unwrap();
    child.wait_with_output().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `FACE/report.json` of a fitted face.
fn face_report(face: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(face.join("report.json")).unwrap()).unwrap()
}

fn json_lines(o: &Output) -> Vec<serde_json::Value> {
    stdout(o).lines().map(|l| serde_json::from_str(l).expect("each output line is JSON")).collect()
}

#[test]
fn optics_json_reproduces_reference_values() {
    let o = dipolar(
        &["optics", "--sigma-a", "0.032,0.17,0.48", "--sigma-s-prime", "0.74,0.88,1.01", "--json"],
        "",
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["eta"], 1.3);
    let ch = v["channels"].as_array().unwrap();
    assert_eq!(ch.len(), 3);
    for (c, (ld, rd)) in [(3.6733, 0.435956), (1.3665, 0.227331), (0.6827, 0.130999)].into_iter().enumerate()
    {
        assert!((ch[c]["ld"].as_f64().unwrap() - ld).abs() < 5e-5);
        assert!((ch[c]["rd"].as_f64().unwrap() - rd).abs() < 5e-6);
        for key in ["sigma_a", "sigma_s_prime", "alpha_prime"] {
            assert!(ch[c][key].is_number(), "{key}");
        }
    }
    // And back from (rd, ld), any number of channels.
    let o = dipolar(&["optics", "--rd", "0.435956", "--ld", "3.6733", "--json"], "");
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!((v["channels"][0]["sigma_a"].as_f64().unwrap() - 0.032).abs() < 1e-5);
}

#[test]
fn optics_table_and_infinite_translucency() {
    let o = dipolar(&["optics", "--sigma-a", "0", "--sigma-s-prime", "1"], "");
    assert!(o.status.success());
    assert!(stdout(&o).contains("inf"), "{}", stdout(&o));
    let o = dipolar(&["optics", "--sigma-a", "0", "--sigma-s-prime", "1", "--json"], "");
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["channels"][0]["ld"].is_null(), "JSON has no infinity: null");
}

#[test]
fn optics_rejects_bad_input_with_a_message() {
    for (args, needle) in [
        (&["optics", "--rd", "1.5", "--ld", "1"][..], "rd = 1.5"),
        (&["optics", "--sigma-a", "0.1,0.2", "--sigma-s-prime", "1"][..], "channels"),
        (&["optics", "--sigma-a", "-1", "--sigma-s-prime", "1"][..], "sigma_a"),
        (&["optics", "--sigma-a", "0.1", "--sigma-s-prime", "1", "--eta", "0.5"][..], "eta"),
    ] {
        let o = dipolar(args, "");
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    // A malformed command line is clap's exit code 2, with a hint.
    let o = dipolar(&["optics", "--sigma-a", "x", "--sigma-s-prime", "1"], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a number"));
}

#[test]
fn synthesised_profiles_fit_back() {
    let p = dipolar(&["profiles", "--preset", "female-lips", "--points", "3"], "");
    assert!(p.status.success());
    let lines = stdout(&p);
    let fits = dipolar(&["fit-profiles"], &lines);
    assert!(fits.status.success(), "{}", String::from_utf8_lossy(&fits.stderr));
    let inputs: Vec<serde_json::Value> = lines.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let outputs = json_lines(&fits);
    assert_eq!(outputs.len(), 9);
    for (i, o) in inputs.iter().zip(&outputs) {
        let truth = &i["truth"];
        for (key, tol) in [("ld", 0.01), ("sigma_a", 0.02), ("sigma_s_prime", 0.02)] {
            let (got, want) = (o[key].as_f64().unwrap(), truth[key].as_f64().unwrap());
            assert!((got - want).abs() < tol * want, "{key}: {got} vs {want}");
        }
        assert!(o["flags"].as_array().unwrap().is_empty(), "{o}");
    }
    // The search-free estimator: the same media within 1 %, flagged as having no
    // error minimum (it has no residual or confidence); it excludes --magnitudes.
    let ratio = dipolar(&["fit-profiles", "--ratio"], &lines);
    assert!(ratio.status.success(), "{}", String::from_utf8_lossy(&ratio.stderr));
    for (i, o) in inputs.iter().zip(&json_lines(&ratio)) {
        let (got, want) = (o["ld"].as_f64().unwrap(), i["truth"]["ld"].as_f64().unwrap());
        assert!((got - want).abs() < 0.01 * want, "ratio ld: {got} vs {want}");
        assert!(o["flags"].as_array().unwrap().iter().any(|f| f == "flat_minimum"), "{o}");
    }
    let both = dipolar(&["fit-profiles", "--ratio", "--magnitudes", "4"], &lines);
    assert_eq!(both.status.code(), Some(2), "conflicting options");
}

#[test]
fn fit_profiles_reports_bad_lines_and_goes_on() {
    let good = stdout(&dipolar(&["profiles", "--sigma-a", "0.1", "--sigma-s-prime", "1.2"], ""));
    let zeros = format!("{{\"rd\": 0.3, \"pitch_mm\": 0.3, \"profile\": [{}]}}", vec!["0"; 40].join(","));
    let input = format!(
        "not json\n{good}{{\"rd\": 0.3}}\n{zeros}\n{{\"rd\":0.3,\"pitch_mm\":0.3,\"profile\":[1,2]}}\n"
    );
    let o = dipolar(&["fit-profiles"], &input);
    assert_eq!(o.status.code(), Some(3), "some lines failed");
    let out = json_lines(&o);
    assert_eq!(out.len(), 5);
    assert_eq!(out[0]["line"], 1);
    assert!(out[0]["error"].as_str().unwrap().contains("not a profile line"));
    assert!(out[1]["ld"].is_number() && out[1]["line"] == 2);
    assert!(out[2]["error"].as_str().unwrap().contains("pitch_mm"));
    assert!(out[3]["ld"].is_null() && out[3]["flags"][0] == "low_signal", "{}", out[3]);
    assert!(out[4]["error"].as_str().unwrap().contains("2 readings"));
}

#[test]
fn help_teaches() {
    let o = dipolar(&["--help"], "");
    let text = stdout(&o);
    for needle in ["optics", "fit-profiles", "profiles", "Exit codes", "Examples"] {
        assert!(text.contains(needle), "--help lacks {needle}");
    }
    let o = dipolar(&["fit-profiles", "--help"], "");
    assert!(stdout(&o).contains("Flags:") && stdout(&o).contains("\"column\""));
}

/// A fresh, empty directory under the target dir for one test.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn patterns_are_complete_checksummed_and_decode() {
    use sha2::Digest;
    let dir = scratch("patterns");
    let out = dir.join("p");
    let o = dipolar(&["patterns", "--projector", "100x30", "--out", out.to_str().unwrap()], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("patterns.json")).unwrap()).unwrap();
    assert_eq!(manifest["format"], "dipolar-patterns/2");
    let images = manifest["images"].as_array().unwrap();
    // black, full, 40 stripes, 7 column bits and 5 row bits with inverses
    assert_eq!(images.len(), 2 + 40 + 14 + 10);
    let load = |file: &str| image::open(out.join(file)).unwrap().into_luma8();
    let loaded: std::collections::HashMap<String, image::GrayImage> = images
        .iter()
        .map(|e| e["file"].as_str().unwrap().to_string())
        .map(|f| (f.clone(), load(&f)))
        .collect();
    for entry in images {
        let file = entry["file"].as_str().unwrap();
        let bytes = std::fs::read(out.join(file)).unwrap();
        let hex: String = sha2::Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(entry["sha256"], hex.as_str(), "{file}");
        let img = &loaded[file];
        assert_eq!(img.dimensions(), (100, 30));
        if entry["kind"] == "stripe" {
            let k = entry["stripe_index"].as_i64().unwrap();
            for c in 0..100i64 {
                let lit = (c - k).rem_euclid(40) < 8;
                assert_eq!(img.get_pixel(c as u32, 17)[0], if lit { 255 } else { 0 }, "{file} column {c}");
            }
        }
    }
    // The column Gray code, read back from the images, gives every column.
    for c in 0..100u32 {
        let mut gray = 0u32;
        for bit in 0..7 {
            let on = loaded[&format!("gray-col-{bit:02}.png")].get_pixel(c, 5)[0];
            let off = loaded[&format!("gray-col-{bit:02}-inv.png")].get_pixel(c, 5)[0];
            assert_ne!(on, off);
            gray = (gray << 1) | u32::from(on > off);
        }
        let mut v = gray;
        let mut shift = 1;
        while shift < 32 {
            v ^= v >> shift;
            shift <<= 1;
        }
        assert_eq!(v, c);
    }
    assert_eq!(loaded["black.png"].iter().max(), Some(&0));
    assert_eq!(loaded["full.png"].iter().min(), Some(&255));
    let rows = &loaded["gray-row-00.png"];
    assert_ne!(rows.get_pixel(0, 0), rows.get_pixel(0, 29));
    // No temporary files are left behind, and a second run, with other stripes,
    // replaces files and manifest consistently.
    let no_tmp = || {
        std::fs::read_dir(&out).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().ends_with(".tmp"))
    };
    assert!(no_tmp());
    let args = ["patterns", "--projector", "100x30", "--stripe-gap", "12", "--out", out.to_str().unwrap()];
    assert!(dipolar(&args, "").status.success());
    assert!(no_tmp());
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("patterns.json")).unwrap()).unwrap();
    assert_eq!(manifest["stripes"]["gap"], 12);
    for entry in manifest["images"].as_array().unwrap() {
        let bytes = std::fs::read(out.join(entry["file"].as_str().unwrap())).unwrap();
        let hex: String = sha2::Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(entry["sha256"], hex.as_str());
    }
    // With motion references: three 8-bit fringes of 64 columns before stripes 0 and
    // 20 and after the last, in the capture order, across the stripes only.
    let args =
        ["patterns", "--projector", "100x30", "--references-every", "20", "--out", out.to_str().unwrap()];
    assert!(dipolar(&args, "").status.success());
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("patterns.json")).unwrap()).unwrap();
    assert_eq!(manifest["references"]["every"], 20);
    let names: Vec<&str> =
        manifest["images"].as_array().unwrap().iter().map(|e| e["name"].as_str().unwrap()).collect();
    assert_eq!(names.len(), 2 + 40 + 9 + 14 + 10);
    assert_eq!(&names[2..6], ["fringe-00-0", "fringe-00-1", "fringe-00-2", "stripe-00"]);
    assert_eq!(names[25], "fringe-01-0");
    for shift in 0..3 {
        let img = image::open(out.join(format!("fringe-02-{shift}.png"))).unwrap().into_luma8();
        for c in 0..100u32 {
            let angle = 2.0 * std::f64::consts::PI * ((f64::from(c) + 0.5) / 64.0 - f64::from(shift) / 3.0);
            let want = (255.0 * 0.5 * (1.0 + angle.cos())).round() as u8;
            assert_eq!(img.get_pixel(c, 3)[0], want, "fringe shift {shift}, column {c}");
            assert_eq!(img.get_pixel(c, 29)[0], want, "constant along the stripes");
        }
    }
}

#[test]
fn patterns_refuse_bad_arguments() {
    let dir = scratch("patterns-bad");
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let o = dipolar(&["patterns", "--out", file.to_str().unwrap()], "");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is a file"));
    for bad in ["0x10", "1024", "axb", "99999x10"] {
        let o = dipolar(&["patterns", "--projector", bad, "--out", dir.to_str().unwrap()], "");
        assert_eq!(o.status.code(), Some(2), "{bad}");
    }
}

#[test]
fn report_writes_markdown_and_plots() {
    let dir = scratch("report");
    let o = dipolar(&["report", "--quick", "--out", dir.to_str().unwrap()], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(dir.join("accuracy.md")).unwrap();
    for plot in ["table-resolution", "domain", "indirect", "noise", "stripe-width", "blur"] {
        let file = format!("accuracy-{plot}.svg");
        assert!(md.contains(&file), "accuracy.md links {file}");
        let svg = std::fs::read_to_string(dir.join(&file)).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{file}");
        assert!(!svg.contains("NaN"), "{file}");
    }
    assert!(md.contains("Pareto") || md.contains("s / Mpx"));
    // The blur sweep's rows: a constant blur and a depth of field, each modelled and not.
    assert!(md.contains("| camera | 1.0 px |") && md.contains("mm pupil:"), "the blur sweep's rows");
    assert!(!md.contains("NaN"));
}

#[test]
fn scene_summarises_what_it_will_simulate() {
    let examples = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let o = dipolar(&["scene", examples.join("default.toml").to_str().unwrap(), "--json"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["patterns"], 82);
    assert_eq!(v["frames"], 164);
    assert!(v["effects_on"].as_array().unwrap().iter().any(|e| e == "subsurface"));
    let pitch = v["projector"]["pixel_mm"].as_f64().unwrap();
    assert!((0.2..0.5).contains(&pitch), "projector pitch {pitch} mm");
    assert!(v["region_area_fraction"]["lips"].as_f64().unwrap() > 0.0);
    let none = dipolar(&["scene", examples.join("no-effects.toml").to_str().unwrap(), "--json"], "");
    let v: serde_json::Value = serde_json::from_str(&stdout(&none)).unwrap();
    assert!(v["effects_on"].as_array().unwrap().is_empty());
    // The mesh can be written for a 3-D viewer.
    let dir = scratch("scene-obj");
    let obj = dir.join("head.obj");
    let o = dipolar(
        &["scene", examples.join("flat-slab.toml").to_str().unwrap(), "--mesh-obj", obj.to_str().unwrap()],
        "",
    );
    assert!(o.status.success());
    let text = std::fs::read_to_string(&obj).unwrap();
    assert_eq!(text.lines().filter(|l| l.starts_with("f ")).count(), 8192);
    // And the camera's view previewed: the head in the middle, background at the corners.
    let png = dir.join("camera.png");
    let o = dipolar(
        &["scene", examples.join("default.toml").to_str().unwrap(), "--camera-png", png.to_str().unwrap()],
        "",
    );
    assert!(o.status.success());
    let img = image::open(&png).unwrap().into_rgb8();
    assert_eq!(img.dimensions(), (640, 480));
    // Background: only the camera's black level, 0.01 of full scale, shown with a 2.2 gamma.
    let black = (255.0 * 0.01f64.powf(1.0 / 2.2)).round() as i32;
    // The scene declares read noise of 0.001: within 4 sigma (about 5 display levels).
    assert!((i32::from(img.get_pixel(0, 0)[0]) - black).abs() <= 5, "{:?} vs {black}", img.get_pixel(0, 0));
    let face = img.get_pixel(320, 240);
    assert!(face[0] > 100 && face[0] > face[2], "the face is lit, and skin is redder than blue: {face:?}");
}

#[test]
fn scene_errors_name_the_file_and_the_key() {
    let dir = scratch("scene-bad");
    let path = dir.join("bad.toml");
    std::fs::write(&path, "format = \"dipolar-scene/1\"\n[head]\nmesh = \"builtin\"\n").unwrap();
    let o = dipolar(&["scene", path.to_str().unwrap()], "");
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml") && err.contains("skin"), "{err}");
    let o = dipolar(&["scene", dir.join("missing.toml").to_str().unwrap()], "");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.toml"));
}

/// Hostile profile lines: each gets a line of output (an error or a fit), no panic.
#[test]
fn fit_profiles_survives_hostile_lines() {
    let huge = format!("{{\"rd\":0.3,\"pitch_mm\":0.3,\"profile\":[{}]}}", vec!["1"; 100_000].join(","));
    let nested = format!("{}1{}", "[".repeat(10_000), "]".repeat(10_000));
    let lines = [
        huge.as_str(),
        nested.as_str(),
        "{\"rd\":1e400,\"pitch_mm\":0.3,\"profile\":[]}",
        "{\"rd\":\"0.3\",\"pitch_mm\":0.3,\"profile\":[1]}",
        "{\"rd\":0.3,\"pitch_mm\":-0.3,\"profile\":[1,2,3,4,5,6,7,8,9,10,1,2,3,4,5,6,7,8,9,10,1,2,3,4,5,6,7,8,9,10,1,2,3,4,5,6,7,8,9,10]}",
        "{\"rd\":0.3,\"pitch_mm\":0.3,\"channel\":\"ultraviolet\",\"profile\":[1]}",
        "\u{feff}{}",
        "null",
    ];
    let o = dipolar(&["fit-profiles"], &(lines.join("\n") + "\n"));
    assert_eq!(o.status.code(), Some(3));
    let out = json_lines(&o);
    assert_eq!(out.len(), lines.len());
    assert!(out[0]["error"].as_str().unwrap().contains("100000 readings"));
    assert!(out[4]["flags"][0] == "invalid_pitch", "{}", out[4]);
    assert!(out[5]["error"].as_str().unwrap().contains("ultraviolet"));
}

#[test]
fn absurd_eta_is_refused_before_any_line_is_read() {
    for eta in ["0.5", "1e9", "nan"] {
        let o = dipolar(&["fit-profiles", "--eta", eta], "");
        assert_eq!(o.status.code(), Some(1), "eta {eta}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("eta"), "eta {eta}: {err}");
    }
}

/// A small version of the default scene (every effect), written to `dir`.
fn small_scene(dir: &std::path::Path, effects: Option<&str>) -> std::path::PathBuf {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/scenes/default.toml"))
            .unwrap();
    let mut text = text
        .replace("resolution = [640, 480]", "resolution = [64, 48]")
        .replace("resolution = [1024, 768]", "resolution = [256, 192]");
    if let Some(e) = effects {
        text = format!("{}[effects]\n{e}\n", text.split("[effects]").next().unwrap());
    }
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn simulate_writes_a_capture_that_checks_and_tampering_is_caught() {
    let dir = scratch("simulate");
    let scene = small_scene(&dir, None);
    let out = dir.join("capture");
    let o = dipolar(&["simulate", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = stdout(&o);
    for want in [
        "time per stage",
        "subsurface",
        "indirect",
        "noise: random draws",
        "74 patterns x 2 exposures = 148 frames",
    ] {
        assert!(text.contains(want), "summary lacks {want:?}:\n{text}");
    }
    let o = dipolar(&["check", out.to_str().unwrap()], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout(&o)
            .contains("valid dipolar-capture/6 capture (simulated), 148 frames + 2 standard, 8 truth maps")
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("capture.json")).unwrap()).unwrap();
    assert_eq!(
        manifest["frame_encoding"], "pnm16",
        "saturation declared: frames fit in full scale (PPM by default)"
    );
    assert_eq!(manifest["frames"][0]["pattern"], "black");
    assert_eq!(manifest["camera"]["bit_depth"], 12);
    assert!(manifest["timings_s"].as_array().unwrap().iter().any(|t| t["stage"] == "subsurface"));
    for map in ["sigma_a", "sigma_s_prime", "ld", "rd", "depth", "normal", "indirect", "mask"] {
        assert!(out.join(format!("truth/{map}.exr")).is_file(), "{map}");
    }
    // The same capture with its frames as PNG: the same 16-bit samples, so the fit reads
    // the same numbers from either (its maps are equal to the bit).
    let png = dir.join("capture-png");
    let o = dipolar(
        &["simulate", scene.to_str().unwrap(), "--out", png.to_str().unwrap(), "-q", "--frames", "png"],
        "",
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png_manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(png.join("capture.json")).unwrap()).unwrap();
    assert_eq!(png_manifest["frame_encoding"], "png16");
    assert!(png.join("frames/stripe-03-e1.png").is_file());
    let mut faces = Vec::new();
    for capture in [&out, &png] {
        let face = dir.join(format!("face-{}", capture.file_name().unwrap().to_str().unwrap()));
        let o = dipolar(&["fit", capture.to_str().unwrap(), "--out", face.to_str().unwrap(), "-q"], "");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        faces.push(std::fs::read(face.join("maps/ld.exr")).unwrap());
    }
    assert!(faces[0] == faces[1], "the PPM and PNG captures fit differently");
    // A changed frame is caught, with its name.
    let frame = out.join("frames/stripe-03-e1.ppm");
    let mut bytes = std::fs::read(&frame).unwrap();
    bytes.push(0);
    std::fs::write(&frame, bytes).unwrap();
    let o = dipolar(&["check", out.to_str().unwrap()], "");
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("stripe-03-e1.ppm") && err.contains("checksum"), "{err}");
    // Not a capture directory.
    let o = dipolar(&["check", dir.to_str().unwrap()], "");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("capture directory"));
}

#[test]
fn simulate_without_effects_writes_float_frames_and_refuses_bad_scenes() {
    let dir = scratch("simulate-plain");
    let scene = small_scene(&dir, Some(""));
    let out = dir.join("capture");
    let o = dipolar(&["simulate", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout(&o).contains("effects: none"));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("capture.json")).unwrap()).unwrap();
    assert_eq!(manifest["frame_encoding"], "exr", "no saturation: values may pass full scale");
    assert!(dipolar(&["check", out.to_str().unwrap()], "").status.success());
    // A bad scene fails before anything is written.
    std::fs::write(&scene, "format = \"dipolar-scene/1\"\n[head]\nmesh = \"builtin\"\n").unwrap();
    let fresh = dir.join("never");
    let o = dipolar(&["simulate", scene.to_str().unwrap(), "--out", fresh.to_str().unwrap()], "");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("scene.toml"));
    assert!(!fresh.exists());
    let o =
        dipolar(&["simulate", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--theta", "0"], "");
    assert_eq!(o.status.code(), Some(2), "bad command line");
}

#[test]
fn fit_writes_a_face_and_a_broken_capture_leaves_none() {
    let dir = scratch("fit");
    let scene = small_scene(&dir, Some("subsurface = true"));
    // A camera large enough for a face, the rest small.
    let text =
        std::fs::read_to_string(&scene).unwrap().replace("resolution = [64, 48]", "resolution = [128, 96]");
    std::fs::write(&scene, text.replace("resolution = [256, 192]", "resolution = [1024, 768]")).unwrap();
    let capture = dir.join("capture");
    let o = dipolar(&["simulate", scene.to_str().unwrap(), "--out", capture.to_str().unwrap(), "-q"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let face = dir.join("face");
    let o = dipolar(&["fit", capture.to_str().unwrap(), "--out", face.to_str().unwrap(), "-q"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = stdout(&o);
    assert!(text.contains("fitted") && text.contains("per-pixel fit"), "{text}");
    let report = face_report(&face);
    assert_eq!(report["format"], "dipolar-face/1");
    assert!(report["pixels"]["fitted"].as_u64().unwrap() > 1000, "{}", report["pixels"]);
    let ld = report["statistics"]["ld"]["R"]["median"].as_f64().unwrap();
    assert!(ld > 1.0 && ld < 3.0, "red ld of female skin: {ld}");
    for map in [
        "sigma_a",
        "sigma_s_prime",
        "ld",
        "rd",
        "residual",
        "indirect",
        "confidence",
        "mask",
        "depth",
        "normal",
    ] {
        assert!(face.join(format!("maps/{map}.exr")).is_file(), "{map}");
    }
    if let Some(v) = validate_gltf(&face.join("face.glb")) {
        let issues = &v["issues"];
        assert_eq!(issues["numErrors"], 0, "{}", issues["messages"]);
        assert_eq!(issues["numWarnings"], 0, "{}", issues["messages"]);
        let extensions = v["info"]["extensionsUsed"].as_array().cloned().unwrap_or_default();
        assert!(extensions.iter().any(|e| e == "DIPOLAR_subsurface"), "{}", v["info"]);
        assert!(v["info"]["totalVertexCount"].as_u64().unwrap_or(0) > 500, "{}", v["info"]);
    }
    render_relights_the_face(&dir, &face);
    // A simulated capture carries its truth: the fit says how far it is from it, and
    // how its per-pixel stage compares with reading its input.
    assert!(text.contains("against the capture's ground truth"), "{text}");
    let truth_ld = report["truth_errors"]["median"]["ld"]["R"].as_f64().unwrap();
    assert!(truth_ld < 0.05, "{}", report["truth_errors"]);
    assert!(
        report["per_pixel_speed"]["stream_input_s"].as_f64().unwrap() > 0.0,
        "{}",
        report["per_pixel_speed"]
    );
    // The search-free estimator writes a face too, within a few times the errors.
    let quick = dir.join("face-ratio");
    let o = dipolar(
        &["fit", capture.to_str().unwrap(), "--out", quick.to_str().unwrap(), "--match", "ratio", "-q"],
        "",
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let quick_report = face_report(&quick);
    let quick_ld = quick_report["truth_errors"]["median"]["ld"]["R"].as_f64().unwrap();
    eprintln!("median red ld error: profile {truth_ld:.4}, ratio {quick_ld:.4}");
    assert!(quick_ld < 3.0 * truth_ld.max(0.01), "ratio {quick_ld} against profile {truth_ld}");
    // A frame with a NaN pixel, then one of the wrong size (checksums updated, so only
    // the content is wrong): the NaN is flagged where it is, the wrong size refused.
    let manifest_path = capture.join("capture.json");
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest_path).unwrap()).unwrap();
    let file = manifest["frames"][5]["file"].as_str().unwrap().to_string();
    let mut replace_frame = |(w, h): (usize, usize), nan_at: Option<usize>| {
        let mut r = vec![0.1f32; w * h];
        if let Some(i) = nan_at {
            r[i] = f32::NAN;
        }
        let g = vec![0.1f32; w * h];
        let image = exr::prelude::Image::from_channels(
            (w, h),
            exr::prelude::AnyChannels::sort(
                [("R", r), ("G", g.clone()), ("B", g)]
                    .into_iter()
                    .map(|(c, v)| exr::prelude::AnyChannel::new(c, exr::prelude::FlatSamples::F32(v)))
                    .collect(),
            ),
        );
        exr::prelude::WritableImage::write(&image).to_file(capture.join(&file)).unwrap();
        use sha2::Digest;
        let sum: String = sha2::Sha256::digest(std::fs::read(capture.join(&file)).unwrap())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        manifest["frames"][5]["sha256"] = serde_json::Value::String(sum);
        std::fs::write(&manifest_path, serde_json::to_string_pretty(&manifest).unwrap()).unwrap();
    };
    replace_frame((128, 96), Some(77));
    let flagged = dir.join("face-nan");
    let o = dipolar(&["fit", capture.to_str().unwrap(), "--out", flagged.to_str().unwrap(), "-q"], "");
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let report = face_report(&flagged);
    assert_eq!(report["pixels"]["non_finite"], 1, "{}", report["pixels"]);
    replace_frame((64, 48), None);
    let fresh = dir.join("face2");
    let o = dipolar(&["fit", capture.to_str().unwrap(), "--out", fresh.to_str().unwrap()], "");
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&file) && err.contains("the camera is 128 x 96"), "{err}");
    assert!(!fresh.exists(), "no partial face");
    assert!(
        std::fs::read_dir(&dir).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .contains("partial"))
    );
    // The earlier face is untouched by a failed refit.
    let o = dipolar(&["fit", capture.to_str().unwrap(), "--out", face.to_str().unwrap()], "");
    assert_eq!(o.status.code(), Some(1));
    assert!(face.join("report.json").is_file());
}

/// `dipolar render` on a fitted face: both backends, an EXR and a PNG, and errors that
/// leave earlier output alone.
fn render_relights_the_face(dir: &std::path::Path, face: &std::path::Path) {
    let rig =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/lights/stripes-and-spots.toml");
    let (rig, face_arg) = (rig.to_str().unwrap(), face.to_str().unwrap());
    let png = dir.join("relit.png");
    let o = dipolar(
        &["render", face_arg, "--lights", rig, "--backend", "cpu", "--out", png.to_str().unwrap(), "-q"],
        "",
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout(&o).contains("shadow rays"), "{}", stdout(&o));
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (128, 96));
    assert!(img.pixels().any(|p| p[0] > 30), "the face is lit");
    let exr = dir.join("relit.exr");
    let texture = dir.join("texture.exr");
    let o = dipolar(
        &["render", face_arg, "--lights", rig, "--mode", "constant:skin1", "--out", exr.to_str().unwrap()]
            .into_iter()
            .chain(["--texture-out", texture.to_str().unwrap(), "-q"])
            .collect::<Vec<_>>(),
        "",
    );
    let err = String::from_utf8_lossy(&o.stderr);
    if o.status.success() {
        assert!(exr.is_file() && texture.is_file());
        assert!(stdout(&o).contains("blur passes"), "{}", stdout(&o));
    } else {
        assert!(std::env::var("CI").is_err(), "CI must have a Vulkan adapter (lavapipe): {err}");
        assert!(err.contains("no GPU adapter"), "{err}");
        eprintln!("skipped the GPU render: {err}");
    }
    // Bad input: a clear message, exit 1, and the earlier image is untouched.
    let before = std::fs::read(&png).unwrap();
    for (lights, extra, says) in [
        (rig, "--mode=constant:nope", "no preset"),
        (rig, "--backend=tpu", "expected cpu or gpu"),
        ("/nonexistent/rig.toml", "--backend=cpu", "cannot read the light rig"),
    ] {
        let all = ["render", face_arg, "--lights", lights, "--out", png.to_str().unwrap(), extra];
        let o = dipolar(&all, "");
        assert_eq!(o.status.code(), Some(1));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{err}");
    }
    assert_eq!(std::fs::read(&png).unwrap(), before);
    // A viewer state (docs/share-link.md) rendered as the viewer would: refusals first.
    let state = dir.join("state.json");
    std::fs::write(&state, r#"{"format":"dipolar-view/1","mode":"varying","exposure":1.0,"subsurface":true,"shadows":true,"ambient":0.01,"camera":{"yaw_deg":0.0,"pitch_deg":0.0,"zoom":1.0},"stripes":[],"spots":[]}"#).unwrap();
    let (state_arg, out) = (state.to_str().unwrap(), png.to_str().unwrap());
    for (args, code, says) in [
        (vec!["--view", state_arg, "--backend", "cpu"], 1, "on the GPU"),
        (vec!["--view", state_arg, "--lights", rig], 2, "cannot be used with"),
        (vec!["--lights", rig, "--width", "100"], 1, "--view"),
        (vec!["--view", "http://x/?face=a#state=%7B%22format%22%3A1%7D"], 1, "not a viewer state"),
        (vec!["--view", state_arg, "--width", "0"], 1, "1 to 8192"),
        (vec![], 2, "--lights"),
    ] {
        let o = dipolar(&[&["render", face_arg, "--out", out][..], &args].concat(), "");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read(&png).unwrap(), before);
    let o = dipolar(
        &["render", face_arg, "--view", state_arg, "--width", "64", "--height", "48", "--out", out],
        "",
    );
    if o.status.success() {
        assert_eq!(image::open(&png).unwrap().to_rgb8().dimensions(), (64, 48));
        assert!(stdout(&o).contains("the viewer's state"), "{}", stdout(&o));
    } else {
        assert!(std::env::var("CI").is_err(), "CI must have a Vulkan adapter (lavapipe)");
    }
    // A static site of the face (needs the built viewer, `cargo xtask web`).
    let site = dir.join("site");
    let o = dipolar(&["site", face_arg, "--out", site.to_str().unwrap()], "");
    let built =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../www/pkg/dipolar_web_bg.wasm").is_file();
    if built {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for file in ["index.html", "main.js", "pkg/dipolar_web_bg.wasm", "faces/face.glb", "faces.html"] {
            assert!(site.join(file).is_file(), "{file}");
        }
        let index = std::fs::read_to_string(site.join("faces.html")).unwrap();
        assert!(index.contains("index.html?face=faces/face.glb"), "{index}");
        // Not a bundle: refused, and the earlier site stays whole.
        let o = dipolar(&["site", png.to_str().unwrap(), "--out", site.to_str().unwrap()], "");
        assert_eq!(o.status.code(), Some(1));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("not a glTF"),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(site.join("faces/face.glb").is_file());
    } else {
        assert_eq!(o.status.code(), Some(1));
        assert!(String::from_utf8_lossy(&o.stderr).contains("cargo xtask web"));
    }
    // `dipolar view` without --www serves the page built into the binary, from any folder.
    let www = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../www");
    if built {
        let mut server = Command::new(env!("CARGO_BIN_EXE_dipolar"))
            .args(["view", face_arg, "--port", "0"])
            .current_dir(std::env::temp_dir())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let port = view_port(&mut server);
        for (path, file) in [("/", "index.html"), ("/pkg/dipolar_web_bg.wasm", "pkg/dipolar_web_bg.wasm")] {
            let (head, body) = http_get(port, path);
            assert!(head.starts_with("HTTP/1.1 200"), "{path}: {head}");
            assert!(body == std::fs::read(www.join(file)).unwrap(), "{path}: the embedded page is www/'s");
        }
        let _ = server.kill();
        let _ = server.wait();
    } else {
        let o = dipolar(&["view", face_arg, "--port", "0"], "");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("cargo xtask web"),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

/// The port of a `dipolar view --port 0` child, from the link it prints first.
fn view_port(server: &mut std::process::Child) -> u16 {
    use std::io::{BufRead, BufReader};
    let mut link = String::new();
    BufReader::new(server.stdout.take().expect("stdout piped")).read_line(&mut link).unwrap();
    let port = link.trim().split(':').nth(2).and_then(|p| p.split('/').next());
    port.and_then(|p| p.parse().ok()).unwrap_or_else(|| panic!("no port in {link:?}"))
}

/// `GET path` from a server on 127.0.0.1:`port`: the status line and headers, and the body.
fn http_get(port: u16, path: &str) -> (String, Vec<u8>) {
    use std::io::Read;
    let mut client = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
    write!(client, "GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").unwrap();
    let mut response = Vec::new();
    client.read_to_end(&mut response).unwrap();
    let split = response.windows(4).position(|w| w == b"\r\n\r\n").expect("a header block");
    (String::from_utf8_lossy(&response[..split]).into_owned(), response[split + 4..].to_vec())
}

/// Khronos glTF-Validator on a face bundle (installed into tools/ by `cargo xtask test`;
/// outside CI the check is skipped with a note when it is not installed).
fn validate_gltf(file: &std::path::Path) -> Option<serde_json::Value> {
    let tools = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools");
    if !tools.join("node_modules/gltf-validator/package.json").is_file() {
        assert!(std::env::var("CI").is_err(), "CI must have the glTF validator: run cargo xtask test");
        eprintln!("skipped: glTF-Validator not installed (cargo xtask test installs it)");
        return None;
    }
    let o = Command::new("node").arg(tools.join("validate-gltf.mjs")).arg(file).output().expect("node runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Some(serde_json::from_slice(&o.stdout).expect("the validator prints JSON"))
}

/// A reader that stops early (`dipolar ... | head -1`) ends the command quietly.
#[test]
fn a_closed_pipe_is_not_a_crash() {
    use std::io::{BufRead, BufReader};
    let mut child = Command::new(env!("CARGO_BIN_EXE_dipolar"))
        .args(["profiles", "--preset", "female-cheek", "--points", "20000"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    assert!(first.starts_with('{'));
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !err.contains("panicked"), "{:?} {err}", out.status);
}

/// The web viewer in headless Chromium (WebGPU on SwiftShader) against `dipolar view`:
/// `tests/browser/viewer.mjs` loads a fitted face, checks the canvas, moving stripes,
/// red bleeding further than blue, share links and hostile input. Needs the built
/// viewer (`cargo xtask web`), Chromium and playwright-core (`cargo xtask test` sets all
/// up); outside CI it is skipped with a note when they are missing.
#[test]
fn viewer_in_headless_chromium() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let needs = [
        root.join("www/pkg/dipolar_web_bg.wasm"),
        root.join("tools/node_modules/playwright-core/package.json"),
        std::path::PathBuf::from("/usr/bin/chromium"),
    ];
    if let Some(missing) = needs.iter().find(|p| !p.exists()) {
        assert!(std::env::var("CI").is_err(), "CI must run the browser test: {} missing", missing.display());
        eprintln!("skipped: {} missing (cargo xtask test sets it up)", missing.display());
        return;
    }
    let dir = scratch("viewer");
    let scene = small_scene(&dir, Some("subsurface = true\nshadows = true"));
    let text =
        std::fs::read_to_string(&scene).unwrap().replace("resolution = [64, 48]", "resolution = [160, 120]");
    std::fs::write(&scene, text.replace("resolution = [256, 192]", "resolution = [1024, 768]")).unwrap();
    let (capture, face) = (dir.join("capture"), dir.join("face"));
    let o = dipolar(&["simulate", scene.to_str().unwrap(), "--out", capture.to_str().unwrap(), "-q"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = dipolar(&["fit", capture.to_str().unwrap(), "--out", face.to_str().unwrap(), "-q"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new("node")
        .arg(root.join("tests/browser/viewer.mjs"))
        .arg(env!("CARGO_BIN_EXE_dipolar"))
        .arg(&face)
        .arg(root.join("www"))
        .current_dir(&root)
        .output()
        .expect("node runs");
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "browser test failed:\n{err}\n{out}");
    eprintln!("viewer in Chromium: {out}");
}

/// The Monte Carlo model through the binary: `mc-table` walks a table, profiles of the Monte Carlo
/// model fit back with its tables (not with the dipole's), and a capture simulated with
/// `skin.model = "mc"` and fitted with `--model mc` records the model in its bundle
/// and renders.
#[test]
fn the_monte_carlo_model_end_to_end() {
    let dir = scratch("mc");
    let table = dir.join("t.mct");
    let o = dipolar(&["mc-table", "--out", table.to_str().unwrap(), "--photons", "3000"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout(&o).contains("Rd_total"), "{}", stdout(&o));
    assert!(stdout(&o).contains("what a camera records"), "{}", stdout(&o));
    assert_eq!(&std::fs::read(&table).unwrap()[..8], b"DPLRMCT\0");
    let o = dipolar(&["mc-table", "--out", table.to_str().unwrap(), "--photons", "10"], "");
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--photons"));

    let p = dipolar(
        &["profiles", "--model", "mc", "--preset", "male-stubble", "--points", "2", "--pitch-mm", "0.5"],
        "",
    );
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    for (model, within) in [("mc", true), ("dipole", false)] {
        let fits = dipolar(&["fit-profiles", "--model", model], &stdout(&p));
        assert!(fits.status.success(), "{}", String::from_utf8_lossy(&fits.stderr));
        for (i, o) in stdout(&p).lines().zip(json_lines(&fits)) {
            let truth: serde_json::Value = serde_json::from_str(i).unwrap();
            let (got, want) = (o["ld"].as_f64().unwrap(), truth["truth"]["ld"].as_f64().unwrap());
            assert_eq!((got / want - 1.0).abs() < 0.01, within, "{model}: ld {got} vs {want}");
        }
    }

    let scene = small_scene(&dir, Some("subsurface = true"));
    let text =
        std::fs::read_to_string(&scene).unwrap().replace("resolution = [64, 48]", "resolution = [128, 96]");
    let text = text.replace("resolution = [256, 192]", "resolution = [1024, 768]");
    std::fs::write(&scene, text.replace("preset = \"female\"", "preset = \"female\"\nmodel = \"mc\""))
        .unwrap();
    let capture = dir.join("capture");
    let o = dipolar(&["simulate", scene.to_str().unwrap(), "--out", capture.to_str().unwrap(), "-q"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let face = dir.join("face");
    let o = dipolar(
        &["fit", capture.to_str().unwrap(), "--out", face.to_str().unwrap(), "--model", "mc", "-q"],
        "",
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = face_report(&face);
    assert_eq!(report["model"], "mc");
    let glb = std::fs::read(face.join("face.glb")).unwrap();
    assert!(glb.windows(12).any(|w| w == b"\"model\":\"mc\""), "the bundle records the model");
    // The viewer's reader renders it with the Monte Carlo model, not the dipole.
    let bundle = dipolar_face::bundle::parse(&glb).unwrap();
    assert_eq!(bundle.model.name(), "mc");
    assert!(matches!(bundle.model, dipolar_core::Model::MonteCarlo(_)));
    let out = dir.join("relit.exr");
    let lights = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/lights/stripes-and-spots.toml");
    let o = dipolar(
        &[
            "render",
            face.to_str().unwrap(),
            "--lights",
            lights,
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
            "-q",
        ],
        "",
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.is_file());
    // A scene naming an unknown model is refused with its key.
    std::fs::write(
        &scene,
        std::fs::read_to_string(&scene).unwrap().replace("model = \"mc\"", "model = \"mcml\""),
    )
    .unwrap();
    let o = dipolar(&["scene", scene.to_str().unwrap()], "");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("model") && err.contains("mcml"), "{err}");
}

/// `examples/scenes/NAME.toml` with a 160 x 120 camera, written into `dir`.
fn example_at_160(dir: &std::path::Path, name: &str) -> std::path::PathBuf {
    let text =
        std::fs::read_to_string(format!("{}/../examples/scenes/{name}.toml", env!("CARGO_MANIFEST_DIR")))
            .unwrap();
    assert!(text.contains("resolution = [640, 480]"), "{name}.toml");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text.replace("resolution = [640, 480]", "resolution = [160, 120]")).unwrap();
    path
}

#[test]
fn measure_optics_from_target_captures_into_a_rig_the_fit_takes() {
    let dir = scratch("measure-optics");
    let mut targets = Vec::new();
    for name in ["optics-target-near", "optics-target", "optics-target-far"] {
        let scene = example_at_160(&dir, name);
        let out = dir.join(name);
        let args =
            ["simulate", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--supersample", "1", "-q"];
        let o = dipolar(&args, "");
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        targets.push(out.to_str().unwrap().to_string());
    }
    let rig = dir.join("rig.json");
    let mut args: Vec<&str> = vec!["measure-optics", "-q", "--out", rig.to_str().unwrap()];
    args.extend(targets.iter().map(String::as_str));
    let o = dipolar(&args, "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = stdout(&o);
    for needle in ["camera blur:", "projector blur:", "thin lens", "flat field:", "wrote"] {
        assert!(text.contains(needle), "{needle}: {text}");
    }
    let written: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&rig).unwrap()).unwrap();
    assert_eq!(written["format"], "dipolar-rig/4");
    // Declared: both lenses in focus at 600 mm with 10 mm pupils; radial falloffs and
    // brightness maps (how the flat field splits between the two devices is checked on
    // their product, in fit::tests).
    for device in ["camera", "projector"] {
        let focus = written[device]["defocus"]["focus_mm"].as_f64().unwrap();
        assert!((focus - 600.0).abs() < 30.0, "{device} focus {focus}: {text}");
        let map = &written[device]["falloff"]["map"];
        assert_eq!(map["columns"], 16, "{device}: {text}");
        assert_eq!(map["values"].as_array().map(Vec::len), Some(16 * 12), "{device}");
    }
    assert!(text.contains("brightness maps: projector 16 x 12 nodes"), "{text}");

    // The face through the same rig, fitted with the measured optics.
    let scene = example_at_160(&dir, "optics");
    let capture = dir.join("capture");
    let o = dipolar(&["simulate", scene.to_str().unwrap(), "--out", capture.to_str().unwrap(), "-q"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let face = dir.join("face");
    let fit = [
        "fit",
        capture.to_str().unwrap(),
        "--out",
        face.to_str().unwrap(),
        "-q",
        "--optics",
        rig.to_str().unwrap(),
    ];
    let o = dipolar(&fit, "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(face_report(&face)["pixels"]["fitted"].as_u64().unwrap() > 500);
    let o = dipolar(&[&fit[..], &["--no-optics"]].concat(), "");
    assert_eq!(o.status.code(), Some(2), "--optics with --no-optics is a usage error");

    // Bad input: a rig file that is not there, captures of another rig, no captures.
    let missing = dir.join("missing.json");
    let o = dipolar(&[&args[..], &["--rig", missing.to_str().unwrap()]].concat(), "");
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("missing.json"));
    let measure = |second: &std::path::Path| {
        let args =
            ["measure-optics", "-q", "--out", rig.to_str().unwrap(), &targets[0], second.to_str().unwrap()];
        let o = dipolar(&args, "");
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let err = measure(&capture);
    assert!(err.contains("the target is not flat") && err.contains("capture"), "a face is no target: {err}");
    let small = small_scene(&dir, Some("subsurface = false"));
    let other = dir.join("other-rig");
    let o = dipolar(&["simulate", small.to_str().unwrap(), "--out", other.to_str().unwrap(), "-q"], "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = measure(&other);
    assert!(err.contains("not the first capture's"), "{err}");
    // A rig file of another rig than the targets'.
    let other_rig = dir.join("other-rig.json");
    let scene_rig = ["scene", small.to_str().unwrap(), "--rig", other_rig.to_str().unwrap()];
    assert!(dipolar(&scene_rig, "").status.success());
    let o = dipolar(&[&args[..], &["--rig", other_rig.to_str().unwrap()]].concat(), "");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("not the one the target captures record"), "{err}");
    assert_eq!(dipolar(&["measure-optics", "--out", "x.json"], "").status.code(), Some(2));
    // The rig file is untouched by the failed runs.
    assert_eq!(
        serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(&rig).unwrap()).unwrap(),
        written
    );
}

#[test]
fn fit_rejects_a_negative_pool_radius_before_reading_anything() {
    let out = std::env::temp_dir().join(format!("dipolar-pool-{}", std::process::id()));
    let o = dipolar(&["fit", "no-such-capture", "--out", out.to_str().unwrap(), "--indirect-pool-mm=-1"], "");
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--indirect-pool-mm -1") && err.contains("0 or more"), "{err}");
    assert!(!out.exists(), "nothing written");
    let o =
        dipolar(&["fit", "no-such-capture", "--out", "x", "--indirect-pool-mm", "5", "--no-indirect"], "");
    assert_eq!(o.status.code(), Some(2), "pooling what is not removed: a usage error");
}

/// `dipolar view` under load: 24 clients download a 64 MiB bundle at once (a third of
/// them by byte ranges) from 6 workers. Every download completes with the right bytes,
/// none is refused (those beyond the workers wait their turn), and the server's peak
/// memory stays under one bundle (it streams from disk; the hand-written server it
/// replaced read the whole file per request: 24 x 64 MiB).
#[test]
fn the_viewer_streams_a_large_bundle_to_many_clients_in_bounded_memory() {
    use std::io::{BufRead, BufReader, Read};
    let dir = scratch("serve");
    let www = dir.join("www");
    std::fs::create_dir_all(www.join("pkg")).unwrap();
    std::fs::write(www.join("index.html"), "<!doctype html>").unwrap();
    std::fs::write(www.join("pkg/dipolar_web_bg.wasm"), b"\0asm").unwrap();
    const SIZE: usize = 64 << 20;
    let byte = |i: usize| (i % 251) as u8;
    let bundle = dir.join("face.glb");
    std::fs::write(&bundle, (0..SIZE).map(byte).collect::<Vec<u8>>()).unwrap();
    let mut server = Command::new(env!("CARGO_BIN_EXE_dipolar"))
        .args([
            "view",
            bundle.to_str().unwrap(),
            "--port",
            "0",
            "--workers",
            "6",
            "--www",
            www.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let port = view_port(&mut server);
    let clients: Vec<_> = (0..24usize)
        .map(|k| {
            std::thread::spawn(move || {
                let range = (k % 3 == 0)
                    .then(|| (k * 1_000_003 % SIZE, (k * 1_000_003 % SIZE + 9_999_999).min(SIZE - 1)));
                let mut c = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
                let ask = range.map_or(String::new(), |(a, b)| format!("Range: bytes={a}-{b}\r\n"));
                write!(c, "GET /face.glb HTTP/1.1\r\nHost: x\r\n{ask}Connection: close\r\n\r\n").unwrap();
                let mut r = BufReader::with_capacity(1 << 16, c);
                let mut status = String::new();
                r.read_line(&mut status).unwrap();
                loop {
                    let mut h = String::new();
                    r.read_line(&mut h).unwrap();
                    if h == "\r\n" || h.is_empty() {
                        break;
                    }
                }
                let (first, expected) = range.map_or((0, SIZE), |(a, b)| (a, b - a + 1));
                let (mut got, mut buffer, mut wrong) = (0usize, vec![0u8; 1 << 16], 0usize);
                loop {
                    let n = r.read(&mut buffer).unwrap();
                    if n == 0 {
                        break;
                    }
                    wrong +=
                        buffer[..n].iter().enumerate().filter(|(j, b)| **b != byte(first + got + j)).count();
                    got += n;
                }
                let status = format!("{} (got {got} of {expected} bytes, {wrong} wrong)", status.trim_end());
                (status, got == expected && wrong == 0, range.is_some())
            })
        })
        .collect();
    let results: Vec<_> = clients.into_iter().map(|c| c.join().unwrap()).collect();
    let status = std::fs::read_to_string(format!("/proc/{}/status", server.id())).unwrap_or_default();
    let peak_kib: Option<u64> = status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1)?.parse().ok());
    let _ = server.kill();
    let _ = server.wait();
    for (status, whole, ranged) in &results {
        let want = if *ranged { "HTTP/1.1 206" } else { "HTTP/1.1 200" };
        assert!(status.starts_with(want) && *whole, "{status}: every byte, in order");
    }
    if let Some(kib) = peak_kib {
        eprintln!("dipolar view: peak memory {} MiB serving 24 downloads of a 64 MiB bundle", kib >> 10);
        assert!(kib < (SIZE as u64 >> 10), "peak {kib} KiB: bounded, under one bundle");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
