//! A lens's blur as a function of distance: the thin-lens depth of field plus a floor
//! (docs/method.md section 4, "Defocus"). One owner for the simulator, which renders it,
//! and the fit, which models it.
//!
//! A thin lens of entrance pupil `A` focused at distance `z_f` images a point at
//! distance `z` as a disc of diameter `c = A f |1/z_f - 1/z|` (in pixels when the focal
//! length `f` is in pixels, for `f << z_f`; Hecht, *Optics*, 5th ed., section 5.7.2).
//! The disc is represented by the Gaussian of the same variance (`sigma = c / 4`: a
//! disc of radius `R` has `sigma = R / 2` along any axis), and a lens that is never
//! perfect adds its own floor in quadrature:
//! `sigma(z)^2 = floor^2 + (A f |1/z_f - 1/z| / 4)^2`.
//!
//! The line spread across stripes of a Gaussian blur of `sigma` projector pixels
//! multiplies stripe harmonic `n` of period `P` by `exp(-2 pi^2 sigma^2 n^2 / P^2)`
//! ([`gaussian_transfer`]).

use core::f64::consts::PI;

/// A lens's defocus: a Gaussian standard deviation in the image's pixels that grows
/// away from the focal plane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Defocus {
    /// The blur at the focal plane (the lens's floor), pixels (standard deviation).
    pub floor_px: f64,
    /// Distance along the optical axis that is in focus, mm (unused when the aperture
    /// is 0).
    pub focus_mm: f64,
    /// Entrance pupil diameter, mm (0: a pinhole, the blur is the floor everywhere).
    pub aperture_mm: f64,
}

impl Defocus {
    /// A blur of `floor_px` at every distance.
    pub fn constant(floor_px: f64) -> Self {
        Self { floor_px, focus_mm: 0.0, aperture_mm: 0.0 }
    }

    /// No blur at all.
    pub fn is_sharp(&self) -> bool {
        self.floor_px == 0.0 && self.aperture_mm == 0.0
    }

    /// Whether every field is finite, the floor and aperture non-negative and, with an
    /// aperture, the focus distance positive.
    pub fn is_valid(&self) -> bool {
        let finite = self.floor_px.is_finite() && self.focus_mm.is_finite() && self.aperture_mm.is_finite();
        finite
            && self.floor_px >= 0.0
            && self.aperture_mm >= 0.0
            && (self.aperture_mm == 0.0 || self.focus_mm > 0.0)
    }

    /// The blur's standard deviation, pixels, of a point `distance_mm` along the
    /// optical axis, for a lens of focal length `focal_px` pixels. Finite for any
    /// input: a non-positive or non-finite distance (behind the lens, unknown) gives the
    /// floor.
    pub fn sigma_px(&self, distance_mm: f64, focal_px: f64) -> f64 {
        if !(self.aperture_mm > 0.0 && distance_mm > 0.0 && distance_mm.is_finite() && focal_px.is_finite()) {
            return self.floor_px;
        }
        let disc_px = self.aperture_mm * focal_px.abs() * libm::fabs(1.0 / self.focus_mm - 1.0 / distance_mm);
        let defocus = 0.25 * disc_px;
        let sigma = libm::hypot(self.floor_px, defocus);
        if sigma.is_finite() { sigma } else { self.floor_px }
    }
}

/// The transfer of a Gaussian line spread of `sigma` pixels at `cycles_per_px`:
/// `exp(-2 pi^2 sigma^2 f^2)`, in `(0, 1]` (1 at `sigma = 0`).
pub fn gaussian_transfer(sigma: f64, cycles_per_px: f64) -> f64 {
    let s = sigma * cycles_per_px;
    libm::exp(-2.0 * PI * PI * s * s)
}

/// [`gaussian_transfer`] at `n / period_px` cycles per pixel for `n = 1 ..= out.len()`,
/// into `out`, by `g_n = g_{n-1} q^(2n - 1)` (`q = g_1`) instead of an `exp` per
/// harmonic; values below 1e-300 are 0 (they would underflow anyway).
pub fn gaussian_transfers(sigma: f64, period_px: f64, out: &mut [f64]) {
    let q = gaussian_transfer(sigma, 1.0 / period_px);
    if !q.is_finite() || q >= 1.0 {
        out.fill(if q.is_finite() { 1.0 } else { 0.0 });
        return;
    }
    let (mut g, mut step, q2) = (1.0f64, q, q * q);
    for o in out.iter_mut() {
        g *= step; // q^(n^2)
        step *= q2; // q^(2n + 1)
        if g < 1e-300 {
            g = 0.0;
        }
        *o = g;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_recurrence_gives_the_gaussian_transfer() {
        for sigma in [0.0, 0.3, 1.0, 2.5, 12.0] {
            let mut out = vec![0.0; 400];
            gaussian_transfers(sigma, 40.0, &mut out);
            for (n, v) in out.iter().enumerate() {
                let want = gaussian_transfer(sigma, (n + 1) as f64 / 40.0);
                // q's own rounding grows as n^2 in q^(n^2): 1e-11 relative at n = 180,
                // where the transfer is 1e-16.
                let close = (v - want).abs() <= 1e-11 * want + 1e-20;
                assert!(close, "sigma {sigma}, harmonic {}: {v} against {want}", n + 1);
            }
        }
    }

    #[test]
    fn in_focus_is_the_floor_and_blur_grows_both_ways() {
        let d = Defocus { floor_px: 0.5, focus_mm: 600.0, aperture_mm: 10.0 };
        let f = 1500.0;
        assert_eq!(d.sigma_px(600.0, f), 0.5);
        // 100 mm nearer: disc 10 * 1500 * (1/500 - 1/600) = 5 px, sigma 1.25 (+ floor).
        assert!((d.sigma_px(500.0, f) - libm::hypot(0.5, 1.25)).abs() < 1e-12);
        assert!(d.sigma_px(700.0, f) > 0.5 && d.sigma_px(700.0, f) < d.sigma_px(500.0, f));
        assert_eq!(Defocus::constant(0.7).sigma_px(123.0, f), 0.7);
        assert!(Defocus::default().is_sharp() && !Defocus::constant(0.1).is_sharp());
    }

    #[test]
    fn the_transfer_is_the_gaussians_fourier_transform() {
        assert_eq!(gaussian_transfer(0.0, 0.3), 1.0);
        // sigma 1 px at 1/(2 pi) cycles/px: exp(-1/2).
        assert!((gaussian_transfer(1.0, 0.5 / PI) - libm::exp(-0.5)).abs() < 1e-15);
        // Numerically: sum of a sampled unit Gaussian times cos(2 pi f x).
        let (sigma, f) = (1.3, 0.1);
        let dx = 0.01;
        let numeric: f64 = (-2000..=2000)
            .map(|i| {
                let x = f64::from(i) * dx;
                libm::exp(-0.5 * x * x / (sigma * sigma)) * libm::cos(2.0 * PI * f * x) * dx
            })
            .sum::<f64>()
            / (sigma * libm::sqrt(2.0 * PI));
        assert!((numeric - gaussian_transfer(sigma, f)).abs() < 1e-9, "{numeric}");
    }

    proptest! {
        #[test]
        fn blur_is_finite_and_at_least_the_floor(
            floor in 0.0f64..50.0, focus in 1.0f64..1e5, aperture in 0.0f64..100.0,
            distance in prop::num::f64::ANY, focal in prop::num::f64::ANY,
        ) {
            let d = Defocus { floor_px: floor, focus_mm: focus, aperture_mm: aperture };
            prop_assert!(d.is_valid());
            let s = d.sigma_px(distance, focal);
            prop_assert!(s.is_finite() && s >= floor, "{s}");
        }

        #[test]
        fn transfer_is_in_zero_one(sigma in 0.0f64..1e3, f in -10.0f64..10.0) {
            let t = gaussian_transfer(sigma, f);
            prop_assert!((0.0..=1.0).contains(&t));
        }
    }
}
