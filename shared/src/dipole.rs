//! The dipole diffusion model (Jensen et al. 2001; docs/method.md section 2): the radial
//! profile `Rd(r)`, the response `L(x)` to a line of light, and the Fourier
//! transform of both, which the lookup table is built from.
//!
//! These are the dipole's closed forms; callers use the [`Medium`] methods of the same
//! names, which dispatch on the medium's transport model ([`crate::transport`]).

use crate::bessel::x_k1;
use crate::medium::Medium;
use core::f64::consts::PI;

/// Radial diffuse reflectance `Rd(r)` in 1/mm^2: the fraction of a unit impulse,
/// entering at distance `r_mm`, that leaves per unit area.
///
/// `Rd(r) = alpha'/(4 pi) [z_r (sigma_tr d_r + 1) e^{-sigma_tr d_r} / d_r^3 + z_v (...) / d_v^3]`
/// with `d = sqrt(r^2 + z^2)` (docs/method.md section 2). Even in `r`; 0 at infinity.
pub fn rd_radial(m: &Medium, r_mm: f64) -> f64 {
    if r_mm.is_infinite() {
        return 0.0;
    }
    let term = |z: f64| {
        let d = libm::hypot(r_mm, z);
        let sd = m.sigma_tr() * d;
        z * (sd + 1.0) * libm::exp(-sd) / (d * d * d)
    };
    m.alpha_prime() / (4.0 * PI) * (term(m.z_r_mm()) + term(m.z_v_mm()))
}

/// `[Rd, dRd/dr, d^2Rd/dr^2]` at `r_mm` in one pass (shared square roots and
/// exponentials), by differentiating [`rd_radial`] through `d = sqrt(r^2 + z^2)`.
/// With `g(d) = (sigma d + 1) e^{-sigma d} / d^3`:
/// `g'(d) = -e^{-sigma d} (sigma^2 d^2 + 3 sigma d + 3) / d^4`,
/// `g''(d) = e^{-sigma d} (sigma^3 d^3 + 5 sigma^2 d^2 + 12 sigma d + 12) / d^5`,
/// `Rd' = alpha'/(4 pi) sum_z z g'(d) r / d` and
/// `Rd'' = alpha'/(4 pi) sum_z z [g'(d) z^2 / d^3 + g''(d) r^2 / d^2]`.
pub fn rd_radial_jet(m: &Medium, r_mm: f64) -> [f64; 3] {
    if r_mm.is_infinite() {
        return [0.0; 3];
    }
    let s = m.sigma_tr();
    let term = |z: f64| {
        let d = libm::hypot(r_mm, z);
        let sd = s * d;
        let e = libm::exp(-sd);
        let d2 = d * d;
        let g0 = (sd + 1.0) * e / (d2 * d);
        let g1 = -e * (sd * sd + 3.0 * sd + 3.0) / (d2 * d2);
        let g2 = e * (sd * sd * sd + 5.0 * sd * sd + 12.0 * sd + 12.0) / (d2 * d2 * d);
        [z * g0, z * g1 * r_mm / d, z * (g1 * z * z / (d2 * d) + g2 * r_mm * r_mm / d2)]
    };
    let (a, b) = (term(m.z_r_mm()), term(m.z_v_mm()));
    let k = m.alpha_prime() / (4.0 * PI);
    [k * (a[0] + b[0]), k * (a[1] + b[1]), k * (a[2] + b[2])]
}

/// Disc integral `int_{|r| < a} Rd(r) dA`, dimensionless: the fraction of light
/// entering at a point that leaves within `a_mm` of it (the near field of a patch).
///
/// Since `r (sigma d + 1) e^{-sigma d} / d^3 = -d/dr (e^{-sigma d} / d)`:
/// `alpha'/2 sum_z z [e^{-sigma_tr z}/z - e^{-sigma_tr d(a)}/d(a)]`; its limit at
/// `a -> inf` is `Rd_total` (docs/method.md section 2).
pub fn rd_disc(m: &Medium, a_mm: f64) -> f64 {
    let term = |z: f64| {
        let inner = libm::exp(-m.sigma_tr() * z);
        if a_mm.is_infinite() {
            return inner;
        }
        // e^{-sigma z} - z e^{-sigma d}/d = -e^{-sigma z} expm1(ln(z/d) - sigma (d - z)),
        // with d - z = a^2 / (d + z): no cancellation for a << z.
        let d = libm::hypot(a_mm, z);
        let ratio = a_mm / z;
        let exponent = -0.5 * libm::log1p(ratio * ratio) - m.sigma_tr() * a_mm * a_mm / (d + z);
        -inner * libm::expm1(exponent)
    };
    0.5 * m.alpha_prime() * (term(m.z_r_mm()) + term(m.z_v_mm()))
}

/// Line-source response `L(x)` in 1/mm: the radiant exitance at distance `x_mm` from
/// an infinite line of unit irradiance, `int Rd(sqrt(x^2 + y^2)) dy`.
///
/// `L(x) = alpha'/(2 pi) sigma_tr [z_r K1(sigma_tr rho_r)/rho_r + z_v K1(sigma_tr rho_v)/rho_v]`,
/// `rho = sqrt(x^2 + z^2)` (docs/method.md section 2), evaluated as
/// `z (x K1)(sigma_tr rho) / rho^2` so that `sigma_tr -> 0` stays finite.
pub fn line_response(m: &Medium, x_mm: f64) -> f64 {
    if x_mm.is_infinite() {
        return 0.0;
    }
    let term = |z: f64| {
        let rho = libm::hypot(x_mm, z);
        z * x_k1(m.sigma_tr() * rho) / (rho * rho)
    };
    m.alpha_prime() / (2.0 * PI) * (term(m.z_r_mm()) + term(m.z_v_mm()))
}

/// Fourier transform of the line response, `int L(x) e^{i omega x} dx`, at angular
/// frequency `omega` in rad/mm; equally the 2-D Fourier transform of `Rd(r)` at
/// `|k| = omega`. Dimensionless; `line_transfer(0) = Rd_total`.
///
/// From `z (sigma d + 1) e^{-sigma d} / d^3 = -d/dz (e^{-sigma d} / d)` and the 2-D
/// transform of `e^{-sigma d}/d`, `2 pi e^{-z q} / q`:
/// `L^(omega) = alpha'/2 [e^{-z_r q} + e^{-z_v q}]`, `q = sqrt(sigma_tr^2 + omega^2)`.
pub fn line_transfer(m: &Medium, omega_per_mm: f64) -> f64 {
    let q = libm::hypot(m.sigma_tr(), omega_per_mm);
    0.5 * m.alpha_prime() * (libm::exp(-m.z_r_mm() * q) + libm::exp(-m.z_v_mm() * q))
}

#[cfg(test)]
mod tests;
