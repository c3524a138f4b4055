//! `dipolar fit`: from a capture directory to a face, stage by stage
//! (docs/method.md sections 4 to 6): [`hdr`] loads and merges exposures and calibrates by
//! the reflectance standard; [`decode`] reads the structured light; [`geometry`]
//! triangulates; [`optics`] finds each pixel's blur across the stripes; [`pixels`] corrects, fits and masks each pixel; [`mod@write`] writes the
//! face directory (`docs/face-format.md`).

pub mod decode;
pub mod flat_map;
pub mod geometry;
pub mod glb;
pub mod hdr;
pub mod indirect;
pub mod mosaic;
pub mod motion;
pub mod optics;
pub mod pixels;
pub mod target;
pub mod truth;
pub mod undistort;
pub mod write;

use crate::capture::{self, Manifest};
use crate::model::toward;
use crate::progress::Progress;
use anyhow::Result;
use dipolar_core::sequence::PatternImage;
use dipolar_core::{FitOptions, Indirect};
use geometry::PixelGeometry;
use hdr::Merged;
use pixels::{Compensation, PixelFit, Reason};
use std::borrow::Cow;
use std::ops::Range;
use std::path::Path;
use std::time::Instant;

/// Everything the fit found.
#[derive(Debug)]
pub struct Face {
    pub manifest: Manifest,
    pub width: u32,
    pub height: u32,
    pub geometry: Vec<Option<PixelGeometry>>,
    pub fits: Vec<PixelFit>,
    pub mask: Vec<Reason>,
    /// Camera gain per channel found from the reflectance standard.
    pub gain: [f64; 3],
    /// Which of the standard's pixels the gain came from.
    pub standard: hdr::StandardReading,
    /// The index of refraction the tables assumed.
    pub eta: f64,
    /// The transport model of the tables.
    pub model: dipolar_core::Model,
    /// Seconds per stage, in order.
    pub timings: Vec<(String, f64)>,
    /// Seconds to merely read the per-pixel stage's input once (its floor, measured
    /// after it on the same threads: [`pixels::stream_input_seconds`]).
    pub stream_input_s: f64,
    /// Errors against the capture's ground truth, or why there are none.
    pub truth: Result<truth::TruthErrors, truth::NotCompared>,
    /// What motion compensation found (a capture with motion references), or why none.
    pub motion: Option<MotionSummary>,
}

/// What motion compensation found and did.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionSummary {
    /// The references' motion, or `None` where it could not be estimated (too few
    /// references or pixels that see them) or compensation is off.
    pub estimate: Option<motion::Estimate>,
    /// Whether the frames were compensated.
    pub compensated: bool,
    /// Pixels masked `moved`.
    pub moved: usize,
    /// The largest shift a fitted pixel's profile was resampled by, projector pixels.
    pub largest_shift_px: f64,
}

/// Runs the whole fit on the capture in `dir`.
/// `eta` is the skin's relative index of refraction the tables assume, `model` the
/// transport model they are built from.
///
/// The capture is read in bands of rows (`compensation.band_rows`, [`hdr::Loader`]):
/// a first pass merges every pattern of a band and decodes its columns; the geometry
/// is then found for the whole image (its smoothing and its scale are the image's);
/// a second pass merges each band's fully lit and stripe images again and fits its
/// pixels. Only a band of merged images is held at a time; with one band (frames that
/// decode only whole, or `--band-rows 0`) the first pass's images serve the second.
pub fn fit_capture(
    dir: &Path,
    eta: f64,
    model: dipolar_core::Model,
    compensation: &Compensation,
    progress: &dyn Progress,
) -> Result<Face> {
    let mut timings = Vec::new();
    let mut clock = Instant::now();
    let lap = |name: &str, clock: &mut Instant, timings: &mut Vec<(String, f64)>| {
        timings.push((name.to_string(), clock.elapsed().as_secs_f64()));
        *clock = Instant::now();
    };
    progress.stage("verifying the capture", 1);
    let manifest = capture::validate_with(dir, capture::Contents::Headers)?;
    lap("verify (checksums, sizes, order)", &mut clock, &mut timings);
    progress.stage("calibrating by the reflectance standard", 1);
    let mut manifest = manifest;
    if let Some(optics) = &compensation.optics_from {
        optics.apply(&mut manifest);
    }
    // A camera with a lens: every band is resampled onto the ideal pinhole, and from here
    // on the face's camera is that pinhole. The loader reads the real camera's frames.
    let lensed = manifest.camera.pinhole.pinhole();
    let resample = (!lensed.is_ideal()).then(|| undistort::Resample::to_ideal(&lensed));
    let recorded = manifest.clone();
    let loader = hdr::Loader::open(dir, &recorded, compensation.hdr, compensation.optics, resample)?;
    let loader = if compensation.photosites { loader } else { loader.without_photosites() };
    if !lensed.is_ideal() {
        manifest.camera.pinhole = dipolar_face::PinholeRecord::of(&lensed.ideal());
    }
    lap("reflectance standard (merge, gain)", &mut clock, &mut timings);
    let sequence = manifest.sequence()?;
    let [width, height] = manifest.camera.pinhole.resolution;
    let (w, h) = (width as usize, height as usize);
    // The motion is estimated over the whole image (compensated or only reported): one band.
    let references = sequence.references_every > 0;
    let band_rows = if references { Some(0) } else { compensation.band_rows };
    let bands = loader.bands(loader.band_rows(loader.images().len(), band_rows));
    let mut frames = Frames {
        loader: &loader,
        bands,
        whole: None,
        saturated: vec![false; w * h],
        non_finite: vec![false; w * h],
        width: w,
        period: sequence.stripes.period_px(),
    };
    let undistorted = if lensed.is_ideal() { "" } else { ", lens undistortion" };
    progress.stage(
        &format!("merging exposures{undistorted} and decoding, band by band"),
        frames.bands.len() as u64,
    );
    let pass = frames.decode(&sequence, progress)?;
    let (columns, merge_s, decode_s) =
        (pass.columns, clock.elapsed().as_secs_f64() - pass.decode_s, pass.decode_s);
    let rows = frames.bands.first().map_or(0, |b| b.len());
    let bands = match frames.bands.len() {
        1 => "whole".to_string(),
        n => format!("{n} bands of {rows} rows"),
    };
    timings.push((format!("load and HDR merge{undistorted} ({bands})"), merge_s));
    timings.push(("structured light decoding".to_string(), decode_s));
    clock = Instant::now();
    progress.stage("triangulating", 1);
    let camera = manifest.camera.pinhole.pinhole();
    let projector = manifest.projector.pinhole.pinhole();
    let triangulate = |columns: &[Option<f64>]| {
        let mut geometry =
            geometry::triangulate(&camera, &projector, sequence.stripes.orientation(), columns);
        if let (true, Some(falloff)) = (compensation.optics, &manifest.projector.falloff) {
            // The projector's falloff where it lit each point: part of the irradiance.
            optics::dim_by_falloff(&mut geometry, &projector, &falloff.falloff());
        }
        geometry
    };
    let mut geometry = triangulate(&columns);
    drop(columns);
    lap("geometry", &mut clock, &mut timings);
    let mut moved = Vec::new();
    let motion = references.then(|| {
        let (summary, flagged) =
            compensate_motion(&mut frames, &geometry, &camera, &projector, &sequence, compensation);
        if summary.compensated {
            // The columns again, from the stripes at the first reference's pose.
            let whole = frames.whole.as_ref().expect("one band");
            geometry = triangulate(&decode::columns(whole, &sequence));
            moved = flagged;
        }
        lap("motion compensation (estimate, resample, decode again)", &mut clock, &mut timings);
        summary
    });
    let blur_px = optics::line_spread(
        &camera,
        &projector,
        manifest.camera.defocus.map(|d| d.defocus()),
        manifest.projector.defocus.map(|d| d.defocus()),
        &geometry,
    );
    let pixels = PixelStage {
        frames: &frames,
        geometry: &geometry,
        blur_px: &blur_px,
        stripes: sequence.stripes,
        eta,
        model,
    };
    let pool_px = (compensation.options.indirect == Indirect::Harmonics
        && compensation.indirect_pool_mm > 0.0)
        .then(|| indirect::radius_px(&geometry, camera.focal_px, compensation.indirect_pool_mm))
        .flatten();
    let (mut fits, mut mask, stream_input_s) = match pool_px {
        None => pixels.fit(compensation, None, "", progress, &mut timings)?,
        Some(radius_px) => {
            // Each pixel's own estimate, unclamped; their median over the pool; every
            // pixel matched again with it given.
            let options = FitOptions { indirect: Indirect::Free, ..compensation.options };
            let free = Compensation { options, ..compensation.clone() };
            let (first, first_mask, _) =
                pixels.fit(&free, None, " (1 of 2: each pixel's indirect light)", progress, &mut timings)?;
            let start = Instant::now();
            let pooled = indirect::pool(&first, &first_mask, w, h, radius_px);
            timings.push((
                format!("indirect light pooled ({radius_px} px radius)"),
                start.elapsed().as_secs_f64(),
            ));
            pixels.fit(
                compensation,
                Some(&pooled),
                " (2 of 2: pooled indirect light)",
                progress,
                &mut timings,
            )?
        }
    };
    for (i, &m) in moved.iter().enumerate() {
        let kept = matches!(
            mask[i],
            Reason::Undecodable
                | Reason::GrazingProjector
                | Reason::GrazingCamera
                | Reason::Saturated
                | Reason::NonFinite
        );
        if m && !kept {
            (mask[i], fits[i]) = (Reason::Moved, PixelFit::default());
        }
    }
    if let Some(cfa) = loader.mosaic() {
        let start = Instant::now();
        mosaic::fill(&mut fits, &mut mask, w, h, cfa);
        timings.push(("colours from the neighbouring photosites".to_string(), start.elapsed().as_secs_f64()));
    }
    let truth = truth::compare(&manifest, dir, !lensed.is_ideal(), &fits, &mask)?;
    Ok(Face {
        width,
        height,
        manifest,
        geometry,
        fits,
        mask,
        gain: loader.gain(),
        standard: loader.standard(),
        eta,
        model,
        timings,
        stream_input_s,
        truth,
        motion,
    })
}

/// Estimates the motion from the references of the (whole) merged capture and brings
/// its stripe images back to the first reference's pose (`fit::motion`); returns what
/// it found and, per pixel, whether it moved more than that corrects.
fn compensate_motion(
    frames: &mut Frames<'_>,
    geometry: &[Option<PixelGeometry>],
    camera: &dipolar_core::camera::Pinhole,
    projector: &dipolar_core::camera::Pinhole,
    sequence: &dipolar_core::sequence::SequenceSpec,
    compensation: &Compensation,
) -> (MotionSummary, Vec<bool>) {
    let none = |estimate| {
        (MotionSummary { estimate, compensated: false, moved: 0, largest_shift_px: 0.0 }, Vec::new())
    };
    let Some(whole) = frames.whole.as_mut() else { return none(None) };
    let orientation = sequence.stripes.orientation();
    let points: Vec<glam::DVec3> = geometry.iter().flatten().map(|g| g.position_mm).collect();
    let centre = points.iter().copied().sum::<glam::DVec3>() / points.len().max(1) as f64;
    let designs: Vec<Option<motion::Design>> = geometry
        .iter()
        .map(|g| g.as_ref().and_then(|g| motion::Design::of(g, camera, projector, orientation, centre)))
        .collect();
    let usable = |i: usize| {
        geometry[i].as_ref().is_some_and(|g| {
            !g.discontinuity && g.cos_camera >= pixels::MIN_COSINE && g.cos_projector >= pixels::MIN_COSINE
        }) && !whole.saturated[i]
            && !whole.non_finite[i]
    };
    let places = motion::Places::of(sequence);
    let coordinates = motion::coordinates(whole, &places);
    let estimate = motion::estimate(&coordinates, &usable, &designs, &places, centre);
    let Some(found) = estimate.clone().filter(|_| compensation.motion) else { return none(estimate) };
    let done = motion::compensate(whole, &sequence.stripes, &found, &designs, &places, &coordinates);
    let moved = done.moved.iter().filter(|&&m| m).count();
    (
        MotionSummary { estimate, compensated: true, moved, largest_shift_px: done.largest_shift_px },
        done.moved,
    )
}

/// The capture's merged images, band by band, for the per-pixel stage.
struct Frames<'a> {
    loader: &'a hdr::Loader<'a>,
    /// The camera rows of each band, top to bottom.
    bands: Vec<Range<usize>>,
    /// With one band: the first pass's merged images (every pattern).
    whole: Option<Merged>,
    /// Per pixel, from the first pass: saturated, or unreadable, in some pattern.
    saturated: Vec<bool>,
    non_finite: Vec<bool>,
    /// The camera's width, pixels.
    width: usize,
    /// The stripe period, images.
    period: u32,
}

/// What the first pass found: every pixel's column, and the seconds spent decoding.
struct FirstPass {
    columns: Vec<Option<f64>>,
    decode_s: f64,
}

impl Frames<'_> {
    /// The first pass: every pattern of each band merged and its columns decoded (the
    /// lit floor from the whole fully lit image), each pattern's saturated and unreadable
    /// pixels kept for the second pass; with one band, its images too.
    fn decode(
        &mut self,
        sequence: &dipolar_core::sequence::SequenceSpec,
        progress: &dyn Progress,
    ) -> Result<FirstPass> {
        let (loader, w) = (self.loader, self.width);
        let h = self.saturated.len() / w.max(1);
        let floor = if self.bands.len() > 1 {
            loader.merge(0..h, &[PatternImage::FullyLit])?.of(PatternImage::FullyLit).map(decode::lit_floor)
        } else {
            None
        };
        let all = loader.images().to_vec();
        let (mut columns, mut decode_s) = (Vec::with_capacity(w * h), 0.0);
        for rows in self.bands.clone() {
            let merged = loader.merge(rows.clone(), &all)?;
            let start = Instant::now();
            let floor =
                floor.or_else(|| merged.of(PatternImage::FullyLit).map(decode::lit_floor)).unwrap_or(0.0);
            columns.extend(decode::columns_in(&merged, sequence, floor));
            let pixels = rows.start * w..rows.end * w;
            self.saturated[pixels.clone()].copy_from_slice(&merged.saturated);
            self.non_finite[pixels].copy_from_slice(&merged.non_finite);
            decode_s += start.elapsed().as_secs_f64();
            if self.bands.len() == 1 {
                self.whole = Some(merged);
            }
            progress.advance(1);
        }
        Ok(FirstPass { columns, decode_s })
    }

    /// The fully lit and stripe images of the band `rows`, with the first pass's flags.
    fn band(&self, rows: Range<usize>) -> Result<Cow<'_, Merged>> {
        if let Some(whole) = &self.whole {
            return Ok(Cow::Borrowed(whole));
        }
        let images: Vec<PatternImage> = std::iter::once(PatternImage::FullyLit)
            .chain((0..self.period).map(|index| PatternImage::Stripe { index }))
            .collect();
        let mut merged = self.loader.merge(rows.clone(), &images)?;
        let w = self.width;
        let pixels = rows.start * w..rows.end * w;
        merged.saturated.copy_from_slice(&self.saturated[pixels.clone()]);
        merged.non_finite.copy_from_slice(&self.non_finite[pixels]);
        Ok(Cow::Owned(merged))
    }
}

/// What the per-pixel stage reads besides its options.
struct PixelStage<'a> {
    frames: &'a Frames<'a>,
    geometry: &'a [Option<PixelGeometry>],
    blur_px: &'a [f64],
    stripes: dipolar_core::StripePattern,
    eta: f64,
    model: dipolar_core::Model,
}

impl PixelStage<'_> {
    /// Fits every pixel (with `given` indirect light per pixel, if pooled), timing the
    /// tables and the fit under names ending in `pass`; returns the fits, the mask and
    /// the seconds merely reading the stage's input takes (its floor: the fastest of
    /// three [`pixels::stream_input`] passes, summed over the bands). Against what the
    /// camera records from each pixel's angle (a model with exit bands, unless
    /// `compensation.view` is off) the pixels are grouped by the fit's view node of their
    /// `cos_camera` (`model::toward::FIT_NODES`), each group matched against tables
    /// toward its centre, built one group at a time (a group's three tables are as large
    /// as the exitance's, so the memory stays that of one set), each group's bands merged
    /// in turn; else one group, the model's.
    fn fit(
        &self,
        compensation: &Compensation,
        given: Option<&[Option<[f32; 3]>]>,
        pass: &str,
        progress: &dyn Progress,
        timings: &mut Vec<(String, f64)>,
    ) -> Result<(Vec<PixelFit>, Vec<Reason>, f64)> {
        let geometry = self.geometry;
        let frames = self.frames;
        let stripes = self.stripes;
        let views = compensation.view && toward::resolves_views(self.model);
        let nodes = if views { toward::FIT_NODES } else { 1 };
        let node_of: Vec<Option<usize>> = geometry
            .iter()
            .map(|g| g.as_ref().map(|g| if views { toward::node(g.cos_camera, nodes) } else { 0 }))
            .collect();
        let mut fits = vec![PixelFit::default(); geometry.len()];
        let mut mask = vec![Reason::Undecodable; geometry.len()];
        let (mut table_s, mut fit_s, mut merge_s, mut stream_s) = (0.0, 0.0, 0.0, 0.0);
        let mut measured = vec![false; frames.bands.len()];
        let angles = if views { " (tables per view angle)" } else { "" };
        progress.stage(&format!("fitting pixels{angles}{pass}"), geometry.len() as u64);
        // Pixels without geometry are written as such by any group's pass: the first.
        let first = node_of.iter().flatten().min().copied().unwrap_or(0);
        for node in 0..nodes {
            let chosen = |i: usize| node_of[i] == Some(node) || (node == first && node_of[i].is_none());
            if !(0..geometry.len()).any(chosen) {
                continue;
            }
            let start = Instant::now();
            let model = if views { toward::toward_node(self.model, node, nodes) } else { self.model };
            let tables = crate::tables::build_channels_cached(stripes, self.eta, model)?;
            table_s += start.elapsed().as_secs_f64();
            for (b, rows) in frames.bands.iter().enumerate() {
                let w = frames.width;
                if !(rows.start * w..rows.end * w).any(chosen) {
                    continue;
                }
                let start = Instant::now();
                let merged = frames.band(rows.clone())?;
                merge_s += start.elapsed().as_secs_f64();
                let start = Instant::now();
                let out = pixels::Outputs { fits: &mut fits, mask: &mut mask };
                pixels::fit_pixels_into(
                    &merged,
                    geometry,
                    self.blur_px,
                    &tables,
                    compensation,
                    given,
                    &chosen,
                    out,
                    &|n| progress.advance(n),
                );
                fit_s += start.elapsed().as_secs_f64();
                if !measured[b] {
                    stream_s += pixels::stream_input_seconds(&merged, geometry, frames.period);
                    measured[b] = true;
                }
            }
        }
        let groups = if views { format!(" per view group, {nodes} groups at most") } else { String::new() };
        timings.push((format!("lookup tables (3 channels{groups}){pass}"), table_s));
        if frames.whole.is_none() {
            timings.push((format!("load and HDR merge again, lit and stripes{pass}"), merge_s));
        }
        timings.push((format!("per-pixel fit{pass}"), fit_s));
        Ok((fits, mask, stream_s))
    }
}

#[cfg(test)]
mod tests;
