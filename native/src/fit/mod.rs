//! `dipolar fit`: from a capture directory to a face, stage by stage
//! (docs/method.md sections 4 to 6): [`hdr`] loads and merges exposures and calibrates by
//! the reflectance standard; [`decode`] reads the structured light; [`geometry`]
//! triangulates; [`optics`] finds each pixel's blur across the stripes; [`pixels`] corrects, fits and masks each pixel; [`mod@write`] writes the
//! face directory (`docs/face-format.md`).

pub mod decode;
pub mod geometry;
pub mod glb;
pub mod hdr;
pub mod optics;
pub mod pixels;
pub mod truth;
pub mod undistort;
pub mod write;

use crate::capture::{self, Manifest};
use crate::progress::Progress;
use anyhow::Result;
use geometry::PixelGeometry;
use hdr::Merged;
use pixels::{Compensation, PixelFit, Reason};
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
}

/// Runs the whole fit on the capture in `dir`.
/// `eta` is the skin's relative index of refraction the tables assume, `model` the
/// transport model they are built from.
pub fn fit_capture(
    dir: &Path,
    eta: f64,
    model: dipolar_core::Model,
    compensation: &Compensation,
    progress: &dyn Progress,
) -> Result<Face> {
    let mut timings = Vec::new();
    let mut clock = Instant::now();
    let mut lap = |name: &str, timings: &mut Vec<(String, f64)>| {
        timings.push((name.to_string(), clock.elapsed().as_secs_f64()));
        clock = Instant::now();
    };
    progress.stage("verifying the capture", 1);
    let manifest = capture::validate_with(dir, capture::Contents::Headers)?;
    lap("verify (checksums, sizes, order)", &mut timings);
    progress.stage("loading and merging exposures", 1);
    let mut manifest = manifest;
    let mut merged: Merged = hdr::load_and_merge(dir, &manifest, compensation.hdr, compensation.optics)?;
    lap("load and HDR merge", &mut timings);
    // A camera with a lens: from here on, the ideal pinhole's images (and the face's
    // camera is that pinhole).
    let lensed = manifest.camera.pinhole.pinhole();
    if !lensed.is_ideal() {
        progress.stage("undoing the camera's lens distortion", 1);
        merged = undistort::Resample::to_ideal(&lensed).merged(merged);
        manifest.camera.pinhole = dipolar_face::PinholeRecord::of(&lensed.ideal());
        lap("lens undistortion", &mut timings);
    }
    let sequence = manifest.sequence()?;
    progress.stage("decoding structured light", 1);
    let columns = decode::columns(&merged, &sequence);
    lap("structured light decoding", &mut timings);
    progress.stage("triangulating", 1);
    let camera = manifest.camera.pinhole.pinhole();
    let projector = manifest.projector.pinhole.pinhole();
    let mut geometry = geometry::triangulate(&camera, &projector, sequence.stripes.orientation(), &columns);
    if let (true, Some(falloff)) = (compensation.optics, manifest.projector.falloff) {
        // The projector's falloff where it lit each point: part of the irradiance.
        optics::dim_by_falloff(&mut geometry, &projector, falloff.falloff());
    }
    lap("geometry", &mut timings);
    progress.stage("lookup tables", 1);
    let tables = crate::tables::build_channels_cached(sequence.stripes, eta, model)?;
    lap("lookup tables (3 channels)", &mut timings);
    let blur_px = optics::line_spread(
        &camera,
        &projector,
        manifest.camera.defocus.map(|d| d.defocus()),
        manifest.projector.defocus.map(|d| d.defocus()),
        &geometry,
    );
    progress.stage("fitting pixels", geometry.len() as u64);
    let (fits, mask) =
        pixels::fit_pixels(&merged, &geometry, &blur_px, &tables, compensation, &|n| progress.advance(n));
    lap("per-pixel fit", &mut timings);
    let stream_input_s = pixels::stream_input_seconds(&merged, &geometry, sequence.stripes.period_px());
    let truth = truth::compare(&manifest, dir, !lensed.is_ideal(), &fits, &mask)?;
    Ok(Face {
        width: merged.width,
        height: merged.height,
        manifest,
        geometry,
        fits,
        mask,
        gain: merged.gain,
        eta,
        model,
        timings,
        stream_input_s,
        truth,
    })
}

#[cfg(test)]
mod tests;
