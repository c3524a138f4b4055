//! Report section: the fit's error against each lens's blur, 0 to 3 px, with the blur
//! modelled and ignored, each with its time: what optics a rig needs for an accuracy.

use super::Report;
use super::fit_images::median_error;
use super::svg::{Plot, Series};
use crate::fit::fit_capture;
use crate::fit::pixels::{Compensation, Reason};
use crate::scene;
use crate::sim::run::{Options, simulate};
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// Which lens blurs in a row of the sweep.
#[derive(Clone, Copy, PartialEq)]
enum Lens {
    Sharp,
    Camera,
    Projector,
}

/// One fit of one capture: median errors per parameter and channel, seconds, pixels.
struct FitErrors {
    median: [[f64; 3]; 3],
    seconds: f64,
    fitted: usize,
    blurred_out: usize,
}

fn fit_errors(capture: &Path, sim: &crate::sim::run::Simulation, optics: bool) -> Result<FitErrors> {
    let compensation = Compensation { optics, ..Compensation::default() };
    let start = Instant::now();
    let face = fit_capture(capture, 1.3, dipolar_core::Model::Dipole, &compensation, &())?;
    let seconds = start.elapsed().as_secs_f64();
    let t = &sim.truth;
    let median = [
        median_error(&face, sim, |i| (face.fits[i].ld_mm, t.ld_mm[i])),
        median_error(&face, sim, |i| (face.fits[i].sigma_a, t.sigma_a[i])),
        median_error(&face, sim, |i| (face.fits[i].sigma_s_prime, t.sigma_s_prime[i])),
    ];
    let count = |reason: Reason| face.mask.iter().filter(|m| **m == reason).count();
    Ok(FitErrors { median, seconds, fitted: count(Reason::Fitted), blurred_out: count(Reason::BlurredOut) })
}

fn mean(v: [f64; 3]) -> f64 {
    v.iter().sum::<f64>() / 3.0
}

fn cell(e: [f64; 3]) -> String {
    e.map(|v| format!("{:.2}", 100.0 * v)).join(" / ") + " %"
}

pub fn error_against_blur(r: &mut Report, quick: bool) -> Result<()> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).context("reading default.toml")?;
    let (size, blurs): (&str, &[f64]) =
        if quick { ("[160, 120]", &[1.0]) } else { ("[320, 240]", &[0.5, 1.0, 1.5, 2.0, 3.0]) };
    // The camera's depth of field alone: a thin lens in focus at the head's look-at
    // distance, no floor, pupils of these diameters (mm).
    let pupils: &[f64] = if quick { &[10.0] } else { &[5.0, 10.0, 20.0] };
    if !text.contains("defocus = false") {
        anyhow::bail!("default.toml no longer says \"defocus = false\": update report/blur_sweep.rs");
    }
    let text = text
        .replace("resolution = [640, 480]", &format!("resolution = {size}"))
        .replace("defocus = false", "defocus = true");
    let base = scene::parse(&text, &dir.join("default.toml"))?;
    let mesh = base.load_mesh()?;
    // One pixel's footprint on the face at the look-at distance, mm, for each lens.
    let footprint = |resolution: u32, fov_deg: f64, at_mm: f64| {
        2.0 * at_mm * (0.5 * fov_deg).to_radians().tan() / f64::from(resolution)
    };
    let distance = (glam::DVec3::from(base.scene.camera.look_at_mm)
        - glam::DVec3::from(base.scene.camera.position_mm))
    .length();
    let camera_mm = footprint(base.scene.camera.resolution[0], base.scene.camera.fov_deg, distance);
    let projector_mm = footprint(base.scene.projector.resolution[0], base.scene.projector.fov_deg, distance);
    let _ = writeln!(
        r.md,
        "\n## Error against each lens's blur\n\n\
         `examples/scenes/default.toml` at {size} (every effect it declares, noise included), \
         with one lens blurred by a constant Gaussian of the standard deviation given (the \
         other sharp): the camera's in camera pixels ({camera_mm:.2} mm on the face at \
         {distance:.0} mm), the projector's in projector pixels ({projector_mm:.2} mm); then \
         the camera's depth of field alone (a thin lens in focus at {distance:.0} mm, no \
         floor: its blur over the face's skin pixels, from their true depths). Each \
         capture fitted with the blur modelled (as recorded) and ignored (`--no-optics`). \
         **x sharp**: the modelled row's median `ld` error over the sharp rig's, mean of R, G, \
         B. **Blurred out**: pixels whose stripes the blur left under 5 % of their first \
         harmonic (no estimate). Times on {} threads.\n\n\
         | lens | blur | simulation | fit | median ld | x sharp | median sigma_a | median sigma_s' | ld, blur ignored | fitted | blurred out |\n\
         |---|---|---|---|---|---|---|---|---|---|---|",
        rayon::current_num_threads()
    );
    // (lens, constant blur px, camera pupil mm).
    let rows = std::iter::once((Lens::Sharp, 0.0, 0.0))
        .chain(blurs.iter().map(|&b| (Lens::Camera, b, 0.0)))
        .chain(blurs.iter().map(|&b| (Lens::Projector, b, 0.0)))
        .chain(pupils.iter().map(|&a| (Lens::Camera, 0.0, a)));
    let camera_focal_px = base.scene.camera.view().pinhole().focal_px;
    let mut sharp_ld = f64::NAN;
    let mut series: Vec<(String, Vec<(f64, f64)>)> =
        ["camera, modelled", "camera, ignored", "projector, modelled", "projector, ignored"]
            .iter()
            .map(|n| (n.to_string(), Vec::new()))
            .collect();
    for (lens, blur, pupil_mm) in rows {
        let mut s = base.clone();
        s.scene.camera.blur_px = if lens == Lens::Camera { blur } else { 0.0 };
        s.scene.projector.blur_px = if lens == Lens::Projector { blur } else { 0.0 };
        if pupil_mm > 0.0 {
            s.scene.camera.focus_mm = distance;
            s.scene.camera.aperture_mm = pupil_mm;
        }
        let start = Instant::now();
        let mut sim = simulate(&s, &mesh, &Options::default(), &());
        let simulation_s = start.elapsed().as_secs_f64();
        let capture = std::env::temp_dir().join(format!("dipolar-report-blur-{}", std::process::id()));
        crate::capture::write::write_simulated(&capture, &dir.join("default.toml"), &s, &mut sim, &())?;
        let modelled = fit_errors(&capture, &sim, true);
        let ignored = if lens == Lens::Sharp { None } else { Some(fit_errors(&capture, &sim, false)) };
        let _ = std::fs::remove_dir_all(&capture);
        let modelled = modelled?;
        let ignored = ignored.transpose()?;
        let ld = mean(modelled.median[0]);
        if lens == Lens::Sharp {
            sharp_ld = ld;
        }
        let name = match lens {
            Lens::Sharp => "both sharp",
            Lens::Camera if pupil_mm > 0.0 => "camera, depth of field",
            Lens::Camera => "camera",
            Lens::Projector => "projector",
        };
        let blur_cell = if pupil_mm > 0.0 {
            let lens = s.scene.camera.defocus();
            let mut sigmas: Vec<f64> = (0..sim.truth.mask.len())
                .filter(|&i| sim.truth.mask[i] == 1.0)
                .map(|i| lens.sigma_px(f64::from(sim.truth.depth_mm[i]), camera_focal_px))
                .collect();
            sigmas.sort_by(f64::total_cmp);
            let at =
                |q: f64| sigmas.get(((sigmas.len().max(1) - 1) as f64 * q) as usize).copied().unwrap_or(0.0);
            format!(
                "{pupil_mm:.0} mm pupil: {:.2} px median, {:.2} at the 95th percentile",
                at(0.5),
                at(0.95)
            )
        } else {
            format!("{blur:.1} px")
        };
        let _ = writeln!(
            r.md,
            "| {name} | {blur_cell} | {simulation_s:.1} s | {:.1} s | {} | {:.2} | {} | {} | {} | {} | {} |",
            modelled.seconds,
            cell(modelled.median[0]),
            ld / sharp_ld,
            cell(modelled.median[1]),
            cell(modelled.median[2]),
            ignored.as_ref().map_or("-".into(), |e| cell(e.median[0])),
            modelled.fitted,
            modelled.blurred_out,
        );
        let ignored_ld = ignored.as_ref().map_or(ld, |e| mean(e.median[0]));
        // The plot: constant blurs only (a depth of field has no one blur).
        let lanes: &[usize] = match lens {
            Lens::Sharp => &[0, 1, 2, 3],
            Lens::Camera if pupil_mm > 0.0 => &[],
            Lens::Camera => &[0, 1],
            Lens::Projector => &[2, 3],
        };
        for &k in lanes {
            let y = if k % 2 == 0 { ld } else { ignored_ld };
            series[k].1.push((blur, y));
        }
    }
    r.plot(
        "blur",
        &Plot {
            title: "The fit's ld error against each lens's blur".into(),
            x_label: "blur, standard deviation in the lens's pixels".into(),
            y_label: "median relative error of ld (mean of R, G, B)".into(),
            log_x: false,
            log_y: true,
            series: series.into_iter().map(|(name, points)| Series { name, points }).collect(),
            pareto: false,
        },
    )?;
    Ok(())
}
