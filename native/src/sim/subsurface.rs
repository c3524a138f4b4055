//! The subsurface integral (docs/method.md section 2) over the 3-D surface:
//! `M(x_o) = sum_i Rd_o(|x_o - x_i|) P(x_i)`, with each exit point's own `Rd_o` (its
//! own `sigma_a`, `sigma_s'` per channel) and true 3-D distances to every patch of
//! light entering the skin ([`LightSamples`]). Nothing of the lookup table's
//! flat-surface line model is used, so the fit's assumptions are tested, not assumed.
//!
//! The sum is hierarchical (after Jensen and Buhler 2002): a pyramid node is taken
//! whole once its extent is below `theta` times its distance, otherwise its children
//! are visited. A node taken whole is exact to first order whatever the pattern inside
//! it (its first moments per image) and carries the second-order term of its
//! white-image covariance (`1/2 tr(H C)`, the Hessian of `Rd` from
//! [`Medium::rd_radial_jet`]); without that term the node size would also have to stay
//! below a fraction of `ld`, which cost 10 to 35 times more for the same error
//! (measured on the flat slab, `docs/performance.md`). Projector
//! pixels near the exit point are integrated over their patch, since `Rd` peaks
//! within `z_r` of the point: each pixel patch is split into `n x n` pieces
//! (`n` from the patch size over `z_r`), each the mean of `Rd` over the ring its
//! equal-area disc sweeps ([`Medium::rd_disc`], exact for the disc). Patches beyond
//! the radius that holds all but `tail` of `Rd_total` are skipped per channel.

use crate::sim::light::{LightSamples, Node};
use dipolar_core::Medium;
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicU64, Ordering};

/// Patches nearer than `2 h + NEAR_Z_R z_r` are integrated, farther ones sampled at their centre.
const NEAR_Z_R: f64 = 2.0;
/// Pieces of a near patch are at most `z_r / SUBDIVIDE_Z_R` wide.
const SUBDIVIDE_Z_R: f64 = 3.0;

/// Accuracy knobs of the hierarchical sum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accuracy {
    /// Opening ratio: a node is taken whole when `extent < theta d`.
    pub theta: f64,
    /// Fraction of `Rd_total` allowed beyond the cut-off radius.
    pub tail: f64,
}

impl Default for Accuracy {
    fn default() -> Self {
        Self { theta: 0.3, tail: 1e-3 }
    }
}

/// A camera pixel's surface point and its skin, per channel (R, G, B).
#[derive(Debug, Clone, Copy)]
pub struct Exit {
    pub position_mm: DVec3,
    /// Unit surface normal.
    pub normal: DVec3,
    /// Texture coordinates.
    pub uv: [f64; 2],
    pub media: [Medium; 3],
}

/// Radiant exitance per camera pixel, channel and image, in irradiance units.
#[derive(Debug, Clone)]
pub struct Exitance {
    pub width: u32,
    pub height: u32,
    pub images: usize,
    /// `data[(pixel * 3 + channel) * images + k]`.
    pub data: Vec<f32>,
}

impl Exitance {
    /// Zero everywhere.
    pub fn zeros(width: u32, height: u32, images: usize) -> Self {
        Self { width, height, images, data: vec![0.0; (width * height) as usize * 3 * images] }
    }

    /// Exitance of `pixel` (row-major), `channel`, image `k`.
    pub fn get(&self, pixel: usize, channel: usize, k: usize) -> f32 {
        self.data[(pixel * 3 + channel) * self.images + k]
    }
}

/// Work done, for tests and the summary.
#[derive(Debug, Default)]
pub struct Counters {
    /// Pyramid nodes taken whole (with their moments).
    pub nodes: AtomicU64,
    /// Projector-pixel patches summed one by one.
    pub patches: AtomicU64,
}

/// The subsurface exitance at every exit point (`None`: the pixel sees no skin).
pub fn exitance(
    samples: &LightSamples,
    exits: &[Option<Exit>],
    width: u32,
    height: u32,
    accuracy: Accuracy,
    counters: &Counters,
    progress: &(dyn Fn(u64) + Sync),
) -> Exitance {
    let k = samples.images;
    let mut out = Exitance::zeros(width, height, k);
    out.data.par_chunks_mut(3 * k).zip(exits).for_each(|(acc, exit)| {
        if let Some(exit) = exit {
            gather(samples, exit, accuracy, acc, counters);
            progress(1);
        }
    });
    out
}

/// Radius beyond which `Rd` holds less than `tail` of `Rd_total` ([`Medium::rd_outside`]),
/// grown geometrically from `z_v`; capped at 500 mm (no absorption: a power-law tail).
pub fn cutoff_radius(m: &Medium, tail: f64) -> f64 {
    let total = m.rd();
    if total <= 0.0 {
        return 0.0;
    }
    let mut r = m.z_v_mm().max(1e-3);
    while m.rd_outside(r) > tail * total && r < 500.0 {
        r *= 1.2;
    }
    r.min(500.0)
}

fn gather(samples: &LightSamples, exit: &Exit, accuracy: Accuracy, acc: &mut [f32], counters: &Counters) {
    let k = samples.images;
    let x_o = exit.position_mm;
    let cut = exit.media.map(|m| cutoff_radius(&m, accuracy.tail));
    let reach = cut.iter().copied().fold(0.0, f64::max);
    let (mut nodes, mut patches) = (0u64, 0u64);
    let mut stack: Vec<(usize, usize, u32)> = Vec::new();
    for (s, sheet) in samples.sheets.iter().enumerate() {
        let top = sheet.levels.len() - 1;
        stack.extend((0..sheet.levels[top].nodes.len() as u32).map(|n| (s, top, n)));
    }
    while let Some((s, l, n)) = stack.pop() {
        let level = &samples.sheets[s].levels[l];
        let node = &level.nodes[n as usize];
        let diff = node.centre_mm - x_o;
        let d = diff.length();
        let gap = d - node.extent_mm;
        if gap > reach {
            continue;
        }
        let active = [0, 1, 2].map(|c| cut[c] > gap);
        if l > 0 {
            if node.extent_mm > accuracy.theta * d {
                let fine = &samples.sheets[s].levels[l - 1];
                let (x, y) = node.cell;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    if let Some(child) = fine.node_at(2 * x + dx, 2 * y + dy) {
                        stack.push((s, l - 1, child));
                    }
                }
                continue;
            }
            nodes += 1;
            let e = diff / d;
            let (eu, ev) = (e.dot(node.tangent_u_mm), e.dot(node.tangent_v_mm));
            let power = &level.power[n as usize * k..(n as usize + 1) * k];
            let mu = &level.moments[2 * n as usize * k..(2 * n as usize + 1) * k];
            let mv = &level.moments[(2 * n as usize + 1) * k..(2 * n as usize + 2) * k];
            for c in (0..3).filter(|&c| active[c]) {
                let jet = exit.media[c].rd_radial_jet(d);
                let w = (jet[0] + second_order(jet, node, e, d)) as f32;
                let slope = jet[1];
                let (gu, gv) = ((slope * eu) as f32, (slope * ev) as f32);
                let out = &mut acc[c * k..(c + 1) * k];
                for (((o, p), a), b) in out.iter_mut().zip(power).zip(mu).zip(mv) {
                    *o += w * p + gu * a + gv * b;
                }
            }
        } else {
            patches += 1;
            let power = &level.power[n as usize * k..(n as usize + 1) * k];
            let h = node.area_mm2.sqrt();
            for c in (0..3).filter(|&c| active[c]) {
                let m = &exit.media[c];
                let w = if d < 2.0 * h + NEAR_Z_R * m.z_r_mm() {
                    patch_mean(m, node, x_o)
                } else {
                    m.rd_radial(d)
                } as f32;
                let out = &mut acc[c * k..(c + 1) * k];
                for (o, p) in out.iter_mut().zip(power) {
                    *o += w * p;
                }
            }
        }
    }
    counters.nodes.fetch_add(nodes, Ordering::Relaxed);
    counters.patches.fetch_add(patches, Ordering::Relaxed);
}

/// Second-order term of the sum of `Rd(|x - x_o|)` over a node's power:
/// `1/2 tr(H C)` per unit power, `H` the Hessian of the radial `Rd` at the centroid
/// (`Rd'' e e^T + Rd'/d (I - e e^T)`) in projector pixel coordinates through the
/// tangents, `C` the node's covariance.
fn second_order([_, slope, curvature]: [f64; 3], node: &Node, e: DVec3, d: f64) -> f64 {
    let (ju, jv) = (node.tangent_u_mm, node.tangent_v_mm);
    let (au, av) = (e.dot(ju), e.dot(jv));
    let radial = slope / d;
    let huu = curvature * au * au + radial * (ju.dot(ju) - au * au);
    let huv = curvature * au * av + radial * (ju.dot(jv) - au * av);
    let hvv = curvature * av * av + radial * (jv.dot(jv) - av * av);
    let [cuu, cuv, cvv] = node.cov_uv_px2;
    0.5 * (huu * cuu + 2.0 * huv * cuv + hvv * cvv)
}

/// Mean of `Rd(|x_o - x|)` over a projector pixel's patch. Where the patch comes
/// within [`EXACT_GAP`] patch widths of `x_o` (its own patch and the nearest of its
/// neighbours, where `Rd` changes across the patch: near its peak, and for a Monte Carlo
/// table at `eta = 1` near its `1 / r` single-scattering spike), exactly
/// ([`patch_mean_exact`]); farther, by the midpoint rule on `n x n` pieces no wider than
/// a third of the gap or of `z_r` (`Rd` is smooth on the scale of `z_r` away from its
/// source, and on the scale of the distance to it near it).
fn patch_mean(m: &Medium, patch: &Node, x_o: DVec3) -> f64 {
    let h = patch.area_mm2.sqrt();
    let gap = (nearest_on_patch(patch, x_o) - x_o).length();
    if gap < EXACT_GAP * h {
        return patch_mean_exact(m, patch, x_o);
    }
    let n = (SUBDIVIDE_Z_R * h / m.z_r_mm().min(gap)).ceil().clamp(1.0, 8.0) as u32;
    let mut sum = 0.0;
    for i in 0..n {
        for j in 0..n {
            let (fu, fv) =
                ((f64::from(i) + 0.5) / f64::from(n) - 0.5, (f64::from(j) + 0.5) / f64::from(n) - 0.5);
            let q = patch.centre_mm + patch.tangent_u_mm * fu + patch.tangent_v_mm * fv;
            sum += m.rd_radial((q - x_o).length());
        }
    }
    sum / f64::from(n * n)
}

/// Patches that come nearer to the exit point than this many patch widths are
/// integrated exactly: on average eight patches (the own and its nearest neighbours).
const EXACT_GAP: f64 = 1.0;

/// A point of the parallelogram `centre +- tangent_u / 2 +- tangent_v / 2` near `x`:
/// `x`'s coordinates in the tangents, clamped to the patch (the nearest point for a
/// rectangle; within the patch, and near enough to rank patches, for a sheared one).
fn nearest_on_patch(patch: &Node, x: DVec3) -> DVec3 {
    let (tu, tv, o) = (patch.tangent_u_mm, patch.tangent_v_mm, x - patch.centre_mm);
    let (uu, uv, vv) = (tu.dot(tu), tu.dot(tv), tv.dot(tv));
    let det = uu * vv - uv * uv;
    if det.is_nan() || det <= 0.0 {
        return patch.centre_mm;
    }
    let (ou, ov) = (o.dot(tu), o.dot(tv));
    let a = ((vv * ou - uv * ov) / det).clamp(-0.5, 0.5);
    let b = ((uu * ov - uv * ou) / det).clamp(-0.5, 0.5);
    patch.centre_mm + tu * a + tv * b
}

/// Gauss-Legendre nodes per angular piece of [`patch_mean_exact`].
const EDGE_NODES: usize = 3;

/// Mean of `Rd(|x_o - x|)` over the parallelogram `centre +- tangent_u / 2 +- tangent_v / 2`,
/// for `x_o` anywhere (inside, outside, off its plane by `z`). In polar coordinates
/// about `x_o`'s foot `p` on the plane, the integral over the triangle `(p, a, b)` of an
/// edge is `int G(R(phi)) dphi` with `R = h / cos phi` the distance to the edge's line
/// (`h` from `p`, `phi` from the perpendicular) and `G(R) = F(sqrt(R^2 + z^2)) - F(|z|)`,
/// `F(s) = int_0^s Rd(r) r dr = rd_disc(s) / 2 pi` (Medium::rd_disc: exact for either
/// model). The edges' signed angles sum to the polygon's integral wherever `p` lies.
/// Along an edge, `s = h sinh t` from the perpendicular's foot turns it into
/// `int G(h cosh t) / cosh t dt`, smooth however near `p` is to the edge's line (in
/// `phi` the integrand steepens as `h -> 0`); split at `t = 0`, by Gauss-Legendre.
/// Nothing is sampled at `x_o` itself, so `Rd`'s peak (or spike) is never aliased by
/// where a pixel centre falls within a patch.
fn patch_mean_exact(m: &Medium, patch: &Node, x_o: DVec3) -> f64 {
    static RULE: std::sync::LazyLock<Vec<(f64, f64)>> =
        std::sync::LazyLock::new(|| dipolar_core::quadrature::gauss_legendre(EDGE_NODES));
    let (tu, tv) = (patch.tangent_u_mm, patch.tangent_v_mm);
    let normal = tu.cross(tv);
    let area = normal.length();
    if area.is_nan() || area <= 0.0 {
        return m.rd_radial((patch.centre_mm - x_o).length());
    }
    let normal = normal / area;
    let (e1, offset) = (tu.normalize(), x_o - patch.centre_mm);
    let e2 = normal.cross(e1);
    let z = offset.dot(normal).abs();
    // Corners relative to the foot of x_o, counter-clockwise about the normal.
    let foot = DVec2::new(offset.dot(e1), offset.dot(e2));
    let corner = |su: f64, sv: f64| {
        let q = (tu * su + tv * sv) * 0.5;
        DVec2::new(q.dot(e1), q.dot(e2)) - foot
    };
    let corners = [corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0)];
    let f_of = |s: f64| m.rd_disc(s) / (2.0 * PI);
    let f_z = f_of(z);
    let g = |r: f64| f_of((r * r + z * z).sqrt()) - f_z;
    let mut total = 0.0;
    for i in 0..4 {
        let (a, b) = (corners[i], corners[(i + 1) % 4]);
        let edge = b - a;
        let length2 = edge.length_squared();
        if length2.is_nan() || length2 <= 0.0 {
            continue;
        }
        // The perpendicular's foot on the edge's line; each end's place along it.
        let along = edge / length2.sqrt();
        let perpendicular = a - along * a.dot(along);
        let h = perpendicular.length();
        if h.is_nan() || h <= 1e-12 * length2.sqrt() {
            continue; // p on the edge's line: a triangle of no area
        }
        // phi = sign atan(s / h) with s = h sinh t: dphi = dt / cosh t, R = h cosh t.
        let sign = perpendicular.perp_dot(along).signum();
        let (t_a, t_b) = ((a.dot(along) / h).asinh(), (b.dot(along) / h).asinh());
        let piece = |lo: f64, hi: f64| {
            dipolar_core::quadrature::integrate(&RULE, lo, hi, |t| {
                let c = t.cosh();
                g(h * c) / c
            })
        };
        let span = if t_a * t_b < 0.0 { piece(t_a, 0.0) + piece(0.0, t_b) } else { piece(t_a, t_b) };
        total += sign * span;
    }
    // Counter-clockwise corners: a positive sum (clamped against rounding far away).
    total.max(0.0) / area
}

#[cfg(test)]
mod tests;
