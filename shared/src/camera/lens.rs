//! Lens distortion: the Brown-Conrady model (radial `k1, k2, k3`, tangential `p1, p2`,
//! OpenCV's order and convention), on normalised image coordinates `(x, y) = view-space
//! (X / Z, Y / Z)`:
//!
//! `x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)`,
//! `y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y` (Brown 1966).
//!
//! `dipolar calibrate` estimates it, the rig and capture files carry it
//! (`docs/capture-format.md`), the simulator renders through it and the fit resamples
//! a distorted camera's images to an ideal pinhole.

use glam::{DMat2, DVec2};

/// `[k1, k2, p1, p2, k3]`; all zero is an ideal lens.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion(pub [f64; 5]);

impl Distortion {
    /// No distortion.
    pub const NONE: Self = Self([0.0; 5]);

    /// Whether this is the ideal lens.
    pub fn is_none(&self) -> bool {
        self.0.iter().all(|k| *k == 0.0)
    }

    /// Distorted normalised coordinates of ideal ones.
    pub fn distort(&self, p: DVec2) -> DVec2 {
        if self.is_none() {
            return p;
        }
        let [k1, k2, p1, p2, k3] = self.0;
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        DVec2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// The Jacobian of [`Distortion::distort`] at `p`.
    fn jacobian(&self, p: DVec2) -> DMat2 {
        let [k1, k2, p1, p2, k3] = self.0;
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        // d radial / d r2.
        let dr = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);
        let dxdx = radial + x * dr * 2.0 * x + 2.0 * p1 * y + p2 * 6.0 * x;
        let dxdy = x * dr * 2.0 * y + 2.0 * p1 * x + p2 * 2.0 * y;
        let dydx = y * dr * 2.0 * x + p1 * 2.0 * x + 2.0 * p2 * y;
        let dydy = radial + y * dr * 2.0 * y + p1 * 6.0 * y + 2.0 * p2 * x;
        DMat2::from_cols(DVec2::new(dxdx, dydx), DVec2::new(dxdy, dydy))
    }

    /// The ideal normalised coordinates that distort to `d` (Newton's method from `d`),
    /// `None` where the model folds over (no unique inverse) or for non-finite input.
    pub fn undistort(&self, d: DVec2) -> Option<DVec2> {
        if self.is_none() {
            return d.is_finite().then_some(d);
        }
        if !d.is_finite() {
            return None;
        }
        let mut p = d;
        for _ in 0..30 {
            let residual = self.distort(p) - d;
            if residual.length() < 1e-14 * (1.0 + d.length()) {
                return Some(p);
            }
            let j = self.jacobian(p);
            let det = j.determinant();
            if det.is_nan() || det <= 1e-6 {
                return None;
            }
            p -= j.inverse() * residual;
            if !p.is_finite() {
                return None;
            }
        }
        ((self.distort(p) - d).length() < 1e-9 * (1.0 + d.length())).then_some(p)
    }

    /// Whether the model is one-to-one over normalised radii up to `r_max` (its
    /// Jacobian stays positive there): a calibration's lens must be, over its image.
    pub fn is_invertible_within(&self, r_max: f64) -> bool {
        let steps = 24;
        (0..=steps).all(|i| {
            (0..16).all(|a| {
                let r = r_max * f64::from(i) / f64::from(steps);
                let angle = f64::from(a) * core::f64::consts::TAU / 16.0;
                self.jacobian(DVec2::new(r * libm::cos(angle), r * libm::sin(angle))).determinant() > 1e-3
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BARREL: Distortion = Distortion([-0.12, 0.03, 0.0005, -0.0003, 0.0]);

    #[test]
    fn undistort_inverts_distort_across_the_image() {
        for d in [BARREL, Distortion([0.08, -0.01, 0.0, 0.0, 0.002]), Distortion::NONE] {
            for i in -10..=10 {
                for j in -8..=8 {
                    let p = DVec2::new(f64::from(i) * 0.05, f64::from(j) * 0.05);
                    let back = d.undistort(d.distort(p)).expect("inverts");
                    assert!((back - p).length() < 1e-12, "{d:?} {p}: {back}");
                }
            }
        }
    }

    #[test]
    fn the_jacobian_matches_finite_differences() {
        let p = DVec2::new(0.3, -0.2);
        let j = BARREL.jacobian(p);
        let h = 1e-6;
        for (k, e) in [DVec2::X, DVec2::Y].into_iter().enumerate() {
            let numeric = (BARREL.distort(p + e * h) - BARREL.distort(p - e * h)) / (2.0 * h);
            assert!((numeric - j.col(k)).length() < 1e-8, "{numeric} vs {}", j.col(k));
        }
    }

    #[test]
    fn no_distortion_is_exactly_the_identity_and_folds_are_refused() {
        let p = DVec2::new(0.123, -0.456);
        assert_eq!(Distortion::NONE.distort(p), p);
        assert_eq!(Distortion::NONE.undistort(p), Some(p));
        assert_eq!(BARREL.undistort(DVec2::NAN), None);
        // Strong barrel distortion folds over past r = 1/sqrt(3 |k1|): no inverse there.
        let fold = Distortion([-0.5, 0.0, 0.0, 0.0, 0.0]);
        assert!(fold.is_invertible_within(0.5));
        assert!(!fold.is_invertible_within(1.2));
        assert_eq!(fold.undistort(DVec2::new(1.0, 0.0)), None, "beyond the fold's maximum");
    }
}
