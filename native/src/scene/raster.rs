//! Visibility by z-buffer rasterisation: which triangle each pixel of a pinhole sees,
//! where on it, and how far; the projector's raster doubles as its shadow map.
//!
//! Limitation: there is no near-plane clipping. A triangle with a vertex at or behind
//! the pinhole plane is dropped, so views must be outside the mesh (every scene rig
//! is: camera and projector stand in front of the head).

use super::head::Mesh;
use dipolar_core::camera::Pinhole;
use glam::{DVec2, DVec3};

/// Marks a pixel that sees no surface.
pub const NO_TRIANGLE: u32 = u32::MAX;

/// What each pixel of a view sees, row-major.
#[derive(Debug, Clone)]
pub struct Raster {
    pub width: u32,
    pub height: u32,
    /// View-space depth (z, mm) of the nearest surface; infinity where none.
    pub depth_mm: Vec<f64>,
    /// Index of the triangle seen, or [`NO_TRIANGLE`].
    pub triangle: Vec<u32>,
    /// Perspective-correct barycentric weights of vertices 1 and 2 (vertex 0 has the rest).
    pub barycentric: Vec<[f64; 2]>,
}

/// A point on the mesh, with its interpolated attributes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    pub position_mm: DVec3,
    pub normal: DVec3,
    pub uv: [f64; 2],
}

impl Raster {
    /// Rasterises `mesh` as seen by `view`, sampling each pixel at its centre.
    pub fn render(mesh: &Mesh, view: &Pinhole) -> Self {
        Self::render_beyond(mesh, view, None)
    }

    /// Depth peeling: the nearest surface behind what `front` saw at each pixel (by more
    /// than 1e-6 of the depth), or the nearest surface when `front` is `None`.
    pub fn render_beyond(mesh: &Mesh, view: &Pinhole, front: Option<&Raster>) -> Self {
        let (w, h) = (view.width as usize, view.height as usize);
        let mut r = Self {
            width: view.width,
            height: view.height,
            depth_mm: vec![f64::INFINITY; w * h],
            triangle: vec![NO_TRIANGLE; w * h],
            barycentric: vec![[0.0; 2]; w * h],
        };
        let projected: Vec<Option<(DVec2, f64)>> = mesh
            .positions
            .iter()
            .map(|p| {
                let q = view.view_from_world(*p);
                view.project_view(q).map(|px| (px, q.z))
            })
            .collect();
        for (t, tri) in mesh.triangles.iter().enumerate() {
            let [Some(a), Some(b), Some(c)] = tri.map(|i| projected[i as usize]) else { continue };
            let area = edge(a.0, b.0, c.0);
            if area.abs() < 1e-12 {
                continue;
            }
            let (lo, hi) = (a.0.min(b.0).min(c.0), a.0.max(b.0).max(c.0));
            let x0 = (lo.x - 0.5).ceil().max(0.0) as usize;
            let y0 = (lo.y - 0.5).ceil().max(0.0) as usize;
            let x1 = ((hi.x - 0.5).floor() as i64).min(w as i64 - 1);
            let y1 = ((hi.y - 0.5).floor() as i64).min(h as i64 - 1);
            if x1 < 0 || y1 < 0 {
                continue;
            }
            for y in y0..=y1 as usize {
                for x in x0..=x1 as usize {
                    let p = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                    // Screen-space barycentrics (either winding).
                    let (l0, l1, l2) =
                        (edge(b.0, c.0, p) / area, edge(c.0, a.0, p) / area, edge(a.0, b.0, p) / area);
                    if l0 < 0.0 || l1 < 0.0 || l2 < 0.0 {
                        continue;
                    }
                    // Perspective-correct: interpolate 1/z.
                    let inv_z = l0 / a.1 + l1 / b.1 + l2 / c.1;
                    let z = 1.0 / inv_z;
                    let i = y * w + x;
                    if front.is_some_and(|f| z <= f.depth_mm[i] * (1.0 + 1e-6)) {
                        continue;
                    }
                    if z < r.depth_mm[i] {
                        r.depth_mm[i] = z;
                        r.triangle[i] = t as u32;
                        r.barycentric[i] = [l1 / b.1 * z, l2 / c.1 * z];
                    }
                }
            }
        }
        r
    }

    /// The surface seen at pixel (`x`, `y`), if any.
    pub fn surface(&self, mesh: &Mesh, x: u32, y: u32) -> Option<SurfacePoint> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = (y * self.width + x) as usize;
        let t = self.triangle[i];
        if t == NO_TRIANGLE {
            return None;
        }
        let [b1, b2] = self.barycentric[i];
        let b0 = 1.0 - b1 - b2;
        let [i0, i1, i2] = mesh.triangles[t as usize].map(|v| v as usize);
        let lerp3 = |v: &[DVec3]| v[i0] * b0 + v[i1] * b1 + v[i2] * b2;
        let uv = [0, 1].map(|k| mesh.uvs[i0][k] * b0 + mesh.uvs[i1][k] * b1 + mesh.uvs[i2][k] * b2);
        Some(SurfacePoint {
            position_mm: lerp3(&mesh.positions),
            normal: lerp3(&mesh.normals).normalize_or(DVec3::Z),
            uv,
        })
    }

    /// Whether world point `p` is the nearest surface along its ray from `view` (the
    /// projector's raster as a shadow map): within `tolerance_mm` of the stored depth.
    pub fn sees(&self, view: &Pinhole, p: DVec3, tolerance_mm: f64) -> bool {
        let q = view.view_from_world(p);
        let Some(px) = view.project_view(q) else { return false };
        let (x, y) = (px.x.floor(), px.y.floor());
        if x < 0.0 || y < 0.0 || x >= f64::from(self.width) || y >= f64::from(self.height) {
            return false;
        }
        q.z <= self.depth_mm[(y as u32 * self.width + x as u32) as usize] + tolerance_mm
    }
}

/// Twice the signed area of (a, b, p).
fn edge(a: DVec2, b: DVec2, p: DVec2) -> f64 {
    (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::View;
    use crate::scene::head::{builtin_head, builtin_plane};

    fn view(position: [f64; 3], res: [u32; 2]) -> Pinhole {
        View {
            resolution: res,
            fov_deg: 30.0,
            position_mm: position,
            look_at_mm: [0.0, 0.0, 0.0],
            up: [0.0, 1.0, 0.0],
            distortion: [0.0; 5],
        }
        .pinhole()
    }

    #[test]
    fn a_plane_seen_head_on_has_exact_depth_and_positions() {
        // 400 mm is wider than the 321 mm the view spans at 600 mm.
        let mesh = builtin_plane(400.0, 8);
        let v = view([0.0, 0.0, 600.0], [64, 48]);
        let r = Raster::render(&mesh, &v);
        assert!(r.triangle.iter().all(|&t| t != NO_TRIANGLE), "the plane fills the view");
        for (x, y) in [(0, 0), (31, 23), (63, 47)] {
            let s = r.surface(&mesh, x, y).unwrap();
            assert!(s.position_mm.z.abs() < 1e-9);
            assert!((r.depth_mm[(y * 64 + x) as usize] - 600.0).abs() < 1e-9);
            // The surface point lies on the pixel's ray.
            let px = v.project(s.position_mm).unwrap();
            assert!((px - DVec2::new(f64::from(x) + 0.5, f64::from(y) + 0.5)).length() < 1e-6);
            assert!((s.normal - DVec3::Z).length() < 1e-12);
        }
    }

    #[test]
    fn peeling_finds_the_surfaces_behind() {
        // Two parallel planes: z = 0 and z = -50 (the second shifted back).
        let mut mesh = builtin_plane(400.0, 4);
        let mut back = builtin_plane(400.0, 4);
        back.positions.iter_mut().for_each(|p| p.z -= 50.0);
        let offset = mesh.positions.len() as u32;
        mesh.positions.extend(back.positions);
        mesh.normals.extend(back.normals);
        mesh.uvs.extend(back.uvs);
        mesh.triangles.extend(back.triangles.iter().map(|t| t.map(|i| i + offset)));
        let v = view([0.0, 0.0, 600.0], [32, 24]);
        let first = Raster::render(&mesh, &v);
        let second = Raster::render_beyond(&mesh, &v, Some(&first));
        let third = Raster::render_beyond(&mesh, &v, Some(&second));
        assert!(first.depth_mm.iter().all(|d| (d - 600.0).abs() < 1e-9));
        assert!(second.depth_mm.iter().all(|d| (d - 650.0).abs() < 1e-9));
        assert!(third.triangle.iter().all(|&t| t == NO_TRIANGLE));
    }

    #[test]
    fn an_oblique_view_is_perspective_correct() {
        let mesh = builtin_plane(400.0, 4);
        let v = view([300.0, 0.0, 500.0], [80, 60]);
        let r = Raster::render(&mesh, &v);
        for (x, y) in [(5, 5), (40, 30), (70, 50)] {
            let s = r.surface(&mesh, x, y).unwrap();
            let px = v.project(s.position_mm).unwrap();
            assert!((px - DVec2::new(f64::from(x) + 0.5, f64::from(y) + 0.5)).length() < 1e-6, "({x}, {y})");
        }
    }

    #[test]
    fn the_nose_casts_a_shadow_from_a_projector_to_the_side() {
        let mesh = builtin_head(120, 192);
        let camera = view([0.0, 0.0, 600.0], [160, 120]);
        let projector = view([250.0, 0.0, 550.0], [256, 192]);
        let seen = Raster::render(&mesh, &camera);
        let shadow_map = Raster::render(&mesh, &projector);
        // Count camera pixels on the face, left of the nose, that the projector cannot reach.
        let (mut face, mut shadowed) = (0, 0);
        for y in 0..120 {
            for x in 0..160 {
                let Some(s) = seen.surface(&mesh, x, y) else { continue };
                let p = s.position_mm;
                if p.z > 60.0 && (-35.0..-5.0).contains(&p.x) && (-40.0..10.0).contains(&p.y) {
                    face += 1;
                    if !shadow_map.sees(&projector, p, 0.5) {
                        shadowed += 1;
                    }
                }
            }
        }
        assert!(face > 50 && shadowed > 5, "{shadowed} of {face} pixels beside the nose in shadow");
        // The side facing the projector is lit.
        let lit = (0..120)
            .flat_map(|y| (0..160).map(move |x| (x, y)))
            .filter_map(|(x, y)| seen.surface(&mesh, x, y))
            .filter(|s| s.position_mm.x > 30.0 && s.position_mm.z > 40.0)
            .all(|s| {
                shadow_map.sees(&projector, s.position_mm, 1.0)
                    || s.normal.dot(DVec3::new(250.0, 0.0, 550.0).normalize()) < 0.2
            });
        assert!(lit);
    }
}
