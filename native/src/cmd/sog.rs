//! `dipolar sog`: sum-of-Gaussians weights for a medium, as the real-time renderer uses.

use crate::args::{Channels, parse_channels, same_length};
use crate::cmd::optics::channel_label;
use anyhow::{Context, Result};
use dipolar_core::Medium;
use dipolar_core::sog::{GaussianBasis, fit_sum_of_gaussians};
use std::process::ExitCode;

/// Fit non-negative weights of shared Gaussians to the dipole's radial profile Rd(r).
///
/// The default basis is d'Eon and Luebke's six skin variances plus a wider one (30 mm^2).
#[derive(clap::Args, Debug)]
#[command(after_help = "Example:\n  dipolar sog --sigma-a 0.032,0.17,0.48 --sigma-s-prime 0.74,0.88,1.01")]
pub struct Args {
    /// Absorption coefficient per channel, 1/mm.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_channels)]
    sigma_a: Channels,
    /// Reduced scattering coefficient per channel, 1/mm.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_channels)]
    sigma_s_prime: Channels,
    /// Gaussian variances in mm^2, increasing (default: the skin basis).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_channels)]
    variances: Option<Channels>,
    /// Relative index of refraction.
    #[arg(long, default_value_t = 1.3)]
    eta: f64,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let (Channels(sigma_a), Channels(sigma_s_prime)) = (&args.sigma_a, &args.sigma_s_prime);
    same_length(("--sigma-a", sigma_a), ("--sigma-s-prime", sigma_s_prime))?;
    let basis = match &args.variances {
        Some(Channels(v)) => GaussianBasis::new(v.clone()).context("--variances")?,
        None => GaussianBasis::skin(),
    };
    let mut header = format!("{:>7}", "channel");
    for v in basis.variances_mm2() {
        header += &format!("  {:>9}", format!("v={v}"));
    }
    outln!("{header}  {:>9}  {:>9}", "L2 err", "Rd err");
    let n = sigma_a.len();
    for (i, (a, s)) in sigma_a.iter().zip(sigma_s_prime).enumerate() {
        let m = Medium::from_coefficients(*a, *s, args.eta)
            .with_context(|| format!("channel {}", channel_label(i, n)))?;
        let fit = fit_sum_of_gaussians(&m, &basis);
        let mut line = format!("{:>7}", channel_label(i, n));
        for w in &fit.weights {
            line += &format!("  {w:>9.5}");
        }
        outln!("{line}  {:>8.3}%  {:>+8.3}%", 100.0 * fit.rel_l2_error, 100.0 * fit.total_rel_error);
    }
    Ok(ExitCode::SUCCESS)
}
