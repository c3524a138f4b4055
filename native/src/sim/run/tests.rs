//! Tests of [`super`]: each effect does its work only when declared, and changes only
//! what it should.

use super::*;
use crate::scene;
use std::path::Path;

/// The default scene at low resolution, the projector further to the side (a longer
/// nose shadow), with `effects` only.
fn scene_with(effects: &str) -> (LoadedScene, Mesh) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    let text = text.split("[effects]").next().unwrap();
    let text = text.replace("resolution = [640, 480]", "resolution = [96, 72]");
    let text = text.replace("resolution = [1024, 768]", "resolution = [256, 192]");
    let text = text.replace("position_mm = [70.0, 0.0, 600.0]", "position_mm = [250.0, 0.0, 550.0]");
    let s = scene::parse(&format!("{text}\n[effects]\n{effects}\n"), &dir.join("x.toml")).unwrap();
    let mesh = s.load_mesh().unwrap();
    (s, mesh)
}

fn run(effects: &str) -> Simulation {
    let (s, mesh) = scene_with(effects);
    simulate(&s, &mesh, &Options { supersample: 2, ..Options::default() }, &())
}

fn work(sim: &Simulation, key: &str) -> u64 {
    sim.work.iter().find(|(k, _)| k.starts_with(key)).map_or(0, |w| w.1)
}

fn image(sim: &Simulation, wanted: PatternImage) -> usize {
    sim.images.iter().position(|&i| i == wanted).unwrap()
}

#[test]
fn without_effects_no_effect_does_work() {
    let sim = run("");
    assert!(sim.work.iter().all(|(_, n)| *n == 0), "{:?}", sim.work);
    let stages: Vec<&str> = sim.timings.iter().map(|(s, _)| s.as_str()).collect();
    assert_eq!(stages, ["camera view and ground truth", "local reflection (no subsurface)"]);
    assert!(sim.truth.indirect.iter().all(|v| *v == [0.0; 3]));
    let seen = sim.truth.mask.iter().filter(|&&m| m == 1.0).count();
    assert!(seen > 96 * 72 / 4, "the head fills the view: {seen}");
}

#[test]
fn every_declared_effect_does_its_work() {
    let sim = run(
        "subsurface = true\nindirect = true\nshadows = true\nprojector_black = true\nspecular_leak = 0.05\ndefocus = true",
    );
    for key in [
        "projector_black",
        "defocus: projector",
        "subsurface: pyramid",
        "indirect",
        "specular_leak",
        "defocus: camera",
    ] {
        assert!(work(&sim, key) > 0, "{key}: {:?}", sim.work);
    }
    assert_eq!(work(&sim, "light samples: layers peeled"), 0, "shadows declared: nothing peeled");
    assert!(sim.radiance.data.iter().all(|v| v.is_finite() && *v >= 0.0));
}

/// Enabling one effect changes only what it should, against the same scene without it.
#[test]
fn each_effect_changes_only_what_it_should() {
    let base = run("");
    let k = base.radiance.images;
    let (full, black) = (image(&base, PatternImage::FullyLit), image(&base, PatternImage::Black));
    let stripe = image(&base, PatternImage::Stripe { index: 4 });
    let at = |s: &Simulation, i: usize, c: usize, j: usize| s.radiance.data[(i * 3 + c) * k + j];
    let pixels = base.truth.mask.len();

    let b = run("projector_black = true");
    for i in 0..pixels {
        assert_eq!(at(&b, i, 0, full), at(&base, i, 0, full), "fully lit: no dark pixels");
        assert!(at(&b, i, 1, stripe) >= at(&base, i, 1, stripe));
    }
    assert!(
        (0..pixels).any(|i| at(&b, i, 0, black) > 0.0) && (0..pixels).all(|i| at(&base, i, 0, black) == 0.0)
    );

    let sh = run("shadows = true");
    assert!((0..pixels).all(|i| at(&sh, i, 0, full) <= at(&base, i, 0, full)), "shadows only remove light");
    assert!(
        (0..pixels).any(|i| at(&sh, i, 0, full) < 0.5 * at(&base, i, 0, full)),
        "the nose casts a shadow"
    );

    let ind = run("indirect = true");
    assert!((0..pixels).all(|i| at(&ind, i, 2, full) >= at(&base, i, 2, full)), "inter-reflection only adds");
    assert!(
        (0..pixels).any(|i| at(&ind, i, 2, full) > 1.01 * at(&base, i, 2, full)),
        "concavities gain light"
    );
    assert!(ind.truth.indirect.iter().any(|v| v[0] > 0.0));

    let sp = run("specular_leak = 0.1");
    for i in 0..pixels {
        let d: Vec<f32> = (0..3).map(|c| at(&sp, i, c, full) - at(&base, i, c, full)).collect();
        assert!(
            d[0] >= 0.0 && (d[0] - d[1]).abs() <= 1e-6 && (d[1] - d[2]).abs() <= 1e-6,
            "white specular: {d:?}"
        );
        assert_eq!(at(&sp, i, 0, black), 0.0);
    }
    assert!((0..pixels).any(|i| at(&sp, i, 0, full) > at(&base, i, 0, full)));

    let ss = run("subsurface = true");
    // Fully lit: light moves but is not made or lost (a few % at the silhouette and in shadowless
    // concavities, where it leaves the view).
    let total = |s: &Simulation, j: usize| (0..pixels).map(|i| f64::from(at(s, i, 0, j))).sum::<f64>();
    assert!(
        (total(&ss, full) / total(&base, full) - 1.0).abs() < 0.05,
        "{} vs {}",
        total(&ss, full),
        total(&base, full)
    );
    // Stripes: light bleeds into the gaps.
    let dark_in_base = (0..pixels).filter(|&i| base.truth.mask[i] == 1.0 && at(&base, i, 0, stripe) == 0.0);
    assert!(dark_in_base.clone().count() > 100);
    assert!(
        dark_in_base.filter(|&i| at(&ss, i, 0, stripe) > 0.0).count() > 50,
        "red light bleeds into the gaps"
    );
    assert!(ss.standard == base.standard, "the standard is not skin");

    let df = run("defocus = true");
    assert!((total(&df, full) / total(&base, full) - 1.0).abs() < 0.02, "blur keeps the light");
    assert!((0..pixels).any(|i| (at(&df, i, 0, stripe) - at(&base, i, 0, stripe)).abs() > 1e-3));
}

/// The scanned head (`examples/data/lps-head`) simulates.
#[test]
fn the_scanned_head_simulates() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("lps-head.toml")).unwrap();
    let s = scene::parse(
        &text
            .replace("resolution = [640, 480]", "resolution = [64, 48]")
            .replace("resolution = [1024, 768]", "resolution = [256, 192]"),
        &dir.join("lps-head.toml"),
    )
    .unwrap();
    let mesh = s.load_mesh().unwrap();
    let sim = simulate(&s, &mesh, &Options::default(), &());
    let seen = sim.truth.mask.iter().filter(|&&m| m == 1.0).count();
    assert!(seen > 64 * 48 / 4, "the head fills the view: {seen}");
    let full = image(&sim, PatternImage::FullyLit);
    let k = sim.radiance.images;
    let lit = (0..sim.truth.mask.len())
        .filter(|&i| sim.truth.mask[i] == 1.0 && sim.radiance.data[(i * 3) * k + full] > 0.05)
        .count();
    assert!(lit * 2 > seen, "most of the face is lit: {lit} of {seen}");
    assert!(sim.radiance.data.iter().all(|v| v.is_finite()));
}

/// Coefficient maps in UV space: constant maps of Skin1 simulate as the uniform preset.
#[test]
fn uniform_maps_match_the_uniform_preset() {
    let dir = std::env::temp_dir().join(format!("dipolar-maps-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let skin1 = dipolar_core::presets::preset("skin1").unwrap();
    for (name, values) in [("a.exr", skin1.sigma_a), ("s.exr", skin1.sigma_s_prime)] {
        let channels: Vec<Vec<f32>> = values.iter().map(|v| vec![*v as f32; 16]).collect();
        let bytes =
            crate::imageio::exr_bytes(4, 4, &[("R", &channels[0]), ("G", &channels[1]), ("B", &channels[2])])
                .unwrap();
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(scenes.join("flat-slab.toml")).unwrap();
    let text = text
        .replace("resolution = [320, 240]", "resolution = [40, 30]")
        .replace("resolution = [1024, 768]", "resolution = [128, 96]");
    let preset = scene::parse(&text, &scenes.join("x.toml")).unwrap();
    let maps_text =
        text.replace("preset = \"uniform:skin1\"", "sigma_a_map = \"a.exr\"\nsigma_s_prime_map = \"s.exr\"");
    let maps = scene::parse(&maps_text, &dir.join("x.toml")).unwrap();
    assert!(matches!(maps.skin, crate::scene::SkinSource::Maps(_)));
    let mesh = preset.load_mesh().unwrap();
    let a = simulate(&preset, &mesh, &Options::default(), &());
    let b = simulate(&maps, &mesh, &Options::default(), &());
    // Equal to rounding (f32 maps against f64 presets; the pixel-area filter mixes the
    // phases, so the darkest readings carry the brightest's rounding).
    for (x, y) in a.radiance.data.iter().zip(&b.radiance.data) {
        assert!((x - y).abs() <= 1e-5 * x.abs().max(1e-4), "{x} vs {y}");
    }
    // One map alone, or a preset with maps, is refused with the key.
    let one = text.replace("preset = \"uniform:skin1\"", "sigma_a_map = \"a.exr\"");
    let e = format!("{:#}", scene::parse(&one, &dir.join("x.toml")).unwrap_err());
    assert!(e.contains("skin") && e.contains("both"), "{e}");
    let missing = maps_text.replace("a.exr", "nope.exr");
    let e = format!("{:#}", scene::parse(&missing, &dir.join("x.toml")).unwrap_err());
    assert!(e.contains("nope.exr"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `motion`: at rest it is the still scene to the bit; moving, each pattern sees the
/// head where the path has it (the fully lit image's light shifts by the sway's image
/// of it), and the poses are rendered once each.
#[test]
fn motion_renders_each_pattern_at_its_pose() {
    let base = run("subsurface = true");
    let at_rest = run("subsurface = true\nmotion = true\n[motion]\nsway_mm = 0.0");
    assert_eq!(at_rest.radiance.data, base.radiance.data, "no motion: the still capture");
    assert_eq!(work(&at_rest, "motion: poses rendered"), 1);
    assert_eq!(at_rest.truth.depth_mm, base.truth.depth_mm);

    let (s, _) = scene_with("subsurface = true\nmotion = true\n[motion]\nsway_mm = 3.0");
    let moving = run("subsurface = true\nmotion = true\n[motion]\nsway_mm = 3.0");
    let poses = work(&moving, "motion: poses rendered");
    assert!(poses > 10, "{:?}", moving.work);
    assert!(work(&moving, "motion: largest pose rounding, um") <= 50);
    assert_eq!(moving.truth.depth_mm, base.truth.depth_mm, "the truth is the head at rest");
    let k = base.radiance.images;
    let plane = |sim: &Simulation, j: usize| -> Vec<f32> {
        (0..base.truth.mask.len()).map(|i| sim.radiance.data[i * 3 * k + j]).collect()
    };
    // The centroid of the fully lit image moves as far as the head's image does.
    let full = image(&base, PatternImage::FullyLit);
    let m = &s.scene.motion;
    let sway = m.pose_at(m.pattern_time_s(full, s.scene.capture.exposures.len())).sway_mm;
    let camera = s.scene.camera.view().pinhole();
    let w = camera.width as usize;
    let centroid = |v: &[f32]| {
        let (sum, sx) = v
            .iter()
            .enumerate()
            .fold((0.0, 0.0), |(s, sx), (i, &x)| (s + f64::from(x), sx + f64::from(x) * (i % w) as f64));
        sx / sum
    };
    let depth = {
        let mut d: Vec<f32> = base.truth.depth_mm.iter().copied().filter(|&z| z > 0.0).collect();
        d.sort_by(f32::total_cmp);
        f64::from(d[d.len() / 2])
    };
    let expected_px = sway * camera.focal_px / depth;
    let moved_px = centroid(&plane(&moving, full)) - centroid(&plane(&base, full));
    assert!(expected_px.abs() > 0.3, "a visible sway at the fully lit image ({expected_px} px)");
    assert!((moved_px / expected_px - 1.0).abs() < 0.25, "moved {moved_px} px, expected {expected_px} px");
}

/// A uniform plane sliding along itself looks the same to a rig that stays put: with
/// `motion`, every image of the sequence matches the still plane's (away from its rim),
/// the stripes' pixel areas included (integrated across all phases of each pose).
#[test]
fn a_uniform_plane_sliding_along_itself_looks_still() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("flat-slab.toml")).unwrap();
    let text = text.replace("resolution = [320, 240]", "resolution = [64, 48]");
    let text = text.replace("resolution = [1024, 768]", "resolution = [256, 192]");
    let still = scene::parse(&text, &dir.join("x.toml")).unwrap();
    let moving =
        text.replace("subsurface = true", "subsurface = true\nmotion = true") + "\n[motion]\nsway_mm = 1.5\n";
    let moving = scene::parse(&moving, &dir.join("x.toml")).unwrap();
    let mesh = still.load_mesh().unwrap();
    let a = simulate(&still, &mesh, &Options::default(), &());
    let b = simulate(&moving, &mesh, &Options::default(), &());
    assert!(work(&b, "motion: poses rendered") > 5, "{:?}", b.work);
    let k = a.radiance.images;
    let mut worst = 0.0f32;
    for j in 0..k {
        let peak = (0..a.truth.mask.len()).map(|i| a.radiance.get(i, 1, j)).fold(0.0, f32::max);
        for y in 4..44 {
            for x in 4..60 {
                let i = y * 64 + x;
                worst = worst.max((a.radiance.get(i, 1, j) - b.radiance.get(i, 1, j)).abs() / peak.max(1e-6));
            }
        }
    }
    assert!(worst < 0.01, "largest difference {worst} of an image's peak");
}
