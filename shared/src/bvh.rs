//! A bounding-volume hierarchy over a mesh's triangles: visibility between two points
//! (the simulator's indirect bounce, the CPU renderer's shadows) and the nearest hit
//! along a ray (the viewer's picking). Median split on the longest axis of the
//! centroids' bounds, up to 4 triangles per leaf; Moller-Trumbore hits.

use alloc::vec::Vec;
use glam::DVec3;

const LEAF_SIZE: usize = 4;

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: first triangle in `order`, count > 0. Inner: index of the second child
    /// (the first follows the node), count = 0.
    start: u32,
    count: u32,
}

/// The hierarchy; triangles are referenced through `order`.
#[derive(Debug, Clone)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
    triangles: Vec<[DVec3; 3]>,
}

impl Bvh {
    /// Builds the hierarchy of the triangles `triangles` (indices into `positions`; an
    /// index out of range stands for the origin, so bad indices cannot panic).
    pub fn new(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        let at = |i: u32| positions.get(i as usize).copied().unwrap_or(DVec3::ZERO);
        let triangles: Vec<[DVec3; 3]> = triangles.iter().map(|t| t.map(at)).collect();
        let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
        let mut bvh = Self {
            nodes: Vec::with_capacity(2 * triangles.len() / LEAF_SIZE + 1),
            order: Vec::new(),
            triangles,
        };
        if !bvh.triangles.is_empty() {
            let n = order.len();
            bvh.build(&mut order, 0, n);
        }
        bvh.order = order;
        bvh
    }

    fn build(&mut self, order: &mut [u32], start: usize, end: usize) -> usize {
        let tris = &self.triangles;
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        let (mut clo, mut chi) = (lo, hi);
        for &t in &order[start..end] {
            let [a, b, c] = tris[t as usize];
            lo = lo.min(a.min(b).min(c));
            hi = hi.max(a.max(b).max(c));
            let centroid = (a + b + c) / 3.0;
            clo = clo.min(centroid);
            chi = chi.max(centroid);
        }
        let index = self.nodes.len();
        self.nodes.push(Node { lo, hi, start: start as u32, count: (end - start) as u32 });
        let extent = chi - clo;
        if end - start <= LEAF_SIZE || extent.max_element() <= 0.0 {
            return index;
        }
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let mid = (start + end) / 2;
        let key = |t: &u32| {
            let [a, b, c] = tris[*t as usize];
            (a + b + c)[axis]
        };
        order[start..end].select_nth_unstable_by(mid - start, |x, y| key(x).total_cmp(&key(y)));
        self.build(order, start, mid);
        let second = self.build(order, mid, end);
        self.nodes[index].start = second as u32;
        self.nodes[index].count = 0;
        index
    }

    /// Whether the open segment from `a` to `b` hits any triangle (ends excluded by
    /// `epsilon_mm` at each side).
    pub fn occluded(&self, a: DVec3, b: DVec3, epsilon_mm: f64) -> bool {
        let d = b - a;
        let length = d.length();
        if length <= 2.0 * epsilon_mm || !length.is_finite() {
            return false;
        }
        let mut blocked = false;
        self.walk(a, d / length, (epsilon_mm, length - epsilon_mm), |_, _| {
            blocked = true;
            None
        });
        blocked
    }

    /// The nearest triangle hit by the ray from `origin` along `dir` (any length) within
    /// `(0, max_t]` (in units of `dir`'s length); `None` for a miss or a non-finite ray.
    pub fn nearest(&self, origin: DVec3, dir: DVec3, max_t: f64) -> Option<Hit> {
        if !(origin.is_finite() && dir.is_finite()) || dir.length_squared() == 0.0 {
            return None;
        }
        let mut best: Option<Hit> = None;
        self.walk(origin, dir, (0.0, max_t), |triangle, t| {
            best = Some(Hit { t, triangle });
            Some(t)
        });
        best
    }

    /// Visits every triangle hit in `range` of `t`, in no particular order; `on_hit`
    /// returns the new far end (`Some(t)` to keep only nearer hits) or `None` to stop.
    fn walk(
        &self,
        o: DVec3,
        dir: DVec3,
        range: (f64, f64),
        mut on_hit: impl FnMut(usize, f64) -> Option<f64>,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let inv = dir.recip();
        let (t_min, mut t_max) = range;
        let mut stack = [0usize; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let index = stack[top];
            let node = self.nodes[index];
            // Slab test.
            let t0 = (node.lo - o) * inv;
            let t1 = (node.hi - o) * inv;
            let near = t0.min(t1).max_element().max(t_min);
            let far = t0.max(t1).min_element().min(t_max);
            if near > far || near.is_nan() {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start as usize..(node.start + node.count) as usize] {
                    if let Some(at) = hit(&self.triangles[t as usize], o, dir)
                        && at > t_min
                        && at < t_max
                    {
                        match on_hit(t as usize, at) {
                            Some(far) => t_max = far,
                            None => return,
                        }
                    }
                }
            } else {
                // Depth is at most ~2 log2(triangles) for median splits: 64 holds any mesh.
                stack[top] = node.start as usize;
                stack[top + 1] = index + 1;
                top += 2;
            }
        }
    }

    /// The corners of triangle `index` (as given to [`Bvh::new`]).
    pub fn triangle(&self, index: usize) -> [DVec3; 3] {
        self.triangles[index]
    }
}

/// Where a ray meets the mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the ray, in units of its direction's length.
    pub t: f64,
    /// The triangle's index (as given to [`Bvh::new`]).
    pub triangle: usize,
}

impl Hit {
    /// Barycentric weights of the hit point `p` in `tri` (for interpolating vertex data).
    pub fn barycentric(tri: &[DVec3; 3], p: DVec3) -> [f64; 3] {
        let (e1, e2, d) = (tri[1] - tri[0], tri[2] - tri[0], p - tri[0]);
        let (d11, d12, d22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
        let (d1, d2) = (d.dot(e1), d.dot(e2));
        let det = d11 * d22 - d12 * d12;
        if det.abs() < 1e-30 {
            return [1.0, 0.0, 0.0];
        }
        let v = (d22 * d1 - d12 * d2) / det;
        let w = (d11 * d2 - d12 * d1) / det;
        [1.0 - v - w, v, w]
    }
}

/// Ray-triangle distance (Moller-Trumbore) in units of `d`, if the ray from `o` hits.
fn hit(tri: &[DVec3; 3], o: DVec3, d: DVec3) -> Option<f64> {
    let e1 = tri[1] - tri[0];
    let e2 = tri[2] - tri[0];
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-14 * d.length() {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - tri[0];
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(e2.dot(q) * inv)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::XorShift;

    /// A square of side `side` in z = 0 centred on the origin, `n x n` cells.
    fn plane(side: f64, n: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let positions = (0..=n)
            .flat_map(|j| {
                (0..=n).map(move |i| {
                    DVec3::new(
                        side * (f64::from(i) / f64::from(n) - 0.5),
                        side * (f64::from(j) / f64::from(n) - 0.5),
                        0.0,
                    )
                })
            })
            .collect();
        let k = |i: u32, j: u32| j * (n + 1) + i;
        let triangles = (0..n)
            .flat_map(|j| {
                (0..n).flat_map(move |i| {
                    [[k(i, j), k(i + 1, j), k(i, j + 1)], [k(i + 1, j), k(i + 1, j + 1), k(i, j + 1)]]
                })
            })
            .collect();
        (positions, triangles)
    }

    /// 400 random triangles in a 300 mm cube.
    fn soup(rng: &mut XorShift) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut p = || DVec3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5) * 300.0;
        let mut positions = Vec::new();
        for _ in 0..400 {
            let c = p();
            positions.extend([c, c + p() * 0.1, c + p() * 0.1]);
        }
        let triangles = (0..400).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
        (positions, triangles)
    }

    #[test]
    fn segments_through_a_plane_are_blocked_and_others_not() {
        let (positions, triangles) = plane(100.0, 16);
        let bvh = Bvh::new(&positions, &triangles);
        let z = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
        assert!(bvh.occluded(z(0.0, 0.0, 10.0), z(3.0, 1.0, -10.0), 1e-6));
        assert!(!bvh.occluded(z(0.0, 0.0, 10.0), z(30.0, 1.0, 5.0), 1e-6), "same side");
        assert!(
            !bvh.occluded(z(0.0, 0.0, 10.0), z(150.0, 0.0, -10.0), 1e-6),
            "passes beside the edge (crosses z = 0 at x = 75)"
        );
        assert!(!bvh.occluded(z(1.0, 1.0, 0.0), z(2.0, 5.0, 0.0), 1e-3), "within the plane, ends excluded");
    }

    #[test]
    fn agrees_with_brute_force_on_a_triangle_soup() {
        let mut rng = XorShift::new(5);
        let (positions, triangles) = soup(&mut rng);
        let bvh = Bvh::new(&positions, &triangles);
        let (mut blocked, mut hits) = (0, 0);
        for _ in 0..300 {
            let mut p = || DVec3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5) * 300.0;
            let (a, b) = (p(), p());
            let length = (b - a).length();
            let dir = (b - a) / length;
            let all = bvh.triangles.iter().enumerate().filter_map(|(i, t)| hit(t, a, dir).map(|t| (i, t)));
            let brute = all.clone().any(|(_, t)| t > 1e-6 && t < length - 1e-6);
            assert_eq!(bvh.occluded(a, b, 1e-6), brute);
            blocked += usize::from(brute);
            // The nearest hit along the whole ray, with a direction that is not unit.
            let nearest = all.filter(|(_, t)| *t > 0.0).min_by(|x, y| x.1.total_cmp(&y.1));
            let found = bvh.nearest(a, dir * 2.0, f64::INFINITY);
            assert_eq!(found.map(|h| h.triangle), nearest.map(|n| n.0));
            if let (Some(h), Some(n)) = (found, nearest) {
                assert!((h.t * 2.0 - n.1).abs() < 1e-9, "{} vs {}", h.t * 2.0, n.1);
                hits += 1;
            }
        }
        assert!(blocked > 10 && blocked < 290, "{blocked}");
        assert!(hits > 10, "{hits}");
    }

    #[test]
    fn the_nearest_hit_on_a_plane_and_its_barycentric_weights() {
        let (positions, triangles) = plane(100.0, 16);
        let bvh = Bvh::new(&positions, &triangles);
        let origin = DVec3::new(10.3, -7.9, 50.0);
        let h = bvh.nearest(origin, DVec3::new(0.0, 0.0, -1.0), 1e9).expect("hits the plane");
        assert!((h.t - 50.0).abs() < 1e-12);
        let tri = bvh.triangle(h.triangle);
        let w = Hit::barycentric(&tri, origin - DVec3::Z * h.t);
        let p = tri[0] * w[0] + tri[1] * w[1] + tri[2] * w[2];
        assert!((p - DVec3::new(10.3, -7.9, 0.0)).length() < 1e-9, "{p}");
        assert!(w.iter().all(|w| (-1e-12..=1.0 + 1e-12).contains(w)), "{w:?}");
        assert!(bvh.nearest(origin, DVec3::new(0.0, 0.0, 1.0), 1e9).is_none(), "facing away");
        assert!(bvh.nearest(origin, DVec3::new(0.0, 0.0, -1.0), 49.0).is_none(), "beyond max_t");
    }

    #[test]
    fn bad_rays_and_bad_meshes_hit_nothing() {
        let (positions, triangles) = plane(100.0, 4);
        let bvh = Bvh::new(&positions, &triangles);
        let o = DVec3::new(0.0, 0.0, 10.0);
        for dir in [DVec3::ZERO, DVec3::NAN, DVec3::new(0.0, f64::INFINITY, -1.0)] {
            assert!(bvh.nearest(o, dir, 1e9).is_none(), "{dir}");
        }
        assert!(bvh.nearest(DVec3::NAN, DVec3::NEG_Z, 1e9).is_none());
        assert!(!bvh.occluded(o, DVec3::splat(f64::NAN), 1e-6));
        // Indices past the positions and an empty mesh: no panic, no hit.
        let broken = Bvh::new(&positions, &[[997, 998, 999]]);
        assert!(broken.nearest(o, DVec3::NEG_Z, 1e9).is_none());
        assert!(Bvh::new(&[], &[]).nearest(o, DVec3::NEG_Z, 1e9).is_none());
    }
}
