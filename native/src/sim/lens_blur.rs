//! The camera lens's blur of the image it records (`defocus`, docs/method.md section 4,
//! "Defocus"): a Gaussian of `sigma_c` camera pixels, constant or each pixel's own.
//!
//! The simulator holds the image as one sample per pixel centre, and a lens blurs the
//! continuous image before the sensor samples it. The discrete filter that does to
//! samples what the continuous Gaussian does to the image they sample is the one whose
//! frequency response below the sampling's Nyquist frequency is the Gaussian's,
//! `exp(-2 pi^2 sigma^2 f^2)` ([`band_limited_gaussian`]). The Gaussian's own values at
//! the taps are not that filter when `sigma` is under about a pixel: at 0.7 px they pass
//! 2 % more than the lens at 0.3 cycles per pixel and 14 % more at 0.4, where a face's
//! stripes are at 320 x 240; the fit, whose model is the lens's Gaussian, then read the
//! camera's blur too narrow there and `ld` up to 1.6 % short where the stripes are
//! densest (measured: the same blur in millimetres at 640 x 480, 1.4 px, left 0.2 %).

use crate::sim::emission::convolve_clamped;

/// Taps beyond `4 sigma` that keep the band-limited kernel's ringing (its response's
/// step at the Nyquist frequency) from being cut off where it still matters.
const EXTRA_REACH: i64 = 4;
/// Simpson intervals of the inverse transform.
const INTERVALS: usize = 128;

/// Taps at offsets `-r..=r` of the discrete filter whose frequency response below the
/// Nyquist frequency is a Gaussian's of `sigma_px` pixels (the inverse discrete-time
/// Fourier transform, `h[k] = 2 int_0^{1/2} exp(-2 pi^2 sigma^2 f^2) cos(2 pi k f) df`,
/// truncated at `4 sigma + 4` taps and normalised to sum 1; a constant stays constant).
/// `sigma_px` zero, negative or NaN: the identity, `[1]`.
pub fn band_limited_gaussian(sigma_px: f64) -> Vec<f64> {
    if sigma_px.is_nan() || sigma_px <= 0.0 {
        return vec![1.0];
    }
    let reach = (4.0 * sigma_px).ceil() as i64 + EXTRA_REACH;
    // Past 1.2 / sigma cycles per pixel the response is under e^-28: nothing to integrate.
    let top = (1.2 / sigma_px).min(0.5);
    let a = 2.0 * std::f64::consts::PI * std::f64::consts::PI * sigma_px * sigma_px;
    let step = top / INTERVALS as f64;
    let taps: Vec<f64> = (-reach..=reach)
        .map(|k| {
            let omega = 2.0 * std::f64::consts::PI * k as f64;
            let at = |f: f64| (-a * f * f).exp() * (omega * f).cos();
            let inner: f64 =
                (1..INTERVALS).map(|j| if j % 2 == 1 { 4.0 } else { 2.0 } * at(j as f64 * step)).sum();
            2.0 * step / 3.0 * (at(0.0) + inner + at(top))
        })
        .collect();
    let total: f64 = taps.iter().sum();
    taps.into_iter().map(|t| t / total).collect()
}

/// Kernels of [`band_limited_gaussian`] for many sigmas, from levels every
/// [`Self::STEP_PX`]: a sigma between two levels mixes their taps with weights linear in
/// `sigma^2`, so the mixture's response at low frequencies, `1 - 2 pi^2 sigma^2 f^2`, is
/// the sigma's own (the response is linear in the taps).
pub struct KernelLevels {
    levels: Vec<Vec<f64>>,
}

impl KernelLevels {
    /// Spacing of the levels, pixels.
    pub const STEP_PX: f64 = 0.02;

    /// Levels from 0 to at least `widest_px`.
    pub fn up_to(widest_px: f64) -> Self {
        let count = if widest_px.is_finite() && widest_px > 0.0 {
            (widest_px / Self::STEP_PX).ceil() as usize + 2
        } else {
            1
        };
        let levels = (0..count).map(|l| band_limited_gaussian(l as f64 * Self::STEP_PX)).collect();
        Self { levels }
    }

    /// The kernel of `sigma_px` (clamped to the levels built; zero, negative or NaN: the
    /// identity).
    pub fn kernel(&self, sigma_px: f64) -> Vec<f64> {
        if sigma_px.is_nan() || sigma_px <= 0.0 {
            return vec![1.0];
        }
        let last = self.levels.len() - 1;
        let at = (sigma_px / Self::STEP_PX).min(last as f64);
        let below = (at.floor() as usize).min(last.saturating_sub(1));
        let above = (below + 1).min(last);
        let (s0, s1) = (below as f64 * Self::STEP_PX, above as f64 * Self::STEP_PX);
        let s = at * Self::STEP_PX;
        // Weight of the upper level so the variances mix to s^2.
        let t = if above == below { 0.0 } else { ((s * s - s0 * s0) / (s1 * s1 - s0 * s0)).clamp(0.0, 1.0) };
        let (k0, k1) = (&self.levels[below], &self.levels[above]);
        let reach = k0.len().max(k1.len()) / 2;
        let tap = |k: &Vec<f64>, d: usize| {
            let r = k.len() / 2;
            (d + r).checked_sub(reach).and_then(|j| k.get(j)).copied().unwrap_or(0.0)
        };
        (0..2 * reach + 1).map(|d| (1.0 - t) * tap(k0, d) + t * tap(k1, d)).collect()
    }
}

/// A `w x h` image through one lens blur of `sigma_px` everywhere, separably (edges
/// clamp, so a constant image stays constant; the band-limited kernel's small negative
/// lobes can undershoot next to a hard edge, and light cannot be negative: clamped at 0).
pub fn blur_image(plane: &[f32], w: u32, h: u32, sigma_px: f64) -> Vec<f32> {
    let (w, h) = (w as usize, h as usize);
    let kernel = band_limited_gaussian(sigma_px);
    let rows: Vec<f32> = plane.chunks(w).flat_map(|row| convolve_clamped(row, &kernel)).collect();
    let mut out = vec![0.0; w * h];
    for x in 0..w {
        let column: Vec<f32> = (0..h).map(|y| rows[y * w + x]).collect();
        for (y, v) in convolve_clamped(&column, &kernel).into_iter().enumerate() {
            out[y * w + x] = v.max(0.0);
        }
    }
    out
}

/// A blur that varies from pixel to pixel over a `w x h` image: each pixel's light
/// spread by a Gaussian of its own sigma (defocus blurs what a point sends, so the
/// spread is the source's), separably: along rows, then along columns with the kernel
/// of the pixel the light reached. Light spread past the border is lost (the sensor
/// ends there); each kernel is normalised over its whole reach. The kernels are built
/// once and applied to every plane.
pub struct VaryingBlur {
    width: usize,
    height: usize,
    /// Per pixel, its normalised weights at offsets `-r..=r` (`[1]`: no blur).
    kernels: Vec<Vec<f64>>,
}

impl VaryingBlur {
    /// The kernels of `sigmas` (row-major, pixels; non-positive or NaN: no blur).
    pub fn new(w: u32, h: u32, sigmas: &[f64]) -> Self {
        let widest = sigmas.iter().copied().filter(|s| s.is_finite()).fold(0.0, f64::max);
        let levels = KernelLevels::up_to(widest);
        let kernels = sigmas.iter().map(|&sigma| levels.kernel(sigma)).collect();
        Self { width: w as usize, height: h as usize, kernels }
    }

    /// `plane` through the blur (clamped at 0, as [`blur_image`]).
    pub fn apply(&self, plane: &[f32]) -> Vec<f32> {
        let (w, h) = (self.width, self.height);
        let spread = |values: &mut dyn Iterator<Item = (f32, &Vec<f64>)>, len: usize| -> Vec<f32> {
            let mut out = vec![0.0f64; len];
            for (i, (v, kernel)) in values.enumerate() {
                if v == 0.0 {
                    continue;
                }
                let reach = (kernel.len() / 2) as i64;
                for (d, weight) in (-reach..=reach).zip(kernel) {
                    let j = i as i64 + d;
                    if (0..len as i64).contains(&j) {
                        out[j as usize] += f64::from(v) * weight;
                    }
                }
            }
            out.into_iter().map(|v| v as f32).collect()
        };
        let mut rows = vec![0.0f32; w * h];
        for y in 0..h {
            let row = spread(&mut (0..w).map(|x| (plane[y * w + x], &self.kernels[y * w + x])), w);
            rows[y * w..(y + 1) * w].copy_from_slice(&row);
        }
        let mut out = vec![0.0f32; w * h];
        for x in 0..w {
            let column = spread(&mut (0..h).map(|y| (rows[y * w + x], &self.kernels[y * w + x])), h);
            for (y, v) in column.into_iter().enumerate() {
                out[y * w + x] = v.max(0.0);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// The frequency response of symmetric `taps` at `f` cycles per pixel.
    fn response(taps: &[f64], f: f64) -> f64 {
        let r = (taps.len() / 2) as f64;
        taps.iter().enumerate().map(|(i, t)| t * (2.0 * PI * f * (i as f64 - r)).cos()).sum()
    }

    fn lens(sigma: f64, f: f64) -> f64 {
        (-2.0 * PI * PI * sigma * sigma * f * f).exp()
    }

    #[test]
    fn the_kernel_does_to_samples_what_the_lens_does_to_the_image() {
        for sigma in [0.3, 0.5, 0.7, 1.0, 1.7, 3.0, 6.0] {
            let taps = band_limited_gaussian(sigma);
            assert!((taps.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let n = taps.len();
            assert!((0..n).all(|i| (taps[i] - taps[n - 1 - i]).abs() < 1e-15), "symmetric");
            for f in [0.05, 0.1, 0.2, 0.3, 0.35] {
                let (got, want) = (response(&taps, f), lens(sigma, f));
                assert!(
                    (got - want).abs() < 0.003 + 0.01 * want,
                    "sigma {sigma} f {f}: {got} against {want}"
                );
            }
        }
        // The Gaussian's own values at the taps are not that filter below a pixel: what
        // the simulator did before, and what the fit then read too narrow.
        let sampled: Vec<f64> = (-3..=3).map(|k| (-0.5 * (f64::from(k) / 0.7f64).powi(2)).exp()).collect();
        let total: f64 = sampled.iter().sum();
        let sampled: Vec<f64> = sampled.iter().map(|t| t / total).collect();
        assert!(response(&sampled, 0.4) > 1.1 * lens(0.7, 0.4));
        assert_eq!(band_limited_gaussian(0.0), vec![1.0]);
        assert_eq!(band_limited_gaussian(f64::NAN), vec![1.0]);
        assert_eq!(band_limited_gaussian(-1.0), vec![1.0]);
    }

    #[test]
    fn levels_mix_to_the_sigma_asked_for() {
        let levels = KernelLevels::up_to(2.0);
        for sigma in [0.013, 0.25, 0.7, 0.711, 1.234, 1.99] {
            let mixed = levels.kernel(sigma);
            let own = band_limited_gaussian(sigma);
            // Below half a pixel the lens passes much of the Nyquist frequency, whose step
            // rings far: the truncation then moves the response more.
            let tolerance = if sigma < 0.5 { 0.01 } else { 2e-3 };
            for f in [0.02, 0.1, 0.3] {
                let (got, want) = (response(&mixed, f), response(&own, f));
                assert!((got - want).abs() < tolerance, "sigma {sigma} f {f}: {got} against {want}");
            }
        }
        assert_eq!(levels.kernel(0.0), vec![1.0]);
        assert!(levels.kernel(50.0).iter().all(|t| t.is_finite()), "beyond the levels: the widest");
    }

    #[test]
    fn a_constant_image_stays_constant_and_nothing_goes_negative() {
        let (w, h) = (17, 15);
        let flat = vec![0.5f32; w * h];
        assert!(blur_image(&flat, w as u32, h as u32, 0.7).iter().all(|v| (v - 0.5).abs() < 1e-6));
        // A hard edge: the band-limited kernel's lobes undershoot, clamped at zero.
        let edge: Vec<f32> = (0..w * h).map(|i| if i % w < 8 { 0.0 } else { 1.0 }).collect();
        let blurred = blur_image(&edge, w as u32, h as u32, 0.5);
        assert!(blurred.iter().all(|v| *v >= 0.0 && v.is_finite()));
        let varying = VaryingBlur::new(w as u32, h as u32, &vec![0.5; w * h]).apply(&edge);
        assert!(varying.iter().all(|v| *v >= 0.0 && v.is_finite()));
        // Away from the image's border the varying blur of one sigma is the constant one.
        let (y, x) = (7, 8);
        assert!((varying[y * w + x] - blurred[y * w + x]).abs() < 2e-3);
    }
}
