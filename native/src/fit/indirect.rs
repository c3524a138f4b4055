//! Indirect light pooled over neighbours: inter-reflected light changes over
//! centimetres of skin, but each pixel's own estimate of it (the free offset of its
//! profile, `Indirect::Free`) trades against `ld` and noise, most for translucent
//! channels, where a broad profile is nearly a constant. The fit estimates it per pixel
//! unclamped, takes the median over the fitted pixels within a radius of skin
//! (`dipolar fit --indirect-pool-mm`; clamped at zero: no light is negative), and
//! matches every pixel again with that light given (`Indirect::Given`). Off by default:
//! measured, it removes model error as surely as the per-pixel offset does, and on
//! simulated inter-reflection it fits worse (docs/accuracy.md, "Indirect light").
//!
//! The median is taken on a grid of nodes half a radius apart and interpolated
//! bilinearly between them: linear in the pixel count whatever the radius.

use super::geometry::PixelGeometry;
use super::pixels::{PixelFit, Reason};
use rayon::prelude::*;

/// Fewest fitted pixels a pool takes a median of.
const MIN_POOL: usize = 9;

/// The pool's radius in camera pixels for `radius_mm` of skin at the median depth of
/// the decoded pixels (at least 1, at most 256); `None` without decoded pixels.
pub fn radius_px(geometry: &[Option<PixelGeometry>], focal_px: f64, radius_mm: f64) -> Option<usize> {
    let mut depths: Vec<f64> = geometry.iter().flatten().map(|g| g.depth_mm).filter(|d| *d > 0.0).collect();
    if depths.is_empty() || focal_px.is_nan() || focal_px <= 0.0 {
        return None;
    }
    let middle = depths.len() / 2;
    let depth = *depths.select_nth_unstable_by(middle, f64::total_cmp).1;
    Some((radius_mm * focal_px / depth).round().clamp(1.0, 256.0) as usize)
}

/// Per pixel and channel, the pooled indirect light per reading (the unit of
/// `PixelFit::indirect`): the median of `free`'s estimates over the fitted pixels
/// (mask `Fitted` or `TableEdge`) within `radius_px`, clamped at zero. `None` where
/// no grid node near the pixel had [`MIN_POOL`] fitted pixels.
pub fn pool(
    free: &[PixelFit],
    mask: &[Reason],
    width: usize,
    height: usize,
    radius_px: usize,
) -> Vec<Option<[f32; 3]>> {
    let usable = |i: usize| matches!(mask[i], Reason::Fitted | Reason::TableEdge);
    let step = (radius_px / 2).max(1);
    let (nx, ny) = (width.div_ceil(step) + 1, height.div_ceil(step) + 1);
    let nodes: Vec<Option<[f32; 3]>> = (0..nx * ny)
        .into_par_iter()
        .map_init(Vec::new, |values: &mut Vec<[f32; 3]>, n| {
            let (cx, cy) = ((n % nx) * step, (n / nx) * step);
            values.clear();
            for y in cy.saturating_sub(radius_px)..(cy + radius_px + 1).min(height) {
                for x in cx.saturating_sub(radius_px)..(cx + radius_px + 1).min(width) {
                    let i = y * width + x;
                    if usable(i) {
                        values.push(free[i].indirect);
                    }
                }
            }
            (values.len() >= MIN_POOL).then(|| {
                [0, 1, 2].map(|c| {
                    let mut channel: Vec<f32> = values.iter().map(|v| v[c]).collect();
                    let middle = channel.len() / 2;
                    channel.select_nth_unstable_by(middle, f32::total_cmp).1.max(0.0)
                })
            })
        })
        .collect();
    (0..width * height)
        .into_par_iter()
        .map(|i| {
            let (x, y) = ((i % width) as f64 / step as f64, (i / width) as f64 / step as f64);
            let (gx, gy) = (x.floor() as usize, y.floor() as usize);
            let (fx, fy) = (x - gx as f64, y - gy as f64);
            // The surrounding nodes that have a pool, weighted bilinearly (equally if
            // only nodes of no weight have one).
            let corners = [
                (0, 0, (1.0 - fx) * (1.0 - fy)),
                (1, 0, fx * (1.0 - fy)),
                (0, 1, (1.0 - fx) * fy),
                (1, 1, fx * fy),
            ];
            let (mut sum, mut weight, mut plain, mut count) = ([0.0f64; 3], 0.0, [0.0f64; 3], 0.0);
            for (dx, dy, w) in corners {
                let node = if gx + dx < nx { nodes.get((gy + dy) * nx + gx + dx) } else { None };
                let Some(Some(v)) = node else { continue };
                for c in 0..3 {
                    sum[c] += w * f64::from(v[c]);
                    plain[c] += f64::from(v[c]);
                }
                (weight, count) = (weight + w, count + 1.0);
            }
            let (sum, weight) = if weight > 1e-9 { (sum, weight) } else { (plain, count) };
            (weight > 0.0).then(|| sum.map(|s| (s / weight) as f32))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fitted(indirect: [f32; 3]) -> PixelFit {
        PixelFit { indirect, ..PixelFit::default() }
    }

    /// Noise about a smooth field comes back as the field; negative estimates count,
    /// but no pool is negative; pixels far from any fitted one get none.
    #[test]
    fn pools_recover_a_smooth_field_through_noise() {
        let (w, h) = (60, 40);
        let field = |x: usize, _y: usize| 0.01 * x as f32;
        let mut rng = dipolar_core::rng::XorShift::new(7);
        let mut fits = Vec::new();
        let mut mask = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let noise = 0.2 * rng.gaussian() as f32;
                fits.push(fitted([field(x, y) + noise, -0.2 + noise, noise]));
                mask.push(if x < 50 { Reason::Fitted } else { Reason::Undecodable });
            }
        }
        let pooled = pool(&fits, &mask, w, h, 6);
        let mut worst: f32 = 0.0;
        for y in 6..h - 6 {
            for x in 6..40 {
                let v = pooled[y * w + x].expect("a pool");
                worst = worst.max((v[0] - field(x, y)).abs());
                assert_eq!(v[1], 0.0, "a negative median is clamped at zero");
                assert!(v[2].abs() < 0.06, "zero-mean noise pools near zero: {}", v[2]);
            }
        }
        assert!(worst < 0.06, "worst {worst} (noise 0.2 per pixel)");
        assert!(pooled[20 * w + 59].is_none(), "no fitted pixel within reach");
    }
}
