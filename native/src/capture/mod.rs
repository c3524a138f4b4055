//! The capture directory (`dipolar-capture/5`, `docs/capture-format.md`): what a
//! capture, real or simulated, leaves for the fit. A manifest (`capture.json`) with the
//! rig's calibration, the pattern sequence, exposures, black levels and a checksum per
//! file, and the frames: linear, one file per pattern and exposure. The simulator adds
//! `truth/` (camera-space ground truth, EXR).
//!
//! The manifest is written last, so a directory with a manifest is complete;
//! [`validate`] checks one against this format.

// The capture loop runs with the `camera` feature (and in tests).
#[cfg_attr(
    not(feature = "camera"),
    expect(dead_code, reason = "used by the capture commands, which need the `camera` feature")
)]
pub mod journal;
#[cfg_attr(
    not(feature = "camera"),
    expect(dead_code, reason = "used by the capture commands, which need the `camera` feature")
)]
pub mod projector;
pub mod rig;
#[cfg_attr(
    not(feature = "camera"),
    expect(dead_code, reason = "used by the capture commands, which need the `camera` feature")
)]
pub mod session;
#[cfg(feature = "camera")]
pub mod window;
pub mod write;

#[cfg(all(test, feature = "camera"))]
mod tests;

use crate::files::sha256_hex;
use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The format version this build writes (and reads).
pub const FORMAT: &str = "dipolar-capture/6";
/// The fifth version, still read: no motion references.
pub const FORMAT_V5: &str = "dipolar-capture/5";
/// The fourth version, still read: no colour mosaic.
pub const FORMAT_V4: &str = "dipolar-capture/4";
/// The third version, still read: defocus and a radial falloff, no brightness map.
pub const FORMAT_V3: &str = "dipolar-capture/3";
/// The second version, still read: lenses, no defocus.
pub const FORMAT_V2: &str = "dipolar-capture/2";
/// The first version, still read: pinholes without a lens.
pub const FORMAT_V1: &str = "dipolar-capture/1";
/// The manifest's file name.
pub const MANIFEST: &str = "capture.json";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    /// Program and version that wrote the capture.
    pub software: String,
    pub source: Source,
    pub camera: CameraCalibration,
    pub projector: ProjectorCalibration,
    pub patterns: Patterns,
    /// Relative exposure times; frames are recorded at each.
    pub exposures: Vec<f64>,
    /// Reflectance of the white standard in the `standard` frames.
    pub reflectance_standard: f64,
    /// Where the standard stood: a point on its plane and its unit normal (world, mm),
    /// so the fit knows the irradiance it received at every pixel.
    pub reflectance_standard_plane: Plane,
    pub frame_encoding: FrameEncoding,
    /// The camera's colour mosaic, when its frames were demosaiced (version 5; none: every
    /// colour of every pixel was recorded, by an RGB camera or a mono one under each
    /// projector primary).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mosaic: Option<MosaicRecord>,
    /// One per pattern and exposure, patterns in sequence order, exposures in order.
    pub frames: Vec<Frame>,
    /// The reflectance standard under the fully lit pattern, one per exposure.
    pub standard_frames: Vec<Frame>,
    /// Ground truth maps by name (simulated captures), camera space, EXR.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub truth: BTreeMap<String, FileRef>,
    /// Seconds per stage (simulated captures).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub timings_s: Vec<Timing>,
}

/// How a Bayer camera's frames became full colour: its filter layout (GenICam's two
/// letters, `dipolar_core::camera::Cfa`) and the demosaicing method
/// (`dipolar_core::camera::Demosaic`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MosaicRecord {
    pub layout: String,
    pub demosaic: String,
}

impl MosaicRecord {
    /// The record of frames from a `cfa` mosaic demosaiced by Dipolar's one method.
    pub fn of(cfa: dipolar_core::camera::Cfa) -> Self {
        Self {
            layout: cfa.name().into(),
            demosaic: dipolar_core::camera::Demosaic::MalvarHeCutler.name().into(),
        }
    }

    /// Whether both names are ones this build knows.
    fn check(&self) -> Result<()> {
        if dipolar_core::camera::Cfa::from_name(&self.layout).is_none() {
            bail!("mosaic.layout \"{}\": one of RG, GR, GB, BG", self.layout);
        }
        if dipolar_core::camera::Demosaic::from_name(&self.demosaic).is_none() {
            bail!("mosaic.demosaic \"{}\": this build knows \"malvar-he-cutler-2004\"", self.demosaic);
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Source {
    /// `simulated` or `camera`.
    pub kind: String,
    /// The scene file (simulated captures).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_sha256: Option<String>,
    /// Effects the simulation included.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub effects: Vec<String>,
}

/// A pinhole's calibration as the manifest and rig files carry it (one schema for
/// every file: `dipolar_face::PinholeRecord`).
pub use dipolar_face::PinholeRecord as Pinhole;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraCalibration {
    #[serde(flatten)]
    pub pinhole: Pinhole,
    pub bit_depth: u32,
    /// Fraction of full scale read with no light.
    pub black_level: f64,
    /// Channel order of the frames.
    pub channels: Vec<String>,
    /// The lens's blur (version 3; none: sharp, or not known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub defocus: Option<DefocusRecord>,
    /// Brightness across the image (version 3, its map version 4; none: uniform, or not known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub falloff: Option<FalloffRecord>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProjectorCalibration {
    #[serde(flatten)]
    pub pinhole: Pinhole,
    /// Light of a black pixel as a fraction of a white one.
    pub black_level: f64,
    /// The lens's blur (version 3; none: sharp, or not known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub defocus: Option<DefocusRecord>,
    /// Brightness across the image (version 3, its map version 4; none: uniform, or not known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub falloff: Option<FalloffRecord>,
}

/// A lens's blur as the capture and rig files record it: the thin-lens model of
/// `dipolar_core::camera::defocus` (standard deviations in the image's own pixels).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DefocusRecord {
    /// Blur at the focal plane (or everywhere, without an aperture), pixels.
    pub floor_px: f64,
    /// Distance along the optical axis in focus, mm.
    #[serde(default)]
    pub focus_mm: f64,
    /// Entrance pupil diameter, mm (0: no depth of field).
    #[serde(default)]
    pub aperture_mm: f64,
}

impl DefocusRecord {
    /// The record of `d`.
    pub fn of(d: dipolar_core::camera::Defocus) -> Self {
        Self { floor_px: d.floor_px, focus_mm: d.focus_mm, aperture_mm: d.aperture_mm }
    }

    /// The model it records.
    pub fn defocus(&self) -> dipolar_core::camera::Defocus {
        dipolar_core::camera::Defocus {
            floor_px: self.floor_px,
            focus_mm: self.focus_mm,
            aperture_mm: self.aperture_mm,
        }
    }
}

/// Brightness across an image as the capture and rig files record it: the radial model
/// of `dipolar_core::camera::falloff` (a projector's falloff, a camera's vignetting),
/// times an optional grid for what is not radial (version 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FalloffRecord {
    /// Fraction of the light lost at the image's farthest corner, 0 to 0.95.
    pub corner: f64,
    /// With the natural `cos^4` falloff on top (a camera lens).
    #[serde(default)]
    pub natural: bool,
    /// Relative brightness on a grid over the image, multiplying the radial model
    /// (`dipolar_core::camera::falloff::BrightnessMap`; version 4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<BrightnessMapRecord>,
}

/// A [`dipolar_core::camera::falloff::BrightnessMap`] as the files record it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrightnessMapRecord {
    /// Nodes across the image (the first at its left edge, the last at its right).
    pub columns: usize,
    /// Nodes down the image (the first at its top edge).
    pub rows: usize,
    /// `columns * rows` relative brightnesses, row-major from the top row.
    pub values: Vec<f64>,
}

impl FalloffRecord {
    /// The record of `f` (its map's values to 5 significant digits: a flat field is not
    /// known better, and the files stay readable).
    pub fn of(f: &dipolar_core::camera::Falloff) -> Self {
        let round =
            |v: f64| if v.is_finite() && v != 0.0 { format!("{v:.4e}").parse().unwrap_or(v) } else { v };
        Self {
            corner: f.corner,
            natural: f.natural,
            map: f.map.as_ref().map(|m| BrightnessMapRecord {
                columns: m.columns,
                rows: m.rows,
                values: m.values.iter().map(|v| round(*v)).collect(),
            }),
        }
    }

    /// The model it records.
    pub fn falloff(&self) -> dipolar_core::camera::Falloff {
        dipolar_core::camera::Falloff {
            corner: self.corner,
            natural: self.natural,
            map: self.map.as_ref().map(|m| dipolar_core::camera::falloff::BrightnessMap {
                columns: m.columns,
                rows: m.rows,
                values: m.values.clone(),
            }),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plane {
    pub point_mm: [f64; 3],
    pub normal: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Patterns {
    pub stripe_width: u32,
    pub stripe_gap: u32,
    /// `vertical` or `horizontal`.
    pub orientation: String,
    pub gray_columns: bool,
    pub gray_rows: bool,
    /// A motion reference every this many stripes (`SequenceSpec::references_every`;
    /// a dipolar-capture/6 key, absent: 0, none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub references_every: u32,
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameEncoding {
    /// 16-bit RGB PNG, fractions of full scale (frames that clip at full scale).
    Png16,
    /// Binary PPM (Netpbm `P6`), `sample / maxval` fractions of full scale: frames that
    /// clip at full scale, uncompressed, decoded as fast as they are read (version 4).
    Pnm16,
    /// 32-bit float RGB EXR, fractions of full scale, unbounded.
    Exr,
}

/// Readings at or above this fraction of full scale count as saturated, in frames that
/// [clip at full scale](FrameEncoding::clips_at_full_scale): the HDR merge leaves them
/// out, and a demosaic taints the pixels that read them.
pub const SATURATED: f32 = 0.999;

impl FrameEncoding {
    /// Whether frames hold integers of full scale, so that a reading at full scale is
    /// saturated (PNG, PPM); EXR holds unbounded floats.
    pub fn clips_at_full_scale(self) -> bool {
        matches!(self, Self::Png16 | Self::Pnm16)
    }

    /// Whether a band of rows can be read from a frame without decoding the rows above
    /// it (PPM: a seek), so that the fit can merge a capture a band at a time; PNG and
    /// EXR frames are decoded whole, so the fit merges them whole (one band).
    pub fn reads_in_bands(self) -> bool {
        matches!(self, Self::Pnm16)
    }

    /// The file extension frames of this encoding are written with.
    pub fn extension(self) -> &'static str {
        match self {
            Self::Png16 => "png",
            Self::Pnm16 => "ppm",
            Self::Exr => "exr",
        }
    }

    /// A frame's bytes: `rgb` as fractions of full scale (clamped to [0, 1] where the
    /// encoding clips).
    pub fn bytes(self, width: u32, height: u32, rgb: &[[f32; 3]]) -> Result<Vec<u8>> {
        match self {
            Self::Png16 => crate::imageio::png16_rgb_bytes(width, height, rgb),
            Self::Pnm16 => crate::imageio::ppm::bytes(width, height, rgb),
            Self::Exr => {
                let [r, g, b] = [0, 1, 2].map(|c| rgb.iter().map(|p| p[c]).collect::<Vec<f32>>());
                crate::imageio::exr_bytes(width, height, &[("R", &r), ("G", &g), ("B", &b)])
            }
        }
    }

    /// A frame's size from its header, without decoding its pixels (EXR: decoded).
    pub fn dimensions(self, path: &Path) -> Result<(u32, u32)> {
        match self {
            Self::Png16 => crate::imageio::png16_rgb_dimensions(path),
            Self::Pnm16 => crate::imageio::ppm::dimensions(path),
            Self::Exr => self.read(path).map(|(w, h, _)| (w, h)),
        }
    }

    /// A frame's pixels as fractions of full scale.
    pub fn read(self, path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>)> {
        match self {
            Self::Png16 => crate::imageio::read_png16_rgb(path),
            Self::Pnm16 => crate::imageio::ppm::read(path),
            Self::Exr => {
                let img = crate::imageio::read_exr(path)?;
                let (Some(r), Some(g), Some(b)) = (img.channel("R"), img.channel("G"), img.channel("B"))
                else {
                    bail!("{}: needs channels R, G, B", path.display());
                };
                Ok((img.width, img.height, (0..r.len()).map(|i| [r[i], g[i], b[i]]).collect()))
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    /// Pattern name (`black`, `full`, `stripe-07`, `gray-col-03-inv`, ... or `standard`).
    pub pattern: String,
    /// Index into `exposures`.
    pub exposure_index: usize,
    pub file: String,
    pub sha256: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileRef {
    pub file: String,
    pub sha256: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    pub stage: String,
    pub seconds: f64,
}

impl Patterns {
    /// The pattern settings a scene declares.
    pub fn of_scene(p: &crate::scene::Patterns) -> Patterns {
        Patterns {
            stripe_width: p.stripe_width,
            stripe_gap: p.stripe_gap,
            orientation: p.orientation.clone(),
            gray_columns: p.gray_columns,
            gray_rows: p.gray_rows,
            references_every: p.references_every,
        }
    }
}

impl Manifest {
    /// The pattern sequence this capture records.
    pub fn sequence(&self) -> Result<dipolar_core::sequence::SequenceSpec> {
        let p = &self.patterns;
        let orientation = match p.orientation.as_str() {
            "vertical" => dipolar_core::Orientation::Vertical,
            "horizontal" => dipolar_core::Orientation::Horizontal,
            o => bail!("patterns.orientation = \"{o}\": vertical or horizontal"),
        };
        let stripes = dipolar_core::StripePattern::new(p.stripe_width, p.stripe_gap, orientation)
            .context("patterns")?;
        Ok(dipolar_core::sequence::SequenceSpec {
            width_px: self.projector.pinhole.resolution[0],
            height_px: self.projector.pinhole.resolution[1],
            stripes,
            gray_columns: p.gray_columns,
            gray_rows: p.gray_rows,
            references_every: p.references_every,
        })
    }
}

/// How far [`validate_with`] reads each frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contents {
    /// Decode every frame (`dipolar check`).
    Decoded,
    /// PNG and PPM frames: the header's encoding and size only, for a caller that decodes
    /// them next anyway (`dipolar fit`); EXR frames are decoded.
    Headers,
}

/// Reads `dir/capture.json` and checks the directory against the format: version,
/// the frame list (every pattern of the sequence at every exposure, once, in order),
/// every file's presence, checksum, encoding and size (every frame decoded).
pub fn validate(dir: &Path) -> Result<Manifest> {
    validate_with(dir, Contents::Decoded)
}

/// [`validate`], reading frames as far as `contents` says; files are checked in
/// parallel, and the first problem in the manifest's order is the one reported.
pub fn validate_with(dir: &Path, contents: Contents) -> Result<Manifest> {
    let path = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("reading {} (is {} a capture directory?)", path.display(), dir.display()))?;
    let version: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    match version.get("format").and_then(|f| f.as_str()) {
        Some(FORMAT | FORMAT_V5 | FORMAT_V4 | FORMAT_V3 | FORMAT_V2 | FORMAT_V1) => {}
        Some(other) => bail!(
            "{}: format \"{other}\": this build reads \"{FORMAT}\" and \"{FORMAT_V5}\" to \"{FORMAT_V1}\"",
            path.display()
        ),
        None => bail!("{}: no \"format\" field", path.display()),
    }
    let m: Manifest = serde_json::from_value(version)
        .with_context(|| format!("{}: not a valid manifest", path.display()))?;
    let at = |what: &str| format!("{}: {what}", path.display());
    if m.format == FORMAT_V1 {
        for (name, p) in [("camera", &m.camera.pinhole), ("projector", &m.projector.pinhole)] {
            if p.focal_y_px.is_some() || p.distortion.is_some() {
                bail!(
                    "{}",
                    at(&format!(
                        "{name}: focal_y_px and distortion are {FORMAT_V2} keys; this manifest says {FORMAT_V1}"
                    ))
                );
            }
        }
    }
    let optics = m.camera.defocus.is_some()
        || m.projector.defocus.is_some()
        || m.camera.falloff.is_some()
        || m.projector.falloff.is_some();
    if [FORMAT_V2, FORMAT_V1].contains(&m.format.as_str()) && optics {
        bail!(
            "{}",
            at(&format!("defocus and falloff are {FORMAT_V3} keys; this manifest says {}", m.format))
        );
    }
    let mapped =
        [&m.camera.falloff, &m.projector.falloff].iter().any(|f| f.as_ref().is_some_and(|f| f.map.is_some()));
    let before_v4 = ![FORMAT, FORMAT_V5, FORMAT_V4].contains(&m.format.as_str());
    if before_v4 && mapped {
        bail!("{}", at(&format!("a falloff's map is a {FORMAT_V4} key; this manifest says {}", m.format)));
    }
    if before_v4 && m.frame_encoding == FrameEncoding::Pnm16 {
        bail!(
            "{}",
            at(&format!("frame_encoding pnm16 is a {FORMAT_V4} encoding; this manifest says {}", m.format))
        );
    }
    if let Some(mosaic) = &m.mosaic {
        if ![FORMAT, FORMAT_V5].contains(&m.format.as_str()) {
            bail!("{}", at(&format!("mosaic is a {FORMAT_V5} key; this manifest says {}", m.format)));
        }
        mosaic.check().with_context(|| at("mosaic"))?;
    }
    if m.patterns.references_every > 0 && m.format != FORMAT {
        bail!(
            "{}",
            at(&format!("patterns.references_every is a {FORMAT} key; this manifest says {}", m.format))
        );
    }
    if m.patterns.references_every > 1000 {
        bail!(
            "{}",
            at(&format!("patterns.references_every = {}: 0 (none) to 1000", m.patterns.references_every))
        );
    }
    // The calibration is a rig file's: one set of checks for both.
    let rig = rig::Rig {
        format: rig::RIG_FORMAT.into(),
        camera: m.camera.clone(),
        projector: m.projector.clone(),
        reflectance_standard: m.reflectance_standard,
        reflectance_standard_plane: m.reflectance_standard_plane,
    };
    rig.check().with_context(|| at("calibration"))?;
    let [w, h] = m.camera.pinhole.resolution;
    if m.exposures.is_empty() || m.exposures.iter().any(|e| !(e.is_finite() && *e > 0.0)) {
        bail!("{}", at("exposures: at least one, each finite and > 0"));
    }
    if m.camera.channels != ["R", "G", "B"] {
        bail!("{}", at("camera.channels: this version records R, G, B"));
    }
    let sequence = m.sequence().with_context(|| at("patterns"))?;
    let mut expected = Vec::new();
    for image in sequence.images() {
        for e in 0..m.exposures.len() {
            expected.push((image.name(), e));
        }
    }
    let got: Vec<(String, usize)> = m.frames.iter().map(|f| (f.pattern.clone(), f.exposure_index)).collect();
    if got != expected {
        let first =
            got.iter().zip(&expected).position(|(a, b)| a != b).unwrap_or(got.len().min(expected.len()));
        bail!(
            "{}",
            at(&format!(
                "frames: {} listed, {} expected; first difference at entry {first} (expected {:?})",
                got.len(),
                expected.len(),
                expected.get(first)
            ))
        );
    }
    let standards: Vec<usize> = m.standard_frames.iter().map(|f| f.exposure_index).collect();
    if standards != (0..m.exposures.len()).collect::<Vec<_>>()
        || m.standard_frames.iter().any(|f| f.pattern != "standard")
    {
        bail!("{}", at("standard_frames: one `standard` frame per exposure, in order"));
    }
    let check_frame = |f: &Frame| -> Result<()> {
        check_file(dir, &f.file, &f.sha256)?;
        let file = dir.join(&f.file);
        let (fw, fh) = match contents {
            Contents::Headers => m.frame_encoding.dimensions(&file)?,
            Contents::Decoded => m.frame_encoding.read(&file).map(|(w, h, _)| (w, h))?,
        };
        if (fw, fh) != (w, h) {
            bail!("{}: {fw} x {fh}, the camera is {w} x {h}", file.display());
        }
        Ok(())
    };
    let frames: Vec<&Frame> = m.frames.iter().chain(&m.standard_frames).collect();
    let checked: Vec<Result<()>> = frames.par_iter().map(|f| check_frame(f)).collect();
    checked.into_iter().collect::<Result<Vec<()>>>()?;
    for r in m.truth.values() {
        check_file(dir, &r.file, &r.sha256)?;
    }
    Ok(m)
}

pub(crate) fn check_file(dir: &Path, file: &str, sha256: &str) -> Result<()> {
    let rel = Path::new(file);
    if rel.is_absolute() || rel.components().any(|c| matches!(c, std::path::Component::ParentDir)) {
        bail!("{file}: file names must stay inside the capture directory");
    }
    let path = dir.join(rel);
    let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
    let actual = sha256_hex(&bytes);
    if actual != sha256 {
        bail!(
            "{}: checksum {actual} differs from the manifest's {sha256} (file changed or truncated)",
            path.display()
        );
    }
    Ok(())
}
