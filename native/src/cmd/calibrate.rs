//! `dipolar calibrate`: camera and projector calibration from views of a checkerboard,
//! written as a rig file (`dipolar-rig/4`) for `dipolar capture --rig`.

use super::capture::{AravisCamera, Terminal};
use crate::calibrate::session::{self, Board};
use crate::capture::projector::{Headless, Projector};
use crate::capture::window::Window;
use crate::files::write_atomic;
use anyhow::{Context, Result, bail};
use dipolar_camera::{Settings, Trigger};
use dipolar_core::sequence::SequenceSpec;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Calibrate the rig: camera intrinsics with lens distortion from checkerboard views,
/// projector intrinsics and the camera-projector pose from the Gray codes seen on the
/// same boards (local homographies around each corner), reprojection errors reported,
/// the result written as a rig file.
///
/// Print a checkerboard (sides of different parity, e.g. 10 x 7 squares = 9 x 6 inner
/// corners), glue it flat, and hold it in front of the rig at a different tilt for each
/// view (the prompt says when); the last view is where the reflectance standard will
/// stand. The rig file's world frame is the camera's view space. Each device's lens
/// (Brown-Conrady `k1, k2, p1, p2`; `k3` held at 0) and its focal lengths across and
/// down are estimated, reported (with the largest shift the lens makes in its image)
/// and written into the rig file, which captures embed and the fit undoes.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar calibrate --camera 127.0.0.1 --projector HDMI-1 --board 9x6 --square-mm 25 --out rig.json\n  \
    dipolar calibrate --camera 127.0.0.1 --projector headless --patterns patterns --views 10 --out rig.json")]
pub struct Args {
    /// Camera id or address (the first one found if left out).
    #[arg(long)]
    camera: Option<String>,
    /// Monitor by name or index, or `headless` (with --patterns).
    #[arg(long, default_value = "0")]
    projector: String,
    /// Pattern images from `dipolar patterns` (headless projector; with Gray-code rows).
    #[arg(long, value_name = "DIR")]
    patterns: Option<PathBuf>,
    /// Headless projector: settle time after each cue, ms.
    #[arg(long, default_value_t = 150)]
    settle_ms: u64,
    /// Inner corners of the board, COLSxROWS.
    #[arg(long, default_value = "9x6", value_parser = parse_board)]
    board: (usize, usize),
    /// Side of a square, mm.
    #[arg(long, default_value_t = 25.0)]
    square_mm: f64,
    /// Views of the board.
    #[arg(long, default_value_t = 8)]
    views: usize,
    /// Exposure time, µs.
    #[arg(long, default_value_t = 10000.0)]
    exposure_us: f64,
    /// Sensor region X,Y,WIDTH,HEIGHT, pixels (the one captures will use).
    #[arg(long, value_parser = crate::args::parse_region)]
    region: Option<[u32; 4]>,
    /// GenICam pixel format.
    #[arg(long)]
    pixel_format: Option<String>,
    /// Projector latency, ms (time from a pattern on screen to a frame that sees it).
    #[arg(long, default_value_t = 150)]
    latency_ms: u64,
    /// Reflectance of the white standard the captures will use.
    #[arg(long, default_value_t = 0.99)]
    reflectance_standard: f64,
    /// Do not wait for Enter before each view.
    #[arg(long)]
    no_prompt: bool,
    /// The rig file to write.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
}

fn parse_board(s: &str) -> Result<(usize, usize), String> {
    let err = || format!("'{s}': inner corners COLSxROWS, e.g. 9x6 (each 3 to 64)");
    let (c, r) = s.split_once(['x', 'X']).ok_or_else(err)?;
    let (c, r): (usize, usize) = (c.trim().parse().map_err(|_| err())?, r.trim().parse().map_err(|_| err())?);
    if !(3..=64).contains(&c) || !(3..=64).contains(&r) {
        return Err(err());
    }
    Ok((c, r))
}

pub fn run(args: &Args) -> Result<ExitCode> {
    if !(args.square_mm.is_finite() && args.square_mm > 0.0) {
        bail!("--square-mm {}: must be > 0", args.square_mm);
    }
    if !(args.reflectance_standard > 0.0 && args.reflectance_standard <= 1.0) {
        bail!("--reflectance-standard {}: in (0, 1]", args.reflectance_standard);
    }
    let stripes = dipolar_core::StripePattern::new(8, 32, dipolar_core::Orientation::Vertical)?;
    let spec = |[w, h]: [u32; 2]| SequenceSpec {
        width_px: w,
        height_px: h,
        stripes,
        gray_columns: true,
        gray_rows: true,
        references_every: 0,
    };
    let (mut projector, sequence): (Box<dyn Projector>, SequenceSpec) = match args.projector.as_str() {
        "headless" => {
            let dir = args.patterns.as_ref().context("--projector headless needs --patterns DIR")?;
            let sequence = crate::capture::projector::pattern_directory_sequence(dir)?;
            if !(sequence.gray_columns && sequence.gray_rows) {
                bail!(
                    "{}: calibration needs the Gray codes of the rows and of the columns (write the patterns without --no-gray-rows)",
                    dir.display()
                );
            }
            let headless = Headless::new(
                dir,
                &sequence,
                Duration::from_millis(args.settle_ms),
                Box::new(std::io::stdout()),
            )?;
            (Box::new(headless), sequence)
        }
        monitor => {
            let window = Window::open(monitor, |size| Ok(spec(size)))?;
            let sequence = *window.sequence();
            (Box::new(window), sequence)
        }
    };
    let settings = Settings {
        pixel_format: args.pixel_format.clone(),
        region: args.region,
        trigger: Trigger::Software,
        frame_timeout: Duration::from_secs(2),
        ..Settings::default()
    };
    let mut camera = AravisCamera::open(args.camera.as_deref(), &settings)?;
    let board = Board { cols: args.board.0, rows: args.board.1, square_mm: args.square_mm };
    let solved = session::run(
        &mut camera,
        projector.as_mut(),
        &mut Terminal { prompt: !args.no_prompt },
        &sequence,
        &board,
        args.views,
        args.exposure_us,
        Duration::from_millis(args.latency_ms),
        args.reflectance_standard,
    )?;
    let (c, p) = (&solved.camera, &solved.projector);
    eprintln!(
        "camera: f {:.1} x {:.1} px, centre ({:.1}, {:.1}), k1 {:.4} k2 {:.4} p1 {:.5} p2 {:.5}; reprojection rms {:.3} px (per view {})",
        c.intrinsics.fx,
        c.intrinsics.fy,
        c.intrinsics.cx,
        c.intrinsics.cy,
        c.intrinsics.distortion[0],
        c.intrinsics.distortion[1],
        c.intrinsics.distortion[2],
        c.intrinsics.distortion[3],
        c.rms_px,
        c.view_rms_px.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(" ")
    );
    eprintln!(
        "projector: f {:.1} x {:.1} px, centre ({:.1}, {:.1}); reprojection rms {:.3} px (per view {})",
        p.intrinsics.fx,
        p.intrinsics.fy,
        p.intrinsics.cx,
        p.intrinsics.cy,
        p.rms_px,
        p.view_rms_px.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(" ")
    );
    let t = solved.pose.translation;
    eprintln!(
        "projector from camera: {:.1} mm away, turned {:.2} deg",
        t.norm(),
        solved.pose.rotation.angle().to_degrees()
    );
    let (dc, dp) = solved.distortion_px;
    eprintln!(
        "lens distortion shifts pixels by up to {dc:.1} px (camera) and {dp:.1} px (projector); \
         the rig file records it and the fit undoes it"
    );
    let json = serde_json::to_string_pretty(&solved.rig)?;
    write_atomic(&args.out, format!("{json}\n").as_bytes())?;
    outln!("{}", args.out.display());
    Ok(ExitCode::SUCCESS)
}
