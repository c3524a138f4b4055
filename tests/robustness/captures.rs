//! Broken capture directories: manifests and frames, against `dipolar check` and `dipolar fit`.

use super::*;

#[test]
fn a_corpus_of_broken_captures_ends_cleanly_and_keeps_earlier_faces() {
    let root = scratch("captures");
    let exr_capture = simulate(&root, "subsurface = true");
    let png_root = root.join("png");
    std::fs::create_dir_all(&png_root).unwrap();
    let png_capture = simulate_with(&png_root, "subsurface = true\nsaturation = true", &["--frames", "png"]);
    let ppm_root = root.join("ppm");
    std::fs::create_dir_all(&ppm_root).unwrap();
    let ppm_capture = simulate(&ppm_root, "subsurface = true\nsaturation = true");
    assert_eq!(
        json(&ppm_capture.join("capture.json"))["frame_encoding"],
        "pnm16",
        "the default for frames that clip"
    );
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
    let edits: [(&str, Edit, &str); 19] = [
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
        (
            "lens blur of a negative width",
            &|m| m["projector"]["defocus"] = serde_json::json!({"floor_px": -1.0}),
            "defocus",
        ),
        (
            "lens with a pupil and no focus",
            &|m| m["camera"]["defocus"] = serde_json::json!({"floor_px": 0.5, "aperture_mm": 8.0}),
            "defocus",
        ),
        (
            "falloff losing more than all the light",
            &|m| m["projector"]["falloff"] = serde_json::json!({"corner": 2.0}),
            "falloff",
        ),
        (
            "optics in a version 2 manifest",
            &|m| {
                m["format"] = "dipolar-capture/2".into();
                m["camera"]["defocus"] = serde_json::json!({"floor_px": 0.5});
            },
            "dipolar-capture/3",
        ),
        (
            "a brightness map in a version 3 manifest",
            &|m| {
                m["format"] = "dipolar-capture/3".into();
                m["projector"]["falloff"] = serde_json::json!({"corner": 0.1, "map": {"columns": 2, "rows": 2, "values": [1, 1, 1, 1]}});
            },
            "dipolar-capture/4",
        ),
        (
            "a colour mosaic in a version 4 manifest",
            &|m| {
                m["format"] = "dipolar-capture/4".into();
                m["mosaic"] = serde_json::json!({"layout": "RG", "demosaic": "malvar-he-cutler-2004"});
            },
            "mosaic is a dipolar-capture/5 key",
        ),
        (
            "a colour mosaic of an unknown layout",
            &|m| {
                m["mosaic"] = serde_json::json!({"layout": "RGBW", "demosaic": "malvar-he-cutler-2004"});
            },
            "mosaic.layout",
        ),
        (
            "a colour mosaic demosaiced by an unknown method",
            &|m| {
                m["mosaic"] = serde_json::json!({"layout": "BG", "demosaic": "nearest"});
            },
            "mosaic.demosaic",
        ),
        (
            "a brightness map with fewer values than nodes",
            &|m| {
                m["camera"]["falloff"] = serde_json::json!({"corner": 0.1, "map": {"columns": 3, "rows": 2, "values": [1, 1, 1, 1]}});
            },
            "falloff.map",
        ),
        (
            "a brightness map that is dark at a node",
            &|m| {
                m["projector"]["falloff"] = serde_json::json!({"corner": 0.0, "map": {"columns": 2, "rows": 2, "values": [1, 0, 1, 1]}});
            },
            "falloff.map",
        ),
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
    // A frame of NaN or infinities: every pixel flagged `non_finite` (mask code 9), the
    // fit ends cleanly (hard_cases.rs checks the flags); negative readings fit or flag.
    for (name, value) in
        [("NaN pixels", f32::NAN), ("infinite pixels", f32::INFINITY), ("negative pixels", -0.5)]
    {
        case("frames", name, &exr_capture, &|d| replace_frame(d, 5, &exr(128, 96, value)), (false, false));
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
    // A frame cut to a third of its bytes (checksum updated: only the content is wrong).
    let truncated = |d: &Path| {
        let m = json(&manifest(d));
        let file = m["frames"][5]["file"].as_str().unwrap().to_string();
        let bytes = std::fs::read(d.join(&file)).unwrap();
        replace_frame(d, 5, &bytes[..bytes.len() / 3])
    };
    case("frames", "PNG truncated", &png_capture, &truncated, (true, true));
    case(
        "frames",
        "PNG of 8-bit RGB",
        &png_capture,
        &|d| {
            let mut bytes = Vec::new();
            image::RgbImage::new(128, 96)
                .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
                .unwrap();
            replace_frame(d, 5, &bytes)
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
    case(
        "frames",
        "PPM declaring 100000 x 100000",
        &ppm_capture,
        &|d| replace_frame(d, 5, b"P6\n100000 100000\n65535\n\0\0\0\0\0\0"),
        (true, true),
    );
    case("frames", "PPM truncated", &ppm_capture, &truncated, (true, true));
    case(
        "frames",
        "PPM of another size",
        &ppm_capture,
        &|d| {
            let mut bytes = b"P6\n64 48\n65535\n".to_vec();
            bytes.resize(bytes.len() + 64 * 48 * 6, 0x40);
            replace_frame(d, 5, &bytes)
        },
        (true, true),
    );
    eprintln!("{}", lines.join("\n"));
    let _ = std::fs::remove_dir_all(&root);
}
