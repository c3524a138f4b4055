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
    dipolar simulate examples/scenes/default.toml --out big --camera-resolution 2700x1700\n  \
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
    /// The camera's resolution instead of the scene's, WIDTHxHEIGHT (the same field of
    /// view, so smaller or larger pixels): a quick preview, or the published 2700x1700 of
    /// a scene made at 640x480. The capture's manifest records the resolution it has.
    #[arg(long, value_name = "WxH", value_parser = parse_resolution)]
    camera_resolution: Option<[u32; 2]>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

fn parse_resolution(s: &str) -> Result<[u32; 2], String> {
    let bad = || format!("'{s}': WIDTHxHEIGHT, each 2 to 16384 pixels (for example 2700x1700)");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
    if !(2..=16384).contains(&w) || !(2..=16384).contains(&h) {
        return Err(bad());
    }
    Ok([w, h])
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
    let mut loaded = scene::load(&args.scene)?;
    if let Some(resolution) = args.camera_resolution {
        loaded.scene.camera.resolution = resolution;
    }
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
    if let Some(peak) = crate::memory::peak_bytes() {
        outln!("peak memory: {} ({peak} bytes)", crate::memory::human(peak));
    }
    outln!("work per effect:");
    for (what, count) in &sim.work {
        outln!("  {what:52} {count:>12}");
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_resolutions_are_width_by_height_within_bounds() {
        assert_eq!(parse_resolution("2700x1700"), Ok([2700, 1700]));
        assert_eq!(parse_resolution("640X480"), Ok([640, 480]));
        for bad in ["2700", "x", "0x480", "640x1", "99999x2", "640x-4", "axb", "640x480x3"] {
            assert!(parse_resolution(bad).is_err(), "{bad}");
        }
    }
}
