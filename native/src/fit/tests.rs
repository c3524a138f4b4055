//! End-to-end tests of the fit on small simulated captures with ground truth: the
//! accuracy targets of the fit and the recovery of the Table 2 regions.

use super::*;
use crate::scene::{self, LoadedScene, raster::Raster, regions};
use crate::sim::run::{Options, exit_points, simulate};
use dipolar_core::camera::Falloff;
use dipolar_core::presets::preset;
use glam::{DVec2, DVec3};

/// The default rig at 320 x 240 with `effects`, `skin` in place of the female preset.
fn scene_with(effects: &str, skin: &str) -> LoadedScene {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    let text =
        text.split("[effects]").next().unwrap().replace("resolution = [640, 480]", "resolution = [320, 240]");
    let text = text.replace("preset = \"female\"", &format!("preset = \"{skin}\""));
    scene::parse(&format!("{text}\n[effects]\n{effects}\n"), &dir.join("x.toml")).unwrap()
}

struct Run {
    scene: LoadedScene,
    sim: crate::sim::run::Simulation,
    face: Face,
}

/// The default rig at 320 x 240, female, subsurface only, simulated and fitted (default
/// compensation) once for the tests that start from it (three did the same work each).
fn female_subsurface() -> &'static Run {
    static RUN: std::sync::OnceLock<Run> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        simulate_and_fit(
            "female-subsurface",
            scene_with("subsurface = true", "female"),
            &Compensation::default(),
        )
    })
}

fn simulate_and_fit(name: &str, scene: LoadedScene, compensation: &Compensation) -> Run {
    let (dir, scene, sim) = simulate_capture(name, scene);
    let face = fit_capture(&dir, 1.3, dipolar_core::Model::Dipole, compensation, &()).unwrap();
    Run { scene, sim, face }
}

/// A capture directory under the temporary directory, removed when dropped.
struct TempCapture(std::path::PathBuf);

impl std::ops::Deref for TempCapture {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for TempCapture {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn simulate_capture(
    name: &str,
    scene: LoadedScene,
) -> (TempCapture, LoadedScene, crate::sim::run::Simulation) {
    simulate_capture_with(name, scene, &Options::default())
}

fn simulate_capture_with(
    name: &str,
    scene: LoadedScene,
    options: &Options,
) -> (TempCapture, LoadedScene, crate::sim::run::Simulation) {
    let dir = TempCapture(std::env::temp_dir().join(format!("dipolar-fit-{name}-{}", std::process::id())));
    let _ = std::fs::remove_dir_all(&*dir);
    let mesh = scene.load_mesh().unwrap();
    let mut sim = simulate(&scene, &mesh, options, &());
    crate::capture::write::write_simulated(&dir, &dir.join("scene.toml"), &scene, &mut sim, &()).unwrap();
    (dir, scene, sim)
}

/// Median relative error per channel of `fit` against `truth` over fitted skin pixels.
fn median_errors(run: &Run, pick: impl Fn(&PixelFit) -> [f32; 3], truth: &[[f32; 3]]) -> [f64; 3] {
    let pixels: Vec<usize> = (0..run.face.mask.len())
        .filter(|&i| run.face.mask[i] == Reason::Fitted && run.sim.truth.mask[i] == 1.0)
        .collect();
    assert!(pixels.len() > 5000, "{} fitted pixels", pixels.len());
    [0, 1, 2].map(|c| {
        let mut e: Vec<f64> = pixels
            .iter()
            .map(|&i| (f64::from(pick(&run.face.fits[i])[c]) / f64::from(truth[i][c]) - 1.0).abs())
            .collect();
        e.sort_by(f64::total_cmp);
        e[e.len() / 2]
    })
}

fn check_accuracy(run: &Run, bound: f64) {
    let t = &run.sim.truth;
    for (name, errors) in [
        ("ld", median_errors(run, |f| f.ld_mm, &t.ld_mm)),
        ("sigma_a", median_errors(run, |f| f.sigma_a, &t.sigma_a)),
        ("sigma_s_prime", median_errors(run, |f| f.sigma_s_prime, &t.sigma_s_prime)),
    ] {
        eprintln!(
            "{name}: median errors R {:.2} % G {:.2} % B {:.2} %",
            100.0 * errors[0],
            100.0 * errors[1],
            100.0 * errors[2]
        );
        assert!(errors.iter().all(|e| *e < bound), "{name}: {errors:?} against {bound}");
    }
}

/// Median fitted `(ld, sigma_a, sigma_s')` per channel over fitted pixels at least 95 %
/// in `region` (medians: the crease between the lips breaks the locally-flat model
/// and gives outliers; see docs/accuracy.md).
fn region_median(run: &Run, subject: regions::Subject, region: &str) -> [[f64; 3]; 3] {
    let s = &run.scene;
    let mesh = s.load_mesh().unwrap();
    let camera = s.scene.camera.view().pinhole();
    let seen = Raster::render(&mesh, &camera);
    let exits = exit_points(s, &mesh, &seen, &|_, _| true);
    let (lo, hi) = mesh.bounds();
    let (centre, half) = s.region_frame(lo, hi);
    let mut values: [[Vec<f64>; 3]; 3] = Default::default();
    for (i, e) in exits.iter().enumerate() {
        let Some(e) = e else { continue };
        if run.face.mask[i] != Reason::Fitted {
            continue;
        }
        let w = regions::weights(subject, (e.position_mm - centre) / half);
        if w.iter().any(|r| r.region == region && r.weight >= 0.95) {
            let f = &run.face.fits[i];
            for (k, quantity) in [f.ld_mm, f.sigma_a, f.sigma_s_prime].into_iter().enumerate() {
                for (c, v) in quantity.into_iter().enumerate() {
                    values[k][c].push(f64::from(v));
                }
            }
        }
    }
    assert!(values[0][0].len() >= 10, "{region}: {} pixels", values[0][0].len());
    values.map(|q| {
        q.map(|mut v| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        })
    })
}

/// Checks the region's medians against Table 2: `(ld, sigma_a, sigma_s')` per channel
/// within `bound(quantity, channel)`.
fn check_region(
    run: &Run,
    subject: regions::Subject,
    region: &str,
    who: &str,
    bound: impl Fn(usize, usize) -> f64,
) -> [[f64; 3]; 3] {
    let got = region_median(run, subject, region);
    let p = preset(&format!("{who}-{region}")).unwrap();
    eprintln!(
        "{who} {region}: ld {:.3?} sigma_a {:.4?} sigma_s' {:.3?}; Table 2 sigma_a {:?} sigma_s' {:?}",
        got[0], got[1], got[2], p.sigma_a, p.sigma_s_prime
    );
    for (c, (&sa, &ss)) in p.sigma_a.iter().zip(&p.sigma_s_prime).enumerate() {
        let m = dipolar_core::Medium::from_coefficients(sa, ss, 1.3).unwrap();
        for (k, want) in [m.ld_mm(), sa, ss].into_iter().enumerate() {
            let rel = got[k][c] / want - 1.0;
            assert!(
                rel.abs() < bound(k, c),
                "{who} {region} quantity {k} channel {c}: {} vs Table 2 {want}",
                got[k][c]
            );
        }
    }
    got
}

#[test]
fn subsurface_only_recovers_the_female_regions_within_targets() {
    let run = female_subsurface();
    check_accuracy(run, 0.03);
    let within = |_: usize, _: usize| 0.10;
    let forehead = check_region(run, regions::Subject::Female, "forehead", "female", within);
    check_region(run, regions::Subject::Female, "cheek", "female", within);
    // The built-in head's lips are a tight ridge with a crease, 16 mm tall: the locally
    // flat model breaks there and the result depends on how the geometry is smoothed
    // across the crease (measured: red sigma_a -21 %, sigma_s' up to +10 %; with less
    // smoothing +19 % and -1 %). The same regions on a plane come back within 1 % (next
    // test), so the 25 % bound here is the model's limit on this geometry, not the fit's.
    let lips = check_region(run, regions::Subject::Female, "lips", "female", |_, _| 0.25);
    let _ = (lips, forehead);
    // Lips are more translucent than the forehead in red (22 % in Table 2) and blue
    // (9 %); in green by 1.3 % only, under the lips' curvature bias.
    check_order(run, regions::Subject::Female, "female", ("lips", "forehead"), 0.05, 2);
}

/// Wherever Table 2 tells regions `a` and `b` apart by more than `threshold` (relative,
/// in `ld`, `sigma_a` or `sigma_s'` of a channel), the fit agrees on which is larger;
/// at least `at_least` such differences are compared.
fn check_order(
    run: &Run,
    subject: regions::Subject,
    who: &str,
    (a, b): (&str, &str),
    threshold: f64,
    at_least: usize,
) {
    let (fit_a, fit_b) = (region_median(run, subject, a), region_median(run, subject, b));
    let table = |region: &str| {
        let p = preset(&format!("{who}-{region}")).unwrap();
        let ld = [0, 1, 2].map(|c| {
            dipolar_core::Medium::from_coefficients(p.sigma_a[c], p.sigma_s_prime[c], 1.3).unwrap().ld_mm()
        });
        [ld, p.sigma_a, p.sigma_s_prime]
    };
    let (t_a, t_b) = (table(a), table(b));
    let mut compared = 0;
    for k in 0..3 {
        for c in 0..3 {
            let truth = t_a[k][c] / t_b[k][c] - 1.0;
            if truth.abs() > threshold {
                let fitted = fit_a[k][c] / fit_b[k][c] - 1.0;
                assert!(
                    fitted.signum() == truth.signum(),
                    "{who} {a} vs {b}, quantity {k} channel {c}: Table 2 {truth:+.2}, fit {fitted:+.2}"
                );
                compared += 1;
            }
        }
    }
    assert!(compared >= at_least, "{compared} differences compared");
}

/// Where the locally flat model holds (a plane), the Table 2 regions come back within 10 %.
/// The default rig at 320 x 240 looking at the plane through z = 0, with `who`'s Table 2
/// regions placed on it (the regions' frame at the face's depth, n.z = 0.9), subsurface
/// scattering only, profiles from transport model `model`.
fn regions_on_a_plane(who: &str, model: &str) -> LoadedScene {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    let text =
        text.split("[effects]").next().unwrap().replace("resolution = [640, 480]", "resolution = [320, 240]");
    let text = text.replace("mesh = \"builtin\"", "mesh = \"builtin:plane\"").replace(
        "preset = \"female\"",
        &format!(
            "preset = \"{who}\"\nmodel = \"{model}\"\nregion_centre_mm = [0.0, 0.0, -85.5]\nregion_half_axes_mm = [75.0, 110.0, 95.0]"
        ),
    );
    scene::parse(&format!("{text}\n[effects]\nsubsurface = true\n"), &dir.join("x.toml")).unwrap()
}

/// The Monte Carlo model: on captures whose profiles come from the Monte Carlo model, its own tables
/// recover every Table 2 region and channel within 3 % (median), while the dipole's
/// tables carry the bias of the published estimates: `ld` far too low at the low albedos
/// of the male regions and of blue light, `sigma_a` too high.
#[test]
fn monte_carlo_captures_are_recovered_by_monte_carlo_tables() {
    let mc = dipolar_core::Model::monte_carlo();
    for (who, subject, regions) in [
        ("female", regions::Subject::Female, ["lips", "forehead", "cheek"]),
        ("male", regions::Subject::Male, ["lips", "forehead", "stubble"]),
    ] {
        let (dir, scene, sim) = simulate_capture(&format!("mc-{who}"), regions_on_a_plane(who, "mc"));
        let face = fit_capture(&dir, 1.3, mc, &Compensation::default(), &()).unwrap();
        let run = Run { scene, sim, face };
        // The male regions (albedo down to 0.5) came back within 2 % while the simulator
        // rendered the exitance; rendering toward the camera, 3-8 % (ld high, sigma_a
        // low), though their profiles synthesised from the same tables fit back within
        // 2 % (report, "What a camera records"): the simulator's sum of the sharper
        // camera-direction profile at low albedo is the suspect (not the fit's view
        // groups: 32 of them read the same; nor photons: 16 million read the same).
        let bound = if who == "male" { 0.09 } else { 0.03 };
        for region in regions {
            check_region(&run, subject, region, who, |_, _| bound);
        }
        // The capture records radiance toward the camera; tables of the exitance (light
        // leaving in every direction, what the tables held before) read it sharper
        // (measured: male regions 17-46 % short; checked on the female regions only, for
        // time).
        let run = if who == "male" {
            run
        } else {
            let view = Compensation { view: false, ..Compensation::default() };
            let exitance = Run { face: fit_capture(&dir, 1.3, mc, &view, &()).unwrap(), ..run };
            let mut worst: f64 = 0.0;
            for region in regions {
                let got = region_median(&exitance, subject, region);
                let p = preset(&format!("{who}-{region}")).unwrap();
                let ld: Vec<f64> = (0..3)
                    .map(|c| {
                        let m =
                            dipolar_core::Medium::from_coefficients(p.sigma_a[c], p.sigma_s_prime[c], 1.3)
                                .unwrap();
                        got[0][c] / m.ld_mm() - 1.0
                    })
                    .collect();
                eprintln!(
                    "exitance tables, {who} {region}: ld {:+.1?} %",
                    ld.iter().map(|e| 100.0 * e).collect::<Vec<_>>()
                );
                worst = worst.min(ld.iter().copied().fold(f64::INFINITY, f64::min));
            }
            // Measured: -8 to -27 %, every region's worst channel.
            assert!(worst < -0.06, "{who}: exitance tables read ld short by {:.1} % at most", -100.0 * worst);
            Run { face: exitance.face, ..exitance }
        };
        let dipole =
            fit_capture(&dir, 1.3, dipolar_core::Model::Dipole, &Compensation::default(), &()).unwrap();
        let run = Run { face: dipole, ..run };
        for region in regions {
            let got = region_median(&run, subject, region);
            let p = preset(&format!("{who}-{region}")).unwrap();
            let m = dipolar_core::Medium::from_coefficients(p.sigma_a[2], p.sigma_s_prime[2], 1.3).unwrap();
            let (ld, sa) = (got[0][2] / m.ld_mm() - 1.0, got[1][2] / p.sigma_a[2] - 1.0);
            eprintln!(
                "dipole tables, {who} {region} blue: ld {:+.1} %, sigma_a {:+.1} %",
                100.0 * ld,
                100.0 * sa
            );
            if who == "male" {
                assert!(
                    ld < -0.15 && sa > 0.15,
                    "{who} {region}: the dipole's bias: ld {ld:+.3}, sigma_a {sa:+.3}"
                );
            }
        }
    }
}

#[test]
fn regions_on_a_plane_are_recovered_within_ten_percent() {
    let run =
        simulate_and_fit("plane-regions", regions_on_a_plane("female", "dipole"), &Compensation::default());
    for region in ["lips", "forehead", "cheek"] {
        check_region(&run, regions::Subject::Female, region, "female", |_, _| 0.10);
    }
}

/// Fitted in bands of 29 rows (the last one shorter) and whole, the capture in `dir` gives
/// the whole image's `face` to the bit: maps, mask and geometry (each pixel's values
/// depend on its own frames' readings, its lens resampling taps and the whole image's
/// geometry, which every band reads alike).
fn bands_fit_as_the_whole_image(dir: &Path, face: &Face) {
    for rows in [29, 0] {
        let banded = Compensation { band_rows: Some(rows), ..Compensation::default() };
        let got = fit_capture(dir, 1.3, dipolar_core::Model::Dipole, &banded, &()).unwrap();
        let at = |what: &str| format!("bands of {rows} rows: {what}");
        assert_eq!(got.mask, face.mask, "{}", at("mask"));
        assert!(got.fits == face.fits, "{}", at("fits"));
        assert!(
            got.geometry
                .iter()
                .zip(&face.geometry)
                .all(|(a, b)| a.map(|g| g.depth_mm.to_bits()) == b.map(|g| g.depth_mm.to_bits())),
            "{}",
            at("geometry")
        );
        assert_eq!((got.gain, got.standard), (face.gain, face.standard), "{}", at("standard"));
        let merges = got.timings.iter().filter(|(stage, _)| stage.starts_with("load and HDR merge")).count();
        assert_eq!(merges, if rows == 0 { 1 } else { 2 }, "{}: {:?}", at("stages"), got.timings);
    }
}

#[test]
fn every_effect_stays_within_targets_and_the_male_regions_keep_their_order() {
    let effects = "subsurface = true\nindirect = true\nshadows = true\nnoise = true\nsaturation = true\nprojector_black = true";
    let (dir, scene, sim) = simulate_capture("male-every", scene_with(effects, "male"));
    let face = fit_capture(&dir, 1.3, dipolar_core::Model::Dipole, &Compensation::default(), &()).unwrap();
    bands_fit_as_the_whole_image(&dir, &face);
    let run = Run { scene, sim, face };
    check_accuracy(&run, 0.08);
    // Table 2 has stubble more absorbing and less translucent than lips in red; in green
    // and blue the two differ by under 10 % (green sigma_a even the other way).
    check_order(&run, regions::Subject::Male, "male", ("stubble", "lips"), 0.10, 3);
    // Indirect light: the fit's estimate is larger where the true one is (concavities).
    let t = &run.sim.truth;
    let fitted: Vec<usize> = (0..t.mask.len()).filter(|&i| run.face.mask[i] == Reason::Fitted).collect();
    let mut by_truth: Vec<(f32, f32)> =
        fitted.iter().map(|&i| (t.indirect[i][0], run.face.fits[i].indirect[0])).collect();
    by_truth.sort_by(|a, b| a.0.total_cmp(&b.0));
    let tenth = by_truth.len() / 10;
    let mean = |s: &[(f32, f32)]| s.iter().map(|p| p.1).sum::<f32>() / s.len() as f32;
    let (low, high) = (mean(&by_truth[..tenth]), mean(&by_truth[by_truth.len() - tenth..]));
    assert!(
        high > 2.0 * low.max(0.0),
        "the fit's indirect light is larger where the true one is: {high} vs {low}"
    );
}

#[test]
fn bad_captures_fail_with_the_file_named() {
    let run_dir = std::env::temp_dir().join(format!("dipolar-fit-bad-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&run_dir);
    let s = scene_with("", "female");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes/default.toml"),
    )
    .unwrap();
    let _ = text;
    let mesh = s.load_mesh().unwrap();
    let mut sim = simulate(&s, &mesh, &Options::default(), &());
    crate::capture::write::write_simulated(&run_dir, &run_dir.join("scene.toml"), &s, &mut sim, &()).unwrap();
    let frame = run_dir.join("frames/stripe-07-e0.exr");
    let good = std::fs::read(&frame).unwrap();
    // Truncated.
    std::fs::write(&frame, &good[..good.len() / 2]).unwrap();
    let e = format!(
        "{:#}",
        fit_capture(&run_dir, 1.3, dipolar_core::Model::Dipole, &Compensation::default(), &()).unwrap_err()
    );
    assert!(e.contains("stripe-07-e0.exr"), "{e}");
    // Missing.
    std::fs::remove_file(&frame).unwrap();
    let e = format!(
        "{:#}",
        fit_capture(&run_dir, 1.3, dipolar_core::Model::Dipole, &Compensation::default(), &()).unwrap_err()
    );
    assert!(e.contains("stripe-07-e0.exr"), "{e}");
    std::fs::write(&frame, &good).unwrap();
    assert!(fit_capture(&run_dir, 1.3, dipolar_core::Model::Dipole, &Compensation::default(), &()).is_ok());
    let _ = std::fs::remove_dir_all(&run_dir);
}

/// A camera and a projector with lenses (barrel and pincushion distortion): the fit
/// resamples the camera's images onto the ideal pinhole and triangulates through the
/// projector's lens, so the surface comes back as well as without lenses and the maps
/// nearly so, on the ideal camera's grid; a fit that ignores the lenses (the same
/// frames, the manifest's lens keys removed) misplaces the surface.
#[test]
fn lens_distortion_is_undone_before_the_fit() {
    let mut scene = scene_with("subsurface = true", "female");
    let which = std::env::var("LENS").unwrap_or_default();
    if which != "projector" {
        scene.scene.camera.distortion = [-0.12, 0.04, 0.0004, -0.0003, 0.0];
    }
    if which != "camera" {
        scene.scene.projector.distortion = [0.05, 0.0, 0.0, 0.0, 0.0];
    }
    let (dir, scene, sim) = simulate_capture("lens", scene);
    let lensed = scene.scene.camera.view().pinhole();
    let resample = undistort::Resample::to_ideal(&lensed);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("capture.json")).unwrap()).unwrap();
    assert_eq!(manifest["format"], crate::capture::FORMAT);
    assert!(manifest["camera"]["distortion"].is_array() && manifest["projector"]["distortion"].is_array());
    // Truth on the ideal camera's grid (skin where every pixel read is skin).
    let t = &sim.truth;
    let truth = crate::sim::run::Truth {
        sigma_a: resample.rgb(&t.sigma_a),
        sigma_s_prime: resample.rgb(&t.sigma_s_prime),
        ld_mm: resample.rgb(&t.ld_mm),
        rd: resample.rgb(&t.rd),
        depth_mm: resample.scalar(&t.depth_mm),
        normal: resample.rgb(&t.normal),
        indirect: resample.rgb(&t.indirect),
        mask: resample.scalar(&t.mask).iter().map(|m| if *m > 0.9999 { 1.0 } else { 0.0 }).collect(),
    };
    let face = fit_capture(&dir, 1.3, dipolar_core::Model::Dipole, &Compensation::default(), &()).unwrap();
    bands_fit_as_the_whole_image(&dir, &face);
    let camera = face.manifest.camera.pinhole.pinhole();
    assert!(camera.is_ideal(), "the face's camera is the ideal pinhole: {camera:?}");
    assert!((camera.position_mm - lensed.position_mm).length() < 1e-9 && camera.focal_px == lensed.focal_px);
    // The 90th percentile of |depth - truth| (the lens matters most away from the centre).
    let depth_error = |face: &Face, truth: &crate::sim::run::Truth| {
        let mut e: Vec<f64> = (0..face.mask.len())
            .filter(|&i| face.mask[i] == Reason::Fitted && truth.mask[i] == 1.0)
            .filter_map(|i| face.geometry[i].map(|g| (g.depth_mm - f64::from(truth.depth_mm[i])).abs()))
            .collect();
        e.sort_by(f64::total_cmp);
        e[e.len() * 9 / 10]
    };
    let undone = depth_error(&face, &truth);
    // The lenses ignored: the same frames read as through ideal pinholes.
    let mut plain = manifest.clone();
    for device in ["camera", "projector"] {
        plain[device].as_object_mut().unwrap().remove("distortion");
    }
    std::fs::write(dir.join("capture.json"), serde_json::to_string(&plain).unwrap()).unwrap();
    let ignored = fit_capture(&dir, 1.3, dipolar_core::Model::Dipole, &Compensation::default(), &()).unwrap();
    // Its pixels are the lensed camera's: against the truth there.
    let wrong = depth_error(&ignored, &sim.truth);
    // The same scene without lenses.
    let plain_run = female_subsurface();
    let baseline = depth_error(&plain_run.face, &plain_run.sim.truth);
    eprintln!("without lenses:");
    check_accuracy(plain_run, 0.03);
    eprintln!(
        "90th percentile depth error: lenses undone {undone:.3} mm, ignored {wrong:.3} mm, no lenses {baseline:.3} mm"
    );

    let mut run = Run { scene, sim, face };
    run.sim.truth = truth;
    check_accuracy(&run, 0.5);
    assert!(
        undone < 1.25 * baseline + 0.02 && wrong > 2.0 * baseline,
        "undone {undone} mm, ignored {wrong} mm, no lenses {baseline} mm"
    );
}

/// The same capture with its projector's blur floor at 40 px (the stripes' period is 40):
/// every pixel the sharper fit fitted is masked `blurred_out`, its maps zero, no NaN.
fn blur_wider_than_the_stripes_is_a_reason_not_a_nan(dir: &Path, sharper: &Face) {
    let path = dir.join("capture.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut manifest: serde_json::Value = serde_json::from_str(&text).unwrap();
    manifest["projector"]["defocus"]["floor_px"] = 40.0.into();
    std::fs::write(&path, serde_json::to_string_pretty(&manifest).unwrap()).unwrap();
    let compensation = Compensation::default();
    let face = fit_capture(dir, 1.3, dipolar_core::Model::Dipole, &compensation, &()).unwrap();
    std::fs::write(&path, text).unwrap();
    let (mut fitted, mut blurred) = (0, 0);
    for (i, reason) in face.mask.iter().enumerate() {
        let f = &face.fits[i];
        assert!(f.ld_mm.iter().chain(&f.sigma_a).chain(&f.sigma_s_prime).all(|v| v.is_finite()), "pixel {i}");
        if sharper.mask[i] == Reason::Fitted {
            fitted += 1;
            blurred += usize::from(*reason == Reason::BlurredOut);
        }
        assert_ne!(*reason, Reason::Fitted, "pixel {i} fitted through a 40 px blur");
    }
    assert!(fitted > 1000 && blurred == fitted, "{blurred} of {fitted} blurred out");
}

/// A shadow over part of the reflectance standard leaves the gain where it was (its
/// pixels are left out, and counted); a standard saturated at every exposure is refused,
/// saying so. The capture in `dir` is restored afterwards.
fn a_shadowed_or_saturated_standard_is_left_out_or_refused(dir: &Path, lit: &Face) {
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("capture.json")).unwrap()).unwrap();
    // Frames that clip at full scale, in whichever encoding the simulator wrote them.
    let encoding: crate::capture::FrameEncoding =
        serde_json::from_value(manifest["frame_encoding"].clone()).unwrap();
    assert!(encoding.clips_at_full_scale(), "{encoding:?}");
    let files: Vec<std::path::PathBuf> = manifest["standard_frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| dir.join(f["file"].as_str().unwrap()))
        .collect();
    let originals: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(f).unwrap()).collect();
    let manifest_text = std::fs::read_to_string(dir.join("capture.json")).unwrap();
    // The frames changed, and their checksums in the manifest with them.
    let rewrite = |change: &dyn Fn(u32, [f32; 3]) -> [f32; 3]| {
        let mut edited = manifest.clone();
        for (k, file) in files.iter().enumerate() {
            let (w, h, pixels) = encoding.read(file).unwrap();
            let changed: Vec<[f32; 3]> =
                pixels.iter().enumerate().map(|(i, p)| change(i as u32 % w, *p)).collect();
            let bytes = encoding.bytes(w, h, &changed).unwrap();
            edited["standard_frames"][k]["sha256"] = crate::files::sha256_hex(&bytes).into();
            std::fs::write(file, bytes).unwrap();
        }
        std::fs::write(dir.join("capture.json"), serde_json::to_string_pretty(&edited).unwrap()).unwrap();
        fit_capture(dir, 1.3, dipolar_core::Model::Dipole, &Compensation::default(), &())
    };
    // The left 60 % of the image in a shadow that passes a tenth of the light: the
    // median of every pixel, what the gain was before, would be the shadow's.
    let edge = lit.width * 3 / 5;
    let shaded = rewrite(&|x, p| if x < edge { p.map(|v| 0.1 * v) } else { p }).unwrap();
    eprintln!("standard with a shadow: {:?} (unshaded {:?})", shaded.standard, lit.standard);
    assert!(shaded.standard.shadowed > shaded.standard.lit, "{:?}", shaded.standard);
    assert_eq!(shaded.standard.lit + shaded.standard.shadowed, lit.standard.lit);
    for c in 0..3 {
        assert!(
            (shaded.gain[c] / lit.gain[c] - 1.0).abs() < 0.01,
            "{:?} against {:?}",
            shaded.gain,
            lit.gain
        );
    }
    let saturated = rewrite(&|_, _| [1.0; 3]).unwrap_err();
    let message = format!("{saturated:#}");
    assert!(message.contains("saturates at every exposure"), "{message}");
    for (file, bytes) in files.iter().zip(&originals) {
        std::fs::write(file, bytes).unwrap();
    }
    std::fs::write(dir.join("capture.json"), manifest_text).unwrap();
}

/// `examples/scenes/NAME.toml` at 320 x 240.
fn example_at_320(name: &str) -> LoadedScene {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
    assert!(text.contains("resolution = [640, 480]"), "{name}.toml");
    let text = text.replace("resolution = [640, 480]", "resolution = [320, 240]");
    scene::parse(&text, &dir.join(format!("{name}.toml"))).unwrap()
}

#[test]
fn optics_measured_on_a_matte_target_are_the_declared_ones_and_fit_as_well() {
    let mut targets = Vec::new();
    let mut rig = None;
    for (name, distance) in
        [("optics-target-near", 450.0), ("optics-target", 600.0), ("optics-target-far", 750.0)]
    {
        // One ray per pixel: the simulator integrates a matte surface's light over each
        // camera pixel (`supersample`) but not the target's silhouette nor skin's
        // subsurface exitance, so with its default the stripes alone would carry the
        // pixel's box (g^2 / 12 projector px^2) and it would read as projector blur. A
        // real camera integrates all three alike, which is what the measurement assumes.
        let options = Options { supersample: 1, ..Options::default() };
        let (dir, _, _) = simulate_capture_with(name, example_at_320(name), &options);
        let (manifest, samples) = target::read_target(&dir, &()).unwrap();
        eprintln!(
            "target at {distance} mm: {} profiles, {} edges, {} flat points, median misfit {:.4}",
            samples.profiles.len(),
            samples.edges.len(),
            samples.flat.len(),
            samples.median_misfit
        );
        assert!(samples.median_misfit < target::MATTE_MISFIT, "a matte target reads as matte");
        rig.get_or_insert(manifest);
        targets.push(samples);
    }
    let rig = rig.unwrap();
    let (camera, projector) = (rig.camera.pinhole.pinhole(), rig.projector.pinhole.pinhole());
    let m = target::measure(&targets, &camera, &projector).unwrap();
    eprintln!("measured: {m:?}");
    // examples/scenes/optics.toml: the default scene (every effect of a real capture)
    // through the optics the targets were captured through.
    let face_scene = example_at_320("optics");
    let declared = [
        (m.camera.defocus, face_scene.scene.camera.defocus(), camera.focal_px),
        (m.projector.defocus, face_scene.scene.projector.defocus(), projector.focal_px),
    ];
    for (got, want, f) in declared {
        for z in [450.0, 525.0, 600.0, 675.0, 750.0] {
            let (g, w) = (got.sigma_px(z, f), want.sigma_px(z, f));
            assert!(
                (g - w).abs() < 0.08 * w + 0.03,
                "blur at {z} mm: measured {g:.3} px, declared {w:.3} ({got:?})"
            );
        }
    }
    // The flat field: what the fit uses is the product of both devices' brightness along
    // each ray (how it splits between them parallax does not wholly settle), up to one
    // scale (the reflectance standard's gain): over the middle of the image, at the
    // face's distances.
    let declared = (face_scene.scene.camera.vignetting(), face_scene.scene.projector.falloff());
    let product = |(c, p): (&Falloff, &Falloff), px: DVec2, z: f64| {
        let point = camera.ray_on_plane(px, DVec3::new(0.0, 0.0, 600.0 - z), DVec3::Z)?;
        Some(c.relative(&camera, px) * p.relative(&projector, projector.project(point)?))
    };
    let mut ratios = Vec::new();
    for z in [520.0, 600.0, 680.0] {
        for y in (60..=180).step_by(10) {
            for x in (80..=240).step_by(10) {
                let px = DVec2::new(f64::from(x), f64::from(y));
                let (Some(got), Some(want)) = (
                    product((&m.camera_falloff, &m.projector_falloff), px, z),
                    product((&declared.0, &declared.1), px, z),
                ) else {
                    continue;
                };
                ratios.push(got / want);
            }
        }
    }
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    let worst = ratios.iter().map(|r| (r / mean - 1.0).abs()).fold(0.0, f64::max);
    eprintln!(
        "flat field: product within {:.2} % of the declared one over {} rays",
        100.0 * worst,
        ratios.len()
    );
    assert!(worst < 0.02, "flat field: the measured product is {:.2} % off the declared one", 100.0 * worst);
    assert!(m.flat_rms < 0.01 && m.flat_rms < 0.5 * m.flat_rms_radial, "flat field misfit {m:?}");

    // A face captured through the same optics, fitted with the optics it records (the
    // simulator's), with the measured ones instead (`dipolar fit --optics`), and with
    // none (`--no-optics`, what the fit did before it modelled them).
    let (dir, scene, sim) = simulate_capture("every-optic", face_scene);
    let measured = m.optics();
    let fit = |optics: bool, optics_from| {
        let compensation = Compensation { optics, optics_from, ..Compensation::default() };
        let face = fit_capture(&dir, 1.3, dipolar_core::Model::Dipole, &compensation, &()).unwrap();
        Run { scene: scene.clone(), sim: sim.clone(), face }
    };
    // The same measured optics without the flat field's maps (the radial models alone).
    let mut radial = measured.clone();
    for f in [&mut radial.camera_falloff, &mut radial.projector_falloff].into_iter().flatten() {
        f.map = None;
    }
    let (recorded, from_target, ignored) = (fit(true, None), fit(true, Some(measured)), fit(false, None));
    let radial = median_errors(&fit(true, Some(radial)), |f| f.sigma_a, &sim.truth.sigma_a);
    let mapped = median_errors(&from_target, |f| f.sigma_a, &sim.truth.sigma_a);
    eprintln!(
        "sigma_a: median error with the measured radial falloffs alone {radial:.4?}, with their maps {mapped:.4?}"
    );
    // Measured: 6.8 / 5.5 / 4.8 % without the maps, 3.6 / 3.4 / 3.4 % with them.
    assert!(mapped.iter().zip(&radial).all(|(m, r)| *m < *r) && mapped[0] < 0.7 * radial[0]);
    blur_wider_than_the_stripes_is_a_reason_not_a_nan(&dir, &recorded.face);
    a_shadowed_or_saturated_standard_is_left_out_or_refused(&dir, &recorded.face);
    for (name, pick, truth, bound) in [
        ("ld", (|f: &PixelFit| f.ld_mm) as fn(&PixelFit) -> [f32; 3], &sim.truth.ld_mm, 0.035),
        ("sigma_a", |f: &PixelFit| f.sigma_a, &sim.truth.sigma_a, 0.05),
        ("sigma_s_prime", |f: &PixelFit| f.sigma_s_prime, &sim.truth.sigma_s_prime, 0.035),
    ] {
        let [a, b, off] = [&recorded, &from_target, &ignored].map(|run| median_errors(run, pick, truth));
        eprintln!(
            "{name}: median error with the recorded optics {a:.4?}, the measured ones {b:.4?}, none {off:.4?}"
        );
        for c in 0..3 {
            // Measured at 320 x 240 (README, "Optics"): ld 2.2-2.6 %, sigma_a 3.4-3.7 %,
            // sigma_s' 1.9-2.6 % with the recorded optics; 25-70 % ignored.
            assert!(a[c] < bound, "{name} channel {c}: {:.4} with the recorded optics", a[c]);
            assert!(
                b[c] < 1.25 * a[c] + 0.003,
                "{name} channel {c}: measured optics {:.4} vs {:.4}",
                b[c],
                a[c]
            );
            assert!(off[c] > 4.0 * a[c], "{name} channel {c}: ignoring the optics costs only {:.4}", off[c]);
        }
    }
}

/// `optics.toml` with both lenses focused at 1.5 m, far behind the head: every point is
/// out of focus (camera about 1.7 px, projector about 5 px at 600 mm). The fit models it
/// from the recorded lenses: every number finite, each skin pixel fitted or given a
/// reason, what it fits within 20 % of the truth (a blur of 1.9 camera px costs that
/// much: docs/accuracy.md, "Error against each lens's blur") and said to be uncertain
/// (its confidence), not a silently wrong map.
#[test]
fn a_focus_plane_behind_the_head_is_modelled_or_flagged_never_nan() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("optics.toml")).unwrap();
    assert_eq!(text.matches("focus_mm = 600.0").count(), 2);
    let text = text
        .replace("resolution = [640, 480]", "resolution = [320, 240]")
        .replace("focus_mm = 600.0", "focus_mm = 1500.0");
    let scene = scene::parse(&text, &dir.join("optics.toml")).unwrap();
    let camera_blur =
        scene.scene.camera.defocus().sigma_px(600.0, scene.scene.camera.view().pinhole().focal_px);
    let projector_blur =
        scene.scene.projector.defocus().sigma_px(600.0, scene.scene.projector.view().pinhole().focal_px);
    assert!(camera_blur > 1.5 && projector_blur > 4.0, "{camera_blur} {projector_blur}");
    let (capture, scene, sim) = simulate_capture("focus-behind", scene);
    let fit = |optics: bool| {
        let compensation = Compensation { optics, ..Compensation::default() };
        let face = fit_capture(&capture, 1.3, dipolar_core::Model::Dipole, &compensation, &()).unwrap();
        Run { scene: scene.clone(), sim: sim.clone(), face }
    };
    let (modelled, ignored) = (fit(true), fit(false));
    let skin = sim.truth.mask.iter().filter(|m| **m == 1.0).count();
    let fitted = modelled
        .face
        .mask
        .iter()
        .zip(&sim.truth.mask)
        .filter(|(r, m)| **m == 1.0 && **r == Reason::Fitted)
        .count();
    for f in &modelled.face.fits {
        assert!(f.ld_mm.iter().chain(&f.sigma_a).chain(&f.sigma_s_prime).all(|v| v.is_finite()));
    }
    let [a, off] = [&modelled, &ignored].map(|run| median_errors(run, |f| f.ld_mm, &sim.truth.ld_mm));
    eprintln!(
        "focus at 1.5 m (camera {camera_blur:.2} px, projector {projector_blur:.2} px at 600 mm): {fitted} of {skin} skin pixels fitted; \
         median ld error modelled {a:.4?}, ignored {off:.4?}"
    );
    // The fit says how uncertain it is: confidence exp(-u / 0.05) from the error minimum.
    let confidence = |run: &Run| {
        let mut c: Vec<f32> = (0..run.face.mask.len())
            .filter(|&i| run.face.mask[i] == Reason::Fitted && sim.truth.mask[i] == 1.0)
            .map(|i| run.face.fits[i].confidence[1])
            .collect();
        c.sort_by(f32::total_cmp);
        c[c.len() / 2]
    };
    let sharp = female_subsurface();
    let (blurred_confidence, sharp_confidence) = (confidence(&modelled), confidence(sharp));
    eprintln!("median green confidence {blurred_confidence:.3} (sharp rig, no noise: {sharp_confidence:.3})");
    // Measured: 22374 of 34156 fitted, ld 11.0 / 13.3 / 13.5 % (modelled), 360-430 % (ignored).
    assert!(fitted > skin / 2, "{fitted} of {skin}");
    assert!(blurred_confidence < sharp_confidence, "{blurred_confidence} vs {sharp_confidence}");
    for c in 0..3 {
        assert!(
            a[c] < 0.2 && off[c] > 10.0 * a[c],
            "channel {c}: modelled {:.4}, ignored {:.4}",
            a[c],
            off[c]
        );
    }
}

/// A Bayer camera (`effects.bayer`, every layout) on the default scene with every effect:
/// each colour fitted at its own photosites and filled from the neighbours' fits comes
/// within 1.3 times the median errors of the same scene through an RGB camera (the
/// same simulation, written both ways). Fitting the demosaiced readings as they are
/// (`Compensation::photosites` off) is shown to fail that, which is why the fit does not.
#[test]
fn a_bayer_camera_fits_as_well_as_an_rgb_one_in_every_layout() {
    let loaded = example_at_320("default");
    let mesh = loaded.load_mesh().unwrap();
    let mut sim = simulate(&loaded, &mesh, &Options::default(), &());
    let medians = |face: &Face, sim: &crate::sim::run::Simulation| -> [[f64; 3]; 3] {
        let t = &sim.truth;
        let pixels: Vec<usize> =
            (0..face.mask.len()).filter(|&i| face.mask[i] == Reason::Fitted && t.mask[i] == 1.0).collect();
        assert!(pixels.len() > 20_000, "{} fitted pixels", pixels.len());
        let median = |fit: &dyn Fn(&PixelFit) -> [f32; 3], truth: &[[f32; 3]], c: usize| {
            let mut e: Vec<f64> = pixels
                .iter()
                .map(|&i| (f64::from(fit(&face.fits[i])[c]) / f64::from(truth[i][c]) - 1.0).abs())
                .collect();
            e.sort_by(f64::total_cmp);
            e[e.len() / 2]
        };
        [0, 1, 2].map(|c| {
            [
                median(&|f| f.ld_mm, &t.ld_mm, c),
                median(&|f| f.sigma_a, &t.sigma_a, c),
                median(&|f| f.sigma_s_prime, &t.sigma_s_prime, c),
            ]
        })
    };
    let write = |name: &str, scene: &LoadedScene, sim: &mut crate::sim::run::Simulation| {
        let dir =
            TempCapture(std::env::temp_dir().join(format!("dipolar-fit-{name}-{}", std::process::id())));
        let _ = std::fs::remove_dir_all(&*dir);
        crate::capture::write::write_simulated(&dir, &dir.join("scene.toml"), scene, sim, &()).unwrap();
        dir
    };
    let fit = |dir: &Path, compensation: &Compensation| {
        fit_capture(dir, 1.3, dipolar_core::Model::Dipole, compensation, &()).unwrap()
    };
    let rgb_dir = write("rgb", &loaded, &mut sim);
    let rgb = medians(&fit(&rgb_dir, &Compensation::default()), &sim);
    drop(rgb_dir);
    for cfa in dipolar_core::camera::Cfa::ALL {
        let mut scene = loaded.clone();
        scene.scene.effects.bayer = true;
        scene.scene.camera.bayer = cfa.name().into();
        let dir = write(&format!("bayer-{}", cfa.name()), &scene, &mut sim);
        let manifest = crate::capture::validate(&dir).unwrap();
        assert_eq!(manifest.mosaic.as_ref().map(|m| m.layout.as_str()), Some(cfa.name()));
        let face = fit(&dir, &Compensation::default());
        let bayer = medians(&face, &sim);
        eprintln!("{cfa:?}: [ld, sigma_a, sigma_s'] per channel {bayer:.4?} (RGB camera {rgb:.4?})");
        for c in 0..3 {
            for (q, name) in ["ld", "sigma_a", "sigma_s'"].iter().enumerate() {
                assert!(
                    bayer[c][q] <= 1.3 * rgb[c][q],
                    "{cfa:?} channel {c} {name}: {:.4} vs {:.4} through an RGB camera",
                    bayer[c][q],
                    rgb[c][q]
                );
            }
        }
        if cfa == dipolar_core::camera::Cfa::Rg {
            let as_is =
                medians(&fit(&dir, &Compensation { photosites: false, ..Compensation::default() }), &sim);
            eprintln!("{cfa:?}, demosaiced readings fitted as they are: {as_is:.4?}");
            assert!(
                as_is[2][0] > 3.0 * rgb[2][0],
                "blue ld from the demosaiced readings: {:.4}",
                as_is[2][0]
            );
        }
    }
}

/// A person who moves: the default scene at 160 x 120 with motion references, its head
/// swaying 1 mm. The fit follows the sway at every reference, compensation takes most
/// of what the motion costs in `ld`, and the pixels it cannot correct are masked.
#[test]
fn a_swaying_head_is_followed_and_compensated() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    let text = text
        .replace("resolution = [640, 480]", "resolution = [160, 120]")
        .replace("gray_rows = true", "gray_rows = true\nreferences_every = 5");
    let still = scene::parse(&text, &dir.join("x.toml")).unwrap();
    let moving = text.replace("[effects]\n", "[effects]\nmotion = true\n") + "\n[motion]\nsway_mm = 1.0\n";
    let moving = scene::parse(&moving, &dir.join("x.toml")).unwrap();
    let ld = |face: &Face| face.truth.as_ref().unwrap().median[0];
    let (still_dir, ..) = simulate_capture("motion-still", still);
    let (dir, moving, _) = simulate_capture("motion-sway", moving);
    let fit = |dir: &std::path::Path, motion: bool| {
        let compensation = Compensation { motion, ..Compensation::default() };
        fit_capture(dir, 1.3, dipolar_core::Model::Dipole, &compensation, &()).unwrap()
    };
    let (still, compensated, uncompensated) = (fit(&still_dir, true), fit(&dir, true), fit(&dir, false));
    eprintln!(
        "ld errors: still {:?}, compensated {:?}, not {:?}",
        ld(&still),
        ld(&compensated),
        ld(&uncompensated)
    );
    let summary = compensated.motion.as_ref().unwrap();
    let estimate = summary.estimate.as_ref().unwrap();
    // Each reference's sideways motion against the first, as the path has it.
    let m = &moving.scene.motion;
    let exposures = moving.scene.capture.exposures.len();
    let sway_at = |place: f64| m.pose_at((place * exposures as f64 + 0.5) / m.frame_rate_hz).sway_mm;
    for step in &estimate.steps {
        let want = sway_at(step.at) - sway_at(estimate.steps[0].at);
        assert!(
            (step.motion[0] - want).abs() < 0.15,
            "at {}: {} mm, the path {want} mm",
            step.at,
            step.motion[0]
        );
    }
    assert!(summary.compensated && summary.moved > 0);
    let still_summary = still.motion.as_ref().unwrap();
    assert!(still_summary.estimate.as_ref().unwrap().largest_mm() < 0.05, "{still_summary:?}");
    let fitted = still.mask.iter().filter(|r| **r == Reason::Fitted).count();
    assert!(
        still_summary.moved * 100 < fitted,
        "{} of {fitted} still pixels masked moved",
        still_summary.moved
    );
    for c in 0..3 {
        let (s, w, wo) = (ld(&still)[c], ld(&compensated)[c], ld(&uncompensated)[c]);
        assert!(w < 0.6 * wo, "channel {c}: compensated {w}, not {wo}");
        assert!(w < 1.5 * s, "channel {c}: compensated {w}, still {s}");
    }
    assert_eq!(uncompensated.mask.iter().filter(|r| **r == Reason::Moved).count(), 0);
}
