//! Report section: the whole fit on a simulated capture with ground truth, error
//! against time for the fit's options and what each compensation buys.

use super::Report;
use super::svg::{Plot, Series};
use crate::fit::pixels::{Compensation, Reason};
use crate::fit::{Face, fit_capture};
use crate::scene;
use crate::sim::run::{Options, Simulation, simulate};
use anyhow::{Context, Result};
use dipolar_core::{FitOptions, Indirect, MatchDomain, SearchStart};
use std::fmt::Write as _;
use std::path::Path;

/// Median relative error per channel of a fitted quantity over fitted skin pixels.
pub(super) fn median_error(
    face: &Face,
    sim: &Simulation,
    pick: impl Fn(usize) -> ([f32; 3], [f32; 3]),
) -> [f64; 3] {
    [0, 1, 2].map(|c| {
        let mut e: Vec<f64> = (0..face.mask.len())
            .filter(|&i| face.mask[i] == Reason::Fitted && sim.truth.mask[i] == 1.0)
            .map(|i| {
                let (got, want) = pick(i);
                (f64::from(got[c]) / f64::from(want[c]) - 1.0).abs()
            })
            .collect();
        e.sort_by(f64::total_cmp);
        e.get(e.len() / 2).copied().unwrap_or(f64::NAN)
    })
}

pub fn fit_on_images(r: &mut Report, quick: bool) -> Result<()> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).context("reading default.toml")?;
    let size = if quick { "[160, 120]" } else { "[320, 240]" };
    let s = scene::parse(
        &text.replace("resolution = [640, 480]", &format!("resolution = {size}")),
        &dir.join("default.toml"),
    )?;
    let mesh = s.load_mesh()?;
    let mut sim = simulate(&s, &mesh, &Options::default(), &());
    let capture = std::env::temp_dir().join(format!("dipolar-report-capture-{}", std::process::id()));
    crate::capture::write::write_simulated(&capture, &dir.join("default.toml"), &s, &mut sim, &())?;
    let _ = writeln!(
        r.md,
        "\n## The whole fit on a simulated capture\n\n\
         `examples/scenes/default.toml` at {size} (every effect of a real capture: subsurface, \
         indirect light, shadows, noise, saturation, projector black), simulated, written as a \
         capture directory and fitted by `dipolar fit`'s pipeline; errors are medians over the \
         fitted skin pixels against the simulator's ground truth (R / G / B), time is the \
         per-pixel stage on {} threads. The first rows trade the core's fit options; the \
         last switch off one compensation each (`dipolar fit --no-...`).\n\n\
         | variant | median ld | median sigma_a | median sigma_s' | fitted pixels | per-pixel stage |\n\
         |---|---|---|---|---|---|",
        rayon::current_num_threads()
    );
    let options = |f: FitOptions| Compensation { options: f, ..Compensation::default() };
    let base = FitOptions::default();
    let variants: Vec<(&str, Compensation)> = vec![
        ("default (profile, parabolic, harmonic indirect, ratio start)", Compensation::default()),
        ("nearest grid point (no parabola)", options(FitOptions { parabolic: false, ..base })),
        (
            "coarse pass every 32 columns instead of the ratio start",
            options(FitOptions { start: SearchStart::CoarseScan, ..base }),
        ),
        (
            "coarse pass every 8 columns",
            options(FitOptions { start: SearchStart::CoarseScan, coarse_step: 8, ..base }),
        ),
        (
            "4 harmonic magnitudes",
            options(FitOptions { domain: MatchDomain::Magnitudes { harmonics: 4 }, ..base }),
        ),
        (
            "8 harmonic magnitudes",
            options(FitOptions { domain: MatchDomain::Magnitudes { harmonics: 8 }, ..base }),
        ),
        (
            "two-harmonic ratio, no search (--match ratio)",
            options(FitOptions { domain: MatchDomain::HarmonicRatio, ..base }),
        ),
        ("no indirect compensation", options(FitOptions { indirect: Indirect::Off, ..base })),
        ("no cosine correction", Compensation { cosine: false, ..Compensation::default() }),
        ("no angle-aware pitch", Compensation { angle_aware_pitch: false, ..Compensation::default() }),
        ("no HDR (first exposure only)", Compensation { hdr: false, ..Compensation::default() }),
    ];
    let mut points = Vec::new();
    let mut relit = None;
    for (name, compensation) in variants {
        let face = fit_capture(&capture, 1.3, dipolar_core::Model::Dipole, &compensation, &())?;
        if relit.is_none() {
            let dir = std::env::temp_dir().join(format!("dipolar-report-face-{}", std::process::id()));
            crate::fit::write::write_face(&dir, &face, &capture)?;
            relit = Some(dir);
        }
        let seconds = face.timings.iter().find(|(s, _)| s == "per-pixel fit").map_or(f64::NAN, |t| t.1);
        let t = &sim.truth;
        let ld = median_error(&face, &sim, |i| (face.fits[i].ld_mm, t.ld_mm[i]));
        let sa = median_error(&face, &sim, |i| (face.fits[i].sigma_a, t.sigma_a[i]));
        let ss = median_error(&face, &sim, |i| (face.fits[i].sigma_s_prime, t.sigma_s_prime[i]));
        let fitted = face.mask.iter().filter(|m| **m == Reason::Fitted).count();
        let triple =
            |e: [f64; 3]| format!("{:.2} / {:.2} / {:.2} %", 100.0 * e[0], 100.0 * e[1], 100.0 * e[2]);
        let _ = writeln!(
            r.md,
            "| {name} | {} | {} | {} | {fitted} | {seconds:.2} s |",
            triple(ld),
            triple(sa),
            triple(ss)
        );
        points.push((name.to_string(), seconds, (ld[0] + ld[1] + ld[2]) / 3.0));
    }
    let _ = std::fs::remove_dir_all(&capture);
    let series = points.into_iter().map(|(name, s, e)| Series { name, points: vec![(s, e)] }).collect();
    let plotted = r.plot(
        "fit-images",
        &Plot {
            title: "The fit on a simulated capture: ld error against time".into(),
            x_label: "per-pixel stage, s".into(),
            y_label: "median relative error of ld (mean of R, G, B)".into(),
            log_x: true,
            log_y: true,
            series,
            pareto: true,
        },
    );
    if let Some(dir) = relit {
        eprintln!("report: 7b/8 relighting the fitted face against ground truth");
        let result = super::relight::against_truth(r, &s, &mesh, &sim, &dir, quick);
        let _ = std::fs::remove_dir_all(&dir);
        result?;
    }
    plotted
}
