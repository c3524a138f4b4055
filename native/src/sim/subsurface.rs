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
use glam::DVec3;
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

/// Mean of `Rd(|x_o - x|)` over a projector pixel's patch: the midpoint rule on
/// `n x n` pieces no wider than `z_r / SUBDIVIDE_Z_R` (`Rd` is smooth on the scale of
/// `z_r`), except the piece holding `x_o`, which takes the exact mean over its
/// equal-area disc centred on `x_o` ([`Medium::rd_disc`]).
fn patch_mean(m: &Medium, patch: &Node, x_o: DVec3) -> f64 {
    let h = patch.area_mm2.sqrt();
    let n = (SUBDIVIDE_Z_R * h / m.z_r_mm()).ceil().clamp(1.0, 8.0) as u32;
    let piece = patch.area_mm2 / f64::from(n * n);
    let a = (piece / PI).sqrt();
    let mut sum = 0.0;
    for i in 0..n {
        for j in 0..n {
            let (fu, fv) =
                ((f64::from(i) + 0.5) / f64::from(n) - 0.5, (f64::from(j) + 0.5) / f64::from(n) - 0.5);
            let q = patch.centre_mm + patch.tangent_u_mm * fu + patch.tangent_v_mm * fv;
            let d = (q - x_o).length();
            sum += if d < a { m.rd_disc(a) / piece } else { m.rd_radial(d) };
        }
    }
    sum / f64::from(n * n)
}

#[cfg(test)]
mod tests;
