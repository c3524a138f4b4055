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
use dipolar_core::{FitOptions, Indirect};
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
    if let Some(optics) = &compensation.optics_from {
        optics.apply(&mut manifest);
    }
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
    if let (true, Some(falloff)) = (compensation.optics, &manifest.projector.falloff) {
        // The projector's falloff where it lit each point: part of the irradiance.
        optics::dim_by_falloff(&mut geometry, &projector, &falloff.falloff());
    }
    lap("geometry", &mut timings);
    let blur_px = optics::line_spread(
        &camera,
        &projector,
        manifest.camera.defocus.map(|d| d.defocus()),
        manifest.projector.defocus.map(|d| d.defocus()),
        &geometry,
    );
    let pixels = PixelStage {
        merged: &merged,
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
    let (fits, mask) = match pool_px {
        None => pixels.fit(compensation, None, "", progress, &mut timings)?,
        Some(radius_px) => {
            // Each pixel's own estimate, unclamped; their median over the pool; every
            // pixel matched again with it given.
            let options = FitOptions { indirect: Indirect::Free, ..compensation.options };
            let free = Compensation { options, ..compensation.clone() };
            let (first, first_mask) =
                pixels.fit(&free, None, " (1 of 2: each pixel's indirect light)", progress, &mut timings)?;
            let start = Instant::now();
            let pooled =
                indirect::pool(&first, &first_mask, merged.width as usize, merged.height as usize, radius_px);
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
        standard: merged.standard,
        eta,
        model,
        timings,
        stream_input_s,
        truth,
    })
}

/// What the per-pixel stage reads besides its options.
struct PixelStage<'a> {
    merged: &'a Merged,
    geometry: &'a [Option<PixelGeometry>],
    blur_px: &'a [f64],
    stripes: dipolar_core::StripePattern,
    eta: f64,
    model: dipolar_core::Model,
}

impl PixelStage<'_> {
    /// Fits every pixel (with `given` indirect light per pixel, if pooled), timing the
    /// tables and the fit under names ending in `pass`. Against what the camera records
    /// from each pixel's angle (a model with exit bands, unless `compensation.view` is
    /// off) the pixels are grouped by the fit's view node of their `cos_camera`
    /// (`model::toward::FIT_NODES`), each group matched against tables toward its
    /// centre, built one group at a time (a group's three tables are as large as the
    /// exitance's, so the memory stays that of one set); else one group, the model's.
    fn fit(
        &self,
        compensation: &Compensation,
        given: Option<&[Option<[f32; 3]>]>,
        pass: &str,
        progress: &dyn Progress,
        timings: &mut Vec<(String, f64)>,
    ) -> Result<(Vec<PixelFit>, Vec<Reason>)> {
        let geometry = self.geometry;
        let views = compensation.view && toward::resolves_views(self.model);
        let nodes = if views { toward::FIT_NODES } else { 1 };
        let node_of: Vec<Option<usize>> = geometry
            .iter()
            .map(|g| g.as_ref().map(|g| if views { toward::node(g.cos_camera, nodes) } else { 0 }))
            .collect();
        let mut fits = vec![PixelFit::default(); geometry.len()];
        let mut mask = vec![Reason::Undecodable; geometry.len()];
        let (mut table_s, mut fit_s) = (0.0, 0.0);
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
            let tables = crate::tables::build_channels_cached(self.stripes, self.eta, model)?;
            table_s += start.elapsed().as_secs_f64();
            let start = Instant::now();
            let out = pixels::Outputs { fits: &mut fits, mask: &mut mask };
            let (merged, blur_px) = (self.merged, self.blur_px);
            pixels::fit_pixels_into(
                merged,
                geometry,
                blur_px,
                &tables,
                compensation,
                given,
                &chosen,
                out,
                &|n| progress.advance(n),
            );
            fit_s += start.elapsed().as_secs_f64();
        }
        let groups = if views { format!(" per view group, {nodes} groups at most") } else { String::new() };
        timings.push((format!("lookup tables (3 channels{groups}){pass}"), table_s));
        timings.push((format!("per-pixel fit{pass}"), fit_s));
        Ok((fits, mask))
    }
}

#[cfg(test)]
mod tests;
