//! Tests of [`super`] (scene files).

use super::*;

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes")
}

#[test]
fn every_example_scene_parses() {
    let mut seen = 0;
    for entry in std::fs::read_dir(examples()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = load(&path).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
            assert_eq!(s.scene.format, FORMAT);
            seen += 1;
        }
    }
    assert!(seen >= 4);
    let all = load(&examples().join("default.toml")).unwrap();
    assert!(
        all.scene.effects.list().iter().filter(|(_, on)| *on).count() >= 6,
        "default has every effect a capture has"
    );
    let none = load(&examples().join("no-effects.toml")).unwrap();
    assert!(none.scene.effects.list().iter().all(|(_, on)| !on), "absent effects are off");
    let slab = load(&examples().join("flat-slab.toml")).unwrap();
    assert_eq!(slab.mesh, MeshSource::BuiltinPlane);
    assert!(matches!(slab.skin, SkinSource::Uniform(p) if p.name == "skin1"));
}

const MINIMAL: &str = r#"
format = "dipolar-scene/1"
[head]
mesh = "builtin"
[skin]
preset = "female"
[camera]
resolution = [64, 48]
fov_deg = 30.0
position_mm = [0.0, 0.0, 600.0]
look_at_mm = [0.0, 0.0, 0.0]
[projector]
resolution = [128, 96]
fov_deg = 30.0
position_mm = [50.0, 0.0, 600.0]
look_at_mm = [0.0, 0.0, 0.0]
"#;

fn error_of(text: &str) -> String {
    format!("{:#}", parse(text, Path::new("s.toml")).unwrap_err())
}

#[test]
fn defaults_fill_what_is_absent() {
    let s = parse(MINIMAL, Path::new("s.toml")).unwrap();
    assert_eq!(s.stripes, StripePattern::default());
    assert_eq!(s.scene.capture.exposures, vec![1.0, 0.25]);
    assert_eq!(s.scene.effects, Effects::default());
    assert_eq!(s.scene.skin.eta, 1.3);
}

#[test]
fn errors_name_the_file_the_key_and_the_fix() {
    for (from, to, needle) in [
        ("dipolar-scene/1", "dipolar-scene/2", "this build reads"),
        ("mesh = \"builtin\"", "mesh = \"head.obj\"", "head.mesh"),
        ("preset = \"female\"", "preset = \"alien\"", "skin.preset"),
        ("preset = \"female\"", "preset = \"uniform:nothing\"", "list-presets"),
        ("resolution = [64, 48]", "resolution = [0, 48]", "camera.resolution"),
        ("fov_deg = 30.0\nposition_mm = [0.0", "fov_deg = 400.0\nposition_mm = [0.0", "camera.fov_deg"),
        (
            "look_at_mm = [0.0, 0.0, 0.0]\n[projector]",
            "look_at_mm = [0.0, 0.0, 600.0]\n[projector]",
            "own position",
        ),
        ("[skin]", "[skin]\ncolour = 3", "unknown field"),
        ("[head]", "[effects]\nsubsurfac = true\n[head]", "unknown field"),
        ("[projector]", "brightness_map = [[1.0, 1.0], [1.0]]\n[projector]", "camera.brightness_map"),
        ("[projector]", "brightness_map = [[1.0, 0.0], [1.0, 1.0]]\n[projector]", "camera.brightness_map"),
        ("[projector]", "brightness_map = [[1.0, 1.0]]\n[projector]", "camera.brightness_map"),
        (
            "[projector]\n",
            "[projector]\nbrightness_map = [[1.0, 25.0], [1.0, 1.0]]\n",
            "projector.brightness_map",
        ),
    ] {
        assert!(MINIMAL.contains(from), "{from}");
        let text = MINIMAL.replacen(from, to, 1);
        let e = error_of(&text);
        assert!(e.contains("s.toml") && e.contains(needle), "{to}: {e}");
    }
    let e = error_of(&format!("{MINIMAL}\n[capture]\nexposures = [1.0, -2.0]\n"));
    assert!(e.contains("capture.exposures"), "{e}");
    let e = error_of(&format!("{MINIMAL}\n[patterns]\nstripe_gap = 0\n"));
    assert!(e.contains("patterns") && e.contains("gap"), "{e}");
    let e = error_of("not toml at all [");
    assert!(e.contains("s.toml"), "{e}");
}

#[test]
fn mesh_paths_are_relative_to_the_scene() {
    let text = MINIMAL.replacen("mesh = \"builtin\"", "mesh = \"meshes/head.glb\"", 1);
    let s = parse(&text, Path::new("/data/scenes/s.toml")).unwrap();
    assert_eq!(s.mesh, MeshSource::File(PathBuf::from("/data/scenes/meshes/head.glb")));
    let e = format!("{:#}", s.load_mesh().unwrap_err());
    assert!(e.contains("/data/scenes/meshes/head.glb"), "{e}");
}

/// The scanned head (`examples/data/lps-head`) loads as the scan describes it.
#[test]
fn the_scanned_head_loads() {
    let scene = load(&examples().join("lps-head.toml")).unwrap();
    let MeshSource::File(path) = &scene.mesh else { panic!("a file mesh") };
    assert!(path.exists(), "{} is part of the repository", path.display());
    let mesh = scene.load_mesh().unwrap();
    assert_eq!(mesh.positions.len(), 9279);
    assert_eq!(mesh.triangles.len(), 17684);
    let (lo, hi) = mesh.bounds();
    let size = hi - lo;
    // About 8.55 x 7.95 x 5.18 units at 41.7 mm per unit.
    assert!((size.x / 41.7 - 8.55).abs() < 0.1 && (size.z / 41.7 - 5.18).abs() < 0.1, "{size}");
    assert!(mesh.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-6));
}

mod hostile {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Mutated scene text (bytes replaced, lines dropped or duplicated, numbers
        /// swapped for extremes) is parsed or refused with a message: never a panic.
        #[test]
        fn mutated_scenes_never_panic(edits in prop::collection::vec((0usize..2000, 0u8..8, any::<u8>()), 1..6)) {
            let mut text = MINIMAL.to_string();
            for (at, kind, byte) in edits {
                let lines: Vec<&str> = text.lines().collect();
                let i = at % lines.len().max(1);
                let replacement = ["-1e309", "nan", "inf", "0", "1e308", "[]", "\"\"", "[1e9, 1e9]"][kind as usize];
                text = match kind % 4 {
                    0 => lines.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, l)| *l).collect::<Vec<_>>().join("\n"),
                    1 => {
                        let mut l: Vec<&str> = lines.clone();
                        l.insert(i, lines[i]);
                        l.join("\n")
                    }
                    2 => {
                        let mut bytes = text.into_bytes();
                        let k = at % bytes.len().max(1);
                        if !bytes.is_empty() {
                            bytes[k] = byte;
                        }
                        String::from_utf8_lossy(&bytes).into_owned()
                    }
                    _ => text.replacen("30.0", replacement, 1),
                };
            }
            if let Ok(scene) = parse(&text, Path::new("fuzz.toml")) {
                // Whatever parses is valid: the rig can be built from it.
                let _ = scene.scene.camera.view().distance_and_pixel_mm();
                let _ = scene.scene.projector.view().pinhole();
            }
        }
    }
}

#[test]
fn a_region_frame_can_be_given_and_is_validated() {
    let text = MINIMAL.replacen(
        "preset = \"female\"",
        "preset = \"female\"\nregion_centre_mm = [0.0, 10.0, 0.0]\nregion_half_axes_mm = [70.0, 100.0, 90.0]",
        1,
    );
    let s = parse(&text, Path::new("s.toml")).unwrap();
    let (c, h) = s.region_frame(glam::DVec3::ZERO, glam::DVec3::ONE);
    assert_eq!((c, h), (glam::DVec3::new(0.0, 10.0, 0.0), glam::DVec3::new(70.0, 100.0, 90.0)));
    let bad = MINIMAL.replacen(
        "preset = \"female\"",
        "preset = \"female\"\nregion_half_axes_mm = [0.0, 1.0, 1.0]",
        1,
    );
    assert!(error_of(&bad).contains("skin.region_half_axes_mm"));
    // Without one, a built-in head uses its own frame.
    let plain = parse(MINIMAL, Path::new("s.toml")).unwrap();
    assert_eq!(
        plain.region_frame(glam::DVec3::ZERO, glam::DVec3::ONE).1,
        glam::DVec3::new(75.0, 110.0, 95.0)
    );
}
