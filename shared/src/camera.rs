//! The camera model: a calibrated pinhole with a lens, for the capture camera, the
//! projector, the viewer's cameras and the renderers' texels alike (`docs/method.md`,
//! "Conventions"). The one place rays are cast and points projected.
//!
//! View space follows the computer-vision convention: x right, y down, z forward.
//! Pixel `(u, v)` covers `[u, u+1) x [v, v+1)`, so the optical axis of a pinhole built
//! by [`Pinhole::look_at`] passes through the image centre `(W/2, H/2)`; square pixels,
//! `f = (W/2) / tan(fov/2)`. A calibrated pinhole may have its own vertical focal length
//! and lens distortion ([`Distortion`]): pixel = centre + (fx, fy) * distort(X/Z, Y/Z).

pub mod defocus;
pub mod falloff;
pub mod lens;
pub mod measure;
pub mod mosaic;
pub mod pixel_area;

pub use defocus::Defocus;
pub use falloff::Falloff;
pub use lens::Distortion;
pub use mosaic::{Cfa, Demosaic};

use glam::{DMat3, DVec2, DVec3};

/// A calibrated pinhole: intrinsics and pose (`world_from_view`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Horizontal focal length in pixels.
    pub focal_px: f64,
    /// Vertical focal length in pixels (`focal_px` for square pixels).
    pub focal_y_px: f64,
    /// The lens (none for a scene's ideal pinholes).
    pub distortion: Distortion,
    /// Principal point, pixels.
    pub centre_px: DVec2,
    /// Columns: right, down, forward in world coordinates.
    pub world_from_view_rotation: DMat3,
    /// The pinhole's position, mm.
    pub position_mm: DVec3,
}

impl Pinhole {
    /// A pinhole of `resolution` at `position_mm` looking at `look_at_mm` with `up` up
    /// (right = forward x up, down = forward x right), `fov_deg` across the width, the
    /// principal point at the image centre, square pixels, and `distortion`. Degenerate
    /// input stays finite: `up` along the view direction takes some perpendicular as
    /// right, and `look_at_mm` at the position looks along +z (a scene file's views are
    /// refused before that by `scene::parse`).
    pub fn look_at(
        resolution: [u32; 2],
        fov_deg: f64,
        position_mm: DVec3,
        look_at_mm: DVec3,
        up: DVec3,
        distortion: Distortion,
    ) -> Self {
        let position = position_mm;
        let forward = (look_at_mm - position).try_normalize().unwrap_or(DVec3::Z);
        let right = forward.cross(up).try_normalize().unwrap_or_else(|| forward.any_orthonormal_vector());
        let down = forward.cross(right);
        let [w, h] = resolution;
        let focal = 0.5 * f64::from(w) / libm::tan(0.5 * fov_deg.to_radians());
        Self {
            width: w,
            height: h,
            focal_px: focal,
            focal_y_px: focal,
            distortion,
            centre_px: DVec2::new(0.5 * f64::from(w), 0.5 * f64::from(h)),
            world_from_view_rotation: DMat3::from_cols(right, down, forward),
            position_mm: position,
        }
    }

    /// A world point in view coordinates (mm).
    pub fn view_from_world(&self, p: DVec3) -> DVec3 {
        self.world_from_view_rotation.transpose() * (p - self.position_mm)
    }

    /// The largest normalised image radius (the corners' `|(X/Z, Y/Z)|` before the lens).
    pub fn corner_radius(&self) -> f64 {
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
            .iter()
            .map(|&(u, v)| {
                libm::hypot((u - self.centre_px.x) / self.focal_px, (v - self.centre_px.y) / self.focal_y_px)
            })
            .fold(0.0, f64::max)
    }

    /// Whether pixels are square and the lens ideal.
    pub fn is_ideal(&self) -> bool {
        self.focal_y_px == self.focal_px && self.distortion.is_none()
    }

    /// The same pose and principal point through an ideal lens with square pixels of
    /// the horizontal focal length: what the fit resamples a distorted camera to.
    pub fn ideal(&self) -> Self {
        Self { focal_y_px: self.focal_px, distortion: Distortion::NONE, ..*self }
    }

    /// Continuous pixel coordinates of a view-space point in front of the pinhole.
    pub fn project_view(&self, q: DVec3) -> Option<DVec2> {
        if q.z <= 0.0 {
            return None;
        }
        let n = DVec2::new(q.x / q.z, q.y / q.z);
        if self.is_ideal() {
            return Some(self.centre_px + self.focal_px * n);
        }
        Some(pixel_of(DVec2::new(self.focal_px, self.focal_y_px), self.centre_px, &self.distortion, n))
    }

    /// Continuous pixel coordinates of a world point, if in front.
    pub fn project(&self, p: DVec3) -> Option<DVec2> {
        self.project_view(self.view_from_world(p))
    }

    /// The unit world direction of the ray through continuous pixel coordinates
    /// (through the lens: the distortion undone; where it has no inverse, the ray of
    /// the distorted coordinates, which only a lens folding over inside the image meets).
    pub fn ray(&self, pixel: DVec2) -> DVec3 {
        let d = if self.is_ideal() {
            (pixel - self.centre_px) / self.focal_px
        } else {
            let n = (pixel - self.centre_px) / DVec2::new(self.focal_px, self.focal_y_px);
            self.distortion.undistort(n).unwrap_or(n)
        };
        (self.world_from_view_rotation * DVec3::new(d.x, d.y, 1.0)).normalize()
    }

    /// Where the ray through `pixel` meets the plane through `point` with `normal`, if
    /// in front of the pinhole (`None` for a ray parallel to the plane or behind).
    pub fn ray_on_plane(&self, pixel: DVec2, point: DVec3, normal: DVec3) -> Option<DVec3> {
        let ray = self.ray(pixel);
        let denom = ray.dot(normal);
        if denom.abs() < 1e-12 {
            return None;
        }
        let t = (point - self.position_mm).dot(normal) / denom;
        (t.is_finite() && t > 0.0).then(|| self.position_mm + ray * t)
    }
}

/// The pixel of normalised image coordinates `n = (X/Z, Y/Z)` through a lens and
/// intrinsics: `centre + focal * distort(n)` (the calibration refines these numbers
/// without a pose, so the formula stands alone).
pub fn pixel_of(focal_px: DVec2, centre_px: DVec2, distortion: &Distortion, n: DVec2) -> DVec2 {
    centre_px + focal_px * distortion.distort(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pinhole() -> Pinhole {
        Pinhole::look_at(
            [640, 480],
            30.0,
            DVec3::new(70.0, 20.0, 600.0),
            DVec3::new(0.0, -10.0, 0.0),
            DVec3::Y,
            Distortion::NONE,
        )
    }

    #[test]
    fn a_distorted_lens_projects_and_casts_rays_consistently() {
        let mut p = pinhole();
        p.distortion = Distortion([-0.3, 0.1, 0.001, -0.002, 0.0]);
        p.focal_y_px = p.focal_px * 1.01;
        assert!(!p.is_ideal() && p.ideal().is_ideal());
        for px in [
            DVec2::new(0.5, 0.5),
            DVec2::new(600.0, 100.0),
            DVec2::new(320.0, 479.5),
            DVec2::new(321.0, 239.0),
        ] {
            let world = p.position_mm + p.ray(px) * 500.0;
            assert!((p.project(world).unwrap() - px).length() < 1e-9, "{px}");
        }
        // Barrel distortion pulls the corners in: an ideal corner ray lands inside it.
        let corner = p.ideal().position_mm + p.ideal().ray(DVec2::new(0.0, 0.0)) * 500.0;
        let seen = p.project(corner).unwrap();
        assert!(seen.x > 1.0 && seen.y > 1.0, "{seen}");
    }

    #[test]
    fn the_look_at_point_is_the_image_centre_and_up_is_up() {
        let p = pinhole();
        let c = p.project(DVec3::new(0.0, -10.0, 0.0)).unwrap();
        assert!((c - DVec2::new(320.0, 240.0)).length() < 1e-9);
        // A point above the look-at point is higher in the image (smaller v).
        assert!(p.project(DVec3::new(0.0, 40.0, 0.0)).unwrap().y < 240.0);
        // The projection is the inverse of the ray.
        for px in [DVec2::new(0.5, 0.5), DVec2::new(600.0, 100.0), DVec2::new(320.0, 479.5)] {
            let world = p.position_mm + p.ray(px) * 500.0;
            assert!((p.project(world).unwrap() - px).length() < 1e-9);
        }
        assert!(p.project(p.position_mm - p.ray(DVec2::new(320.0, 240.0))).is_none(), "behind");
    }

    #[test]
    fn degenerate_look_ats_stay_finite_and_orthonormal() {
        for (position, target, up) in [
            (DVec3::new(0.0, 0.0, 500.0), DVec3::ZERO, DVec3::Z),
            (DVec3::ZERO, DVec3::ZERO, DVec3::Y),
            (DVec3::new(1.0, 2.0, 3.0), DVec3::new(1.0, 2.0, 3.0), DVec3::ZERO),
        ] {
            let p = Pinhole::look_at([64, 48], 30.0, position, target, up, Distortion::NONE);
            let r = p.world_from_view_rotation;
            assert!(r.is_finite(), "{position} {target} {up}: {r}");
            assert!((r.transpose() * r - DMat3::IDENTITY).abs_diff_eq(DMat3::ZERO, 1e-12), "{r}");
            assert!(p.ray(DVec2::new(10.0, 10.0)).is_finite());
        }
    }

    #[test]
    fn the_field_of_view_spans_the_image_width() {
        let p = pinhole();
        let left = p.ray(DVec2::new(0.0, 240.0));
        let right = p.ray(DVec2::new(640.0, 240.0));
        assert!((left.angle_between(right).to_degrees() - 30.0).abs() < 1e-9);
    }
}
