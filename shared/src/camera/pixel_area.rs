//! What a camera pixel records: the light over its whole area, not at its centre
//! (docs/method.md section 4, "The pixel's area").
//!
//! Across the stripes a pixel's square maps to a parallelogram of projector
//! coordinates, `u = u_0 + a s + b t` with `s, t` in `[-1/2, 1/2]`, where `a` and `b`
//! are the projector coordinate's change over one camera pixel along the image's `x`
//! and `y` (`u` locally linear). The reading is the stripe profile averaged over that
//! footprint: the profile convolved with two boxes, of widths `|a|` and `|b|`
//! projector pixels, so stripe harmonic `n` of a period of `P` pixels is multiplied by
//! `sinc(n a / P) sinc(n b / P)`, `sinc(x) = sin(pi x) / (pi x)`.
//!
//! The simulator applies it to the point-sampled profiles it computes
//! ([`ProfileIntegrator`]); the fit multiplies it into its model ([`transfer`]).

use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::PI;

/// The footprint of a camera pixel across the stripes: the projector coordinate's
/// change over one camera pixel along the image's `x` and `y`, projector pixels (signs
/// do not matter).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PixelFootprint {
    /// Change over one pixel along the image's `x` (its width).
    pub along_x_px: f64,
    /// Change over one pixel along the image's `y` (its height).
    pub along_y_px: f64,
}

impl PixelFootprint {
    /// A point (no area: the transfer is 1).
    pub const POINT: Self = Self { along_x_px: 0.0, along_y_px: 0.0 };

    /// Whether both widths are finite (a non-finite footprint is treated as a point by
    /// [`transfer`], and refused by the matcher).
    pub fn is_finite(&self) -> bool {
        self.along_x_px.is_finite() && self.along_y_px.is_finite()
    }

    /// The variance of the footprint's spread across the stripes, projector pixels^2
    /// (each box of width `w` adds `w^2 / 12`).
    pub fn variance_px2(&self) -> f64 {
        (self.along_x_px * self.along_x_px + self.along_y_px * self.along_y_px) / 12.0
    }
}

/// `sin(pi x) / (pi x)`, 1 at 0 (a series below 1e-4, where the quotient loses digits).
pub fn sinc(x: f64) -> f64 {
    let px = PI * x;
    if libm::fabs(px) < 1e-4 { 1.0 - px * px / 6.0 } else { libm::sin(px) / px }
}

/// The footprint's transfer at `cycles_per_px` (cycles per projector pixel): in
/// `[-0.22, 1]`, negative past a box's first zero (the stripe's phase flips), 1 for a
/// point or a non-finite footprint.
pub fn transfer(footprint: PixelFootprint, cycles_per_px: f64) -> f64 {
    if !footprint.is_finite() || !cycles_per_px.is_finite() {
        return 1.0;
    }
    sinc(footprint.along_x_px * cycles_per_px) * sinc(footprint.along_y_px * cycles_per_px)
}

/// [`transfer`] at `n / period_px` cycles per pixel for `n = 1 ..= out.len()`, into
/// `out`: the same values (to 1e-12 over 1024 harmonics), by the recurrence
/// `sin((n + 1) x) = 2 cos(x) sin(n x) - sin((n - 1) x)` instead of two sines per
/// harmonic (the matcher asks per pixel and channel).
pub fn transfers(footprint: PixelFootprint, period_px: f64, out: &mut [f64]) {
    if !footprint.is_finite() || period_px.is_nan() || period_px <= 0.0 || footprint == PixelFootprint::POINT
    {
        out.fill(1.0);
        return;
    }
    out.fill(1.0);
    for width in [footprint.along_x_px, footprint.along_y_px] {
        let x = PI * width / period_px;
        if libm::fabs(x) < 1e-9 {
            continue;
        }
        let (s1, c1) = (libm::sin(x), libm::cos(x));
        let (mut previous, mut current) = (0.0, s1); // sin(0 x), sin(1 x)
        for (n, o) in out.iter_mut().enumerate() {
            let nx = (n + 1) as f64 * x;
            *o *= current / nx;
            (previous, current) = (current, 2.0 * c1 * current - previous);
        }
    }
}

/// Replaces a profile (one reading per stripe phase, one period of `P` projector
/// pixels, point samples at the pixel's centre) by what the pixel's area records: each
/// harmonic multiplied by [`transfer`]. Exact for a profile whose harmonics above the
/// period's Nyquist are negligible (stripes of a few pixels under subsurface light).
/// Made once per period (its twiddles and buffers), used for every pixel.
#[derive(Debug, Clone)]
pub struct ProfileIntegrator {
    /// `cos(2 pi m / P)`, `sin(2 pi m / P)` for `m = 0 .. P`.
    twiddles: Vec<(f64, f64)>,
    /// Per harmonic `n = 1 ..= P/2`: the footprint's transfer.
    transfer: Vec<f64>,
    /// The profile's harmonics `n = 0 ..= P/2` (a real profile's others are conjugates).
    harmonics: Vec<(f64, f64)>,
}

impl ProfileIntegrator {
    /// For profiles of `period` readings.
    pub fn new(period: usize) -> Self {
        let step = 2.0 * PI / period.max(1) as f64;
        Self {
            twiddles: (0..period).map(|m| (libm::cos(step * m as f64), libm::sin(step * m as f64))).collect(),
            transfer: vec![1.0; period / 2],
            harmonics: vec![(0.0, 0.0); period / 2 + 1],
        }
    }

    /// Averages `profile` over `footprint` in place; a profile of another length than
    /// the period, a point or a non-finite footprint is left as it is.
    pub fn integrate(&mut self, profile: &mut [f64], footprint: PixelFootprint) {
        let p = self.twiddles.len();
        if p < 2 || profile.len() != p || footprint == PixelFootprint::POINT || !footprint.is_finite() {
            return;
        }
        transfers(footprint, p as f64, &mut self.transfer);
        for (n, h) in self.harmonics.iter_mut().enumerate() {
            let (mut re, mut im) = (0.0, 0.0);
            for (j, &v) in profile.iter().enumerate() {
                let (c, s) = self.twiddles[(n * j) % p];
                re += v * c;
                im -= v * s;
            }
            let t = if n == 0 { 1.0 } else { self.transfer[n - 1] };
            *h = (re * t, im * t);
        }
        // Back to readings: harmonics 1 .. P/2 stand for their conjugates too, except
        // the Nyquist harmonic of an even period, which is its own.
        let nyquist = p.is_multiple_of(2).then_some(p / 2);
        for (j, out) in profile.iter_mut().enumerate() {
            let mut v = self.harmonics[0].0;
            for (n, &(re, im)) in self.harmonics.iter().enumerate().skip(1) {
                let (c, s) = self.twiddles[(n * j) % p];
                let term = re * c - im * s;
                v += if Some(n) == nyquist { term } else { 2.0 * term };
            }
            *out = v / p as f64;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A lit stripe of `width` pixels in a period of `p`, seen by a pixel whose footprint
    /// spans `a` projector pixels along the stripes' normal: the lit fraction of the
    /// footprint, integrated finely, for phase `k`.
    fn box_average(p: usize, width: f64, a: f64, centre: f64, k: usize) -> f64 {
        let samples = 4000;
        (0..samples)
            .map(|s| {
                let u = centre + a * ((s as f64 + 0.5) / samples as f64 - 0.5);
                let x = (u - k as f64).rem_euclid(p as f64);
                if x < width { 1.0 } else { 0.0 }
            })
            .sum::<f64>()
            / samples as f64
    }

    #[test]
    fn a_box_footprint_turns_a_point_sampled_smooth_profile_into_the_area_average() {
        // A smooth periodic profile (a few harmonics): exact.
        let p = 40;
        let f = |u: f64| {
            let w = 2.0 * PI * u / p as f64;
            1.0 + 0.6 * libm::cos(w - 0.3) + 0.25 * libm::cos(2.0 * w + 1.0) + 0.1 * libm::cos(3.0 * w)
        };
        let a = 3.2;
        let footprint = PixelFootprint { along_x_px: a, along_y_px: 0.0 };
        let mut profile: Vec<f64> = (0..p).map(|k| f(7.25 - k as f64)).collect();
        ProfileIntegrator::new(p).integrate(&mut profile, footprint);
        for (k, v) in profile.iter().enumerate() {
            let n = 20_000;
            let avg =
                (0..n).map(|s| f(7.25 - k as f64 + a * ((s as f64 + 0.5) / n as f64 - 0.5))).sum::<f64>()
                    / n as f64;
            assert!((v - avg).abs() < 1e-6, "phase {k}: {v} against {avg}");
        }
    }

    #[test]
    fn the_transfer_is_the_product_of_two_boxes() {
        let fp = PixelFootprint { along_x_px: 3.0, along_y_px: -1.5 };
        let f = 1.0 / 40.0;
        let expected = sinc(3.0 * f) * sinc(1.5 * f);
        assert!((transfer(fp, f) - expected).abs() < 1e-15);
        assert_eq!(transfer(PixelFootprint::POINT, 0.3), 1.0);
        assert_eq!(transfer(PixelFootprint { along_x_px: f64::NAN, along_y_px: 0.0 }, 0.3), 1.0);
        // The first zero of a 4-pixel box is at a quarter cycle per pixel.
        assert!(transfer(PixelFootprint { along_x_px: 4.0, along_y_px: 0.0 }, 0.25).abs() < 1e-15);
        // A pixel's footprint is a stripe's lit-fraction average: the matte profile.
        let (p, width, a) = (20, 4.0, 3.2);
        let mut point: Vec<f64> = (0..p).map(|k| box_average(p, width, 1e-9, 9.5, k)).collect();
        // Point samples of a hard-edged stripe alias: the comparison is in harmonics 1-4.
        ProfileIntegrator::new(p).integrate(&mut point, PixelFootprint { along_x_px: a, along_y_px: 0.0 });
        let area: Vec<f64> = (0..p).map(|k| box_average(p, width, a, 9.5, k)).collect();
        let harmonic = |v: &[f64], n: usize| {
            let (mut re, mut im) = (0.0, 0.0);
            for (j, x) in v.iter().enumerate() {
                let t = 2.0 * PI * (n * j) as f64 / p as f64;
                re += x * libm::cos(t);
                im += x * libm::sin(t);
            }
            libm::hypot(re, im)
        };
        for n in 1..=3 {
            let (got, want) = (harmonic(&point, n), harmonic(&area, n));
            assert!((got / want - 1.0).abs() < 0.03, "harmonic {n}: {got} against {want}");
        }
    }

    #[test]
    fn the_recurrence_gives_the_transfer() {
        for (a, b) in [(3.2, 0.3), (-7.5, 1.25), (0.0, 2.0), (40.0, -39.0), (1e-12, 0.0)] {
            let fp = PixelFootprint { along_x_px: a, along_y_px: b };
            let mut out = vec![0.0; 1024];
            transfers(fp, 40.0, &mut out);
            for (n, v) in out.iter().enumerate() {
                let want = transfer(fp, (n + 1) as f64 / 40.0);
                assert!((v - want).abs() < 1e-12, "{fp:?} harmonic {}: {v} against {want}", n + 1);
            }
        }
        let mut out = vec![0.0; 4];
        transfers(PixelFootprint { along_x_px: f64::NAN, along_y_px: 0.0 }, 40.0, &mut out);
        assert_eq!(out, [1.0; 4]);
    }

    proptest! {
        /// Over the whole domain: finite in, finite out; the DC (the pixel's total
        /// light) is kept; the transfer stays in [-0.22, 1].
        #[test]
        fn keeps_the_total_and_stays_finite(
            values in proptest::collection::vec(0.0f64..1e3, 2..64),
            a in -50.0f64..50.0,
            b in -50.0f64..50.0,
            f in 0.0f64..0.5,
        ) {
            let fp = PixelFootprint { along_x_px: a, along_y_px: b };
            let t = transfer(fp, f);
            prop_assert!((-0.2173..=1.0).contains(&t), "{t}");
            let mut v = values.clone();
            ProfileIntegrator::new(v.len()).integrate(&mut v, fp);
            let (before, after): (f64, f64) = (values.iter().sum(), v.iter().sum());
            prop_assert!(v.iter().all(|x| x.is_finite()));
            prop_assert!((before - after).abs() <= 1e-9 * before.max(1.0));
        }
    }
}
