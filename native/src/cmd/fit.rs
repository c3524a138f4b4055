//! `dipolar fit`: a capture directory to a face directory.

use crate::fit::pixels::{Compensation, Reason};
use crate::fit::truth::NotCompared;
use crate::fit::{fit_capture, write::write_face};
use crate::model::ModelKind;
use crate::progress::Bars;
use crate::progress::Progress;
use anyhow::{Context, Result, bail};
use dipolar_core::{Indirect, MatchDomain};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Estimate the skin's scattering per pixel from a capture directory and write a face
/// directory: camera-space maps of sigma_a, sigma_s', ld, rd (RGB), residual,
/// indirect light, confidence, mask (a reason code per pixel), depth and normals, and
/// report.json (docs/face-format.md).
///
/// Stages: verify the capture, merge exposures (HDR) and calibrate by the reflectance
/// standard, decode the structured light, triangulate, correct each image by the
/// angle and distance to the projector, fit each pixel with the lookup tables (all
/// cores), mask what cannot be trusted. The face is written beside --out and moved
/// into place when complete.
///
/// Dipole lookup tables are kept for later fits with the same stripes and --eta in
/// $DIPOLAR_CACHE/tables (else $XDG_CACHE_HOME/dipolar/tables, else
/// ~/.cache/dipolar/tables; ~60 MB, safe to delete: docs/table-cache-format.md).
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar simulate examples/scenes/default.toml --out capture && dipolar fit capture --out face\n  \
    dipolar fit capture --out face-plain --no-indirect --no-cosine   (what the compensations buy)\n  \
    dipolar fit capture --out face-fast --match ratio   (a quicker, noisier preview)\n  \
    dipolar fit capture --out face --optics measured-rig.json   (optics measured after the capture)")]
pub struct Args {
    /// The capture directory (docs/capture-format.md).
    capture: PathBuf,
    /// Output face directory (replaced if it exists).
    #[arg(long)]
    out: PathBuf,
    /// Relative index of refraction of skin the tables assume.
    #[arg(long, default_value_t = 1.3)]
    eta: f64,
    /// Transport model of the lookup tables: `dipole` (the paper's) or `mc` (the
    /// tabulated Monte Carlo walk: unbiased at low albedo; see the README).
    #[arg(long, value_enum, default_value_t = ModelKind::Dipole)]
    model: ModelKind,
    /// Do not compensate constant indirect light (fit the profile as it is).
    #[arg(long)]
    no_indirect: bool,
    /// Pool each pixel's indirect light (the free offset of its profile) with its
    /// neighbours' over this radius of skin, mm: their median, clamped at zero, then
    /// every pixel matched again with it given (twice the per-pixel work). 0: each
    /// pixel's own offset. Measured on simulated and independent captures: docs/accuracy.md.
    #[arg(long, value_name = "MM", default_value_t = 0.0, conflicts_with = "no_indirect")]
    indirect_pool_mm: f64,
    /// Do not divide by the cosine to the projector (as if every pixel faced it).
    #[arg(long)]
    no_cosine: bool,
    /// Use the facing footprint of a projector pixel instead of the tilted one.
    #[arg(long)]
    no_angle_aware_pitch: bool,
    /// Use only the first exposure of each pattern (no HDR merge; saturated pixels are masked).
    #[arg(long)]
    no_hdr: bool,
    /// Ignore the optics the capture records (v3 manifests' `defocus` and `falloff`):
    /// stripes taken as sharp and light as uniform, to measure what modelling them buys.
    #[arg(long)]
    no_optics: bool,
    /// Take the lenses' blur and the flat field from this rig file (`dipolar-rig/4`,
    /// for example what `dipolar measure-optics` wrote) instead of what the capture
    /// records: for captures made before the rig's optics were measured.
    #[arg(long, value_name = "RIG", conflicts_with = "no_optics")]
    optics: Option<PathBuf>,
    /// With `--model mc`: match against the exitance (the light leaving in every
    /// direction, what the tables held before format 2) instead of what the camera
    /// records from each pixel's angle; to measure what the angles buy.
    #[arg(long)]
    exitance: bool,
    /// Take each camera pixel as a point at its centre instead of recording the light
    /// over its area (its footprint across the stripes, from the decoded columns): as
    /// fits did before; to measure what the pixel's area costs.
    #[arg(long)]
    point_pixels: bool,
    /// A Bayer camera's capture: fit its demosaiced frames as they are, every colour at
    /// every pixel, instead of each colour at the photosites that recorded it (with the
    /// other two filled from the neighbours' fits). To measure what that costs.
    #[arg(long)]
    demosaiced: bool,
    /// A capture with motion references: fit its stripes as they were recorded instead
    /// of bringing them back to the first reference's pose (the motion is still
    /// estimated and reported). To measure what the compensation buys.
    #[arg(long)]
    no_motion_compensation: bool,
    /// What each pixel's stripe profile is matched on: "profile" (every reading, least
    /// squares: the most accurate), "magnitudes" (the first --harmonics harmonic
    /// magnitudes), "ratio" (the ratio of the two lowest harmonics, no search: ~2.5x
    /// faster per pixel, noisier on noisy profiles, no residual or confidence maps).
    /// Measured trade-offs: docs/performance.md.
    #[arg(long = "match", value_enum, default_value_t = MatchMode::Profile)]
    match_mode: MatchMode,
    /// Harmonics compared by --match magnitudes.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u16).range(1..))]
    harmonics: u16,
    /// Camera rows merged and fitted at a time: the fit holds a band of merged images
    /// in memory, not the whole capture (4.5 GB at 2700 x 1700). Default: as many rows
    /// as 256 MiB of merged images hold, for PPM frames; PNG and EXR frames decode only
    /// whole, so they are merged whole. 0: the whole image at once. The maps are the same
    /// to the bit whatever the band (docs/performance.md measures time and memory).
    #[arg(long, value_name = "ROWS")]
    band_rows: Option<usize>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

/// `--match`.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatchMode {
    Profile,
    Magnitudes,
    Ratio,
}

impl Args {
    /// The defaults of the command line: fit `capture` into `out` (dipole, eta 1.3,
    /// every compensation).
    #[cfg_attr(
        not(feature = "camera"),
        expect(dead_code, reason = "`dipolar scan` fits with the defaults; it needs the `camera` feature")
    )]
    pub fn defaults(capture: PathBuf, out: PathBuf, quiet: bool) -> Args {
        Args {
            capture,
            out,
            eta: 1.3,
            model: ModelKind::Dipole,
            no_indirect: false,
            indirect_pool_mm: 0.0,
            no_cosine: false,
            no_angle_aware_pitch: false,
            no_hdr: false,
            no_optics: false,
            optics: None,
            exitance: false,
            point_pixels: false,
            demosaiced: false,
            no_motion_compensation: false,
            match_mode: MatchMode::Profile,
            harmonics: 8,
            band_rows: None,
            quiet,
        }
    }
}

pub fn run(args: &Args) -> Result<ExitCode> {
    if !dipolar_core::fresnel::eta_is_valid(args.eta) {
        bail!("--eta {}: outside [1, 3]", args.eta);
    }
    if args.out.is_file() {
        bail!("--out {}: is a file; give a directory", args.out.display());
    }
    let start = Instant::now();
    let mut compensation = Compensation {
        cosine: !args.no_cosine,
        angle_aware_pitch: !args.no_angle_aware_pitch,
        hdr: !args.no_hdr,
        optics: !args.no_optics,
        view: !args.exitance,
        pixel_area: !args.point_pixels,
        photosites: !args.demosaiced,
        motion: !args.no_motion_compensation,
        band_rows: args.band_rows,
        ..Compensation::default()
    };
    if let Some(rig) = &args.optics {
        let rig =
            crate::capture::rig::Rig::load(rig).with_context(|| format!("--optics {}", rig.display()))?;
        compensation.optics_from = Some(crate::fit::optics::RigOptics::of_rig(&rig));
    }
    if args.no_indirect {
        compensation.options.indirect = Indirect::Off;
    }
    if args.indirect_pool_mm.is_nan() || args.indirect_pool_mm < 0.0 || args.indirect_pool_mm.is_infinite() {
        bail!(
            "--indirect-pool-mm {}: give a radius of skin in mm, 0 or more (0: each pixel's own)",
            args.indirect_pool_mm
        );
    }
    compensation.indirect_pool_mm = args.indirect_pool_mm;
    compensation.options.domain = match args.match_mode {
        MatchMode::Profile => MatchDomain::Profile,
        MatchMode::Magnitudes => MatchDomain::Magnitudes { harmonics: usize::from(args.harmonics) },
        MatchMode::Ratio => MatchDomain::HarmonicRatio,
    };
    let bars = Bars::new(args.quiet);
    let model = crate::model::resolve(args.model, args.eta, &bars)?;
    let mut face = fit_capture(&args.capture, args.eta, model, &compensation, &bars)?;
    bars.stage("writing the face", 1);
    let write_start = Instant::now();
    let report = write_face(&args.out, &face, &args.capture)?;
    face.timings.push(("write maps and report".into(), write_start.elapsed().as_secs_f64()));
    bars.stage("", 0);
    let total = face.mask.len();
    let fitted = face.mask.iter().filter(|m| **m == Reason::Fitted).count();
    outln!(
        "{}: {} x {} pixels, {fitted} fitted ({:.1} %)",
        args.out.display(),
        face.width,
        face.height,
        100.0 * fitted as f64 / total.max(1) as f64
    );
    outln!("pixels per mask reason:");
    for reason in Reason::ALL {
        let n = face.mask.iter().filter(|m| **m == reason).count();
        if n > 0 {
            outln!("  {:20} {n:>9}", reason.name());
        }
    }
    let standard = &face.standard;
    let mut left_out = String::new();
    if standard.shadowed > 0 {
        left_out += &format!(
            "; {} left out in shadow (under {:.0} % of its lit level)",
            standard.shadowed,
            100.0 * crate::fit::hdr::SHADOWED
        );
    }
    if standard.saturated > 0 {
        left_out += &format!("; {} left out saturated at every exposure", standard.saturated);
    }
    outln!("reflectance standard: camera gain from {} pixels{left_out}", standard.lit);
    if let Some(m) = &face.motion {
        outln!("{}", motion_line(m));
    }
    outln!("median over fitted pixels (R, G, B):");
    for key in ["sigma_a", "sigma_s_prime", "ld", "rd"] {
        let s = &report["statistics"][key];
        let m = |c: &str| s[c]["median"].as_f64().map_or("-".to_string(), |v| format!("{v:.4}"));
        outln!("  {key:14} {:>9} {:>9} {:>9}", m("R"), m("G"), m("B"));
    }
    match &face.truth {
        Ok(t) => {
            outln!(
                "against the capture's ground truth ({} pixels), median relative error (R, G, B):",
                t.pixels
            );
            // No pixel fitted: no median (a dash, not NaN).
            let percent = |v: f64| {
                if v.is_finite() { format!("{:>8.2} %", 100.0 * v) } else { format!("{:>8} %", "-") }
            };
            for ((name, _), m) in crate::fit::truth::COMPARED.iter().zip(&t.median) {
                outln!("  {name:14} {} {} {}", percent(m[0]), percent(m[1]), percent(m[2]));
            }
        }
        Err(NotCompared::Lensed) => {
            outln!("ground truth not compared: the capture's camera has a lens model")
        }
        Err(NotCompared::NoTruth) => {}
    }
    outln!("time per stage:");
    let column = face.timings.iter().map(|(stage, _)| stage.chars().count()).max().unwrap_or(0).max(38);
    for (stage, seconds) in &face.timings {
        outln!("  {stage:column$} {seconds:8.2} s");
        if stage.starts_with("per-pixel fit") && face.stream_input_s > 0.0 {
            outln!(
                "    ({:.1}x the {:.3} s it takes to read its input once)",
                seconds / face.stream_input_s,
                face.stream_input_s
            );
        }
    }
    outln!("  {:column$} {:8.2} s", "total", start.elapsed().as_secs_f64());
    if let Some(peak) = crate::memory::peak_bytes() {
        outln!("peak memory: {} ({peak} bytes)", crate::memory::human(peak));
    }
    Ok(ExitCode::SUCCESS)
}

/// The summary's line on motion: how far the head moved, what was done about it.
fn motion_line(m: &crate::fit::MotionSummary) -> String {
    let Some(e) = &m.estimate else {
        return "motion: not estimated (fewer than two references, or too few pixels see them)".into();
    };
    let fit = e.steps.iter().skip(1).map(|s| s.rms_px).fold(0.0, f64::max);
    let found = format!(
        "motion: {} references, the head moved up to {:.2} mm (rigid-motion misfit at most {fit:.3} projector px)",
        e.steps.len(),
        e.largest_mm()
    );
    if m.compensated {
        format!(
            "{found}; stripes resampled by up to {:.2} px, {} pixels masked moved",
            m.largest_shift_px, m.moved
        )
    } else {
        format!("{found}; not compensated (--no-motion-compensation)")
    }
}
