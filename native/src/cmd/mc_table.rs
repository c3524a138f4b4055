//! `dipolar mc-table`: walk the Monte Carlo transport table (white Monte Carlo, one eta).

use crate::files::write_atomic;
use crate::model::{SEED, generate};
use crate::progress::Bars;
use anyhow::{Result, ensure};
use dipolar_core::Medium;
use dipolar_core::transport::walk::WalkSpec;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Walk photons through a non-absorbing half-space and tabulate where and after how long
/// they leave: the Monte Carlo transport model behind `--model mc`.
///
/// Photons enter at normal incidence, scatter isotropically (the similarity relation),
/// meet a refractive boundary with exact Fresnel reflection, and are tallied by exit
/// radius and exit direction (--views bands of cos^2 outside: what cameras at
/// different angles record) for 166 albedos at once (absorption as exp(-sigma_a L)). The table for eta 1.3
/// ships with Dipolar (shared/data/mc-eta1.3.mct, 4 million photons); other eta are
/// walked on first use and cached. Format: docs/mc-table-format.md.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar mc-table --out shared/data/mc-eta1.3.mct --photons 4000000   (the shipped table)\n  \
    dipolar mc-table --eta 1.4 --photons 200000 --out /tmp/eta1.4.mct")]
pub struct Args {
    /// Output file (written to a temporary name, then renamed).
    #[arg(long)]
    out: PathBuf,
    /// Photons to walk: the standard error of Rd_total falls as 1/sqrt(photons)
    /// (about 2e-4 at Rd = 0.44 with 4 million).
    #[arg(long, default_value_t = 4_000_000)]
    photons: u64,
    /// Relative index of refraction of the boundary.
    #[arg(long, default_value_t = 1.3)]
    eta: f64,
    /// Seed of the generator (batches of 10 000 photons get independent streams).
    #[arg(long, default_value_t = SEED)]
    seed: u64,
    /// Bands of the exit direction, uniform in cos^2 outside: what cameras at different
    /// angles record (1: the exitance alone, as format version 1 held).
    #[arg(long, default_value_t = dipolar_core::transport::walk::STANDARD_VIEWS)]
    views: usize,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let spec = WalkSpec { views: args.views, ..WalkSpec::standard(args.eta) };
    ensure!(
        (1..=dipolar_core::transport::walk::MAX_VIEWS).contains(&args.views),
        "--views {}: 1 to {} bands",
        args.views,
        dipolar_core::transport::walk::MAX_VIEWS
    );
    ensure!(spec.is_valid(), "--eta {}: the walk needs 1 <= eta <= 3", args.eta);
    ensure!(args.photons >= 1000, "--photons {}: walk at least 1000", args.photons);
    let start = Instant::now();
    let table = generate(spec, args.photons, args.seed, &Bars::new(false));
    let seconds = start.elapsed().as_secs_f64();
    let bytes = table.to_bytes();
    write_atomic(&args.out, &bytes)?;
    outln!(
        "{} photons in {seconds:.1} s ({:.2} us/photon), eta {}: {} ({} bytes)",
        args.photons,
        1e6 * seconds / args.photons as f64,
        args.eta,
        args.out.display(),
        bytes.len()
    );
    outln!("{:>8} {:>10} {:>14} {:>10}", "alpha'", "Rd_total", "std err", "dipole");
    for alpha in [0.99f64, 0.95, 0.9, 0.8, 0.65, 0.5, 0.3] {
        let u = (3.0 * (1.0 - alpha)).sqrt();
        let dipole = Medium::from_coefficients(1.0 - alpha, alpha, args.eta)?.rd();
        outln!("{alpha:>8} {:>10.5} {:>14.2e} {dipole:>10.5}", table.rd_total(u), table.rd_total_std_err(u));
    }
    // What a camera records from each angle, against a Lambertian exit of the same
    // exitance (1 everywhere): the exit bands' angular distribution.
    let angles = [0.0f64, 30.0, 50.0, 70.0];
    let toward: Vec<_> = angles.iter().filter_map(|deg| table.toward(deg.to_radians().cos())).collect();
    if toward.len() == angles.len() {
        outln!("\nwhat a camera records from theta to the normal, over the exitance (1: Lambertian):");
        let header: Vec<String> = angles.iter().map(|deg| format!("{:>8}", format!("{deg} deg"))).collect();
        outln!("{:>8} {}", "alpha'", header.join(" "));
        for alpha in [0.99f64, 0.9, 0.65, 0.3] {
            let u = (3.0 * (1.0 - alpha)).sqrt();
            let ratios: Vec<String> =
                toward.iter().map(|t| format!("{:>8.3}", t.rd_total(u) / table.rd_total(u))).collect();
            outln!("{alpha:>8} {}", ratios.join(" "));
        }
    }
    Ok(ExitCode::SUCCESS)
}
