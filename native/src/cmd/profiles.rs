//! `dipolar profiles`: synthesise stripe profiles of known media, as JSON lines that
//! `dipolar fit-profiles` reads (with the ground truth alongside).

use crate::args::{Channels, StripeArgs, parse_channels, same_length};
use crate::tables::channel_name;
use anyhow::{Context, Result, bail};
use dipolar_core::presets::{PRESETS, preset};
use dipolar_core::rng::XorShift;
use dipolar_core::synth::synthesize_profile;
use dipolar_core::{Channel, Medium};
use std::io::Write;
use std::process::ExitCode;

/// Synthesise the stripe profiles a flat patch of a known medium would show.
///
/// One JSON line per point and channel: {"rd", "pitch_mm", "profile": [P readings],
/// "column", "channel", "truth": {"sigma_a", "sigma_s_prime", "ld"}}. Readings are the
/// fraction of unit irradiance returned (real-space quadrature of the dipole line
/// response over each projector pixel), optionally with noise and indirect light.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar profiles --preset female-cheek --points 4 | dipolar fit-profiles --format table\n  \
    dipolar profiles --sigma-a 0.1 --sigma-s-prime 1.2 --noise 0.01 --omit-column\n  \
    dipolar profiles --list-presets")]
pub struct Args {
    /// A named coefficient set from docs/reference-values.md (see --list-presets).
    #[arg(long, conflicts_with_all = ["sigma_a", "sigma_s_prime"])]
    preset: Option<String>,
    /// Absorption per channel, 1/mm (three values are R, G, B).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_channels, requires = "sigma_s_prime")]
    sigma_a: Option<Channels>,
    /// Reduced scattering per channel, 1/mm.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_channels, requires = "sigma_a")]
    sigma_s_prime: Option<Channels>,
    /// Projector pixel footprint on the skin, mm.
    #[arg(long, default_value_t = 0.3)]
    pitch_mm: f64,
    /// Points per channel, at projector coordinates spread over one stripe period.
    #[arg(long, default_value_t = 1)]
    points: usize,
    /// Gaussian noise, standard deviation as a fraction of the peak reading.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Constant indirect light added to every reading, as a fraction of the mean reading.
    #[arg(long, default_value_t = 0.0)]
    indirect: f64,
    /// Seed of the noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Leave the projector coordinate out, so the fit must find the phase itself.
    #[arg(long)]
    omit_column: bool,
    /// Relative index of refraction.
    #[arg(long, default_value_t = 1.3)]
    eta: f64,
    /// Transport model: `dipole` or `mc` (the tabulated Monte Carlo walk).
    #[arg(long, value_enum, default_value_t = crate::model::ModelKind::Dipole)]
    model: crate::model::ModelKind,
    #[command(flatten)]
    stripes: StripeArgs,
    /// List the presets and exit.
    #[arg(long)]
    list_presets: bool,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    if args.list_presets {
        for p in PRESETS {
            outln!("{:<16} {:<30} sigma_a {:?}  sigma_s' {:?}", p.name, p.source, p.sigma_a, p.sigma_s_prime);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let (sigma_a, sigma_s_prime) = match (&args.preset, &args.sigma_a, &args.sigma_s_prime) {
        (Some(name), None, None) => {
            let p = preset(name)
                .with_context(|| format!("unknown preset '{name}' (see dipolar profiles --list-presets)"))?;
            (p.sigma_a.to_vec(), p.sigma_s_prime.to_vec())
        }
        (None, Some(Channels(a)), Some(Channels(s))) => {
            same_length(("--sigma-a", a), ("--sigma-s-prime", s))?;
            (a.clone(), s.clone())
        }
        _ => bail!("give --preset NAME or --sigma-a with --sigma-s-prime (see dipolar profiles --help)"),
    };
    if !(args.noise >= 0.0 && args.noise.is_finite() && args.indirect >= 0.0 && args.indirect.is_finite()) {
        bail!("--noise and --indirect must be finite and >= 0");
    }
    if args.points == 0 || args.points > 1_000_000 {
        bail!("--points must be between 1 and 1000000");
    }
    let stripes = args.stripes.pattern()?;
    let model = crate::model::resolve(args.model, args.eta, &())?;
    let period = f64::from(stripes.period_px());
    let mut rng = XorShift::new(args.seed);
    let mut out = std::io::stdout().lock();
    for (c, (a, s)) in sigma_a.iter().zip(&sigma_s_prime).enumerate() {
        let medium =
            Medium::from_coefficients_in(model, *a, *s, args.eta).with_context(|| format!("channel {c}"))?;
        for i in 0..args.points {
            let column = (i as f64 + 0.25) * period / args.points as f64;
            let mut profile =
                synthesize_profile(&medium, &stripes, column, args.pitch_mm).context("--pitch-mm")?;
            let mean = profile.iter().sum::<f64>() / period;
            let peak = profile.iter().cloned().fold(0.0, f64::max);
            for v in &mut profile {
                *v += args.indirect * mean + args.noise * peak * rng.gaussian();
            }
            let mut line = serde_json::json!({
                "rd": medium.rd(),
                "pitch_mm": args.pitch_mm,
                "profile": profile,
                "truth": {"sigma_a": a, "sigma_s_prime": s, "ld": medium.ld_mm()},
            });
            if !args.omit_column {
                line["column"] = column.into();
            }
            if sigma_a.len() == 3 {
                line["channel"] = channel_name([Channel::R, Channel::G, Channel::B][c]).into();
            }
            writeln!(out, "{line}")?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
