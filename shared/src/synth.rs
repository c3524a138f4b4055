//! A surface point's stripe profile: its reading under each image of the stripe
//! sequence (docs/method.md section 6.3), in two independent forms.
//!
//! For a point at continuous projector coordinate `u` (pixels, across the stripes)
//! on a flat, homogeneous surface facing the projector, with one projector pixel
//! `pitch_mm` wide on the skin, the reading under image `k` is
//!
//! `p_k = sum over lit pixels c of int_c^{c+1} L((t - u) pitch) pitch dt`,
//!
//! the fraction of unit irradiance that returns; `sum_k p_k = w Rd_total`.
//!
//! - [`synthesize_profile`] evaluates that sum in real space by quadrature: slow,
//!   the reference.
//! - [`profile_from_transfer`] evaluates the same profile as a Fourier series of the
//!   stripe pattern times the medium's transfer function
//!   [`Medium::line_transfer`]; with a box of width `w` and period `P`,
//!   `p_k = (w/P) L^(0) + sum_{n >= 1} a_n L^(omega_n) cos(2 pi n (k - u + w/2) / P)`,
//!   `a_n = 2 sin(pi n w / P) / (pi n)`, `omega_n = 2 pi n / (P pitch)`.
//!   This is what the lookup table stores and matches against.

use crate::medium::Medium;
use crate::quadrature::{gauss_legendre, integrate_panels, integrate_tail};
use crate::stripes::{StripePattern, wrap};
use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::PI;
use core::fmt;

/// Why a profile could not be synthesised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SynthError {
    /// `pitch_mm` must be finite and > 0.
    InvalidPitch(f64),
    /// The projector coordinate must be finite.
    InvalidColumn(f64),
}

impl fmt::Display for SynthError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidPitch(p) => write!(f, "pitch_mm = {p}: must be finite and > 0"),
            Self::InvalidColumn(u) => write!(f, "projector coordinate u = {u}: must be finite"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for SynthError {}

fn check(u_px: f64, pitch_mm: f64) -> Result<(), SynthError> {
    if !(pitch_mm.is_finite() && pitch_mm > 0.0) {
        return Err(SynthError::InvalidPitch(pitch_mm));
    }
    if !u_px.is_finite() {
        return Err(SynthError::InvalidColumn(u_px));
    }
    Ok(())
}

/// Real-space synthesis of the profile (`P` readings) by quadrature of `L(x)`.
///
/// Pixels within `M` periods of the point (enough for 40 mean free paths, at most 64
/// periods) are integrated one by one; the light that travels further, integrated
/// separately to infinity, is spread evenly over the images, which is exact when the
/// far field is constant over a period and never changes `sum_k p_k`.
pub fn synthesize_profile(
    medium: &Medium,
    stripes: &StripePattern,
    u_px: f64,
    pitch_mm: f64,
) -> Result<Vec<f64>, SynthError> {
    check(u_px, pitch_mm)?;
    let period = stripes.period_px();
    let p = f64::from(period);
    let u = wrap(u_px, p); // the profile is periodic in u
    let ld = medium.ld_mm();
    let periods = libm::ceil(40.0 * ld / (p * pitch_mm)).clamp(1.0, 64.0) as i64;
    let n_lo = libm::floor(u) as i64 - periods * i64::from(period);
    let n_hi = libm::floor(u) as i64 + periods * i64::from(period); // last pixel index

    let rule = gauss_legendre(8);
    let near = medium.z_r_mm();
    // Beyond z_v + 60 ld, L is below e^-60 of its peak.
    let far = medium.z_v_mm() + 60.0 * ld;
    let line = |x: f64| medium.line_response(x);
    // H(|x|) = int_0^|x| L at every pixel edge x_n = (n - u) pitch, accumulated outward
    // from the point on either side.
    let edges = (n_hi + 2 - n_lo) as usize;
    let mut h_at = vec![0.0; edges];
    let first_right = libm::ceil(u) as i64; // first edge at x >= 0
    let mut prev_x = 0.0;
    let mut acc = 0.0;
    for n in first_right..=n_hi + 1 {
        let x = (n as f64 - u) * pitch_mm;
        acc += integrate_panels(&rule, prev_x, x, near, ld, far, line);
        h_at[(n - n_lo) as usize] = acc;
        prev_x = x;
    }
    let right_tail = integrate_tail(&rule, prev_x, near.max(prev_x), ld, line);
    prev_x = 0.0;
    acc = 0.0;
    for n in (n_lo..first_right).rev() {
        let x = (u - n as f64) * pitch_mm;
        acc += integrate_panels(&rule, prev_x, x, near, ld, far, line);
        h_at[(n - n_lo) as usize] = -acc; // signed cumulative C(x) = sign(x) H(|x|)
        prev_x = x;
    }
    let left_tail = integrate_tail(&rule, prev_x, near.max(prev_x), ld, line);

    let mut profile = vec![0.0; period as usize];
    for n in n_lo..=n_hi {
        let i = (n - n_lo) as usize;
        let pixel = h_at[i + 1] - h_at[i];
        // Image k lights pixel n when (n - k) mod P < w: k = n - j for j in 0..w.
        for j in 0..i64::from(stripes.width_px()) {
            let k = (n - j).rem_euclid(i64::from(period)) as usize;
            profile[k] += pixel;
        }
    }
    let spread = (left_tail + right_tail) * stripes.lit_fraction();
    for v in &mut profile {
        *v += spread;
    }
    Ok(profile)
}

/// Coefficient `a_n = 2 sin(pi n w / P) / (pi n)` of harmonic `n >= 1` of the stripe box.
pub fn box_harmonic(stripes: &StripePattern, n: usize) -> f64 {
    let nf = n as f64;
    2.0 * libm::sin(PI * nf * f64::from(stripes.width_px()) / f64::from(stripes.period_px())) / (PI * nf)
}

/// Profile from `harmonics` Fourier terms of a transfer function `transfer(n) = L^(omega_n)`
/// (`omega_n = 2 pi n / P` per projector pixel), written into `out` (`P` values).
pub fn profile_from_transfer(
    stripes: &StripePattern,
    u_px: f64,
    harmonics: usize,
    transfer: impl Fn(usize) -> f64,
    out: &mut [f64],
) {
    let p = f64::from(stripes.period_px());
    let w = f64::from(stripes.width_px());
    let u = if u_px.is_finite() { wrap(u_px, p) } else { 0.0 };
    let dc = w / p * transfer(0);
    out.iter_mut().for_each(|v| *v = dc);
    for n in 1..=harmonics {
        let c = box_harmonic(stripes, n) * transfer(n);
        if c == 0.0 {
            continue;
        }
        let omega = 2.0 * PI * n as f64 / p;
        // cos(omega (k + shift)) for k = 0, 1, ...: rotate by e^{i omega} per image.
        let start = omega * (0.5 * w - u);
        let (mut re, mut im) = (libm::cos(start), libm::sin(start));
        let (step_re, step_im) = (libm::cos(omega), libm::sin(omega));
        for v in out.iter_mut() {
            *v += c * re;
            (re, im) = (re * step_re - im * step_im, re * step_im + im * step_re);
        }
    }
}

/// [`profile_from_transfer`] for a medium at `pitch_mm`: the Fourier form of
/// [`synthesize_profile`].
pub fn fourier_profile(
    medium: &Medium,
    stripes: &StripePattern,
    u_px: f64,
    pitch_mm: f64,
    harmonics: usize,
) -> Result<Vec<f64>, SynthError> {
    check(u_px, pitch_mm)?;
    let p = f64::from(stripes.period_px());
    let mut out = vec![0.0; stripes.period_px() as usize];
    profile_from_transfer(
        stripes,
        u_px,
        harmonics,
        |n| medium.line_transfer(2.0 * PI * n as f64 / (p * pitch_mm)),
        &mut out,
    );
    Ok(out)
}

#[cfg(test)]
mod tests;
