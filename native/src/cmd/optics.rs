//! `dipolar optics`: convert between (sigma_a, sigma_s') and (rd, ld) per channel.

use crate::args::{Channels, json_number, parse_channels, same_length};
use anyhow::{Context, Result, bail};
use dipolar_core::Medium;
use std::process::ExitCode;

/// Convert optical coefficients to total diffuse reflectance and translucency, or back.
///
/// Give either --sigma-a with --sigma-s-prime, or --rd with --ld, one comma-separated
/// value per colour channel (any number of channels).
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar optics --sigma-a 0.032,0.17,0.48 --sigma-s-prime 0.74,0.88,1.01\n  \
    dipolar optics --rd 0.44,0.23,0.13 --ld 3.67,1.37,0.68 --eta 1.4 --json")]
pub struct Args {
    /// Absorption coefficient per channel, 1/mm (e.g. 0.032,0.17,0.48).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_channels, requires = "sigma_s_prime", conflicts_with_all = ["rd", "ld"])]
    sigma_a: Option<Channels>,
    /// Reduced scattering coefficient per channel, 1/mm.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_channels, requires = "sigma_a")]
    sigma_s_prime: Option<Channels>,
    /// Total diffuse reflectance per channel, in (0, 1).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_channels, requires = "ld")]
    rd: Option<Channels>,
    /// Translucency (diffuse mean free path) per channel, mm.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_channels, requires = "rd")]
    ld: Option<Channels>,
    /// Relative index of refraction (skin: 1.3 in Jensen's work, 1.4 elsewhere).
    #[arg(long, default_value_t = 1.3)]
    eta: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let media = media(args)?;
    if args.json {
        let channels: Vec<_> = media
            .iter()
            .map(|m| {
                serde_json::json!({
                    "sigma_a": json_number(m.sigma_a()),
                    "sigma_s_prime": json_number(m.sigma_s_prime()),
                    "alpha_prime": json_number(m.alpha_prime()),
                    "rd": json_number(m.rd()),
                    "ld": json_number(m.ld_mm()),
                })
            })
            .collect();
        outln!("{}", serde_json::json!({ "eta": args.eta, "channels": channels }));
    } else {
        let m0 = media[0];
        outln!("eta = {}  (Fdr = {:.6}, A = {:.6})", args.eta, m0.fdr(), m0.a());
        outln!(
            "{:>7}  {:>12}  {:>12}  {:>10}  {:>10}  {:>10}  {:>10}",
            "channel",
            "sigma_a/mm",
            "sigma_s'/mm",
            "alpha'",
            "rd",
            "ld/mm",
            "z_r/mm"
        );
        for (i, m) in media.iter().enumerate() {
            outln!(
                "{:>7}  {:>12.6}  {:>12.6}  {:>10.6}  {:>10.6}  {:>10.4}  {:>10.4}",
                channel_label(i, media.len()),
                m.sigma_a(),
                m.sigma_s_prime(),
                m.alpha_prime(),
                m.rd(),
                m.ld_mm(),
                m.z_r_mm()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn media(args: &Args) -> Result<Vec<Medium>> {
    let label = |i: usize, n: usize| channel_label(i, n);
    match (&args.sigma_a, &args.sigma_s_prime, &args.rd, &args.ld) {
        (Some(Channels(sa)), Some(Channels(ss)), None, None) => {
            same_length(("--sigma-a", sa), ("--sigma-s-prime", ss))?;
            sa.iter()
                .zip(ss)
                .enumerate()
                .map(|(i, (a, s))| {
                    Medium::from_coefficients(*a, *s, args.eta)
                        .with_context(|| format!("channel {}", label(i, sa.len())))
                })
                .collect()
        }
        (None, None, Some(Channels(rd)), Some(Channels(ld))) => {
            same_length(("--rd", rd), ("--ld", ld))?;
            rd.iter()
                .zip(ld)
                .enumerate()
                .map(|(i, (r, l))| {
                    Medium::from_rd_ld(*r, *l, args.eta)
                        .with_context(|| format!("channel {}", label(i, rd.len())))
                })
                .collect()
        }
        _ => bail!("give either --sigma-a and --sigma-s-prime, or --rd and --ld (see dipolar optics --help)"),
    }
}

/// `R`, `G`, `B` for three channels, else the index.
pub fn channel_label(i: usize, n: usize) -> String {
    if n == 3 { ["R", "G", "B"][i].to_string() } else { i.to_string() }
}
