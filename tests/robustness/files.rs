//! Broken scenes, light rigs, rig files, journals, face maps and bundles.

use super::*;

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
    // Found by fuzzing (docs/robustness.md): gltf-json 1.4 indexed the accessors by
    // POSITION before checking it, and panicked.
    let position = b"\"POSITION\":0";
    let at = glb.windows(position.len()).position(|w| w == position).expect("the mesh's POSITION");
    let mut missing = glb.clone();
    missing[at + position.len() - 1] = b'9';
    bundles.push(("POSITION names a missing accessor".into(), missing));
    // The same through a misspelt key (no accessors at all) whose ignored content is not
    // UTF-8: the glTF reader skips it unread, so the check must read as leniently.
    let mut misspelt = glb.clone();
    let key = b"\"accessors\"";
    let at = misspelt.windows(key.len()).position(|w| w == key).expect("the accessors");
    misspelt[at + 5] = b'%';
    let vec3 = b"\"VEC3\"";
    let at = misspelt.windows(vec3.len()).position(|w| w == vec3).expect("an accessor type");
    misspelt[at + 2] = 0xEF;
    bundles.push(("no accessors, and invalid UTF-8 where they were".into(), misspelt));
    // Also found by fuzzing: an embedded map's EXR header declaring 32 x 922746858 pixels
    // made the reader allocate them (an abort); headers are now checked first.
    let window = b"dataWindow\0box2i\0";
    let at = glb.windows(window.len()).position(|w| w == window).expect("an embedded EXR");
    let mut huge = glb.clone();
    let y_max = at + window.len() + 4 + 12;
    huge[y_max..y_max + 4].copy_from_slice(&922_746_858i32.to_le_bytes());
    bundles.push(("an embedded map declares 0.9 G rows".into(), huge));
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
