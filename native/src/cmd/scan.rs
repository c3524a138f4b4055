//! `dipolar scan`: the whole job in one command: capture, fit, bundle, and the viewer.

use anyhow::{Result, bail};
use std::path::PathBuf;
use std::process::ExitCode;

/// Capture (as `dipolar capture`), fit the capture into a face directory with its
/// `face.glb` bundle (as `dipolar fit`, default settings), then serve it with the viewer
/// and print the link (as `dipolar view`; `--no-view` stops after the bundle).
#[derive(clap::Args, Debug)]
#[group(id = "scan_options")] // not "Args", which the flattened capture options use
#[command(after_help = "Examples:\n  \
    dipolar scan --camera 127.0.0.1 --rig rig.json --projector HDMI-1 --out capture --face face\n  \
    dipolar scan --resume capture --camera 127.0.0.1 --projector HDMI-1 --face face --no-view")]
pub struct Args {
    #[command(flatten)]
    capture: super::capture::Args,
    /// The face directory to write (maps, face.glb, report.json).
    #[arg(long, value_name = "DIR")]
    face: PathBuf,
    /// Do not start the viewer at the end.
    #[arg(long)]
    no_view: bool,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let Some(capture) = args.capture.directory().map(PathBuf::from) else {
        bail!("give --out DIR (or --resume DIR) for the capture");
    };
    if capture == args.face {
        bail!("--face {}: give the face a directory of its own, not the capture's", args.face.display());
    }
    let code = super::capture::run(&args.capture)?;
    if code != ExitCode::SUCCESS {
        return Ok(code);
    }
    let code =
        super::fit::run(&super::fit::Args::defaults(capture, args.face.clone(), args.capture.quiet()))?;
    if code != ExitCode::SUCCESS || args.no_view {
        outln!("view it: dipolar view {}", args.face.display());
        return Ok(code);
    }
    super::view::run(&super::view::Args::new(args.face.clone()))
}
