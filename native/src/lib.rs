//! `dipolar`: capture how light moves inside skin, fit it, and show it.
//!
//! Each subcommand lives in its own module under `cmd/`; they share the table
//! building in `tables` and the argument parsers in `args`. The crate is a library
//! with a one-line binary (`main.rs`) so that benchmarks can reach the stages of the
//! pipeline ([`mod@bench`]); its modules are private: it is not a published API.

#![cfg_attr(
    test,
    expect(clippy::disallowed_methods, reason = "tests write their fixtures (and broken files) directly")
)]

/// `println!` that returns an I/O error instead of panicking (`dipolar ... | head`
/// closes the pipe early; `main` then ends quietly). Use inside functions returning
/// `anyhow::Result`.
macro_rules! outln {
    ($($arg:tt)*) => {
        std::io::Write::write_fmt(&mut std::io::stdout(), format_args!("{}\n", format_args!($($arg)*)))?
    };
}

mod args;
#[cfg_attr(
    all(not(feature = "camera"), not(test)),
    expect(dead_code, reason = "`dipolar calibrate` needs the `camera` feature (its tests run without)")
)]
mod calibrate;
mod capture;
mod cmd;
mod exit;
mod files;
mod fit;
mod imageio;
mod memory;
mod model;
mod page;
mod page_files;
mod progress;
mod render;
mod report;
mod scene;
mod sim;
mod tables;

pub mod bench;
pub mod fuzz;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "dipolar",
    version,
    about = "Estimate and show how light scatters inside skin (dipole diffusion model)",
    long_about = "Estimate and show how light scatters inside skin.\n\n\
        Dipolar implements the stripe-pattern method of Tariq et al. (2006): a projector shows \
        shifted stripes, a camera records each point's scattering profile, and a lookup table \
        built from the dipole diffusion model turns profile and reflectance into absorption \
        (sigma_a) and reduced scattering (sigma_s') per colour channel.\n\n\
        Units: lengths in mm, coefficients in 1/mm, projector coordinates in pixels.",
    after_help = "Examples:\n  \
        dipolar optics --sigma-a 0.032,0.17,0.48 --sigma-s-prime 0.74,0.88,1.01\n  \
        dipolar profiles --preset female-cheek --pitch-mm 0.3 | dipolar fit-profiles\n  \
        dipolar patterns --projector 1024x768 --out patterns\n  \
        dipolar simulate examples/scenes/default.toml --out capture\n  \
        dipolar fit capture --out face\n  \
        dipolar render face --lights examples/lights/stripes-and-spots.toml --out relit.png\n\n\
        Exit codes: 0 success, 1 bad input, 2 bad command line, 3 some input lines failed."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Optics(cmd::optics::Args),
    Patterns(cmd::patterns::Args),
    Profiles(cmd::profiles::Args),
    Scene(cmd::scene::Args),
    Simulate(cmd::simulate::Args),
    Check(cmd::check::Args),
    #[cfg(feature = "camera")]
    Calibrate(cmd::calibrate::Args),
    #[cfg(feature = "camera")]
    Cameras(cmd::cameras::Args),
    #[cfg(feature = "camera")]
    Capture(cmd::capture::Args),
    #[cfg(feature = "camera")]
    Project(cmd::project::Args),
    #[cfg(feature = "camera")]
    Scan(cmd::scan::Args),
    Fit(cmd::fit::Args),
    FitProfiles(cmd::fit_profiles::Args),
    Sog(cmd::sog::Args),
    McTable(cmd::mc_table::Args),
    MeasureOptics(cmd::measure_optics::Args),
    Render(cmd::render::Args),
    View(cmd::view::Args),
    Site(cmd::site::Args),
    Report(report::Args),
    Stages(cmd::stages::Args),
}

/// Parses the command line and runs the subcommand: the whole `dipolar` program
/// (`main.rs` only calls this). Errors are reported here, once, with their context.
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Optics(a) => cmd::optics::run(&a),
        Command::Patterns(a) => cmd::patterns::run(&a),
        Command::Profiles(a) => cmd::profiles::run(&a),
        Command::Scene(a) => cmd::scene::run(&a),
        Command::Simulate(a) => cmd::simulate::run(&a),
        Command::Check(a) => cmd::check::run(&a),
        #[cfg(feature = "camera")]
        Command::Calibrate(a) => cmd::calibrate::run(&a),
        #[cfg(feature = "camera")]
        Command::Cameras(a) => cmd::cameras::run(&a),
        #[cfg(feature = "camera")]
        Command::Capture(a) => cmd::capture::run(&a),
        #[cfg(feature = "camera")]
        Command::Project(a) => cmd::project::run(&a),
        #[cfg(feature = "camera")]
        Command::Scan(a) => cmd::scan::run(&a),
        Command::Fit(a) => cmd::fit::run(&a),
        Command::FitProfiles(a) => cmd::fit_profiles::run(&a),
        Command::Sog(a) => cmd::sog::run(&a),
        Command::McTable(a) => cmd::mc_table::run(&a),
        Command::MeasureOptics(a) => cmd::measure_optics::run(&a),
        Command::Render(a) => cmd::render::run(&a),
        Command::View(a) => cmd::view::run(&a),
        Command::Site(a) => cmd::site::run(&a),
        Command::Report(a) => report::run(&a),
        Command::Stages(a) => cmd::stages::run(&a),
    };
    match result {
        Ok(code) => code,
        // The reader went away (e.g. `| head`): nothing is wrong with the work.
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(exit::INPUT)
        }
    }
}
