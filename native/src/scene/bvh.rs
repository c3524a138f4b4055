//! A bounding-volume hierarchy over a mesh's triangles, for visibility between two
//! surface points (the indirect light's one bounce). Median split on the longest axis
//! of the centroids' bounds, up to 4 triangles per leaf; Moller-Trumbore hits.

use super::head::Mesh;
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
    /// Builds the hierarchy of `mesh`.
    pub fn new(mesh: &Mesh) -> Self {
        let triangles: Vec<[DVec3; 3]> =
            mesh.triangles.iter().map(|t| t.map(|i| mesh.positions[i as usize])).collect();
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
        if self.nodes.is_empty() {
            return false;
        }
        let d = b - a;
        let length = d.length();
        if length <= 2.0 * epsilon_mm {
            return false;
        }
        let dir = d / length;
        let inv = dir.recip();
        let (t_min, t_max) = (epsilon_mm, length - epsilon_mm);
        let mut stack = [0usize; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let index = stack[top];
            let node = self.nodes[index];
            // Slab test.
            let t0 = (node.lo - a) * inv;
            let t1 = (node.hi - a) * inv;
            let near = t0.min(t1).max_element().max(t_min);
            let far = t0.max(t1).min_element().min(t_max);
            if near > far || near.is_nan() {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start as usize..(node.start + node.count) as usize] {
                    if let Some(t) = hit(&self.triangles[t as usize], a, dir) {
                        if t > t_min && t < t_max {
                            return true;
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
        false
    }
}

/// Ray-triangle distance (Moller-Trumbore), if the ray from `o` along unit `d` hits.
fn hit(tri: &[DVec3; 3], o: DVec3, d: DVec3) -> Option<f64> {
    let e1 = tri[1] - tri[0];
    let e2 = tri[2] - tri[0];
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-14 {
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
    use crate::scene::head::{builtin_head, builtin_plane};

    #[test]
    fn segments_through_a_plane_are_blocked_and_others_not() {
        let bvh = Bvh::new(&builtin_plane(100.0, 16));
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
    fn agrees_with_brute_force_on_the_head() {
        let mesh = builtin_head(40, 64);
        let bvh = Bvh::new(&mesh);
        let mut rng = dipolar_core::rng::XorShift::new(5);
        let mut blocked = 0;
        for _ in 0..300 {
            let p = |rng: &mut dipolar_core::rng::XorShift| {
                DVec3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5) * 300.0
            };
            let (a, b) = (p(&mut rng), p(&mut rng));
            let length = (b - a).length();
            let dir = (b - a) / length;
            let brute =
                bvh.triangles.iter().any(|t| hit(t, a, dir).is_some_and(|t| t > 1e-6 && t < length - 1e-6));
            assert_eq!(bvh.occluded(a, b, 1e-6), brute);
            blocked += usize::from(brute);
        }
        assert!(blocked > 30 && blocked < 270, "{blocked}");
    }
}
