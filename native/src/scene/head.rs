//! The built-in meshes, in millimetres: a generated head (no data files) with the
//! features where the hard cases live (nose, eye sockets, lips, chin), and a flat
//! square for tests of the fit's assumptions.
//!
//! Head frame: y up, the face toward +z, origin at the centre of the skull; an
//! ellipsoid of half-axes 75 x 110 x 95 mm with the features added along its normal
//! on the front. UVs: `u = phi / 2 pi` around the head (the seam at the back, the face
//! at `u = 0.5`), `v = theta / pi` from the top (glTF convention: v runs down).

use glam::DVec3;

/// Half-width (x), half-height (y), half-depth (z) of the skull ellipsoid, mm.
pub const HEAD_HALF_AXES_MM: [f64; 3] = [75.0, 110.0, 95.0];

/// An indexed triangle mesh.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    pub positions: Vec<DVec3>,
    pub normals: Vec<DVec3>,
    pub uvs: Vec<[f64; 2]>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Axis-aligned bounds `(min, max)`.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        self.positions
            .iter()
            .fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), p| {
                (lo.min(*p), hi.max(*p))
            })
    }

    /// Replaces zero normals (a file without them) by area-weighted ones.
    pub fn fill_missing_normals(&mut self) {
        if self.normals.contains(&DVec3::ZERO) {
            let given = std::mem::take(&mut self.normals);
            self.compute_normals(&[]);
            for (n, g) in self.normals.iter_mut().zip(given) {
                if g != DVec3::ZERO {
                    *n = g;
                }
            }
        }
    }

    /// Area-weighted vertex normals; vertices that share a position (seams, poles)
    /// share their normal.
    fn compute_normals(&mut self, groups: &[Vec<u32>]) {
        let mut n = vec![DVec3::ZERO; self.positions.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            let face = (b - a).cross(c - a); // length = 2 x area
            for &i in t {
                n[i as usize] += face;
            }
        }
        for group in groups {
            let sum: DVec3 = group.iter().map(|&i| n[i as usize]).sum();
            for &i in group {
                n[i as usize] = sum;
            }
        }
        self.normals = n.into_iter().map(|v| v.normalize_or(DVec3::Z)).collect();
    }
}

fn gauss(x: f64, sigma: f64) -> f64 {
    (-0.5 * (x / sigma) * (x / sigma)).exp()
}

fn smoothstep(a: f64, b: f64, x: f64) -> f64 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Height of the facial features above the ellipsoid at face coordinates (x, y), mm.
pub fn feature_height_mm(x: f64, y: f64) -> f64 {
    // Nose: a ridge from the bridge (y = 22) to the tip (y = -30), widening to the base.
    let t = ((22.0 - y) / 52.0).clamp(0.0, 1.0);
    let along = if y >= -30.0 { 24.0 * t.powf(1.5) } else { 24.0 * gauss(y + 30.0, 6.0) };
    let nose = along * gauss(x, 5.0 + 4.0 * t);
    let wings = 5.0 * (gauss(x - 14.0, 5.0) + gauss(x + 14.0, 5.0)) * gauss(y + 27.0, 5.0);
    // Eye sockets (concave), brow ridge, cheekbones.
    let sockets = -11.0 * (gauss(x - 32.0, 12.0) + gauss(x + 32.0, 12.0)) * gauss(y - 30.0, 9.0);
    let brow = 4.0 * gauss(y - 47.0, 6.0) * (-(x / 48.0).powi(4)).exp();
    let cheeks = 5.0 * (gauss(x - 46.0, 16.0) + gauss(x + 46.0, 16.0)) * gauss(y + 12.0, 16.0);
    // Mouth: the muzzle, two lips and the line between them.
    let mouth_width = (-(x / 24.0).powi(4)).exp();
    let muzzle = 6.0 * gauss(x, 22.0) * gauss(y + 55.0, 16.0);
    let lips =
        (6.0 * gauss(y + 50.0, 3.5) + 6.5 * gauss(y + 62.0, 4.0) - 3.0 * gauss(y + 56.0, 1.5)) * mouth_width;
    // Chin.
    let chin = 9.0 * gauss(x, 20.0) * gauss(y + 92.0, 11.0);
    nose + wings + sockets + brow + cheeks + muzzle + lips + chin
}

/// The generated head: `rings` rows from top to bottom, `segments` columns around.
pub fn builtin_head(rings: u32, segments: u32) -> Mesh {
    let [a, b, c] = HEAD_HALF_AXES_MM;
    let (rings, segments) = (rings.max(4), segments.max(8));
    let mut positions = Vec::new();
    let mut uvs = Vec::new();
    for i in 0..=rings {
        let v = f64::from(i) / f64::from(rings);
        let theta = v * std::f64::consts::PI;
        for j in 0..=segments {
            let u = f64::from(j) / f64::from(segments);
            let phi = u * std::f64::consts::TAU;
            // phi = 0 at the back (-z), pi at the front (+z).
            let d = DVec3::new(theta.sin() * phi.sin(), theta.cos(), -theta.sin() * phi.cos());
            let p = DVec3::new(a * d.x, b * d.y, c * d.z);
            let normal = DVec3::new(p.x / (a * a), p.y / (b * b), p.z / (c * c)).normalize_or(DVec3::Y);
            let front = smoothstep(0.25, 0.65, p.z / c);
            positions.push(p + normal * (front * feature_height_mm(p.x, p.y)));
            uvs.push([u, v]);
        }
    }
    let row = segments + 1;
    let mut triangles = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            let (p00, p01, p10, p11) =
                (i * row + j, i * row + j + 1, (i + 1) * row + j, (i + 1) * row + j + 1);
            // Counter-clockwise seen from outside; skip the degenerate halves at the poles.
            if i > 0 {
                triangles.push([p00, p01, p10]);
            }
            if i + 1 < rings {
                triangles.push([p01, p11, p10]);
            }
        }
    }
    // Vertices sharing a position: each pole row, and the seam column pairs.
    let mut groups: Vec<Vec<u32>> = vec![(0..row).collect(), (rings * row..(rings + 1) * row).collect()];
    groups.extend((1..rings).map(|i| vec![i * row, i * row + segments]));
    let mut mesh = Mesh { positions, normals: Vec::new(), uvs, triangles };
    mesh.compute_normals(&groups);
    mesh
}

/// A square of `size_mm` in the z = 0 plane facing +z, `n` x `n` quads.
pub fn builtin_plane(size_mm: f64, n: u32) -> Mesh {
    let n = n.max(1);
    let mut positions = Vec::new();
    let mut uvs = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            let (u, v) = (f64::from(j) / f64::from(n), f64::from(i) / f64::from(n));
            positions.push(DVec3::new((u - 0.5) * size_mm, (0.5 - v) * size_mm, 0.0));
            uvs.push([u, v]);
        }
    }
    let row = n + 1;
    let mut triangles = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (p00, p01, p10, p11) =
                (i * row + j, i * row + j + 1, (i + 1) * row + j, (i + 1) * row + j + 1);
            triangles.push([p00, p10, p01]);
            triangles.push([p01, p10, p11]);
        }
    }
    let mut mesh = Mesh { positions, normals: Vec::new(), uvs, triangles };
    mesh.compute_normals(&[]);
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn head() -> Mesh {
        builtin_head(160, 256)
    }

    /// Height of the front surface at (x, y): the largest z of nearby vertices.
    fn front_z(m: &Mesh, x: f64, y: f64) -> f64 {
        m.positions
            .iter()
            .filter(|p| (p.x - x).abs() < 3.0 && (p.y - y).abs() < 3.0 && p.z > 0.0)
            .map(|p| p.z)
            .fold(f64::MIN, f64::max)
    }

    #[test]
    fn the_nose_tip_is_the_frontmost_point() {
        let m = head();
        let tip = m.positions.iter().max_by(|a, b| a.z.total_cmp(&b.z)).unwrap();
        // The features rise along the skull's normal, which tilts down below the equator.
        assert!(tip.x.abs() < 3.0 && (-40.0..-20.0).contains(&tip.y), "tip at {tip}");
        assert!(tip.z > 105.0, "the nose protrudes: {tip}");
    }

    #[test]
    fn eye_sockets_are_concave_and_lips_protrude() {
        let m = head();
        for x in [-32.0, 32.0] {
            let socket = front_z(&m, x, 30.0);
            assert!(socket < front_z(&m, x, 52.0) - 3.0, "socket below the brow");
            assert!(socket < front_z(&m, x, 8.0) - 3.0, "socket below the cheek");
        }
        // The mouth, on the feature field itself: two lips and the line between them.
        let h = |y: f64| feature_height_mm(0.0, y);
        let (upper, groove, lower) = (h(-50.0), h(-56.0), h(-62.0));
        assert!(groove < upper - 2.0 && groove < lower - 2.0, "a mouth line: {upper} {groove} {lower}");
        assert!(h(-92.0) > h(-78.0) + 3.0, "the chin protrudes");
    }

    #[test]
    fn closed_outward_and_mapped() {
        let m = head();
        // Every edge, with seam and pole duplicates merged by position, has two triangles.
        let key = |i: u32| {
            let p = m.positions[i as usize];
            ((p.x * 1e6).round() as i64, (p.y * 1e6).round() as i64, (p.z * 1e6).round() as i64)
        };
        let mut edges: HashMap<_, u32> = HashMap::new();
        for t in &m.triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                let (ka, kb) = (key(a), key(b));
                *edges.entry(if ka < kb { (ka, kb) } else { (kb, ka) }).or_default() += 1;
            }
        }
        assert!(
            edges.values().all(|&n| n == 2),
            "not closed: {} edges",
            edges.values().filter(|&&n| n != 2).count()
        );
        let outward = m.positions.iter().zip(&m.normals).filter(|(p, n)| p.dot(**n) > 0.0).count();
        assert!(outward as f64 > 0.99 * m.positions.len() as f64);
        assert!(m.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-9));
        assert!(m.uvs.iter().all(|uv| (0.0..=1.0).contains(&uv[0]) && (0.0..=1.0).contains(&uv[1])));
        // Triangles wind counter-clockwise seen from outside.
        let ccw = m.triangles.iter().filter(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            (b - a).cross(c - a).dot(a + b + c) > 0.0
        });
        assert!(ccw.count() as f64 > 0.99 * m.triangles.len() as f64);
    }

    #[test]
    fn plane_faces_the_projector() {
        let m = builtin_plane(200.0, 4);
        assert_eq!(m.triangles.len(), 32);
        assert!(m.normals.iter().all(|n| (*n - DVec3::Z).length() < 1e-12));
        let (lo, hi) = m.bounds();
        assert_eq!((lo.x, hi.x, lo.z, hi.z), (-100.0, 100.0, 0.0, 0.0));
    }
}
