//! A Bayer capture's colours at every pixel: each colour is fitted only at the
//! photosites that recorded it (`fit::pixels`), and a pixel's two other colours are the
//! mean of its nearest photosites' of that colour that were fitted (docs/method.md
//! section 4, "A colour-mosaic camera").
//!
//! Why not fit the demosaiced readings: a pixel's temporal stripe profile in a colour
//! its photosite did not record is a weighted sum of its neighbours' profiles, each at
//! the neighbour's own projector coordinate, plus another colour's correction. Where a
//! camera pixel spans a few projector pixels (the default rig: about three, a fifth of a
//! stripe period), that sum lowers the first harmonic by half and leaks green's profile
//! into red and blue, and `ld` comes back 10-30 % off. Skin's parameters vary far more
//! slowly across the face than the stripe phase does, so interpolating the fitted
//! parameters costs little of that.

use super::pixels::{PixelFit, Reason};
use dipolar_core::camera::Cfa;

/// Whether a pixel's fit holds values (its own colour, so far).
fn has_values(reason: Reason) -> bool {
    matches!(reason, Reason::Fitted | Reason::Discontinuity | Reason::TableEdge)
}

/// Every per-channel map of a fit, in one order.
fn fields(f: &mut PixelFit) -> [&mut [f32; 3]; 7] {
    [
        &mut f.sigma_a,
        &mut f.sigma_s_prime,
        &mut f.ld_mm,
        &mut f.rd,
        &mut f.residual,
        &mut f.indirect,
        &mut f.confidence,
    ]
}

/// Fills every fitted pixel's two colours its photosite did not record from the nearest
/// fitted photosites of each (the 3 x 3 neighbourhood, else the 5 x 5 one); a pixel
/// with none for some colour loses its fit (`Reason::NoEstimate`). Returns how many
/// pixels lost theirs.
pub fn fill(fits: &mut [PixelFit], mask: &mut [Reason], width: usize, height: usize, cfa: Cfa) -> usize {
    let own: Vec<PixelFit> = fits.to_vec();
    let fitted: Vec<bool> = mask.iter().map(|r| has_values(*r)).collect();
    let mut lost = 0;
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            if !fitted[i] {
                continue;
            }
            let mine = cfa.channel_at(x, y);
            for c in (0..3).filter(|&c| c != mine) {
                let mean = [1, 2]
                    .into_iter()
                    .find_map(|reach| neighbours_mean(&own, &fitted, width, height, cfa, (x, y), c, reach));
                let Some(mean) = mean else {
                    fits[i] = PixelFit::default();
                    mask[i] = Reason::NoEstimate;
                    lost += 1;
                    break;
                };
                for (field, value) in fields(&mut fits[i]).into_iter().zip(mean) {
                    field[c] = value;
                }
            }
        }
    }
    lost
}

/// The mean of colour `c`'s maps ([`fields`]' order) at the fitted photosites of that
/// colour within `reach` pixels of `(x, y)`, if any.
#[allow(clippy::too_many_arguments)]
fn neighbours_mean(
    own: &[PixelFit],
    fitted: &[bool],
    width: usize,
    height: usize,
    cfa: Cfa,
    (x, y): (usize, usize),
    c: usize,
    reach: usize,
) -> Option<[f32; 7]> {
    let mut sum = [0f32; 7];
    let mut n = 0u32;
    for ny in y.saturating_sub(reach)..(y + reach + 1).min(height) {
        for nx in x.saturating_sub(reach)..(x + reach + 1).min(width) {
            let j = ny * width + nx;
            if !fitted[j] || cfa.channel_at(nx, ny) != c {
                continue;
            }
            let mut f = own[j];
            for (s, v) in sum.iter_mut().zip(fields(&mut f)) {
                *s += v[c];
            }
            n += 1;
        }
    }
    (n > 0).then(|| {
        let k = 1.0 / n as f32;
        sum.map(|s| s * k)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Own colours set to `value(x, y, own colour)`, every pixel fitted but `holes`.
    fn mosaic_fits(
        w: usize,
        h: usize,
        cfa: Cfa,
        holes: &[(usize, usize)],
        value: impl Fn(usize, usize, usize) -> f32,
    ) -> (Vec<PixelFit>, Vec<Reason>) {
        let mut fits = vec![PixelFit::default(); w * h];
        let mut mask = vec![Reason::Fitted; w * h];
        for y in 0..h {
            for x in 0..w {
                let c = cfa.channel_at(x, y);
                let f = &mut fits[y * w + x];
                f.ld_mm[c] = value(x, y, c);
                f.sigma_a[c] = 2.0 * value(x, y, c);
                if holes.contains(&(x, y)) {
                    mask[y * w + x] = Reason::LowSignal;
                    *f = PixelFit::default();
                }
            }
        }
        (fits, mask)
    }

    #[test]
    fn linear_maps_are_filled_exactly_and_own_colours_kept() {
        let (w, h) = (10, 8);
        for cfa in Cfa::ALL {
            let value = |x: usize, y: usize, c: usize| 1.0 + 0.1 * x as f32 + 0.05 * y as f32 + c as f32;
            let (mut fits, mut mask) = mosaic_fits(w, h, cfa, &[], value);
            assert_eq!(fill(&mut fits, &mut mask, w, h, cfa), 0);
            for y in 1..h - 1 {
                for x in 1..w - 1 {
                    for c in 0..3 {
                        let f = fits[y * w + x];
                        assert!((f.ld_mm[c] - value(x, y, c)).abs() < 1e-5, "{cfa:?} ({x}, {y}) {c}");
                        assert!((f.sigma_a[c] - 2.0 * value(x, y, c)).abs() < 1e-5);
                    }
                }
            }
        }
    }

    #[test]
    fn unfitted_neighbours_are_skipped_and_a_pixel_without_any_loses_its_fit() {
        let (w, h) = (9, 9);
        let cfa = Cfa::Rg;
        // Red photosites at even (x, y). Pixel (3, 3) is blue; its red neighbours are the
        // four diagonals (2|4, 2|4); knock out three: the fourth gives red.
        let holes = [(2, 2), (4, 2), (2, 4)];
        let (mut fits, mut mask) = mosaic_fits(w, h, cfa, &holes, |x, y, _| (10 * y + x) as f32);
        fill(&mut fits, &mut mask, w, h, cfa);
        assert_eq!(mask[3 * w + 3], Reason::Fitted);
        assert_eq!(fits[3 * w + 3].ld_mm[0], 44.0, "the one fitted red neighbour, (4, 4)");
        assert!(fits.iter().flat_map(|f| f.ld_mm).all(f32::is_finite));
        // No fitted red within two pixels at all: the pixel is not given a made-up red.
        let holes: Vec<(usize, usize)> =
            [0, 2, 4, 6].iter().flat_map(|&x| [0, 2, 4, 6].map(|y| (x, y))).collect();
        let (mut fits, mut mask) = mosaic_fits(w, h, cfa, &holes, |_, _, _| 1.0);
        let lost = fill(&mut fits, &mut mask, w, h, cfa);
        assert_eq!(mask[3 * w + 3], Reason::NoEstimate);
        assert!(lost > 0 && fits[3 * w + 3] == PixelFit::default());
    }
}
