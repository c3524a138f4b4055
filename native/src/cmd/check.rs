//! `dipolar check`: validate a capture directory against its documented format.

use crate::capture;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

/// Check a capture directory (docs/capture-format.md): the manifest's version and
/// fields, the frame list against the pattern sequence, and every file's checksum,
/// encoding and size. Exit code 0 when valid, 1 with the first problem otherwise.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example:\n  dipolar simulate examples/scenes/default.toml --out capture && dipolar check capture"
)]
pub struct Args {
    /// The capture directory (holding capture.json).
    dir: PathBuf,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let m = capture::validate(&args.dir)?;
    outln!(
        "{}: valid {} capture ({}), {} frames + {} standard, {} truth maps",
        args.dir.display(),
        m.format,
        m.source.kind,
        m.frames.len(),
        m.standard_frames.len(),
        m.truth.len()
    );
    Ok(ExitCode::SUCCESS)
}
