//! The capture loop: a camera and a projector to a capture directory.
//!
//! Order: the reflectance standard under the fully lit pattern (after a prompt), then
//! the sequence of `docs/pattern-sequence.md` (after another). Each pattern is shown
//! once per primary (three times for a camera without colour, once for RGB or a
//! colour mosaic, whose frames are demosaiced before they are written) and
//! recorded at every exposure; its frames are written under temporary names and
//! renamed, then the journal (`journal.rs`) records them. The projector's latency is
//! measured once per session with a black-to-white step, unless given.

use super::journal::{JOURNAL, JOURNAL_FORMAT, Journal};
use super::projector::{Cue, Primary, Projector};
use super::rig::Rig;
use super::{
    FORMAT, Frame, FrameEncoding, MANIFEST, Manifest, MosaicRecord, Patterns, SATURATED, Source, Timing,
};
use crate::files::{sha256_hex, write_atomic};
use crate::progress::Progress;
use anyhow::{Context, Result, bail};
use dipolar_core::camera::Cfa;
use dipolar_core::camera::mosaic::demosaic;
use dipolar_core::sequence::PatternImage;
use std::path::Path;
use std::time::{Duration, Instant};

/// A frame as a camera delivers it: linear readings in `[0, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RawFrame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// 1 (mono: one primary at a time) or 3 (RGB).
    pub channels: u32,
    /// ADC bits.
    pub bits: u32,
    /// Row-major readings, channels interleaved.
    pub data: Vec<f32>,
}

/// What a camera's photosites record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sensor {
    /// Light without colour: the loop shows each pattern in each projector primary.
    Mono,
    /// Every colour at every pixel (frames of 3 channels).
    Rgb,
    /// One colour per photosite through a Bayer filter (frames of 1 channel, demosaiced
    /// by `dipolar_core::camera::mosaic`).
    Mosaic(Cfa),
}

/// What the loop asks of a camera.
pub trait Camera {
    /// What its photosites record.
    fn sensor(&self) -> Sensor;
    /// One frame at `exposure_us`, triggered now.
    fn grab(&mut self, exposure_us: f64) -> Result<RawFrame>;
}

/// Questions for the person at the rig.
pub trait Operator {
    /// Shows `message` and returns when the operator is ready (an error aborts).
    fn ready(&mut self, message: &str) -> Result<()>;
}

/// What a new capture records.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The rig's calibration.
    pub rig: Rig,
    /// The stripe and Gray-code settings.
    pub patterns: Patterns,
    /// Relative exposure times, ascending (the bracket).
    pub exposures: Vec<f64>,
    /// Exposure time of relative exposure 1, µs.
    pub base_exposure_us: f64,
    /// How the frames are written (PNG or PPM: a camera's frames clip at full scale).
    pub frame_encoding: FrameEncoding,
}

impl Plan {
    /// A fresh journal for this plan.
    pub fn journal(&self) -> Result<Journal> {
        if self.exposures.is_empty() || !self.exposures.iter().all(|e| e.is_finite() && *e > 0.0) {
            bail!("exposures must be positive numbers");
        }
        if !(self.base_exposure_us.is_finite() && self.base_exposure_us > 0.0) {
            bail!("--exposure-us {}: must be > 0", self.base_exposure_us);
        }
        self.rig.check()?;
        if !self.frame_encoding.clips_at_full_scale() {
            bail!("a camera's frames are written as PNG or PPM, not {:?}", self.frame_encoding);
        }
        let manifest = Manifest {
            format: FORMAT.into(),
            software: format!("dipolar {}", env!("CARGO_PKG_VERSION")),
            source: Source { kind: "camera".into(), scene: None, scene_sha256: None, effects: Vec::new() },
            camera: self.rig.camera.clone(),
            projector: self.rig.projector.clone(),
            patterns: self.patterns.clone(),
            exposures: self.exposures.clone(),
            reflectance_standard: self.rig.reflectance_standard,
            reflectance_standard_plane: self.rig.reflectance_standard_plane,
            frame_encoding: self.frame_encoding,
            mosaic: None,
            frames: Vec::new(),
            standard_frames: Vec::new(),
            truth: Default::default(),
            timings_s: Vec::new(),
        };
        manifest.sequence()?;
        Ok(Journal { format: JOURNAL_FORMAT.into(), base_exposure_us: self.base_exposure_us, manifest })
    }
}

/// How the session went.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The finished manifest.
    pub manifest: Manifest,
    /// Frames recorded in this session (resumed ones excluded).
    pub frames_recorded: usize,
    /// Patterns shown in this session (each primary counts once).
    pub shows: usize,
    /// Seconds of the sequence (standard excluded) in this session.
    pub sequence_s: f64,
    /// The projector latency used.
    pub latency: Duration,
    /// Whether it was measured (rather than given).
    pub latency_measured: bool,
}

/// Runs (or resumes) a capture into `dir`. `latency`: the projector's latency if known;
/// otherwise it is measured. Frames already in `journal` are kept.
pub fn capture(
    dir: &Path,
    mut journal: Journal,
    camera: &mut dyn Camera,
    projector: &mut dyn Projector,
    operator: &mut dyn Operator,
    latency: Option<Duration>,
    progress: &dyn Progress,
) -> Result<Summary> {
    std::fs::create_dir_all(dir.join("frames"))
        .with_context(|| format!("creating {}/frames", dir.display()))?;
    if dir.join(MANIFEST).is_file() {
        bail!(
            "{}: already holds a complete capture ({MANIFEST}); give another --out (nothing was changed)",
            dir.display()
        );
    }
    let landed = |j: &Journal| j.manifest.frames.len() + j.manifest.standard_frames.len();
    let mosaic = match camera.sensor() {
        Sensor::Mosaic(cfa) => Some(MosaicRecord::of(cfa)),
        Sensor::Mono | Sensor::Rgb => None,
    };
    if landed(&journal) > 0 && journal.manifest.mosaic != mosaic {
        let say = |m: &Option<MosaicRecord>| {
            m.as_ref()
                .map(|m| format!("a Bayer {} mosaic", m.layout))
                .unwrap_or_else(|| "every colour".into())
        };
        bail!(
            "--resume {}: its frames were recorded as {}, this camera delivers {}: resume with the same camera and pixel format",
            dir.display(),
            say(&journal.manifest.mosaic),
            say(&mosaic)
        );
    }
    journal.manifest.mosaic = mosaic;
    journal.save(dir)?;
    let m = journal.manifest.clone();
    let sequence = m.sequence()?;
    let images = sequence.images();
    let exposures = m.exposures.clone();
    let base = journal.base_exposure_us;
    let [w, h] = m.camera.pinhole.resolution;
    let total = (images.len() + 1) * exposures.len();
    let mut shooter = Shooter {
        camera,
        projector,
        base,
        width: w,
        height: h,
        // Frames already landed fix the bit depth for the rest (a resumed capture must
        // use the same camera and pixel format).
        bits: (landed(&journal) > 0).then_some(m.camera.bit_depth),
        latency: Duration::ZERO,
        shows: 0,
    };
    let fail = |e: anyhow::Error, j: &Journal| {
        e.context(format!(
            "capture stopped: {} of {total} frames are saved in {} ({JOURNAL}); `dipolar capture --resume {}` records the rest",
            landed(j),
            dir.display(),
            dir.display()
        ))
    };
    let latency_measured = latency.is_none();
    shooter.latency = match latency {
        Some(l) => l,
        None => shooter.measure_latency(exposures[0]).map_err(|e| fail(e, &journal))?,
    };
    let mut recorded = 0;
    let standard_left: Vec<usize> = (0..exposures.len()).filter(|&e| !journal.has("standard", e)).collect();
    if !standard_left.is_empty() {
        operator.ready("Place the reflectance standard where the face will be, facing the projector.")?;
        progress.stage("reflectance standard", 1);
        let frames = shooter
            .shoot(&Cue { name: "standard", image: PatternImage::FullyLit, primary: None }, &exposures)
            .map_err(|e| fail(e, &journal))?;
        recorded += land(dir, &mut journal, "standard", &frames, &standard_left, shooter.bits)
            .map_err(|e| fail(e, &journal))?;
        progress.advance(1);
    }
    let todo: Vec<PatternImage> =
        images.iter().copied().filter(|i| (0..exposures.len()).any(|e| !journal.has(&i.name(), e))).collect();
    let start = Instant::now();
    let shows_before = shooter.shows;
    if !todo.is_empty() {
        operator
            .ready("Remove the standard. The subject sits still, eyes closed, until the capture ends.")?;
        progress.stage("capture", todo.len() as u64);
        for image in todo {
            let name = image.name();
            let left: Vec<usize> = (0..exposures.len()).filter(|&e| !journal.has(&name, e)).collect();
            let frames = shooter
                .shoot(&Cue { name: &name, image, primary: None }, &exposures)
                .map_err(|e| fail(e, &journal))?;
            recorded += land(dir, &mut journal, &name, &frames, &left, shooter.bits)
                .map_err(|e| fail(e, &journal))?;
            progress.advance(1);
        }
    }
    let sequence_s = start.elapsed().as_secs_f64();
    // Everything landed: the manifest, in sequence order, then the journal goes.
    let mut manifest = journal.manifest.clone();
    let order = |f: &Frame| {
        let k = images.iter().position(|i| i.name() == f.pattern).unwrap_or(usize::MAX);
        (k, f.exposure_index)
    };
    manifest.frames.sort_by_key(order);
    manifest.standard_frames.sort_by_key(|f| f.exposure_index);
    if let Some(bits) = shooter.bits {
        manifest.camera.bit_depth = bits;
    }
    manifest.timings_s.push(Timing { stage: "sequence (this session)".into(), seconds: sequence_s });
    let json = serde_json::to_string_pretty(&manifest).context("encoding the manifest")?;
    write_atomic(&dir.join(MANIFEST), format!("{json}\n").as_bytes())?;
    let _ = std::fs::remove_file(dir.join(JOURNAL));
    super::validate(dir).context("the finished capture fails its own check")?;
    Ok(Summary {
        manifest,
        frames_recorded: recorded,
        shows: shooter.shows - shows_before,
        sequence_s,
        latency: shooter.latency,
        latency_measured,
    })
}

/// Writes the frames of one pattern (exposures `which`) and records them.
fn land(
    dir: &Path,
    journal: &mut Journal,
    name: &str,
    frames: &[Vec<[f32; 3]>],
    which: &[usize],
    bits: Option<u32>,
) -> Result<usize> {
    if let Some(bits) = bits {
        journal.manifest.camera.bit_depth = bits;
    }
    let [w, h] = journal.manifest.camera.pinhole.resolution;
    for &e in which {
        let encoding = journal.manifest.frame_encoding;
        let file = format!("frames/{name}-e{e}.{}", encoding.extension());
        let bytes = encoding.bytes(w, h, &frames[e])?;
        write_atomic(&dir.join(&file), &bytes)?;
        journal.add(Frame { pattern: name.to_string(), exposure_index: e, file, sha256: sha256_hex(&bytes) });
    }
    journal.save(dir)?;
    Ok(which.len())
}

/// Shows cues and records them.
struct Shooter<'a> {
    camera: &'a mut dyn Camera,
    projector: &'a mut dyn Projector,
    base: f64,
    width: u32,
    height: u32,
    bits: Option<u32>,
    latency: Duration,
    shows: usize,
}

impl Shooter<'_> {
    fn grab(&mut self, exposure_us: f64) -> Result<RawFrame> {
        let frame = self.camera.grab(exposure_us)?;
        if frame.data.len() != frame.width as usize * frame.height as usize * frame.channels as usize {
            bail!(
                "the camera delivered a frame of the wrong size ({} readings for {}x{}x{})",
                frame.data.len(),
                frame.width,
                frame.height,
                frame.channels
            );
        }
        if (frame.width, frame.height) != (self.width, self.height) {
            bail!(
                "the camera delivers {}x{} frames, the rig's calibration is for {}x{}: set --region or recalibrate",
                frame.width,
                frame.height,
                self.width,
                self.height
            );
        }
        match self.bits {
            None => self.bits = Some(frame.bits),
            Some(b) if b != frame.bits => {
                bail!(
                    "the camera delivers {}-bit frames, the capture's are {b}-bit: use the same camera and pixel format",
                    frame.bits
                )
            }
            _ => {}
        }
        Ok(frame)
    }

    /// `cue` at every exposure, as RGB frames (one primary at a time for mono cameras).
    fn shoot(&mut self, cue: &Cue<'_>, exposures: &[f64]) -> Result<Vec<Vec<[f32; 3]>>> {
        let n = (self.width * self.height) as usize;
        let mut out = vec![vec![[0f32; 3]; n]; exposures.len()];
        let sensor = self.camera.sensor();
        let primaries: Vec<Option<Primary>> = match sensor {
            Sensor::Mono => Primary::ALL.iter().map(|p| Some(*p)).collect(),
            Sensor::Rgb | Sensor::Mosaic(_) => vec![None],
        };
        for primary in primaries {
            self.projector.show(&Cue { primary, ..*cue })?;
            self.shows += 1;
            std::thread::sleep(self.latency);
            for (e, &relative) in exposures.iter().enumerate() {
                let frame = self.grab(self.base * relative)?;
                match (primary, sensor) {
                    (None, Sensor::Mosaic(cfa)) if frame.channels == 1 => {
                        let (w, h) = (self.width as usize, self.height as usize);
                        out[e] = demosaic(&frame.data, w, h, cfa, Some(SATURATED));
                    }
                    (None, Sensor::Rgb) if frame.channels == 3 => {
                        for (o, px) in out[e].iter_mut().zip(frame.data.chunks_exact(3)) {
                            *o = [px[0], px[1], px[2]];
                        }
                    }
                    (Some(p), Sensor::Mono) if frame.channels == 1 => {
                        for (o, v) in out[e].iter_mut().zip(&frame.data) {
                            o[p.channel()] = *v;
                        }
                    }
                    _ => bail!("the camera changed its number of channels mid-capture"),
                }
            }
        }
        Ok(out)
    }

    /// The delay after a pattern is presented before a frame sees it: black, then white,
    /// then frames at growing delays until one reads at least halfway to white.
    fn measure_latency(&mut self, relative_exposure: f64) -> Result<Duration> {
        let exposure = self.base * relative_exposure;
        let mean =
            |f: &RawFrame| f.data.iter().map(|v| f64::from(*v)).sum::<f64>() / f.data.len().max(1) as f64;
        let mut delay = Duration::ZERO;
        let settle = Duration::from_millis(500);
        loop {
            self.projector.show(&Cue { name: "black", image: PatternImage::Black, primary: None })?;
            std::thread::sleep(settle);
            let black = mean(&self.grab(exposure)?);
            self.projector.show(&Cue { name: "full", image: PatternImage::FullyLit, primary: None })?;
            std::thread::sleep(settle);
            let white = mean(&self.grab(exposure)?);
            if (white - black).is_nan() || white - black <= 0.02 {
                bail!(
                    "measuring the projector latency: the camera reads {black:.4} under black and {white:.4} under white \
                     (full scale 1): it does not see the projector (aim it, open the aperture, raise --exposure-us), \
                     or give --latency-ms"
                );
            }
            self.projector.show(&Cue { name: "black", image: PatternImage::Black, primary: None })?;
            std::thread::sleep(settle);
            self.grab(exposure)?;
            self.projector.show(&Cue { name: "full", image: PatternImage::FullyLit, primary: None })?;
            std::thread::sleep(delay);
            let step = mean(&self.grab(exposure)?);
            if step >= black + 0.5 * (white - black) {
                return Ok(delay);
            }
            if delay >= Duration::from_secs(1) {
                bail!(
                    "measuring the projector latency: frames still miss a new pattern 1 s after it is shown"
                );
            }
            delay = (delay * 2).max(Duration::from_millis(4));
        }
    }
}
