//! `dipolar capture`: record a capture directory with a GenICam camera and a
//! projector (the reflectance standard, then the whole sequence), resumable.

use crate::args::StripeArgs;
use crate::capture::Patterns;
use crate::capture::journal::Journal;
use crate::capture::projector::{Headless, Projector};
use crate::capture::rig::Rig;
use crate::capture::session::{self, Operator, Plan, RawFrame};
use crate::progress::Bars;
use anyhow::{Context, Result, bail};
use dipolar_camera::{CameraError, Settings, Trigger};
use std::io::BufRead;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The published capture time of the whole sequence (Tariq et al. 2006, section 5).
const PUBLISHED_S: f64 = 18.0;

/// Record a capture: the reflectance standard, then every pattern of the sequence at
/// every exposure, through a GenICam camera (aravis).
///
/// Frames land in the capture directory format (docs/capture-format.md), each written
/// under a temporary name and renamed; the journal `capture.partial.json` lists what
/// has landed, so a crash or an unplugged camera loses at most the pattern in flight
/// and `--resume DIR` records the rest. `capture.json` appears when the capture is
/// complete. A camera without colour records each pattern under the projector's red,
/// green and blue primaries in turn.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar cameras\n  \
    dipolar patterns --projector 1024x768 --out patterns\n  \
    dipolar capture --camera 127.0.0.1 --rig rig.json --projector headless --patterns patterns --out capture\n  \
    dipolar capture --resume capture --camera 127.0.0.1 --projector headless --patterns patterns\n  \
    dipolar capture --projector-list\n  \
    dipolar capture --camera 127.0.0.1 --rig rig.json --projector HDMI-1 --out capture\n\n\
    The rig file (dipolar-rig/4) is the calibration; `dipolar scene SCENE --rig rig.json` writes a\n\
    simulated rig's. With --projector headless, each pattern is announced on stdout as\n\
    `show FILE [red|green|blue]` for the software that drives the projector.")]
pub struct Args {
    /// Camera id or address (`dipolar cameras` lists them); the first one found if left out.
    #[arg(long)]
    camera: Option<String>,
    /// The projector: a monitor by name or index (`--projector-list`), on which a
    /// borderless fullscreen window shows the patterns vsync-locked; or `headless`
    /// (patterns shown by other software, cued on stdout).
    #[arg(long, default_value = "0")]
    projector: String,
    /// List the monitors (name, index, size, refresh rate) and exit.
    #[arg(long)]
    projector_list: bool,
    /// Pattern images from `dipolar patterns` (headless projector).
    #[arg(long, value_name = "DIR")]
    patterns: Option<PathBuf>,
    /// Headless projector: time the other software needs to show a cued pattern, ms.
    #[arg(long, default_value_t = 150)]
    settle_ms: u64,
    /// New capture directory.
    #[arg(long, value_name = "DIR", required_unless_present_any = ["resume", "projector_list"], conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Finish an interrupted capture (its settings come from its journal).
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// The rig's calibration (dipolar-rig/4 JSON), for a new capture.
    #[arg(long, value_name = "FILE", required_unless_present_any = ["resume", "projector_list"])]
    rig: Option<PathBuf>,
    #[command(flatten)]
    stripes: StripeArgs,
    /// Leave out the Gray codes of the rows.
    #[arg(long)]
    no_gray_rows: bool,
    #[command(flatten)]
    references: crate::args::ReferenceArgs,
    /// Exposure time of the shortest exposure, µs.
    #[arg(long, default_value_t = 10000.0)]
    exposure_us: f64,
    /// Exposures per pattern (HDR bracketing).
    #[arg(long, default_value_t = 2)]
    brackets: u32,
    /// Ratio between successive exposures.
    #[arg(long, default_value_t = 4.0)]
    bracket_ratio: f64,
    /// GenICam pixel format (default: the first offered of Mono16, Bayer..16, Mono12, Bayer..12,
    /// Mono10, Bayer..10, Bayer..8, RGB8, Mono8; a Bayer mosaic is demosaiced by Malvar-He-Cutler).
    #[arg(long)]
    pixel_format: Option<String>,
    /// Sensor region X,Y,WIDTH,HEIGHT, pixels (must match the rig's camera resolution).
    #[arg(long, value_parser = crate::args::parse_region)]
    region: Option<[u32; 4]>,
    /// Gain, in the camera's unit.
    #[arg(long)]
    gain: Option<f64>,
    /// Frame rate cap, Hz (cameras that pace triggered frames by `AcquisitionFrameRate`).
    #[arg(long)]
    frame_rate: Option<f64>,
    /// `software`, or a hardware trigger line such as `Line0`.
    #[arg(long, default_value = "software")]
    trigger: String,
    /// How long to wait for a frame beyond its exposure, ms.
    #[arg(long, default_value_t = 2000)]
    frame_timeout_ms: u64,
    /// Projector latency, ms (skips the black-to-white measurement).
    #[arg(long)]
    latency_ms: Option<u64>,
    /// Do not wait for Enter before the standard and before the sequence.
    #[arg(long)]
    no_prompt: bool,
    /// Encoding of the frames: ppm (16-bit binary PPM) decodes at disk speed, png
    /// (16-bit PNG) takes about a sixth less disk and twice as long to read.
    #[arg(long, value_enum, default_value_t)]
    frames: crate::args::Frames,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
}

/// Prompts on the terminal (Enter to go on).
pub(crate) struct Terminal {
    pub(crate) prompt: bool,
}

impl Operator for Terminal {
    fn ready(&mut self, message: &str) -> Result<()> {
        eprintln!("{message}");
        if self.prompt {
            eprint!("Press Enter when ready (Ctrl-C aborts; --resume continues later) ");
            let mut line = String::new();
            let read = std::io::stdin().lock().read_line(&mut line).context("reading the answer")?;
            if read == 0 {
                bail!("no answer on standard input (give --no-prompt to capture without asking)");
            }
        }
        Ok(())
    }
}

/// A dipolar-camera camera as the capture loop sees it.
pub struct AravisCamera {
    camera: dipolar_camera::Camera,
    sensor: session::Sensor,
}

impl AravisCamera {
    /// Opens and configures a camera.
    pub fn open(id: Option<&str>, settings: &Settings) -> Result<Self> {
        let mut camera = dipolar_camera::Camera::open(id)?;
        let configured =
            camera.configure(settings).with_context(|| format!("configuring camera {}", camera.info().id))?;
        eprintln!(
            "camera {} {} ({}): {} {}x{}, exposure {:.0}..{:.0} µs",
            camera.info().vendor,
            camera.info().model,
            camera.info().address,
            configured.format.name(),
            configured.region[2],
            configured.region[3],
            configured.exposure_bounds_us.0,
            configured.exposure_bounds_us.1
        );
        let sensor = match (configured.format.mosaic(), configured.format.channels()) {
            (Some(cfa), _) => session::Sensor::Mosaic(cfa),
            (None, 3) => session::Sensor::Rgb,
            (None, _) => session::Sensor::Mono,
        };
        Ok(Self { camera, sensor })
    }
}

impl session::Camera for AravisCamera {
    fn sensor(&self) -> session::Sensor {
        self.sensor
    }
    /// A damaged frame (packets lost on a busy network) or a late one is asked for
    /// again, twice at most; a camera that stopped answering is not.
    fn grab(&mut self, exposure_us: f64) -> Result<RawFrame> {
        let mut attempt = 0;
        let f = loop {
            attempt += 1;
            let grabbed = if attempt == 1 {
                self.camera.grab(exposure_us)
            } else {
                self.camera.grab_again(exposure_us)
            };
            match grabbed {
                Ok(f) => break f,
                Err(e @ (CameraError::BadFrame { .. } | CameraError::Timeout { .. })) if attempt < 3 => {
                    eprintln!("camera: {e}; trying again");
                }
                Err(e) => return Err(e.into()),
            }
        };
        Ok(RawFrame { width: f.width, height: f.height, channels: f.channels, bits: f.bits, data: f.data })
    }
}

impl Args {
    /// The capture directory this run writes (new or resumed).
    pub fn directory(&self) -> Option<&std::path::Path> {
        self.resume.as_deref().or(self.out.as_deref())
    }

    /// Whether to suppress progress bars.
    pub fn quiet(&self) -> bool {
        self.quiet
    }
}

pub fn run(args: &Args) -> Result<ExitCode> {
    if args.projector_list {
        for m in crate::capture::window::monitors()? {
            let hz = m.refresh_hz.map(|r| format!(" {r:.2} Hz")).unwrap_or_default();
            outln!(
                "{}  {}  {}x{} at ({}, {}){hz}",
                m.index,
                m.name,
                m.size[0],
                m.size[1],
                m.position[0],
                m.position[1]
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let (dir, journal) = match (&args.resume, &args.out) {
        (Some(dir), _) => (dir.clone(), Journal::load(dir)?),
        (None, Some(dir)) => {
            let rig_path = args.rig.as_ref().context("--rig FILE is needed for a new capture")?;
            let rig = Rig::load(rig_path)?;
            if dir.join(crate::capture::journal::JOURNAL).is_file() {
                bail!(
                    "{}: holds an interrupted capture; finish it with --resume {0} or choose another --out",
                    dir.display()
                );
            }
            if !(args.brackets >= 1 && args.brackets <= 8) {
                bail!("--brackets {}: 1 to 8 exposures", args.brackets);
            }
            if !(args.bracket_ratio.is_finite() && args.bracket_ratio > 1.0) {
                bail!("--bracket-ratio {}: must be > 1", args.bracket_ratio);
            }
            let stripes = args.stripes.pattern()?;
            let plan = Plan {
                rig,
                patterns: Patterns {
                    stripe_width: stripes.width_px(),
                    stripe_gap: stripes.gap_px(),
                    orientation: "vertical".into(),
                    gray_columns: true,
                    gray_rows: !args.no_gray_rows,
                    references_every: args.references.references_every,
                },
                exposures: (0..args.brackets).map(|i| args.bracket_ratio.powi(i as i32)).collect(),
                base_exposure_us: args.exposure_us,
                frame_encoding: args.frames.encoding(),
            };
            (dir.clone(), plan.journal()?)
        }
        (None, None) => bail!("give --out DIR (or --resume DIR)"),
    };
    let sequence = journal.manifest.sequence()?;
    let mut projector: Box<dyn Projector> = match args.projector.as_str() {
        "headless" => {
            let patterns = args.patterns.as_ref().context(
                "--projector headless needs --patterns DIR (write it with `dipolar patterns --projector WxH --out DIR`)",
            )?;
            Box::new(Headless::new(
                patterns,
                &sequence,
                Duration::from_millis(args.settle_ms),
                Box::new(std::io::stdout()),
            )?)
        }
        monitor => {
            let window = crate::capture::window::Window::open(monitor, |size| {
                if size != [sequence.width_px, sequence.height_px] {
                    bail!(
                        "the monitor is {}x{}, the rig's projector {}x{}: set the projector to its native resolution",
                        size[0],
                        size[1],
                        sequence.width_px,
                        sequence.height_px
                    );
                }
                Ok(sequence)
            })?;
            eprintln!("projector window on monitor {monitor}, drawn by {}", window.adapter());
            Box::new(window)
        }
    };
    let trigger = match args.trigger.as_str() {
        "software" => Trigger::Software,
        line => Trigger::Line(line.to_string()),
    };
    let settings = Settings {
        pixel_format: args.pixel_format.clone(),
        region: args.region,
        gain: args.gain,
        trigger,
        frame_rate_hz: args.frame_rate,
        frame_timeout: Duration::from_millis(args.frame_timeout_ms),
    };
    let mut camera = AravisCamera::open(args.camera.as_deref(), &settings)?;
    let start = Instant::now();
    let bars = Bars::new(args.quiet);
    let summary = session::capture(
        &dir,
        journal,
        &mut camera,
        projector.as_mut(),
        &mut Terminal { prompt: !args.no_prompt },
        args.latency_ms.map(Duration::from_millis),
        &bars,
    )?;
    crate::progress::Progress::stage(&bars, "", 0);
    let m = &summary.manifest;
    eprintln!(
        "captured {} frames ({} patterns x {} exposures + standard; {} recorded now) in {:.1} s",
        m.frames.len() + m.standard_frames.len(),
        sequence.images().len(),
        m.exposures.len(),
        summary.frames_recorded,
        start.elapsed().as_secs_f64()
    );
    if summary.shows > 0 {
        eprintln!(
            "sequence: {} patterns shown in {:.1} s, {:.1} patterns/s (published: the whole sequence in {PUBLISHED_S:.0} s); projector latency {} ms ({})",
            summary.shows,
            summary.sequence_s,
            summary.shows as f64 / summary.sequence_s.max(1e-9),
            summary.latency.as_millis(),
            if summary.latency_measured { "measured" } else { "given" }
        );
    }
    outln!("{}", dir.join(crate::capture::MANIFEST).display());
    Ok(ExitCode::SUCCESS)
}
