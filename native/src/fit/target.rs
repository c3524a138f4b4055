//! `dipolar measure-optics`: a rig's blur and flat field measured from its own captures
//! of a matte target (docs/method.md section 4, "Measuring the optics"), the same
//! sequence a face capture records, read through the fit's first stages (merge, decode,
//! triangulate; no optics divided out).
//!
//! Three measurements, each of one thing:
//! - *the camera's blur* from the target's reflectance edges in the fully lit image
//!   (uniform light: only the camera blurs them), against each edge's depth;
//! - *the projector's blur* from every target point's stripe profile, whose line
//!   spread is `sigma_u^2 = sigma_p(d)^2 + (sigma_c(z) |grad u|)^2` (`optics.rs`): the
//!   camera's part, known from the edges, taken off;
//! - *the flat field* from the fully lit image over the irradiance the geometry gives:
//!   `reading / E = s B_p(q) B_c(x)` (`dipolar_core::camera::falloff`), the projector's
//!   corner loss and the camera's (on its natural `cos^4`) found by a grid search, then
//!   what that radial model leaves as a coarse map per device (`flat_map.rs`).
//!
//! Each lens's thin-lens model is fitted over the distances measured
//! (`dipolar_core::camera::measure::fit_thin_lens`), so captures at two or more depths
//! across the range a face will stand in give its depth of field.

use super::geometry::{self, PixelGeometry};
use super::{decode, flat_map, hdr, optics, undistort};
use crate::capture::{self, Manifest};
use crate::progress::Progress;
use anyhow::{Context, Result, bail};
use dipolar_core::camera::measure::{self, LensFit};
use dipolar_core::camera::{Falloff, Pinhole};
use dipolar_core::sequence::PatternImage;
use glam::DVec2;
use std::path::Path;

/// Every this many pixels along each axis a profile is measured (the blur is smooth).
const STRIDE: usize = 2;
/// Every this many pixels along each axis a flat-field point is taken.
const FLAT_STRIDE: usize = 4;
/// Samples each side of an edge's crossing.
const EDGE_REACH: usize = 10;
/// Pixels on each side of a crossing that must be flat (all target, or all not).
const EDGE_FLAT: usize = 5;
/// Projector pixels an edge's target side must keep from the projector image's border
/// (the light's own edge is the projector's blur, not the camera's).
const INSIDE_PROJECTOR_PX: f64 = 16.0;
/// Camera pixels a flat-field sample keeps from the target's edge (the camera's blur
/// darkens the last few).
const FLAT_MARGIN: usize = 4;
/// The target's points may lie this far (rms) from their plane.
const MAX_PLANE_RMS_MM: f64 = 1.0;
/// Median misfit of the target's profiles beyond their noise above which the target is
/// taken to spread light inside itself (an exponential spread of 1.5 projector px reads
/// 0.055, noisy Gaussian blur about 0).
pub const MATTE_MISFIT: f64 = 0.03;

/// What one target capture gave.
#[derive(Debug, Clone, Default)]
pub struct TargetSamples {
    /// The capture directory, as given.
    pub name: String,
    /// Per measured point: line spread across the stripes squared (projector px^2),
    /// `|grad u|` (projector px per camera px), camera depth and projector distance, mm.
    pub profiles: Vec<ProfileSample>,
    /// Per edge crossing: the camera's blur (camera px) and the edge's depth (mm).
    pub edges: Vec<(f64, f64)>,
    /// Per flat-field point, what the fully lit image read there.
    pub flat: Vec<FlatSample>,
    /// Median misfit of the profiles beyond their noise (`MatteSpread::misfit`).
    pub median_misfit: f64,
    /// Pixels with geometry.
    pub decoded: usize,
}

/// One stripe profile's measurement.
#[derive(Debug, Clone, Copy)]
pub struct ProfileSample {
    pub sigma_u_sq: f64,
    pub gradient: f64,
    pub depth_mm: f64,
    pub projector_distance_mm: f64,
}

/// One flat-field point of a target capture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatSample {
    /// `ln(reading / irradiance)`, the irradiance from the target's fitted plane.
    pub log_ratio: f64,
    /// The camera's `rho^2` at the point (`dipolar_core::camera::falloff`).
    pub camera_rho2: f64,
    /// The projector's `rho^2` where it lit the point.
    pub projector_rho2: f64,
    /// `ln` of the camera's natural `cos^4` there.
    pub log_natural: f64,
    /// The camera pixel, continuous.
    pub camera_px: DVec2,
    /// The projector pixel that lit it, continuous.
    pub projector_px: DVec2,
}

/// The rig's optics, measured.
#[derive(Debug, Clone)]
pub struct MeasuredOptics {
    pub camera: LensFit,
    pub projector: LensFit,
    pub camera_falloff: Falloff,
    pub projector_falloff: Falloff,
    /// Root-mean-square misfit of the flat field, as a fraction of the reading.
    pub flat_rms: f64,
    /// The same with the radial models alone (no maps).
    pub flat_rms_radial: f64,
}

impl MeasuredOptics {
    /// The optics as a rig file or `fit --optics` takes them (a sharp lens: none).
    pub fn optics(&self) -> optics::RigOptics {
        let lens = |d: dipolar_core::camera::Defocus| (!d.is_sharp()).then_some(d);
        optics::RigOptics {
            camera_defocus: lens(self.camera.defocus),
            camera_falloff: Some(self.camera_falloff.clone()),
            projector_defocus: lens(self.projector.defocus),
            projector_falloff: Some(self.projector_falloff.clone()),
        }
    }
}

/// Reads one target capture: merged without any flat field, undistorted, decoded and
/// triangulated as the fit does, then sampled.
pub fn read_target(dir: &Path, progress: &dyn Progress) -> Result<(Manifest, TargetSamples)> {
    progress.stage("verifying the target capture", 1);
    let manifest = capture::validate_with(dir, capture::Contents::Headers)?;
    read_validated_target(dir, manifest, progress)
}

/// [`read_target`] of a capture whose `manifest` was validated already (its headers).
pub fn read_validated_target(
    dir: &Path,
    mut manifest: Manifest,
    progress: &dyn Progress,
) -> Result<(Manifest, TargetSamples)> {
    progress.stage("loading and merging the target's exposures", 1);
    let mut merged = hdr::load_and_merge(dir, &manifest, true, false)?;
    let lensed = manifest.camera.pinhole.pinhole();
    if !lensed.is_ideal() {
        merged = undistort::Resample::to_ideal(&lensed).merged(merged);
        manifest.camera.pinhole = dipolar_face::PinholeRecord::of(&lensed.ideal());
    }
    let sequence = manifest.sequence()?;
    progress.stage("decoding and triangulating the target", 1);
    let columns = decode::columns(&merged, &sequence);
    let camera = manifest.camera.pinhole.pinhole();
    let projector = manifest.projector.pinhole.pinhole();
    let geometry = geometry::triangulate(&camera, &projector, sequence.stripes.orientation(), &columns);
    let (w, h) = (merged.width as usize, merged.height as usize);
    let full = merged.of(PatternImage::FullyLit).context("the capture has no fully lit image")?;
    let luminance = |i: usize| full[i].iter().map(|v| f64::from(*v)).sum::<f64>();
    let stripes: Vec<&[[f32; 3]]> = (0..sequence.stripes.period_px())
        .map(|index| merged.of(PatternImage::Stripe { index }).context("the capture has no stripe images"))
        .collect::<Result<_>>()?;
    let usable = |i: usize| -> Option<&PixelGeometry> {
        let g = geometry[i].as_ref()?;
        (!merged.saturated[i] && !merged.non_finite[i] && !g.discontinuity).then_some(g)
    };
    let forward = projector.world_from_view_rotation.col(2);
    let mut samples = TargetSamples {
        name: dir.display().to_string(),
        decoded: geometry.iter().flatten().count(),
        ..Default::default()
    };
    // Stripe profiles.
    let mut misfits = Vec::new();
    let mut profile = vec![0.0; stripes.len()];
    for y in (0..h).step_by(STRIDE) {
        for x in (0..w).step_by(STRIDE) {
            let i = y * w + x;
            let Some(g) = usable(i) else { continue };
            for (v, s) in profile.iter_mut().zip(&stripes) {
                *v = s[i].iter().map(|c| f64::from(*c)).sum();
            }
            let Some(spread) = measure::matte_line_spread(&profile, &sequence.stripes) else { continue };
            let Some(gradient) = optics::column_gradient(&geometry, w, h, x, y) else { continue };
            misfits.push(spread.misfit);
            samples.profiles.push(ProfileSample {
                sigma_u_sq: spread.sigma_px * spread.sigma_px,
                gradient,
                depth_mm: g.depth_mm,
                projector_distance_mm: (g.position_mm - projector.position_mm).dot(forward),
            });
        }
    }
    misfits.sort_by(f64::total_cmp);
    samples.median_misfit = misfits.get(misfits.len() / 2).copied().unwrap_or(0.0);
    samples.edges = edges(&geometry, w, h, &luminance, &projector);
    // Flat field, away from the target's edges, on the plane fitted to the target (the
    // triangulated normals of a blurred capture ripple by degrees, and its cosine with
    // them: 4 % of the irradiance in bands, measured).
    let (plane_point, plane_normal, plane_rms_mm) = target_plane(&camera, &geometry, w)?;
    if plane_rms_mm > MAX_PLANE_RMS_MM {
        bail!(
            "the target is not flat: its points lie {plane_rms_mm:.2} mm (rms) off the best plane; \
             measure-optics needs a flat board"
        );
    }
    let near_edge = |x: usize, y: usize| {
        let (x0, x1) = (x.saturating_sub(FLAT_MARGIN), (x + FLAT_MARGIN).min(w - 1));
        let (y0, y1) = (y.saturating_sub(FLAT_MARGIN), (y + FLAT_MARGIN).min(h - 1));
        (y0..=y1).any(|yy| (x0..=x1).any(|xx| geometry[yy * w + xx].is_none()))
    };
    let rho2 = |pinhole: &Pinhole, px: DVec2| 1.0 - Falloff::radial(1.0, false).relative(pinhole, px);
    let natural = Falloff::radial(0.0, true);
    for y in (0..h).step_by(FLAT_STRIDE) {
        for x in (0..w).step_by(FLAT_STRIDE) {
            let i = y * w + x;
            if usable(i).is_none() || near_edge(x, y) {
                continue;
            }
            let px = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
            let Some(point) = camera.ray_on_plane(px, plane_point, plane_normal) else { continue };
            let Some(q) = projector.project(point) else { continue };
            let to_projector = projector.position_mm - point;
            let d2 = to_projector.length_squared();
            let irradiance = plane_normal.dot(to_projector).abs() / (d2 * d2.sqrt());
            let reading = luminance(i);
            if !(reading > 0.0 && irradiance > 0.0) {
                continue;
            }
            let sample = FlatSample {
                log_ratio: (reading / irradiance).ln(),
                camera_rho2: rho2(&camera, px),
                projector_rho2: rho2(&projector, q),
                log_natural: natural.relative(&camera, px).ln(),
                camera_px: px,
                projector_px: q,
            };
            let values = [sample.log_ratio, sample.camera_rho2, sample.projector_rho2, sample.log_natural];
            if values.iter().all(|v| v.is_finite()) && q.is_finite() {
                samples.flat.push(sample);
            }
        }
    }
    Ok((manifest, samples))
}

/// The plane through the target's triangulated points, `z = a x + b y + c` in the
/// camera's view frame by least squares, twice leaving out points more than 4 median
/// deviations off: a point on it, its unit normal (world) and the points' rms distance
/// from it, mm.
fn target_plane(
    camera: &Pinhole,
    geometry: &[Option<PixelGeometry>],
    w: usize,
) -> Result<(glam::DVec3, glam::DVec3, f64)> {
    let mut points: Vec<glam::DVec3> = geometry
        .iter()
        .enumerate()
        .filter(|(i, g)| g.is_some() && (i % w).is_multiple_of(STRIDE) && (i / w).is_multiple_of(STRIDE))
        .filter_map(|(_, g)| g.as_ref().map(|g| camera.view_from_world(g.position_mm)))
        .filter(|p| p.is_finite())
        .collect();
    let fit = |points: &[glam::DVec3]| -> Option<glam::DVec3> {
        let (mut a, mut r) = (glam::DMat3::ZERO, glam::DVec3::ZERO);
        for p in points {
            let x = glam::DVec3::new(p.x, p.y, 1.0);
            a += glam::DMat3::from_cols(x * x.x, x * x.y, x * x.z);
            r += x * p.z;
        }
        (a.determinant().abs() > 1e-9).then(|| a.inverse() * r)
    };
    let residual = |c: glam::DVec3, p: &glam::DVec3| p.z - (c.x * p.x + c.y * p.y + c.z);
    let mut coefficients = None;
    for _ in 0..3 {
        if points.len() < 100 {
            bail!(
                "{} points of the target triangulated (at least 100 needed): is it in the light and decoded?",
                points.len()
            );
        }
        let c = fit(&points).context("the target's points lie on a line")?;
        let mut dev: Vec<f64> = points.iter().map(|p| residual(c, p).abs()).collect();
        dev.sort_by(f64::total_cmp);
        let mad = dev[dev.len() / 2].max(1e-6);
        points.retain(|p| residual(c, p).abs() <= 4.0 * mad);
        coefficients = Some(c);
    }
    let c = fit(&points).or(coefficients).context("the target's points lie on a line")?;
    let normal_view = glam::DVec3::new(-c.x, -c.y, 1.0).normalize();
    // Distance from the plane: the z residual times the normal's z.
    let rms = (points.iter().map(|p| (residual(c, p) * normal_view.z).powi(2)).sum::<f64>()
        / points.len() as f64)
        .sqrt();
    let rotation = camera.world_from_view_rotation;
    Ok((rotation * glam::DVec3::new(0.0, 0.0, c.z) + camera.position_mm, rotation * normal_view, rms))
}

/// The camera's blur at every usable crossing of the target's edge along a row or a
/// column: `(sigma camera px, depth mm)`.
fn edges(
    geometry: &[Option<PixelGeometry>],
    w: usize,
    h: usize,
    luminance: &dyn Fn(usize) -> f64,
    projector: &Pinhole,
) -> Vec<(f64, f64)> {
    let inside = |g: &PixelGeometry| {
        projector.project(g.position_mm).is_some_and(|q| {
            let (pw, ph) = (f64::from(projector.width), f64::from(projector.height));
            let m = INSIDE_PROJECTOR_PX;
            q.x > m && q.x < pw - m && q.y > m && q.y < ph - m
        })
    };
    // Along rows (a line is y fixed, x along) and columns (transposed).
    let mut out = Vec::new();
    for rows in [true, false] {
        let (lines, len) = if rows { (h, w) } else { (w, h) };
        let index = |line: usize, at: usize| if rows { line * w + at } else { at * w + line };
        // Per line, the crossings found: (position along the line, sigma, depth).
        let mut found: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); lines];
        for (line, crossings) in found.iter_mut().enumerate() {
            let has = |at: usize| geometry[index(line, at)].is_some();
            for at in EDGE_REACH..len.saturating_sub(EDGE_REACH + 1) {
                if has(at) == has(at + 1) {
                    continue;
                }
                let target_side = if has(at) { at } else { at + 1 };
                let flat = (1..=EDGE_FLAT).all(|k| {
                    let (t, v) = if has(at) { (at + 1 - k, at + k) } else { (at + k, at + 1 - k) };
                    has(t) && !has(v)
                });
                let Some(g) = geometry[index(line, target_side)].as_ref() else { continue };
                if !flat || !inside(g) {
                    continue;
                }
                let start = at + 1 - EDGE_REACH;
                let line_samples: Vec<f64> =
                    (start..=at + EDGE_REACH).map(|k| luminance(index(line, k))).collect();
                if let Some(e) = measure::edge_spread(&line_samples) {
                    crossings.push((start as f64 + e.position, e.sigma, g.depth_mm));
                }
            }
        }
        // The edge's slope across lines: the crossing 2 lines away on either side.
        for line in 2..lines.saturating_sub(2) {
            for &(at, sigma, depth) in &found[line] {
                let near = |l: usize| found[l].iter().find(|c| (c.0 - at).abs() < 4.0).map(|c| c.0);
                let (Some(before), Some(after)) = (near(line - 2), near(line + 2)) else { continue };
                let slope = (after - before) / 4.0;
                if slope.abs() <= 0.5 {
                    out.push((sigma / (1.0 + slope * slope).sqrt(), depth));
                }
            }
        }
    }
    out
}

/// The rig's optics from the samples of its target captures (`focal_px` of camera and
/// projector).
pub fn measure(targets: &[TargetSamples], camera: &Pinhole, projector: &Pinhole) -> Result<MeasuredOptics> {
    let edges: Vec<(f64, f64)> =
        targets.iter().flat_map(|t| t.edges.iter().map(|&(s, z)| (z, s * s))).collect();
    if edges.len() < 10 {
        bail!(
            "{} edge crossings in the targets' fully lit images (at least 10 needed): the camera's blur is measured \
             on a sharp dark-bright edge of the target inside the projector's light (the target's own border \
             against a dark background, or a printed dark band); see docs/method.md section 4",
            edges.len()
        );
    }
    let camera_lens = measure::fit_thin_lens(&edges, camera.focal_px).context("no usable edge crossings")?;
    let projector_obs: Vec<(f64, f64)> = targets
        .iter()
        .flat_map(|t| t.profiles.iter())
        .map(|p| {
            let camera_px = camera_lens.defocus.sigma_px(p.depth_mm, camera.focal_px) * p.gradient;
            (p.projector_distance_mm, p.sigma_u_sq - camera_px * camera_px)
        })
        .collect();
    if projector_obs.len() < 10 {
        bail!(
            "{} measurable stripe profiles on the targets (at least 10 needed): is the target in the projector's \
             light, decoded, and matte?",
            projector_obs.len()
        );
    }
    let projector_lens =
        measure::fit_thin_lens(&projector_obs, projector.focal_px).context("no usable stripe profiles")?;
    let flat: Vec<&[FlatSample]> =
        targets.iter().map(|t| t.flat.as_slice()).filter(|f| !f.is_empty()).collect();
    let points: usize = flat.iter().map(|f| f.len()).sum();
    if points < 10 {
        bail!("{points} flat-field points on the targets (at least 10 needed)");
    }
    let (camera_corner, projector_corner, flat_rms_radial) = flat_field(&flat);
    let mut camera_falloff = Falloff::radial(camera_corner, true);
    let mut projector_falloff = Falloff::radial(projector_corner, false);
    let size = |p: &Pinhole| DVec2::new(f64::from(p.width), f64::from(p.height));
    let maps = flat_map::fit(&flat, &camera_falloff, &projector_falloff, size(camera), size(projector));
    let flat_rms = maps.as_ref().map_or(flat_rms_radial, |m| m.rms);
    if let Some(maps) = maps {
        camera_falloff.map = Some(maps.camera);
        projector_falloff.map = Some(maps.projector);
    }
    Ok(MeasuredOptics {
        camera: camera_lens,
        projector: projector_lens,
        camera_falloff,
        projector_falloff,
        flat_rms,
        flat_rms_radial,
    })
}

/// The corner losses `(camera, projector)` of least squared misfit in
/// `ln(reading / E) = ln s + ln(1 - c_p rho_p^2) + ln(1 - c_c rho_c^2) + ln cos^4`,
/// `s` free per capture (its exposure and the irradiance's unit), by grids of 0.05, 0.005 and 0.0005 over [0, 0.95]; and the root-mean-square
/// misfit, as a fraction.
pub(super) fn flat_field(captures: &[&[FlatSample]]) -> (f64, f64, f64) {
    let points: usize = captures.iter().map(|c| c.len()).sum();
    let cost = |camera: f64, projector: f64| {
        let mut total = 0.0;
        for flat in captures {
            let (mut sum, mut sum_sq) = (0.0, 0.0);
            for f in flat.iter() {
                let r = f.log_ratio
                    - f.log_natural
                    - (1.0 - camera * f.camera_rho2).ln()
                    - (1.0 - projector * f.projector_rho2).ln();
                sum += r;
                sum_sq += r * r;
            }
            let mean = sum / flat.len() as f64;
            total += (sum_sq - mean * sum).max(0.0);
        }
        total / points as f64
    };
    let search = |(c0, p0): (f64, f64), step: f64, n: i32| {
        let mut best = (f64::INFINITY, c0, p0);
        for i in -n..=n {
            for j in -n..=n {
                let (c, p) = (c0 + f64::from(i) * step, p0 + f64::from(j) * step);
                if !((0.0..=0.95).contains(&c) && (0.0..=0.95).contains(&p)) {
                    continue;
                }
                let e = cost(c, p);
                if e < best.0 {
                    best = (e, c, p);
                }
            }
        }
        best
    };
    let coarse = search((0.5, 0.5), 0.05, 10);
    let fine = search((coarse.1, coarse.2), 0.005, 10);
    let finest = search((fine.1, fine.2), 0.0005, 10);
    (finest.1, finest.2, finest.0.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flat_field_search_finds_both_corners_where_parallax_separates_them() {
        // rho^2 of camera and projector vary independently over the samples.
        let (camera, projector) = (0.2, 0.3);
        let flat: Vec<FlatSample> = (0..400)
            .map(|i| {
                let (rc, rp) = (f64::from(i % 20) / 20.0, f64::from(i / 20) / 20.0);
                let n = -0.1 * rc;
                let y = 0.7f64.ln() + n + (1.0 - camera * rc).ln() + (1.0 - projector * rp).ln();
                FlatSample {
                    log_ratio: y,
                    camera_rho2: rc,
                    projector_rho2: rp,
                    log_natural: n,
                    camera_px: DVec2::ZERO,
                    projector_px: DVec2::ZERO,
                }
            })
            .collect();
        // Two captures of different exposure.
        let other: Vec<FlatSample> =
            flat.iter().map(|f| FlatSample { log_ratio: f.log_ratio + 0.4, ..*f }).collect();
        let (c, p, rms) = flat_field(&[&flat, &other]);
        assert!((c - camera).abs() < 1e-3 && (p - projector).abs() < 1e-3 && rms < 1e-3, "{c} {p} {rms}");
    }
}
