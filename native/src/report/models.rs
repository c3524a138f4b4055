//! Report section: beyond the dipole. The Monte Carlo transport model against the
//! issue's reference totals, what fitting its profiles with dipole tables does per
//! Table 2 region (the model mismatch), what its own tables recover from simulated
//! captures, what the table costs (photons against error and time), and what each
//! model costs in the pipeline (table build, fit, sum-of-Gaussians weights).

use super::Report;
use super::svg::{Plot, Series};
use crate::fit::pixels::{Compensation, Reason};
use crate::fit::{Face, fit_capture};
use crate::model::{SEED, generate};
use crate::scene::{self, raster::Raster, regions};
use crate::sim::run::{Options, exit_points, simulate};
use crate::tables;
use anyhow::{Context, Result};
use dipolar_core::presets::preset;
use dipolar_core::sog::{GaussianBasis, SogTable, fit_sum_of_gaussians};
use dipolar_core::synth::synthesize_profile;
use dipolar_core::transport::walk::WalkSpec;
use dipolar_core::{FitOptions, Medium, Model, ProfileInput, StripePattern, fit_profile};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// An independent Monte Carlo simulation's totals (docs/reference-values.md): (name,
/// sigma_a, sigma_s', Rd_total).
const REFERENCE: [(&str, f64, f64, f64); 4] = [
    ("Skin1 red", 0.032, 0.74, 0.4391),
    ("Skin1 blue", 0.48, 1.01, 0.1155),
    ("Skin2 green", 0.070, 1.59, 0.4365),
    ("male stubble blue", 0.6707, 0.6648, 0.0630),
];

/// Media of the mismatch table: Jensen's skins and the Table 2 regions.
const MEDIA: [&str; 8] = [
    "skin1",
    "skin2",
    "female-lips",
    "female-forehead",
    "female-cheek",
    "male-lips",
    "male-forehead",
    "male-stubble",
];

pub fn beyond_the_dipole(r: &mut Report, quick: bool) -> Result<()> {
    let mc = Model::monte_carlo();
    let Model::MonteCarlo(table) = mc else { unreachable!() };
    let _ = writeln!(
        r.md,
        "\n## Beyond the dipole: the Monte Carlo transport model\n\n\
         `--model mc` replaces the dipole's closed forms by a tabulated white Monte Carlo walk \
         (docs/mc-table-format.md: normal incidence, isotropic scattering after the similarity \
         relation, exact Fresnel boundary at eta 1.3, {} photons, absorption by weighting). \
         **Totals** (fraction of the light that entered) against an independent Monte Carlo simulation's (docs/reference-values.md):\n\n\
         | medium (sigma_a, sigma_s' per mm) | reference Monte Carlo | this table | std err | dipole |\n\
         |---|---|---|---|---|",
        table.photons()
    );
    for (name, sa, ss, want) in REFERENCE {
        let (m, d) =
            (Medium::from_coefficients_in(mc, sa, ss, 1.3)?, Medium::from_coefficients(sa, ss, 1.3)?);
        let _ = writeln!(
            r.md,
            "| {name} ({sa}, {ss}) | {want:.4} | {:.4} | {:.1e} | {:.4} |",
            m.rd(),
            table.rd_total_std_err(m.u()),
            d.rd()
        );
    }
    mismatch(r, mc)?;
    toward_the_camera(r, mc, quick)?;
    captures(r, mc, quick)?;
    table_cost(r, quick)?;
    pipeline_cost(r, mc)?;
    render_cost(r, mc, quick)?;
    Ok(())
}

/// Median relative errors `[ld, sigma_a, sigma_s']` over four phases of noise-free
/// profiles of `truth` at `pitch_mm`, fitted against `table`.
fn phase_median(truth: &Medium, table: &dipolar_core::ScatterTable, pitch_mm: f64) -> Result<[f64; 3]> {
    let stripes = table.spec().stripes;
    let mut per_phase = [Vec::new(), Vec::new(), Vec::new()];
    for phase in 0..4 {
        let column = (f64::from(phase) + 0.3) * f64::from(stripes.period_px()) / 4.0;
        let profile = synthesize_profile(truth, &stripes, column, pitch_mm)?;
        let input = ProfileInput {
            pixel: dipolar_core::camera::pixel_area::PixelFootprint::POINT,
            rd: truth.rd(),
            pitch_mm,
            profile: &profile,
            column_px: Some(column),
            blur_px: 0.0,
        };
        if let Some(e) = fit_profile(table, &input, &FitOptions::default())?.estimate {
            per_phase[0].push(e.ld_mm / truth.ld_mm() - 1.0);
            per_phase[1].push(e.sigma_a / truth.sigma_a() - 1.0);
            per_phase[2].push(e.sigma_s_prime / truth.sigma_s_prime() - 1.0);
        }
    }
    Ok(per_phase.map(|mut v| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    }))
}

fn signed(errors: [f64; 3]) -> String {
    errors.iter().map(|e| format!("{:+.1}", 100.0 * e)).collect::<Vec<_>>().join(" / ") + " %"
}

/// Profiles from the Monte Carlo model (real-space quadrature of its line response, not
/// the transfer the tables hold), fitted with dipole tables and with Monte Carlo tables.
fn mismatch(r: &mut Report, mc: Model) -> Result<()> {
    let stripes = StripePattern::default();
    let dipole_tables = tables::build_channels(stripes, 1.3, Model::Dipole)?;
    let mc_tables = tables::build_channels(stripes, 1.3, mc)?;
    let _ = writeln!(
        r.md,
        "\n### Model mismatch, per region\n\n\
         Noise-free stripe profiles of each medium synthesised from the Monte Carlo model \
         (four phases, real-space quadrature of its line response), then fitted with the \
         default dipole tables and with Monte Carlo tables; median relative error over the \
         phases, R / G / B, at pitch 0.3 mm (the default rig's). The published per-region \
         estimates were made with dipole tables, so they carry a bias like the dipole \
         column's. The bias grows as the pitch shrinks (second table): the Monte Carlo \
         profile's near-source peak (single and low-order scattering, which the dipole lacks) \
         is resolved by fine projector pixels and read by a dipole table as a shorter `ld`.\n\n\
         | medium | alpha' R / G / B | dipole tables: ld | sigma_a | sigma_s' | Monte Carlo tables: ld | sigma_a | sigma_s' |\n\
         |---|---|---|---|---|---|---|---|"
    );
    let mut by_pitch = String::from(
        "\n| medium | dipole tables, ld at pitch 0.1 mm | 0.3 mm | 1.0 mm | Monte Carlo tables, ld at 0.1 mm | 1.0 mm |\n|---|---|---|---|---|---|\n",
    );
    for name in MEDIA {
        let p = preset(name).context("preset")?;
        let media: Vec<Medium> = (0..3)
            .map(|c| Medium::from_coefficients_in(mc, p.sigma_a[c], p.sigma_s_prime[c], 1.3))
            .collect::<Result<_, _>>()?;
        let per_channel = |tables: &[dipolar_core::ScatterTable; 3], pitch: f64| -> Result<[[f64; 3]; 3]> {
            let e: Vec<[f64; 3]> =
                (0..3).map(|c| phase_median(&media[c], &tables[c], pitch)).collect::<Result<_>>()?;
            Ok([0, 1, 2].map(|q| [e[0][q], e[1][q], e[2][q]]))
        };
        let (d, m) = (per_channel(&dipole_tables, 0.3)?, per_channel(&mc_tables, 0.3)?);
        let albedo: Vec<String> = media.iter().map(|m| format!("{:.2}", m.alpha_prime())).collect();
        let cells: Vec<String> = d.iter().chain(&m).map(|q| signed(*q)).collect();
        let _ = writeln!(r.md, "| {name} | {} | {} |", albedo.join(" / "), cells.join(" | "));
        let ld = |tables, pitch| per_channel(tables, pitch).map(|e| signed(e[0]));
        let _ = writeln!(
            by_pitch,
            "| {name} | {} | {} | {} | {} | {} |",
            ld(&dipole_tables, 0.1)?,
            signed(d[0]),
            ld(&dipole_tables, 1.0)?,
            ld(&mc_tables, 0.1)?,
            ld(&mc_tables, 1.0)?
        );
    }
    r.md.push_str(&by_pitch);
    Ok(())
}

/// Profiles as a camera at an angle records them (the Monte Carlo table toward that
/// direction), fitted with the exitance's tables (the light leaving in every
/// direction: what the tables held before exit bands) and with tables toward the
/// fit's view node of that angle.
fn toward_the_camera(r: &mut Report, mc: Model, quick: bool) -> Result<()> {
    use crate::model::toward::{FIT_NODES, RENDER_NODES};
    let _ = writeln!(
        r.md,
        "\n### What a camera records: radiance toward it, not the exitance\n\n\
         The walk tallies each escape by the direction it leaves in (docs/mc-table-format.md, \
         8 bands of cos^2 outside). A camera records the radiance toward it, whose profile is \
         sharper than the exitance's and changes with the angle. Noise-free profiles of each \
         medium as a camera at angle theta to the normal records them (the table toward the \
         simulator's nearest view node: {RENDER_NODES} nodes uniform in cos^2), fitted with the \
         exitance's tables and with the fit's tables toward the pixel's view group ({FIT_NODES} \
         groups, the simulator's nodes; what `dipolar fit --model mc` does, `--exitance` the other); \
         median relative `ld` error over four phases, R / G / B, pitch 0.3 mm, eta 1.3.\n\n\
         | medium | theta | exitance tables: ld | sigma_a | tables toward the camera: ld | sigma_a |\n\
         |---|---|---|---|---|---|"
    );
    for (name, theta_deg, errors) in camera_rows(mc, quick)? {
        let cells: Vec<String> = errors.iter().map(|q| signed(*q)).collect();
        let _ = writeln!(r.md, "| {name} | {theta_deg:.0} deg | {} |", cells.join(" | "));
    }
    Ok(())
}

/// A medium's name, the camera's angle to the normal (degrees), and median errors
/// ([`camera_rows`]).
type CameraRow = (&'static str, f64, [[f64; 3]; 4]);

/// Per medium and camera angle (degrees), median errors R / G / B of
/// `[ld, sigma_a]` with the exitance's tables, then `[ld, sigma_a]` with tables toward
/// the camera ([`toward_the_camera`]); `quick`: two media, two angles.
fn camera_rows(mc: Model, quick: bool) -> Result<Vec<CameraRow>> {
    use crate::model::toward::{FIT_NODES, RENDER_NODES, toward};
    let stripes = StripePattern::default();
    let exitance_tables = tables::build_channels(stripes, 1.3, mc)?;
    let mut rows = Vec::new();
    let (media, angles): (&[&str], &[f64]) = if quick {
        (&["skin1", "male-lips"], &[0.0, 50.0])
    } else {
        (&["skin1", "skin2", "female-cheek", "male-lips"], &[0.0, 25.0, 50.0])
    };
    for &name in media {
        let p = preset(name).context("preset")?;
        for &theta_deg in angles {
            let cos = theta_deg.to_radians().cos();
            let seen = toward(mc, cos, RENDER_NODES);
            let toward_tables = tables::build_channels(stripes, 1.3, toward(mc, cos, FIT_NODES))?;
            let mut errors = [[0.0; 3]; 4];
            for c in 0..3 {
                let m = Medium::from_coefficients_in(seen, p.sigma_a[c], p.sigma_s_prime[c], 1.3)?;
                let (e, t) =
                    (phase_median(&m, &exitance_tables[c], 0.3)?, phase_median(&m, &toward_tables[c], 0.3)?);
                (errors[0][c], errors[1][c], errors[2][c], errors[3][c]) = (e[0], e[1], t[0], t[1]);
            }
            rows.push((name, theta_deg, errors));
        }
    }
    Ok(rows)
}

/// The plane captures of `fit/tests.rs`, simulated with the Monte Carlo model and
/// fitted with both kinds of table: median error per region and channel.
fn captures(r: &mut Report, mc: Model, quick: bool) -> Result<()> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).context("reading default.toml")?;
    let size = if quick { "[160, 120]" } else { "[320, 240]" };
    let _ = writeln!(
        r.md,
        "\n### Captures simulated with the Monte Carlo model\n\n\
         The default rig at {size} looking at a plane carrying the female or male Table 2 \
         regions (subsurface only, `skin.model = \"mc\"`), fitted by `dipolar fit --model mc` \
         and by the default `--model dipole`. Median relative error over each region's core \
         pixels against its coefficients, R / G / B; time is the fit's per-pixel stage.\n\n\
         | region | tables | ld | sigma_a | sigma_s' | per-pixel stage |\n|---|---|---|---|---|---|"
    );
    for who in if quick { &["female"][..] } else { &["female", "male"] } {
        let who = *who;
        let body = text
            .split("[effects]")
            .next()
            .unwrap_or(&text)
            .replace("resolution = [640, 480]", &format!("resolution = {size}"));
        let body = body.replace("mesh = \"builtin\"", "mesh = \"builtin:plane\"").replace(
            "preset = \"female\"",
            &format!(
                "preset = \"{who}\"\nmodel = \"mc\"\nregion_centre_mm = [0.0, 0.0, -85.5]\nregion_half_axes_mm = [75.0, 110.0, 95.0]"
            ),
        );
        let s = scene::parse(&format!("{body}\n[effects]\nsubsurface = true\n"), &dir.join("plane.toml"))?;
        let mesh = s.load_mesh()?;
        let mut sim = simulate(&s, &mesh, &Options::default(), &());
        let capture = std::env::temp_dir().join(format!("dipolar-report-mc-{who}-{}", std::process::id()));
        crate::capture::write::write_simulated(&capture, &dir.join("plane.toml"), &s, &mut sim, &())?;
        let faces = [("Monte Carlo", mc), ("dipole", Model::Dipole)]
            .map(|(name, model)| (name, fit_capture(&capture, 1.3, model, &Compensation::default(), &())));
        let _ = std::fs::remove_dir_all(&capture);
        let (subject, names) = if who == "female" {
            (regions::Subject::Female, ["lips", "forehead", "cheek"])
        } else {
            (regions::Subject::Male, ["lips", "forehead", "stubble"])
        };
        let camera = s.scene.camera.view().pinhole();
        let exits = exit_points(&s, &mesh, &Raster::render(&mesh, &camera), &|_, _| true);
        let (lo, hi) = mesh.bounds();
        let (centre, half) = s.region_frame(lo, hi);
        for region in names {
            let p = preset(&format!("{who}-{region}")).context("preset")?;
            for (name, face) in &faces {
                let face: &Face = face.as_ref().map_err(|e| anyhow::anyhow!("{e:#}"))?;
                let mut v: [[Vec<f64>; 3]; 3] = Default::default();
                for (i, e) in exits.iter().enumerate() {
                    let Some(e) = e else { continue };
                    let core = regions::weights(subject, (e.position_mm - centre) / half)
                        .iter()
                        .any(|w| w.region == region && w.weight >= 0.95);
                    if !core || face.mask[i] != Reason::Fitted {
                        continue;
                    }
                    let f = &face.fits[i];
                    for (c, (&sa, &ss)) in p.sigma_a.iter().zip(&p.sigma_s_prime).enumerate() {
                        let ld = Medium::from_coefficients(sa, ss, 1.3)?.ld_mm();
                        v[0][c].push((f64::from(f.ld_mm[c]) / ld - 1.0).abs());
                        v[1][c].push((f64::from(f.sigma_a[c]) / sa - 1.0).abs());
                        v[2][c].push((f64::from(f.sigma_s_prime[c]) / ss - 1.0).abs());
                    }
                }
                let med = |x: &mut Vec<f64>| {
                    x.sort_by(f64::total_cmp);
                    x.get(x.len() / 2).copied().unwrap_or(f64::NAN)
                };
                let cell = |q: &mut [Vec<f64>; 3]| {
                    q.iter_mut().map(|x| format!("{:.1}", 100.0 * med(x))).collect::<Vec<_>>().join(" / ")
                        + " %"
                };
                let stage = face.timings.iter().find(|(s, _)| s == "per-pixel fit").map_or(f64::NAN, |t| t.1);
                let [a, b, c] = &mut v;
                let _ = writeln!(
                    r.md,
                    "| {who} {region} | {name} | {} | {} | {} | {stage:.2} s |",
                    cell(a),
                    cell(b),
                    cell(c)
                );
            }
        }
    }
    Ok(())
}

/// Photons against the table's error and walk time: each walk against the shipped
/// table (4 million photons), over the skin albedos.
fn table_cost(r: &mut Report, quick: bool) -> Result<()> {
    let Model::MonteCarlo(shipped) = Model::monte_carlo() else { unreachable!() };
    let counts: &[u64] = if quick { &[10_000, 40_000] } else { &[10_000, 40_000, 160_000, 640_000] };
    let _ = writeln!(
        r.md,
        "\n### What the Monte Carlo table costs\n\n\
         Walks of fewer photons (other seeds) against the shipped table: largest relative \
         difference of `Rd_total`, and largest absolute difference of the normalised transfer \
         `tau` the fit tables hold (frequencies 0.1 to 5 per scattering length), over albedos \
         0.5 to 0.99; time on {} threads. Both fall as 1/sqrt(photons). Grid resolution is \
         measured without noise in `transport/tests.rs` (`grid_resolution_costs_little`): \
         halving the albedo step changes `Rd_total` by 1.8e-4 and `tau` by 8e-5, doubling the \
         radial bins changes `tau` by 5e-4.\n\n\
         | photons | walk time | Rd_total, max rel. | tau, max abs. |\n|---|---|---|---|",
        rayon::current_num_threads()
    );
    let mut points = Vec::new();
    for (i, &n) in counts.iter().enumerate() {
        let start = Instant::now();
        let t = generate(WalkSpec::standard(1.3), n, SEED + 1 + i as u64, &());
        let seconds = start.elapsed().as_secs_f64();
        let (mut rd_err, mut tau_err): (f64, f64) = (0.0, 0.0);
        for alpha in [0.5f64, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99] {
            let u = (3.0 * (1.0 - alpha)).sqrt();
            rd_err = rd_err.max((t.rd_total(u) / shipped.rd_total(u) - 1.0).abs());
            for k in [0.1, 0.3, 1.0, 2.0, 5.0] {
                tau_err = tau_err.max((t.tau(u, k) - shipped.tau(u, k)).abs());
            }
        }
        let _ = writeln!(r.md, "| {n} | {seconds:.2} s | {rd_err:.1e} | {tau_err:.1e} |");
        points.push((seconds, tau_err));
    }
    r.plot(
        "mc-table",
        &Plot {
            title: "Monte Carlo table: transfer error against walk time".into(),
            x_label: "walk time, s".into(),
            y_label: "max |tau - tau(4M photons)|".into(),
            log_x: true,
            log_y: true,
            series: vec![Series { name: "photons 1e4 .. 6.4e5".into(), points }],
            pareto: false,
        },
    )
}

/// What each model costs in the pipeline: the three fit tables, the sum-of-Gaussians
/// weight table, and how well seven Gaussians fit each model's skin profiles.
fn pipeline_cost(r: &mut Report, mc: Model) -> Result<()> {
    let stripes = StripePattern::default();
    let _ = writeln!(
        r.md,
        "\n### What each model costs in the pipeline\n\n\
         Building the three default fit tables and the renderer's sum-of-Gaussians weight table \
         ({} threads for the fit tables, one for the weights), and the relative L2 error of \
         seven Gaussians against each model's profile (worst channel over Skin1, Skin2 and the \
         six Table 2 regions). Weight tables of both models have the same layout, so a GPU \
         frame costs the same (next table). A Monte Carlo fit table holds twice the \
         dipole's harmonics (four stripe periods' worth against two) and matching with it \
         costs about twice as much (the captures above): its transfer falls slowly with \
         frequency (the near-source cusp), so the matcher cannot stop loading harmonics \
         early as it does for the dipole. The seven \
         Gaussians miss the Monte Carlo profile's near-source peak (a 1/r cusp within about \
         0.1 mm, narrower than the basis's narrowest Gaussian, sigma 0.08 mm): under a texel \
         (0.4 mm at 640 x 480) it acts as local reflection, and the weights still sum to \
         `Rd_total` exactly, so the error shows as a sharper shadow edge, not lost light.\n\n\
         | model | fit tables | weight table | worst 7-Gaussian L2 error |\n|---|---|---|---|",
        rayon::current_num_threads()
    );
    for model in [Model::Dipole, mc] {
        let start = Instant::now();
        let _ = tables::build_channels(stripes, 1.3, model)?;
        let fit_tables = start.elapsed().as_secs_f64();
        let start = Instant::now();
        let _ = SogTable::new(&GaussianBasis::skin(), model, 1.3)?;
        let weights = start.elapsed().as_secs_f64();
        let mut worst: f64 = 0.0;
        for name in MEDIA {
            let p = preset(name).context("preset")?;
            for c in 0..3 {
                let m = Medium::from_coefficients_in(model, p.sigma_a[c], p.sigma_s_prime[c], 1.3)?;
                worst = worst.max(fit_sum_of_gaussians(&m, &GaussianBasis::skin()).rel_l2_error);
            }
        }
        let _ = writeln!(
            r.md,
            "| {} | {fit_tables:.2} s | {weights:.2} s | {:.2} % |",
            model.name(),
            100.0 * worst
        );
    }
    Ok(())
}

/// The renderers under each model: the built-in face relit by the demo rig, the CPU
/// reference (theta 0.3) and the GPU (7 Gaussians fitted to that model's profiles),
/// time and the GPU's error against the CPU of the same model.
fn render_cost(r: &mut Report, mc: Model, quick: bool) -> Result<()> {
    use crate::render::cpu::{self, Effects};
    use crate::render::{Job, Mode, face::builtin_face, gpu, lights::Lights, media, rig};
    use crate::sim::subsurface::Accuracy;
    let (w, h) = if quick { (96, 72) } else { (160, 120) };
    let rig_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/lights/stripes-and-spots.toml");
    let loaded = rig::load(&rig_path)?;
    let lights = Lights::new(&loaded);
    let rr = &loaded.rig;
    let effects = Effects { shadows: rr.shadows, subsurface: rr.subsurface, colour_matrix: rr.colour_matrix };
    let device = dipolar_gpu::Gpu::new().ok();
    let _ = writeln!(
        r.md,
        "\n### Rendering under each model\n\n\
         The built-in face's coefficients at {w} x {h} texels relit by \
         `examples/lights/stripes-and-spots.toml` under each model: the CPU reference (theta 0.3, \
         {} threads) and the GPU renderer (7 Gaussians fitted to that model; {}); the GPU's \
         relative RMSE against the CPU reference of the same model, over the skin it shows.\n\n\
         | model | CPU reference | GPU | GPU against CPU |\n|---|---|---|---|",
        rayon::current_num_threads(),
        device.as_ref().map_or("no adapter".to_string(), |d| d.adapter.clone())
    );
    for model in [Model::Dipole, mc] {
        let mut face = builtin_face(w, h)?;
        face.model = model;
        let face_media = media(&face, Mode::Varying)?;
        let job = Job { face: &face, media: &face_media, lights: &lights, effects, view: &face.camera };
        let start = Instant::now();
        let reference = cpu::render(&job, Accuracy { theta: 0.3, tail: 1e-3 }, &|_| {});
        let cpu_s = start.elapsed().as_secs_f64();
        let (gpu_cell, error_cell) = match &device {
            Some(d) => {
                let table = SogTable::new(&GaussianBasis::skin(), model, face.eta)?;
                let settings = dipolar_gpu::Settings::default();
                gpu::render(d, &job, &table, &settings)?; // compiles the pipelines
                let start = Instant::now();
                let out = gpu::render(d, &job, &table, &settings)?;
                let gpu_s = start.elapsed().as_secs_f64();
                let (e, _) = super::renderer::view_error(&reference.image, &out.image, &|_| true);
                (format!("{:.0} ms", 1e3 * gpu_s), super::pct(e))
            }
            None => ("-".into(), "-".into()),
        };
        let _ = writeln!(r.md, "| {} | {cpu_s:.2} s | {gpu_cell} | {error_cell} |", model.name());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera's profiles: the exitance's tables read `ld` short toward the normal
    /// (measured: 10 to 37 % in the worst channel), the tables toward the camera recover
    /// `ld` and `sigma_a` within 3 % at every angle (measured: 2 %). The quick rows
    /// (Skin1 and male lips at 0 and 50 degrees), for time.
    #[test]
    fn tables_toward_the_camera_read_what_it_records() {
        for (name, theta, [ld_e, _, ld_t, sa_t]) in camera_rows(Model::monte_carlo(), true).unwrap() {
            eprintln!(
                "{name} {theta} deg: exitance ld {ld_e:+.3?}, toward ld {ld_t:+.3?} sigma_a {sa_t:+.3?}"
            );
            assert!(ld_t.iter().chain(&sa_t).all(|e| e.abs() < 0.03), "{name} {theta}: {ld_t:?} {sa_t:?}");
            if theta == 0.0 {
                assert!(ld_e.iter().copied().fold(0.0, f64::min) < -0.05, "{name}: {ld_e:?}");
            }
        }
    }
}
