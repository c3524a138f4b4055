//! Stages 1 and 2 of the fit: load the frames of a validated capture directory and
//! merge each pattern's exposures into one linear image (docs/method.md section 4).
//!
//! Per pixel and channel, each exposure's reading `v` gives `(v - black) / t`; readings
//! at full scale (saturated) are dropped, the rest weighted by `t` (the inverse
//! variance when shot noise dominates). Then the projector's black: the black image
//! holds `b M_full`, and every image `M_k + b (M_full - M_k)`, so `(I_k - I_black) /
//! (1 - b)` is exactly `M_k`. Last, the reflectance standard: its merged reading
//! divided by `rho E_std(x)` (the irradiance its plane received, from the rig) is the
//! camera's gain, averaged over the standard's pixels per channel; dividing by it puts
//! every image in units of irradiance (1 = a white diffuser facing the projector at
//! unit distance... in the capture's own consistent units, see `geometry`).

use super::undistort::Resample;
use crate::capture::{FrameEncoding, Manifest, SATURATED};
use anyhow::{Result, bail};
use dipolar_core::camera::Cfa;
use dipolar_core::sequence::PatternImage;
use glam::DVec3;
use rayon::prelude::*;
use std::ops::Range;
use std::path::Path;

/// The merged, calibrated images of a capture, or of a band of its rows.
#[derive(Debug, Clone)]
pub struct Merged {
    pub width: u32,
    /// Rows held (the camera's height when whole).
    pub height: u32,
    /// The camera row of the first row held (0 when whole).
    pub first_row: u32,
    pub images: Vec<PatternImage>,
    /// Per image, per pixel of the rows held, RGB: exitance in irradiance units, black
    /// levels removed.
    pub data: Vec<Vec<[f32; 3]>>,
    /// Per pixel held: some channel of some image was saturated at every exposure.
    pub saturated: Vec<bool>,
    /// Per pixel held: some frame read NaN or an infinity there (a broken writer or
    /// camera); such readings are left out of the merge and the pixel is not fitted.
    pub non_finite: Vec<bool>,
    /// Camera gain per channel from the reflectance standard (reading per unit exitance).
    pub gain: [f64; 3],
    /// Which of the standard's pixels the gain came from.
    pub standard: StandardReading,
    /// A Bayer camera's filter, when each pixel's reading of the colour its photosite
    /// recorded is that photosite's own (the frames demosaiced, not resampled since):
    /// the other two colours are its neighbours' interpolated.
    pub mosaic: Option<Cfa>,
}

/// A pixel of the standard reading under this share of its lit level is in a shadow (of
/// the subject, a holder, a cable), not lit: the projector's falloff and the camera's
/// vignetting, even unmodelled, leave more than this at the corners of the default rig
/// (0.48). The lit level is the 75th percentile of its readings over the irradiance: a
/// shadow over up to about three quarters of the standard, or hot or broken pixels on up
/// to a quarter of it, leave that on the lit pixels.
pub const SHADOWED: f64 = 0.4;

/// The reflectance standard's pixels, by what the gain made of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StandardReading {
    /// Pixels the gain is the median of.
    pub lit: usize,
    /// Left out: under [`SHADOWED`] of the lit level, or no light above the black level
    /// in some channel.
    pub shadowed: usize,
    /// Left out: saturated at every exposure, or unreadable (NaN, infinite) in some
    /// channel.
    pub saturated: usize,
}

impl Merged {
    /// The image of `pattern` (the rows held).
    pub fn of(&self, pattern: PatternImage) -> Option<&[[f32; 3]]> {
        self.images.iter().position(|&p| p == pattern).map(|k| self.data[k].as_slice())
    }

    /// The camera rows held.
    pub fn rows(&self) -> Range<usize> {
        self.first_row as usize..(self.first_row + self.height) as usize
    }
}

/// One frame's pixels as fractions of full scale.
fn read_frame(dir: &Path, file: &str, encoding: FrameEncoding, (w, h): (u32, u32)) -> Result<Vec<[f32; 3]>> {
    let path = dir.join(file);
    let (_, _, pixels) = encoding.read(&path)?;
    if pixels.len() != (w * h) as usize {
        bail!("{}: {} pixels, the camera has {w} x {h}", path.display(), pixels.len());
    }
    Ok(pixels)
}

/// One pattern's merged image (of a range of pixels), with the pixels saturated at every
/// exposure (some channel) and those where some reading was NaN or infinite (indices
/// from the range's start).
struct MergedPattern {
    image: Vec<[f32; 3]>,
    saturated: Vec<u32>,
    non_finite: Vec<u32>,
}

/// A frame being merged: decoded whole (PNG, EXR), or read a run of pixels at a time
/// (PPM: no buffer of the whole frame's bytes or pixels, and a band of rows read from
/// its first pixel).
enum FrameSource {
    Whole(Vec<[f32; 3]>),
    Runs(crate::imageio::ppm::Pixels),
}

impl FrameSource {
    /// The frame `file`, positioned at pixel `start`.
    fn open(
        dir: &Path,
        file: &str,
        encoding: FrameEncoding,
        (w, h): (u32, u32),
        start: usize,
    ) -> Result<Self> {
        if encoding != FrameEncoding::Pnm16 {
            return read_frame(dir, file, encoding, (w, h)).map(Self::Whole);
        }
        let path = dir.join(file);
        let mut pixels = crate::imageio::ppm::Pixels::open(&path)?;
        let header = pixels.header();
        if (header.width, header.height) != (w, h) {
            bail!(
                "{}: {} x {} pixels, the camera has {w} x {h}",
                path.display(),
                header.width,
                header.height
            );
        }
        pixels.skip(start as u64)?;
        Ok(Self::Runs(pixels))
    }

    /// Pixels `start..start + out.len()` (runs are read in order from the opening pixel).
    fn fill(&mut self, start: usize, out: &mut [[f32; 3]]) -> Result<()> {
        match self {
            Self::Whole(pixels) => out.copy_from_slice(&pixels[start..start + out.len()]),
            Self::Runs(pixels) => pixels.read(out)?,
        }
        Ok(())
    }
}

/// Pixels merged per run: the other exposures' readings of a run stay in cache.
const MERGE_RUN: usize = 1 << 14;

/// Merges the exposures of one pattern (`files`, in exposure order) over the camera's
/// pixels `range`, a run of pixels at a time, into the first exposure's buffer when it
/// was decoded whole and the range is the whole frame, else into the one buffer the
/// size of the range the merge allocates (no other: at 2700 x 1700 that is what the page
/// faults cost).
fn merge_exposures(dir: &Path, m: &Manifest, files: &[&str], range: Range<usize>) -> Result<MergedPattern> {
    let [w, h] = m.camera.pinhole.resolution;
    let whole = range == (0..(w as usize) * (h as usize));
    let black = m.camera.black_level as f32;
    let clips = m.frame_encoding.clips_at_full_scale();
    let mut frames = files
        .iter()
        .map(|file| FrameSource::open(dir, file, m.frame_encoding, (w, h), range.start))
        .collect::<Result<Vec<_>>>()?;
    let exposures: Vec<f32> = m.exposures.iter().take(frames.len()).map(|&t| t as f32).collect();
    let Some((first, rest)) = frames.split_first_mut() else {
        bail!("no exposures to merge");
    };
    let mut image = match first {
        FrameSource::Whole(pixels) if whole => std::mem::take(pixels),
        FrameSource::Whole(pixels) => pixels[range.clone()].to_vec(),
        FrameSource::Runs(_) => vec![[0f32; 3]; range.len()],
    };
    let mut others = vec![vec![[0f32; 3]; MERGE_RUN.min(range.len())]; rest.len()];
    let (mut saturated, mut non_finite) = (Vec::new(), Vec::new());
    for (run, pixels) in image.chunks_mut(MERGE_RUN).enumerate() {
        let start = run * MERGE_RUN;
        if let FrameSource::Runs(source) = first {
            source.read(pixels)?;
        }
        for (frame, buffer) in rest.iter_mut().zip(&mut others) {
            frame.fill(range.start + start, &mut buffer[..pixels.len()])?;
        }
        for (j, pixel) in pixels.iter_mut().enumerate() {
            let (mut bad, mut empty) = (false, false);
            let mut merged = [0f32; 3];
            for (c, out) in merged.iter_mut().enumerate() {
                // Each reading estimates the radiance as `(v - black) / t`; weighted by `t`
                // they merge to `sum (v - black) / sum t` (no division per reading).
                let (mut sum, mut weight, mut brightest) = (0f32, 0f32, 0f32);
                for (e, &t) in exposures.iter().enumerate() {
                    let v = if e == 0 { pixel[c] } else { others[e - 1][j][c] };
                    if !v.is_finite() {
                        bad = true;
                        continue;
                    }
                    if clips && v >= SATURATED {
                        brightest = brightest.max((v - black) / t);
                        continue;
                    }
                    sum += v - black;
                    weight += t;
                }
                // Every exposure saturated (or unreadable): the brightest, flagged below.
                empty |= weight == 0.0;
                *out = if weight > 0.0 { sum / weight } else { brightest };
            }
            *pixel = merged;
            let i = (start + j) as u32;
            if bad {
                non_finite.push(i);
            } else if empty {
                saturated.push(i);
            }
        }
    }
    Ok(MergedPattern { image, saturated, non_finite })
}

/// [`merge_exposures`] of `range` in `parts` pieces in parallel (each with its own file
/// readers), put back together: for the few patterns merged whole (the standard, the
/// lit floor), which would otherwise keep one thread busy. The same values, to the bit.
fn merge_in_parts(
    dir: &Path,
    m: &Manifest,
    files: &[&str],
    range: Range<usize>,
    parts: usize,
) -> Result<MergedPattern> {
    let per_part = range.len().div_ceil(parts.max(1)).div_ceil(MERGE_RUN).max(1) * MERGE_RUN;
    if per_part >= range.len() {
        return merge_exposures(dir, m, files, range);
    }
    let pieces: Vec<Range<usize>> = (range.start..range.end)
        .step_by(per_part)
        .map(|start| start..(start + per_part).min(range.end))
        .collect();
    let merged: Vec<MergedPattern> = pieces
        .par_iter()
        .map(|piece| merge_exposures(dir, m, files, piece.clone()))
        .collect::<Result<_>>()?;
    let mut whole = MergedPattern {
        image: Vec::with_capacity(range.len()),
        saturated: Vec::new(),
        non_finite: Vec::new(),
    };
    for (piece, part) in pieces.iter().zip(merged) {
        let offset = (piece.start - range.start) as u32;
        whole.image.extend_from_slice(&part.image);
        whole.saturated.extend(part.saturated.iter().map(|i| i + offset));
        whole.non_finite.extend(part.non_finite.iter().map(|i| i + offset));
    }
    Ok(whole)
}

/// Merged images of at most about this many bytes per band of rows, when the frames can
/// be read in bands ([`FrameEncoding::reads_in_bands`]) and no band height is asked for:
/// the fit's memory then holds a band, not the whole capture (4.5 GB at 2700 x 1700).
pub const BAND_BYTES: usize = 256 << 20;

/// Reads a validated capture's patterns merged and calibrated, for any band of rows:
/// the reflectance standard's gain and the camera's vignetting are found once when it
/// opens; each band is then merged from the frames on demand (docs/method.md section
/// 4). With a lens, bands are of the ideal pinhole's rows (`undistort`), merged from
/// the real rows their resampling reads.
pub struct Loader<'a> {
    dir: &'a Path,
    manifest: &'a Manifest,
    hdr: bool,
    images: Vec<PatternImage>,
    gain: [f64; 3],
    standard: StandardReading,
    /// The camera's vignetting per pixel (real camera), when divided out.
    vignetting: Option<Vec<f32>>,
    resample: Option<Resample>,
    /// The capture's colour mosaic, while its photosites are told apart.
    mosaic: Option<Cfa>,
}

impl<'a> Loader<'a> {
    /// Opens the capture in `dir` (validated manifest `m`); with `hdr` off only the
    /// first exposure of each pattern is used (to measure what merging buys; the
    /// reflectance standard is merged regardless). With `flat_field`, the brightness
    /// falloff the capture records is divided out: the camera's vignetting from every
    /// image and the standard, the projector's from the irradiance the standard received
    /// (the fit's geometry divides the face's by it). With `resample`, every band is
    /// resampled onto the ideal pinhole.
    pub fn open(
        dir: &'a Path,
        m: &'a Manifest,
        hdr: bool,
        flat_field: bool,
        resample: Option<Resample>,
    ) -> Result<Self> {
        let [w, h] = m.camera.pinhole.resolution;
        let n = (w * h) as usize;
        let images = m.sequence()?.images();
        // The standard is a calibration: always merged (at the long exposure alone it clips).
        let standard_files: Vec<&str> = m.standard_frames.iter().map(|f| f.file.as_str()).collect();
        let threads = rayon::current_num_threads();
        let mut standard = merge_in_parts(dir, m, &standard_files, 0..n, threads)?;
        // Unreadable standard pixels: left out of the gain like saturated ones.
        let mut standard_saturated = vec![false; n];
        for &i in standard.saturated.iter().chain(&standard.non_finite) {
            standard_saturated[i as usize] = true;
        }
        // The camera's vignetting, per pixel (1 without a recorded one).
        let vignetting: Option<Vec<f32>> = m.camera.falloff.as_ref().filter(|_| flat_field).map(|f| {
            let (falloff, cam) = (f.falloff(), m.camera.pinhole.pinhole());
            (0..n)
                .into_par_iter()
                .map(|i| {
                    let px = glam::DVec2::new(f64::from(i as u32 % w) + 0.5, f64::from(i as u32 / w) + 0.5);
                    falloff.relative(&cam, px) as f32
                })
                .collect()
        });
        if let Some(v) = &vignetting {
            standard.image.iter_mut().zip(v).for_each(|(p, v)| p.iter_mut().for_each(|x| *x /= v));
        }
        let projector_falloff = m.projector.falloff.as_ref().filter(|_| flat_field).map(|f| f.falloff());
        let (gain, standard) =
            standard_gain(m, &standard.image, &standard_saturated, projector_falloff.as_ref())?;
        // Resampled through a lens, a pixel's readings are no photosite's own any more.
        let mosaic = m.mosaic.as_ref().and_then(|r| Cfa::from_name(&r.layout)).filter(|_| resample.is_none());
        Ok(Self { dir, manifest: m, hdr, images, gain, standard, vignetting, resample, mosaic })
    }

    /// Treats a Bayer capture's demosaiced readings as recorded, every colour at every
    /// pixel (`Compensation::photosites` off).
    pub fn without_photosites(mut self) -> Self {
        self.mosaic = None;
        self
    }

    /// The capture's colour mosaic, when the merged images tell its photosites apart.
    pub fn mosaic(&self) -> Option<Cfa> {
        self.mosaic
    }

    /// The sequence's images, in capture order.
    pub fn images(&self) -> &[PatternImage] {
        &self.images
    }

    /// The camera's gain per channel, from the reflectance standard.
    pub fn gain(&self) -> [f64; 3] {
        self.gain
    }

    /// Which of the standard's pixels the gain came from.
    pub fn standard(&self) -> StandardReading {
        self.standard
    }

    /// Rows per band for bands of `patterns` images: `asked` if given (0: the whole
    /// image), else as many as [`BAND_BYTES`] holds where the frames read in bands, else
    /// the whole image.
    pub fn band_rows(&self, patterns: usize, asked: Option<usize>) -> usize {
        let [w, h] = self.manifest.camera.pinhole.resolution;
        let whole = h as usize;
        match asked {
            Some(0) => whole,
            Some(rows) => rows.min(whole),
            None if !self.manifest.frame_encoding.reads_in_bands() => whole,
            None => (BAND_BYTES / (patterns.max(1) * (w as usize).max(1) * 12)).clamp(1, whole),
        }
    }

    /// The bands of `rows` rows that cover the image, top to bottom.
    pub fn bands(&self, rows: usize) -> Vec<Range<usize>> {
        let h = self.manifest.camera.pinhole.resolution[1] as usize;
        let rows = rows.max(1);
        (0..h.div_ceil(rows)).map(|b| b * rows..((b + 1) * rows).min(h)).collect()
    }

    /// The images `patterns` over the camera rows `rows`, merged and calibrated: less the
    /// projector's black image (merged alongside when the sequence has one), over the
    /// camera's gain and vignetting, then resampled onto the ideal pinhole if the
    /// loader has a lens to undo. Each pixel's values are those of a whole-image merge,
    /// to the bit, whatever the band.
    pub fn merge(&self, rows: Range<usize>, patterns: &[PatternImage]) -> Result<Merged> {
        let m = self.manifest;
        let w = m.camera.pinhole.resolution[0] as usize;
        let exposures = m.exposures.len();
        let used = if self.hdr { exposures } else { 1 };
        let source_rows = self.resample.as_ref().map_or(rows.clone(), |r| r.source_rows(rows.clone()));
        let range = source_rows.start * w..source_rows.end * w;
        // The black image too, for the calibration (dropped after it unless asked for).
        let black_k = self.images.iter().position(|&p| p == PatternImage::Black);
        let mut wanted: Vec<usize> =
            patterns.iter().filter_map(|p| self.images.iter().position(|q| q == p)).collect();
        let black_at = black_k.map(|k| match wanted.iter().position(|&j| j == k) {
            Some(at) => at,
            None => {
                wanted.push(k);
                wanted.len() - 1
            }
        });
        // Few patterns (the lit floor's): each in pieces, so that every thread merges.
        let parts = rayon::current_num_threads().div_ceil(wanted.len().max(1));
        let per_pattern: Vec<MergedPattern> = wanted
            .par_iter()
            .map(|&k| {
                let files: Vec<&str> =
                    m.frames[k * exposures..k * exposures + used].iter().map(|f| f.file.as_str()).collect();
                merge_in_parts(self.dir, m, &files, range.clone(), parts)
            })
            .collect::<Result<_>>()?;
        let n = range.len();
        let mut saturated = vec![false; n];
        let mut non_finite = vec![false; n];
        let mut data = Vec::with_capacity(per_pattern.len());
        for pattern in per_pattern {
            pattern.saturated.iter().for_each(|&i| saturated[i as usize] = true);
            pattern.non_finite.iter().for_each(|&i| non_finite[i as usize] = true);
            data.push(pattern.image);
        }
        // Less the projector's black image (its light where it shows black, over the share
        // `1 - b` of its range the patterns modulate), over the camera's gain: one pass per
        // image, the images in parallel.
        let black = black_at.map(|k| data[k].clone());
        let per_range = 1.0 / (1.0 - m.projector.black_level as f32).max(1e-6);
        let per_gain = self.gain.map(|g| 1.0 / g);
        let vignetting = self.vignetting.as_ref().map(|v| &v[range.clone()]);
        data.par_iter_mut().for_each(|image| {
            for (i, p) in image.iter_mut().enumerate() {
                for c in 0..3 {
                    let v = match &black {
                        Some(black) => (p[c] - black[i][c]) * per_range,
                        None => p[c],
                    };
                    p[c] = (f64::from(v) * per_gain[c]) as f32;
                }
                if let Some(vignetting) = vignetting {
                    p.iter_mut().for_each(|x| *x /= vignetting[i]);
                }
            }
        });
        let mut images: Vec<PatternImage> = wanted.iter().map(|&k| self.images[k]).collect();
        if let (Some(at), false) = (black_at, patterns.contains(&PatternImage::Black)) {
            data.swap_remove(at);
            images.swap_remove(at);
        }
        let band = Merged {
            width: w as u32,
            height: source_rows.len() as u32,
            first_row: source_rows.start as u32,
            images,
            data,
            saturated,
            non_finite,
            gain: self.gain,
            standard: self.standard,
            mosaic: self.mosaic,
        };
        Ok(match &self.resample {
            Some(r) => r.band(&band, rows),
            None => band,
        })
    }
}

/// Loads and merges every pattern of the capture in `dir` (validated manifest `m`),
/// whole: `Loader::merge` over every row (`hdr` and `flat_field` as
/// `Loader::open`'s).
pub fn load_and_merge(dir: &Path, m: &Manifest, hdr: bool, flat_field: bool) -> Result<Merged> {
    let loader = Loader::open(dir, m, hdr, flat_field, None)?;
    let h = m.camera.pinhole.resolution[1] as usize;
    let images = loader.images().to_vec();
    loader.merge(0..h, &images)
}

/// The camera's gain per channel: median over the standard's lit pixels of its reading
/// over `rho E_std(x)`, with `E = cos(theta) / d^2` (unit distance; the fit uses the same).
/// The median, not the mean: a few broken or hot pixels must not rescale every reading.
/// Pixels saturated at every exposure are left out, and so are those in a shadow (under
/// [`SHADOWED`] of the 75th percentile): a shadow over part of the standard would
/// otherwise lower the median and brighten every map. Too few lit pixels are an error
/// that says why. `falloff`: the projector's brightness across its image, which lit the
/// standard too.
fn standard_gain(
    m: &Manifest,
    standard: &[[f32; 3]],
    saturated: &[bool],
    falloff: Option<&dipolar_core::camera::Falloff>,
) -> Result<([f64; 3], StandardReading)> {
    let cam = m.camera.pinhole.pinhole();
    let projector = DVec3::from(m.projector.pinhole.position_mm);
    let plane = m.reflectance_standard_plane;
    let (p0, normal) = (DVec3::from(plane.point_mm), DVec3::from(plane.normal));
    let proj = m.projector.pinhole.pinhole();
    // Row by row in parallel: each row's ratios (in any order: only their quantiles are
    // used), and its saturated and dark pixels counted.
    let w = cam.width.max(1) as usize;
    let rows: Vec<(Vec<[f64; 3]>, usize, usize)> = standard
        .par_chunks(w)
        .enumerate()
        .map(|(y, row)| {
            let (mut ratios, mut saturated_here, mut dark) = (Vec::new(), 0, 0);
            for (x, reading) in row.iter().enumerate() {
                let i = y * w + x;
                let pixel = glam::DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                let Some(p) = cam.ray_on_plane(pixel, p0, normal) else { continue };
                let Some(q) = proj.project(p) else { continue };
                // Inside the projector's image, away from its edge (half-lit border pixels).
                if q.x < 1.0
                    || q.y < 1.0
                    || q.x > f64::from(proj.width) - 1.0
                    || q.y > f64::from(proj.height) - 1.0
                {
                    continue;
                }
                let to_projector = projector - p;
                let d2 = to_projector.length_squared();
                let brightness = falloff.map_or(1.0, |f| f.relative(&proj, q));
                let e = brightness * normal.dot(to_projector / d2.sqrt()).max(0.0) / d2;
                if e <= 0.0 {
                    continue;
                }
                if saturated[i] || reading.iter().any(|v| !v.is_finite()) {
                    saturated_here += 1;
                    continue;
                }
                if reading.iter().any(|v| *v <= 0.0) {
                    // No light at all in some channel: the deepest shadow.
                    dark += 1;
                    continue;
                }
                ratios.push(reading.map(|v| f64::from(v) / (m.reflectance_standard * e)));
            }
            (ratios, saturated_here, dark)
        })
        .collect();
    let mut reading_of =
        StandardReading { saturated: rows.iter().map(|r| r.1).sum(), ..StandardReading::default() };
    let dark: usize = rows.iter().map(|r| r.2).sum();
    let mut ratios: Vec<[f64; 3]> = rows.into_iter().flat_map(|r| r.0).collect();
    let level = |r: &[f64; 3]| r.iter().sum::<f64>() / 3.0;
    let mut levels: Vec<f64> = ratios.iter().map(level).collect();
    levels.sort_by(f64::total_cmp);
    let lit_level = levels.get((levels.len() * 3) / 4).copied().unwrap_or(0.0);
    ratios.retain(|r| level(r) >= SHADOWED * lit_level);
    reading_of.lit = ratios.len();
    reading_of.shadowed = levels.len() - ratios.len() + dark;
    if reading_of.lit < 16 {
        let why = if reading_of.saturated > reading_of.lit + reading_of.shadowed {
            "most of it saturates at every exposure: add a shorter exposure or dim the projector for the standard"
        } else if reading_of.shadowed > reading_of.lit {
            "most of it is in shadow: light it fully"
        } else {
            "check reflectance_standard_plane and the standard frames"
        };
        bail!(
            "the reflectance standard lights only {} usable pixels ({} saturated, {} in shadow): {why}",
            reading_of.lit,
            reading_of.saturated,
            reading_of.shadowed
        );
    }
    let gain = [0, 1, 2].map(|c| {
        let mut r: Vec<f64> = ratios.iter().map(|r| r[c]).collect();
        r.sort_by(f64::total_cmp);
        r[r.len() / 2]
    });
    Ok((gain, reading_of))
}
