//! The optics' line spread at every pixel (docs/method.md section 4, "Defocus"): what the
//! projector's and the camera's blur do to the stripes a pixel records, as one Gaussian
//! across the stripes in projector pixels, which the matcher multiplies into the model
//! harmonic by harmonic.
//!
//! The projector blurs the pattern it throws, by `sigma_p(d)` projector pixels at the
//! lit point's distance `d` along its axis. The camera blurs the image it records, by
//! `sigma_c(z)` camera pixels at depth `z`; across the stripes that is
//! `sigma_c |grad u|` projector pixels, `grad u` the decoded projector coordinate's
//! gradient over camera pixels (a 2-D Gaussian of `f(u(x))`, `u` locally linear, is a
//! 1-D Gaussian in `u`). Gaussians add in variance:
//! `sigma_u^2 = sigma_p(d)^2 + (sigma_c(z) |grad u|)^2`.
//!
//! And the projector's brightness falloff where it lit each point, which is part of the
//! irradiance the fit divides by ([`dim_by_falloff`]); the camera's vignetting is divided
//! out of the images when they are merged (`hdr.rs`).

use super::geometry::PixelGeometry;
use crate::capture::{CameraCalibration, DefocusRecord, FalloffRecord, Manifest, ProjectorCalibration};
use dipolar_core::camera::pixel_area::PixelFootprint;
use dipolar_core::camera::{Defocus, Falloff, Pinhole};

/// A rig's optics taken instead of those a capture records (`dipolar fit --optics RIG`:
/// optics measured after the capture, `dipolar measure-optics`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RigOptics {
    pub camera_defocus: Option<Defocus>,
    pub camera_falloff: Option<Falloff>,
    pub projector_defocus: Option<Defocus>,
    pub projector_falloff: Option<Falloff>,
}

impl RigOptics {
    /// The optics a rig file carries (none: sharp and uniform).
    pub fn of_rig(rig: &crate::capture::rig::Rig) -> Self {
        Self {
            camera_defocus: rig.camera.defocus.as_ref().map(|d| d.defocus()),
            camera_falloff: rig.camera.falloff.as_ref().map(|f| f.falloff()),
            projector_defocus: rig.projector.defocus.as_ref().map(|d| d.defocus()),
            projector_falloff: rig.projector.falloff.as_ref().map(|f| f.falloff()),
        }
    }

    /// `manifest` with these optics in place of its own.
    pub fn apply(&self, manifest: &mut Manifest) {
        self.apply_to(&mut manifest.camera, &mut manifest.projector);
    }

    /// The calibrations (a manifest's or a rig file's) with these optics in place of
    /// their own.
    pub fn apply_to(&self, camera: &mut CameraCalibration, projector: &mut ProjectorCalibration) {
        camera.defocus = self.camera_defocus.map(DefocusRecord::of);
        camera.falloff = self.camera_falloff.as_ref().map(FalloffRecord::of);
        projector.defocus = self.projector_defocus.map(DefocusRecord::of);
        projector.falloff = self.projector_falloff.as_ref().map(FalloffRecord::of);
    }
}

/// The line spread across the stripes of every pixel with geometry, projector pixels
/// (0 elsewhere, and everywhere when neither lens is known to blur).
pub fn line_spread(
    camera: &Pinhole,
    projector: &Pinhole,
    camera_lens: Option<Defocus>,
    projector_lens: Option<Defocus>,
    geometry: &[Option<PixelGeometry>],
) -> Vec<f64> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    if camera_lens.is_none() && projector_lens.is_none() {
        return vec![0.0; geometry.len()];
    }
    let forward = projector.world_from_view_rotation.col(2);
    (0..geometry.len())
        .map(|i| {
            let Some(g) = &geometry[i] else { return 0.0 };
            let projector_px = projector_lens.map_or(0.0, |lens| {
                let distance = (g.position_mm - projector.position_mm).dot(forward);
                lens.sigma_px(distance, projector.focal_px)
            });
            let camera_px = camera_lens.map_or(0.0, |lens| {
                let across = column_gradient(geometry, w, h, i % w, i / w).unwrap_or(0.0);
                lens.sigma_px(g.depth_mm, camera.focal_px) * across
            });
            let sigma = projector_px.hypot(camera_px);
            if sigma.is_finite() { sigma } else { 0.0 }
        })
        .collect()
}

/// `|grad u|` at pixel (`x`, `y`) of a `w` x `h` geometry: the decoded projector
/// coordinate's change per camera pixel ([`column_steps`]' length); `None` where the
/// pixel or both neighbours on each axis have no geometry.
pub fn column_gradient(
    geometry: &[Option<PixelGeometry>],
    w: usize,
    h: usize,
    x: usize,
    y: usize,
) -> Option<f64> {
    column_steps(geometry, w, h, x, y).map(|s| s.along_x_px.hypot(s.along_y_px))
}

/// The decoded projector coordinate's change over one camera pixel along the image's
/// `x` and `y` at pixel (`x`, `y`): by central differences (one-sided at an edge of the
/// decoded region, 0 along an axis with no neighbour); the pixel's footprint across
/// the stripes. `None` where the pixel or both neighbours on each axis have no geometry.
pub fn column_steps(
    geometry: &[Option<PixelGeometry>],
    w: usize,
    h: usize,
    x: usize,
    y: usize,
) -> Option<PixelFootprint> {
    let column = |x: usize, y: usize| geometry[y * w + x].as_ref().map(|g| g.column_px);
    let here = column(x, y)?;
    let along = |back: Option<f64>, ahead: Option<f64>| match (back, ahead) {
        (Some(b), Some(a)) => Some(0.5 * (a - b)),
        (Some(b), None) => Some(here - b),
        (None, Some(a)) => Some(a - here),
        (None, None) => None,
    };
    let gx =
        along(x.checked_sub(1).and_then(|x| column(x, y)), (x + 1 < w).then(|| column(x + 1, y)).flatten());
    let gy =
        along(y.checked_sub(1).and_then(|y| column(x, y)), (y + 1 < h).then(|| column(x, y + 1)).flatten());
    let steps = PixelFootprint { along_x_px: gx.unwrap_or(0.0), along_y_px: gy.unwrap_or(0.0) };
    (steps.is_finite() && (gx.is_some() || gy.is_some())).then_some(steps)
}

/// Multiplies each pixel's irradiance by the projector's relative brightness where it
/// lit the pixel's point (the point projected into the projector; unchanged where it
/// projects nowhere).
pub fn dim_by_falloff(geometry: &mut [Option<PixelGeometry>], projector: &Pinhole, falloff: &Falloff) {
    for g in geometry.iter_mut().flatten() {
        if let Some(q) = projector.project(g.position_mm) {
            g.irradiance *= falloff.relative(projector, q);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn geometry_of_plane(w: usize, h: usize, scale: f64) -> Vec<Option<PixelGeometry>> {
        (0..w * h)
            .map(|i| {
                Some(PixelGeometry {
                    position_mm: DVec3::new(0.0, 0.0, 600.0),
                    normal: DVec3::NEG_Z,
                    depth_mm: 600.0,
                    pitch_mm: 0.3,
                    irradiance: 1.0,
                    cos_projector: 1.0,
                    cos_camera: 1.0,
                    discontinuity: false,
                    column_px: scale * (i % w) as f64,
                    facing_pitch_mm: 0.3,
                })
            })
            .collect()
    }

    #[test]
    fn spreads_add_in_variance_and_the_camera_counts_in_projector_pixels() {
        let camera =
            Pinhole::look_at([8, 6], 30.0, DVec3::ZERO, DVec3::Z * 600.0, DVec3::NEG_Y, Default::default());
        let projector = camera;
        let g = geometry_of_plane(8, 6, 1.6);
        let none = line_spread(&camera, &projector, None, None, &g);
        assert!(none.iter().all(|s| *s == 0.0));
        let both =
            line_spread(&camera, &projector, Some(Defocus::constant(0.7)), Some(Defocus::constant(1.0)), &g);
        // 1.6 projector pixels per camera pixel: 0.7 camera px is 1.12 projector px.
        let want = 1.0f64.hypot(0.7 * 1.6);
        assert!(both.iter().all(|s| (s - want).abs() < 1e-12), "{both:?}");
        // A thin lens in focus at 600 mm adds nothing there.
        let lens = Defocus { floor_px: 1.0, focus_mm: 600.0, aperture_mm: 20.0 };
        let focused = line_spread(&camera, &projector, None, Some(lens), &g);
        assert!(focused.iter().all(|s| (s - 1.0).abs() < 1e-12));
    }
}
