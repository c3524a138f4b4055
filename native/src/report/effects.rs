//! Report section: the simulator's effects, what each costs in simulation time and what
//! leaving it out of a scene does to the fit error (which effects a scene must call for
//! to test which part of the fit).

use super::Report;
use super::fit_images::median_error;
use crate::fit::fit_capture;
use crate::fit::pixels::{Compensation, Reason};
use crate::scene;
use crate::sim::run::{Options, simulate};
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The effects of the default scene, each switched off in turn (and those it leaves off,
/// switched on): name, the text replaced, its replacement, and keys added to the camera
/// and the projector.
const VARIANTS: [(&str, &str, &str, &str, &str); 11] = [
    ("every effect of default.toml", "", "", "", ""),
    ("without indirect light", "indirect = true", "indirect = false", "", ""),
    ("without shadows", "shadows = true", "shadows = false", "", ""),
    ("without noise", "noise = true", "noise = false", "", ""),
    ("without saturation", "saturation = true", "saturation = false", "", ""),
    ("without projector black level", "projector_black = true", "projector_black = false", "", ""),
    ("with specular leak (5 %)", "specular_leak = 0.0", "specular_leak = 0.05", "", ""),
    ("with defocus", "defocus = false", "defocus = true", "", ""),
    (
        "with defocus and depth of field (10 mm pupils, in focus at 600 mm)",
        "defocus = false",
        "defocus = true",
        "focus_mm = 600.0\naperture_mm = 10.0",
        "focus_mm = 600.0\naperture_mm = 10.0",
    ),
    (
        "with projector falloff (30 % at the corners) and camera vignetting (cos^4 and 20 %)",
        "defocus = false",
        "defocus = false\nfalloff = true\nvignetting = true",
        "vignetting_corner = 0.2",
        "falloff_corner = 0.3",
    ),
    (
        "with a Bayer camera (RG mosaic, Malvar-He-Cutler demosaic)",
        "defocus = false",
        "defocus = false\nbayer = true",
        "bayer = \"RG\"",
        "",
    ),
];

pub fn leaving_effects_out(r: &mut Report, quick: bool) -> Result<()> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).context("reading default.toml")?;
    let size = if quick { "[160, 120]" } else { "[320, 240]" };
    let text = text.replace("resolution = [640, 480]", &format!("resolution = {size}"));
    let _ = writeln!(
        r.md,
        "\n## The simulator's effects: their cost, and what leaving each out hides\n\n\
         `examples/scenes/default.toml` at {size} (subsurface, indirect light, shadows, \
         noise, saturation, projector black level), then with one effect switched off, or \
         one it leaves off switched on; each capture fitted by `dipolar fit` with every \
         compensation on. **Time**: the whole simulation, and the stages the effect adds \
         (as `dipolar simulate` reports them), on {} threads. **Error**: median relative \
         error over fitted skin pixels against the simulator's ground truth, R / G / B. An \
         effect whose absence lowers the error is one the fit has to cope with: a scene \
         testing that part of the fit must call for it; one that changes nothing can be \
         left out of tests of the rest. Defocus (projector 1 px, camera 0.7 px; the camera's \
         blur is in camera pixels: 0.7 px is {} mm on the face at this size) is recorded in \
         the capture (`defocus`, `docs/capture-format.md`) and modelled by the fit, harmonic \
         by harmonic; so are the projector's falloff and the camera's vignetting (`falloff`), \
         divided out of the irradiance and the images. Each such capture is fitted again \
         with the optics ignored (`--no-optics`), what the fit did before it modelled them. \
         The last four rows: `examples/scenes/optics.toml` (this scene through both thin \
         lenses, the falloff and the vignetting at once, each device's brightness also \
         uneven beyond its radial model: a projector hot spot 12 % above its surroundings \
         below the centre, a sensor 3-7 % uneven) fitted with the optics it records, \
         with the optics `dipolar measure-optics` finds on captures of the three example \
         matte targets at 450, 600 and 750 mm (`optics-target-*.toml`, one ray per pixel; \
         the time to simulate them and to measure), with those measured optics less the \
         flat field's brightness maps (the radial models alone), and with none. A Bayer \
         camera's capture is fitted at each colour's own photosites (the default), and again \
         from its demosaiced readings as they are (`--demosaiced`). The motion rows add \
         motion references every 5 stripes (`patterns.references_every`), still and with \
         the head swaying 1 mm (`effects.motion`), fitted with the motion compensated (the \
         default) and not (`--no-motion-compensation`). \
         **Fit**: the whole `dipolar fit`.\n\n\
         | scene | simulation | its stages | fit | median ld | median sigma_a | median sigma_s' | fitted pixels |\n\
         |---|---|---|---|---|---|---|---|",
        rayon::current_num_threads(),
        if quick { "1.2" } else { "0.6" }
    );
    let mut baseline: Vec<(String, f64)> = Vec::new();
    // Quick (the CLI test's smoke run): the baseline and two variants, enough to show
    // every column is computed.
    let variants = VARIANTS.iter().filter(|(name, ..)| {
        !quick
            || name.starts_with("every")
            || name.contains("indirect")
            || name.starts_with("with defocus and")
    });
    for &(name, from, to, camera_keys, projector_keys) in variants {
        if !text.contains(from) {
            anyhow::bail!("default.toml no longer says {from:?}: update report/effects.rs");
        }
        let mut scene_text = if from.is_empty() { text.clone() } else { text.replace(from, to) };
        for (anchor, keys) in [("exposure_gain = 2.0", camera_keys), ("black_level = 0.002", projector_keys)]
        {
            if keys.is_empty() {
                continue;
            }
            if !scene_text.contains(anchor) {
                anyhow::bail!("default.toml no longer says {anchor:?}: update report/effects.rs");
            }
            scene_text = scene_text.replacen(anchor, &format!("{anchor}\n{keys}"), 1);
        }
        let s = scene::parse(&scene_text, &dir.join("default.toml"))?;
        let mesh = s.load_mesh()?;
        let start = Instant::now();
        let mut sim = simulate(&s, &mesh, &Options::default(), &());
        let seconds = start.elapsed().as_secs_f64();
        let stage = |timings: &[(String, f64)], key: &str| -> f64 {
            timings.iter().filter(|(n, _)| n.contains(key)).map(|(_, t)| t).sum()
        };
        if from.is_empty() {
            baseline = sim.timings.clone();
        }
        // The stage an effect adds, from the run that has it on.
        let stages = match name {
            n if n.contains("indirect") => format!("indirect {:.2} s", stage(&baseline, "indirect")),
            n if n.contains("shadows") => "visibility is traced either way; off peels depth layers".into(),
            n if n.contains("specular") => format!("specular leak {:.2} s", stage(&sim.timings, "specular")),
            n if n.contains("defocus") => format!("defocus {:.2} s", stage(&sim.timings, "defocus")),
            n if n.contains("falloff") => format!("vignetting {:.2} s", stage(&sim.timings, "vignetting")),
            n if n.contains("every") => format!("subsurface {:.2} s", stage(&sim.timings, "subsurface")),
            _ => "inside camera formation and frames".into(),
        };
        let capture = std::env::temp_dir().join(format!("dipolar-report-effects-{}", std::process::id()));
        crate::capture::write::write_simulated(&capture, &dir.join("default.toml"), &s, &mut sim, &())?;
        // Captures with optics are also fitted as if the stripes were sharp and the light
        // uniform: what modelling the optics buys.
        let optics = name.contains("defocus") || name.contains("falloff");
        let bayer = name.contains("Bayer");
        let fits = [(name.to_string(), Compensation::default())]
            .into_iter()
            .chain(optics.then(|| {
                (
                    format!("{name}, not modelled (`--no-optics`)"),
                    Compensation { optics: false, ..Compensation::default() },
                )
            }))
            .chain(bayer.then(|| {
                (
                    format!("{name}, demosaiced readings fitted as they are (`--demosaiced`)"),
                    Compensation { photosites: false, ..Compensation::default() },
                )
            }));
        for (row, compensation) in fits {
            fit_row(r, &capture, &sim, &compensation, [&row, &format!("{seconds:.1} s"), &stages])?;
        }
        let _ = std::fs::remove_dir_all(&capture);
    }
    if !quick {
        moving_head(r, &text, &dir)?;
        measured_optics(r, size)?;
    }
    Ok(())
}

/// Rows of the default scene with motion references every 5 stripes: still, and with
/// 1 mm of sway fitted with and without motion compensation.
fn moving_head(r: &mut Report, text: &str, dir: &Path) -> Result<()> {
    let anchor = "gray_rows = true";
    if !text.contains(anchor) || !text.contains("[effects]\n") {
        anyhow::bail!("default.toml no longer says {anchor:?} and [effects]: update report/effects.rs");
    }
    let still = text.replacen(anchor, "gray_rows = true\nreferences_every = 5", 1);
    let moving =
        still.replacen("[effects]\n", "[effects]\nmotion = true\n", 1) + "\n[motion]\nsway_mm = 1.0\n";
    for (name, scene_text) in [
        ("with motion references every 5 stripes (109 patterns), still", still),
        ("with motion references, the head swaying 1 mm (5 s period, 10 frames/s)", moving),
    ] {
        let s = scene::parse(&scene_text, &dir.join("default.toml"))?;
        let mesh = s.load_mesh()?;
        let start = Instant::now();
        let mut sim = simulate(&s, &mesh, &Options::default(), &());
        let seconds = start.elapsed().as_secs_f64();
        let poses = sim.work.iter().find(|(k, _)| k.starts_with("motion: poses")).map_or(1, |w| w.1);
        let stages = format!("{poses} poses rendered");
        let capture = std::env::temp_dir().join(format!("dipolar-report-motion-{}", std::process::id()));
        crate::capture::write::write_simulated(&capture, &dir.join("default.toml"), &s, &mut sim, &())?;
        let fits = [(name.to_string(), Compensation::default())].into_iter().chain(
            s.scene.effects.motion.then(|| {
                (
                    format!("{name}, not compensated (`--no-motion-compensation`)"),
                    Compensation { motion: false, ..Compensation::default() },
                )
            }),
        );
        for (row, compensation) in fits {
            fit_row(r, &capture, &sim, &compensation, [&row, &format!("{seconds:.1} s"), &stages])?;
        }
        let _ = std::fs::remove_dir_all(&capture);
    }
    Ok(())
}

/// Rows of `examples/scenes/optics.toml` (every optic at once) fitted with the optics it
/// records, with those `dipolar measure-optics` finds on the three example targets'
/// captures (`optics-target-near`, `optics-target`, `optics-target-far`), and with none.
fn measured_optics(r: &mut Report, size: &str) -> Result<()> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let load = |name: &str| -> Result<scene::LoadedScene> {
        let path = dir.join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {name}.toml"))?;
        scene::parse(&text.replace("resolution = [640, 480]", &format!("resolution = {size}")), &path)
    };
    let temp =
        |name: &str| std::env::temp_dir().join(format!("dipolar-report-{name}-{}", std::process::id()));
    let simulate_into =
        |name: &str, options: &Options| -> Result<(std::path::PathBuf, crate::sim::run::Simulation, f64)> {
            let s = load(name)?;
            let mesh = s.load_mesh()?;
            let start = Instant::now();
            let mut sim = simulate(&s, &mesh, options, &());
            let seconds = start.elapsed().as_secs_f64();
            let capture = temp(name);
            crate::capture::write::write_simulated(
                &capture,
                &dir.join(format!("{name}.toml")),
                &s,
                &mut sim,
                &(),
            )?;
            Ok((capture, sim, seconds))
        };
    // One ray per pixel for the targets (the scenes' header says why).
    let one_ray = Options { supersample: 1, ..Options::default() };
    let (mut targets, mut target_s, mut first) = (Vec::new(), 0.0, None);
    let mut measure_s = 0.0;
    for name in ["optics-target-near", "optics-target", "optics-target-far"] {
        let (capture, _, seconds) = simulate_into(name, &one_ray)?;
        target_s += seconds;
        let start = Instant::now();
        let (manifest, samples) = crate::fit::target::read_target(&capture, &())?;
        measure_s += start.elapsed().as_secs_f64();
        first.get_or_insert(manifest);
        targets.push(samples);
        let _ = std::fs::remove_dir_all(&capture);
    }
    let first = first.context("no target")?;
    let start = Instant::now();
    let (camera, projector) = (first.camera.pinhole.pinhole(), first.projector.pinhole.pinhole());
    let m = crate::fit::target::measure(&targets, &camera, &projector)?;
    measure_s += start.elapsed().as_secs_f64();
    let (capture, sim, seconds) = simulate_into("optics", &Options::default())?;
    let measured = m.optics();
    let lens = |d: dipolar_core::camera::Defocus| {
        format!("{:.2} px at {:.0} mm, {:.1} mm pupil", d.floor_px, d.focus_mm, d.aperture_mm)
    };
    let stages = format!(
        "targets {target_s:.1} s; measured in {measure_s:.1} s: camera {}, projector {}, corners {:.3} / {:.3}, \
         brightness maps of 16 nodes across (flat field misfit {:.2} %, radial models alone {:.2} %)",
        lens(m.camera.defocus),
        lens(m.projector.defocus),
        m.camera_falloff.corner,
        m.projector_falloff.corner,
        100.0 * m.flat_rms,
        100.0 * m.flat_rms_radial
    );
    let mut radial = measured.clone();
    for f in [&mut radial.camera_falloff, &mut radial.projector_falloff].into_iter().flatten() {
        f.map = None;
    }
    let face_scene = load("optics")?.scene;
    let declared = format!(
        "declared: camera {}, projector {}, corners {:.3} / {:.3}, brightness maps of {} / {} nodes",
        lens(face_scene.camera.defocus()),
        lens(face_scene.projector.defocus()),
        face_scene.camera.vignetting_corner,
        face_scene.projector.falloff_corner,
        face_scene.camera.vignetting().map.map_or(0, |m| m.values.len()),
        face_scene.projector.falloff().map.map_or(0, |m| m.values.len())
    );
    for (row, optics, optics_from, stage) in [
        (
            "every optic of `optics.toml` (both thin lenses, falloff, vignetting, brightness maps), as recorded",
            true,
            None,
            declared,
        ),
        (
            "the same, with the optics measured on its targets (`measure-optics`, `fit --optics`)",
            true,
            Some(measured),
            stages,
        ),
        (
            "the same, measured, without the brightness maps (radial falloffs alone)",
            true,
            Some(radial),
            String::new(),
        ),
        ("the same, not modelled (`--no-optics`)", false, None, String::new()),
    ] {
        let compensation = Compensation { optics, optics_from, ..Compensation::default() };
        fit_row(r, &capture, &sim, &compensation, [row, &format!("{seconds:.1} s"), &stage])?;
    }
    let _ = std::fs::remove_dir_all(&capture);
    Ok(())
}

/// Fits `capture` with `compensation` and writes its row: the first three cells as
/// given (scene, simulation time, stages), then the fit's time, its median errors
/// against the simulation's truth and the pixels fitted.
fn fit_row(
    r: &mut Report,
    capture: &Path,
    sim: &crate::sim::run::Simulation,
    compensation: &Compensation,
    [row, simulation, stages]: [&str; 3],
) -> Result<()> {
    let start = Instant::now();
    let face = fit_capture(capture, 1.3, dipolar_core::Model::Dipole, compensation, &())?;
    let fit_s = start.elapsed().as_secs_f64();
    let t = &sim.truth;
    let cell = |e: [f64; 3]| e.map(|v| format!("{:.2}", 100.0 * v)).join(" / ") + " %";
    let ld = cell(median_error(&face, sim, |i| (face.fits[i].ld_mm, t.ld_mm[i])));
    let sa = cell(median_error(&face, sim, |i| (face.fits[i].sigma_a, t.sigma_a[i])));
    let sp = cell(median_error(&face, sim, |i| (face.fits[i].sigma_s_prime, t.sigma_s_prime[i])));
    let fitted = face.mask.iter().filter(|m| **m == Reason::Fitted).count();
    let _ =
        writeln!(r.md, "| {row} | {simulation} | {stages} | {fit_s:.1} s | {ld} | {sa} | {sp} | {fitted} |");
    Ok(())
}
