//! `dipolar simulate`: render a scene's capture with the virtual rig and write it as a
//! capture directory (`docs/capture-format.md`) with ground truth.

use crate::capture;
use crate::progress::Bars;
use crate::progress::Progress;
use crate::scene;
use crate::sim::run::{Options, simulate};
use crate::sim::subsurface::Accuracy;
use anyhow::{Result, bail};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Simulate what the camera records of a scene under the projector's patterns, and
/// write it as a capture directory with ground truth (`truth/*.exr`).
///
/// Only the effects the scene declares (its effects table) are computed; the summary
/// gives the time and the work of each. The directory is what `dipolar fit` reads
/// (docs/capture-format.md); its manifest, written last, checksums every file.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar simulate examples/scenes/default.toml --out capture\n  \
    dipolar simulate examples/scenes/no-effects.toml --out plain\n  \
    dipolar simulate examples/scenes/flat-slab.toml --out slab --theta 0.15\n  \
    dipolar check capture")]
pub struct Args {
    /// The scene file (TOML, docs/scene-format.md).
    scene: PathBuf,
    /// Output directory (created if missing; an earlier capture there is replaced).
    #[arg(long)]
    out: PathBuf,
    /// Accuracy of the subsurface sum: a patch of light is taken whole when its size is
    /// below THETA times its distance and the diffusion length. Smaller is slower and
    /// more accurate (0.3: profiles within ~0.4 % of the flat-slab reference).
    #[arg(long, default_value_t = 0.3, value_parser = parse_theta)]
    theta: f64,
    /// Rays per camera pixel side for direct light at each pixel's footprint (used
    /// without subsurface scattering and for the specular leak).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=16))]
    supersample: u32,
    /// Encoding of frames that clip at full scale (a scene with `effects.saturation`;
    /// the others are float EXR): ppm decodes at disk speed, png takes less disk.
    #[arg(long, value_enum, default_value_t)]
    frames: crate::args::Frames,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

fn parse_theta(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 2.0 => Ok(v),
        _ => Err(format!("'{s}': a number in (0, 2]")),
    }
}

pub fn run(args: &Args) -> Result<ExitCode> {
    if args.out.is_file() {
        bail!("--out {}: is a file; give a directory", args.out.display());
    }
    let start = Instant::now();
    let loaded = scene::load(&args.scene)?;
    let mesh = loaded.load_mesh()?;
    let options = Options {
        supersample: args.supersample,
        accuracy: Accuracy { theta: args.theta, ..Accuracy::default() },
    };
    let bars = Bars::new(args.quiet);
    let mut sim = simulate(&loaded, &mesh, &options, &bars);
    let manifest = capture::write::write_simulated_as(
        &args.out,
        &args.scene,
        &loaded,
        &mut sim,
        args.frames.encoding(),
        &bars,
    )?;
    bars.stage("", 0);
    let s = &loaded.scene;
    let on: Vec<&str> = s.effects.list().iter().filter(|(_, on)| *on).map(|(e, _)| *e).collect();
    outln!(
        "{}: {} x {} camera, {} patterns x {} exposures = {} frames (+{} of the reflectance standard)",
        args.out.display(),
        s.camera.resolution[0],
        s.camera.resolution[1],
        sim.images.len(),
        s.capture.exposures.len(),
        manifest.frames.len(),
        manifest.standard_frames.len()
    );
    outln!("effects: {}", if on.is_empty() { "none".to_string() } else { on.join(", ") });
    outln!("time per stage:");
    for (stage, seconds) in &sim.timings {
        outln!("  {stage:38} {seconds:8.2} s");
    }
    outln!("  {:38} {:8.2} s", "total (with loading)", start.elapsed().as_secs_f64());
    outln!("work per effect:");
    for (what, count) in &sim.work {
        outln!("  {what:52} {count:>12}");
    }
    Ok(ExitCode::SUCCESS)
}
