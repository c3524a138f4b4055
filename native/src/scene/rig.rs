//! Pinhole models of the camera and the projector, from a scene's `View`.
//!
//! Camera space follows the computer-vision convention: x right, y down, z forward.
//! Pixel `(u, v)` covers `[u, u+1) x [v, v+1)`, so the optical axis passes through the
//! image centre `(W/2, H/2)`; square pixels, `f = (W/2) / tan(fov/2)`. A calibrated
//! pinhole may have its own vertical focal length and lens distortion
//! ([`Distortion`]): pixel = centre + (fx, fy) * distort(X/Z, Y/Z).

use super::View;
use super::lens::Distortion;
use glam::{DMat3, DVec2, DVec3};

/// A calibrated pinhole: intrinsics and pose (`world_from_view`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    pub width: u32,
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
    /// The pinhole a scene's view describes (validated by `scene::parse`).
    pub fn from_view(view: &View) -> Self {
        let position = DVec3::from(view.position_mm);
        let forward = (DVec3::from(view.look_at_mm) - position).normalize();
        let right = forward.cross(DVec3::from(view.up)).normalize();
        let down = forward.cross(right);
        let [w, h] = view.resolution;
        let focal = 0.5 * f64::from(w) / (0.5 * view.fov_deg.to_radians()).tan();
        Self {
            width: w,
            height: h,
            focal_px: focal,
            focal_y_px: focal,
            distortion: Distortion(view.distortion),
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
                ((u - self.centre_px.x) / self.focal_px).hypot((v - self.centre_px.y) / self.focal_y_px)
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
        Some(self.centre_px + DVec2::new(self.focal_px, self.focal_y_px) * self.distortion.distort(n))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn view() -> View {
        View {
            resolution: [640, 480],
            fov_deg: 30.0,
            position_mm: [70.0, 20.0, 600.0],
            look_at_mm: [0.0, -10.0, 0.0],
            up: [0.0, 1.0, 0.0],
            distortion: [0.0; 5],
        }
    }

    #[test]
    fn a_distorted_lens_projects_and_casts_rays_consistently() {
        let mut p = Pinhole::from_view(&view());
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
        let p = Pinhole::from_view(&view());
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
    fn the_field_of_view_spans_the_image_width() {
        let p = Pinhole::from_view(&view());
        let left = p.ray(DVec2::new(0.0, 240.0));
        let right = p.ray(DVec2::new(640.0, 240.0));
        assert!((left.angle_between(right).to_degrees() - 30.0).abs() < 1e-9);
    }
}
