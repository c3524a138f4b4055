//! Measuring a rig's blur from captures of a matte target (docs/method.md section 4,
//! "Measuring the optics"): the numerics, one owner for `dipolar measure-optics` and
//! its tests.
//!
//! - [`matte_line_spread`]: on a matte target (no subsurface spread) a point's stripe
//!   profile is the pattern's box convolved with the optics' line spread across the
//!   stripes, so harmonic `n`'s magnitude is the box's, `|sin(pi n w / P) / sin(pi n / P)|`,
//!   times the blur's transfer `exp(-2 pi^2 sigma^2 n^2 / P^2)` (the transfer the fit
//!   multiplies into its model, [`super::defocus::gaussian_transfer`]), fitted by least
//!   squares over the harmonics at the phase of the first (which, for a symmetric blur,
//!   is the box's centre); the constant (black level, stray light) is only in `n = 0`.
//!   Fitting magnitudes' logarithms instead reads noise as a wider transfer: 25 % short
//!   at 0.25 % noise and a 4 px blur, measured.
//! - [`edge_spread`]: the camera alone blurs a reflectance step under uniform light: the
//!   step's differences along a line across it are the camera's line spread, whose
//!   variance is `sigma^2` (taken over a window of three spreads: the flat field's slope
//!   across the bright side read a 0.7 px blur as 1.0 px over the whole line, measured).
//! - [`fit_thin_lens`]: a thin lens's `sigma(z)^2 = floor^2 + K^2 (1/z_f - 1/z)^2` is a
//!   quadratic in `1/z`, so blur measured at several distances gives the lens by linear
//!   least squares ([`super::Defocus`]).

use super::Defocus;
use crate::stripes::StripePattern;
use alloc::vec::Vec;
use core::f64::consts::PI;

/// A first harmonic whose transfer is under this is blurred beyond measuring (a blur
/// wider than about a third of the stripe period).
const MIN_FIRST_TRANSFER: f64 = 0.02;

/// The line spread measured at one point of a matte target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatteSpread {
    /// The Gaussian line spread across the stripes, projector pixels.
    pub sigma_px: f64,
    /// The misfit of the blurred box beyond the noise, as a fraction of the profile's
    /// harmonics' root-mean-square: `sqrt(max(0, r - 2 i) / p)` with `r` the squared
    /// residual, `i` the power of the rotated harmonics' imaginary parts (noise alone,
    /// for a symmetric blur: the real parts carry as much) and `p` the harmonics' power.
    /// About 0 for a Gaussian blur whatever the noise; a target that spreads light inside
    /// itself has a shape a Gaussian does not (its transfer falls as
    /// `1 / (1 + (ld f)^2)`-like) and reads more.
    pub misfit: f64,
}

/// The optics' line spread from `profile`, the `P` readings of one point of a matte
/// target under `stripes`: least squares of the blurred box against the profile over
/// its harmonics `n >= 1` (Parseval: the profile's own least squares, offset free), at
/// the phase of the first harmonic, scale in closed form, blur by a scan and a golden
/// section. `None` when it cannot be measured: a wrong length, a non-finite reading, no
/// modulation, or a blur so wide the first harmonic is gone.
pub fn matte_line_spread(profile: &[f64], stripes: &StripePattern) -> Option<MatteSpread> {
    let p = stripes.period_px() as usize;
    if profile.len() != p || p < 4 || profile.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let width = f64::from(stripes.width_px());
    let period = p as f64;
    let harmonics = p / 2;
    // The box's signed spectrum about its centre, and the data's harmonics.
    let box_n = |n: usize| {
        let n = n as f64;
        libm::sin(PI * n * width / period) / libm::sin(PI * n / period)
    };
    let dft = |n: usize| {
        let (mut re, mut im) = (0.0, 0.0);
        for (k, v) in profile.iter().enumerate() {
            let phase = 2.0 * PI * (n * k % p) as f64 / period;
            re += v * libm::cos(phase);
            im -= v * libm::sin(phase);
        }
        (re, im)
    };
    let dc: f64 = profile.iter().sum();
    let (re1, im1) = dft(1);
    let first = libm::hypot(re1, im1);
    if !(dc > 0.0 && first > 0.0) || (first / dc) / (box_n(1) / width) < MIN_FIRST_TRANSFER {
        return None;
    }
    // The centre's phase, from the first harmonic (the box's is positive there); the
    // data rotated to it: real parts carry the model, imaginary ones only noise.
    let theta = libm::atan2(im1, re1);
    let mut real = alloc::vec![0.0; harmonics + 1];
    let (mut power, mut imaginary) = (0.0, 0.0);
    for (n, r) in real.iter_mut().enumerate().skip(1) {
        let (re, im) = dft(n);
        let (c, s) = (libm::cos(n as f64 * theta), libm::sin(n as f64 * theta));
        *r = re * c + im * s;
        let i = im * c - re * s;
        power += re * re + im * im;
        imaginary += i * i;
    }
    // Squared misfit at blur sigma, the scale solved: sum R^2 - (sum R m)^2 / sum m^2.
    let cost = |sigma: f64| {
        let (mut rm, mut mm) = (0.0, 0.0);
        for (n, r) in real.iter().enumerate().skip(1) {
            let m = box_n(n) * super::defocus::gaussian_transfer(sigma, n as f64 / period);
            rm += r * m;
            mm += m * m;
        }
        if mm > 0.0 { power - rm * rm / mm } else { power }
    };
    let top = period * libm::sqrt(libm::log(1.0 / MIN_FIRST_TRANSFER) / (2.0 * PI * PI));
    let steps = 48;
    let at = |i: usize| top * i as f64 / steps as f64;
    let best = (0..=steps).min_by(|&a, &b| cost(at(a)).total_cmp(&cost(at(b))))?;
    let (mut lo, mut hi) = (at(best.saturating_sub(1)), at((best + 1).min(steps)));
    let golden = 0.5 * (libm::sqrt(5.0) - 1.0);
    for _ in 0..40 {
        let (a, b) = (hi - golden * (hi - lo), lo + golden * (hi - lo));
        if cost(a) < cost(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let sigma_px = 0.5 * (lo + hi);
    let misfit = libm::sqrt((cost(sigma_px) - 2.0 * imaginary).max(0.0) / power);
    (sigma_px.is_finite() && misfit.is_finite()).then_some(MatteSpread { sigma_px, misfit })
}

/// A reflectance step measured along a line of samples across it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeSpread {
    /// Where the step crosses half its height, in samples from the first.
    pub position: f64,
    /// The line spread's standard deviation, in samples.
    pub sigma: f64,
    /// The step's height over its mean level at the bright side: the contrast.
    pub contrast: f64,
}

/// The line spread of one step in `samples` (a line of readings across a reflectance
/// edge, dark on one side and bright on the other, in either order, the step near the
/// middle and flat for a few spreads on each side). `None` without a clear step: too
/// few samples, a non-finite one, contrast under 30 %, or the step at an end.
pub fn edge_spread(samples: &[f64]) -> Option<EdgeSpread> {
    let n = samples.len();
    if n < 8 || samples.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let ends = 2.min(n / 4);
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let (a, b) = (mean(&samples[..ends]), mean(&samples[n - ends..]));
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    let height = hi - lo;
    if !(height > 0.0 && height > 0.3 * libm::fabs(hi)) {
        return None;
    }
    // Rising order: t from 0 (dark) to 1 (bright).
    let t = |i: usize| {
        let v = if a < b { samples[i] } else { samples[n - 1 - i] };
        (v - lo) / height
    };
    // The line spread: differences of the normalised step at x = i + 1/2. Its moments
    // over the whole line, then (three rounds) over a window of 3 spreads about its
    // centre, each side's level outside the window taken off (a slope of the bright
    // side, a flat field's, adds to the second moment as the cube of the reach) and the
    // window's truncation of the Gaussian undone.
    let lines: Vec<(f64, f64)> = (0..n - 1).map(|i| (i as f64 + 0.5, t(i + 1) - t(i))).collect();
    let moments = |window: Option<(f64, f64)>| -> Option<(f64, f64)> {
        let (mut mass, mut first, mut second) = (0.0, 0.0, 0.0);
        let (mut left, mut right) = ((0.0, 0usize), (0.0, 0usize));
        if let Some((c, reach)) = window {
            for &(x, l) in &lines {
                if x < c - reach {
                    left = (left.0 + l, left.1 + 1);
                } else if x > c + reach {
                    right = (right.0 + l, right.1 + 1);
                }
            }
        }
        let level = |side: (f64, usize)| if side.1 > 0 { side.0 / side.1 as f64 } else { 0.0 };
        let (left, right) = (level(left), level(right));
        for &(x, l) in &lines {
            let l = match window {
                Some((c, reach)) if (x - c).abs() > reach => continue,
                Some((c, _)) => l - if x < c { left } else { right },
                None => l,
            };
            mass += l;
            first += l * x;
            second += l * x * x;
        }
        if mass.is_nan() || mass <= 0.5 {
            return None;
        }
        let centre = first / mass;
        Some((centre, second / mass - centre * centre))
    };
    let (mut centre, mut variance) = moments(None)?;
    for _ in 0..3 {
        let sigma = libm::sqrt(variance.max(0.0));
        let reach = (3.0 * sigma).max(2.5);
        let (c, v) = moments(Some((centre, reach)))?;
        // Variance of a Gaussian truncated at +-k sigma: sigma^2 (1 - 2 k phi(k) / erf(k / sqrt 2)).
        let k = if sigma > 0.0 { reach / sigma } else { f64::INFINITY };
        let kept = if k.is_finite() {
            1.0 - 2.0 * k * libm::exp(-0.5 * k * k)
                / libm::sqrt(2.0 * PI)
                / libm::erf(k / core::f64::consts::SQRT_2)
        } else {
            1.0
        };
        (centre, variance) = (c, v / kept.max(0.5));
    }
    if variance.is_nan() || variance < 0.0 || centre < 2.0 || centre > (n - 3) as f64 {
        return None;
    }
    let position = if a < b { centre } else { (n - 1) as f64 - centre };
    let sigma = libm::sqrt(variance);
    sigma.is_finite().then_some(EdgeSpread { position, sigma, contrast: height / hi })
}

/// A lens's blur fitted to measurements at several distances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LensFit {
    /// The lens: a thin lens over a floor, or a constant blur (`aperture_mm` 0) when the
    /// distances were too close together to tell, or the blur did not change with them.
    pub defocus: Defocus,
    /// Root-mean-square misfit of `sigma`, pixels, over the measurements kept.
    pub rms_px: f64,
    /// Measurements kept (the rest of those given were outliers).
    pub kept: usize,
    /// Measurements given.
    pub given: usize,
    /// Nearest and farthest distance measured, mm.
    pub distance_range_mm: (f64, f64),
}

/// Distances whose reciprocals span less than this fraction give a constant blur.
const MIN_DEPTH_SPAN: f64 = 0.05;

/// The thin lens (focal length `focal_px` pixels) whose `sigma(z)^2` fits the
/// measured `(distance_mm, sigma_px^2)` pairs (a squared blur may be slightly negative:
/// a difference of two measured ones) best in the least-squares sense, after
/// leaving out measurements more than 4 median absolute deviations off (three rounds).
/// `None` without a finite, positive distance among them.
pub fn fit_thin_lens(measured: &[(f64, f64)], focal_px: f64) -> Option<LensFit> {
    // w = 1000 / z: reciprocal metres, of order 1 (conditioning).
    let mut obs: Vec<(f64, f64)> = measured
        .iter()
        .filter(|(z, s2)| z.is_finite() && *z > 0.0 && s2.is_finite())
        .map(|(z, s2)| (1000.0 / z, *s2))
        .collect();
    let given = measured.len();
    if obs.is_empty() || !(focal_px.is_finite() && focal_px > 0.0) {
        return None;
    }
    for _ in 0..3 {
        let model = Quadratic::fit(&obs);
        let mut dev: Vec<f64> = obs.iter().map(|&(w, s2)| libm::fabs(s2 - model.at(w))).collect();
        dev.sort_by(f64::total_cmp);
        let mad = dev[dev.len() / 2].max(1e-9);
        let before = obs.len();
        obs.retain(|&(w, s2)| libm::fabs(s2 - model.at(w)) <= 4.0 * mad);
        if obs.len() == before || obs.len() < 3 {
            break;
        }
    }
    let model = Quadratic::fit(&obs);
    let (wmin, wmax) = obs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), o| (a.min(o.0), b.max(o.0)));
    let defocus = model.lens(focal_px);
    let rms_px = libm::sqrt(
        obs.iter()
            .map(|&(w, s2)| {
                let sigma = defocus.sigma_px(1000.0 / w, focal_px);
                {
                    let d = libm::sqrt(s2.max(0.0)) - sigma;
                    d * d
                }
            })
            .sum::<f64>()
            / obs.len() as f64,
    );
    Some(LensFit {
        defocus,
        rms_px,
        kept: obs.len(),
        given,
        distance_range_mm: (1000.0 / wmax, 1000.0 / wmin),
    })
}

/// `sigma^2 = c0 + c1 w + c2 w^2`.
#[derive(Debug, Clone, Copy)]
struct Quadratic {
    c: [f64; 3],
}

impl Quadratic {
    fn at(&self, w: f64) -> f64 {
        self.c[0] + w * (self.c[1] + w * self.c[2])
    }

    fn constant(obs: &[(f64, f64)]) -> Self {
        let mean = obs.iter().map(|o| o.1).sum::<f64>() / obs.len().max(1) as f64;
        Self { c: [mean, 0.0, 0.0] }
    }

    /// Least squares over `obs`; a constant when the distances span too little or the
    /// quadratic opens downwards (no thin lens does).
    fn fit(obs: &[(f64, f64)]) -> Self {
        let (wmin, wmax) = obs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), o| (a.min(o.0), b.max(o.0)));
        if obs.len() < 3 || wmax - wmin <= MIN_DEPTH_SPAN * wmax {
            return Self::constant(obs);
        }
        // Centred on the mean w, normal equations, Cramer's rule (3 x 3).
        let m = obs.iter().map(|o| o.0).sum::<f64>() / obs.len() as f64;
        let mut a = [[0.0; 3]; 3];
        let mut r = [0.0; 3];
        for &(w, s2) in obs {
            let x = [1.0, w - m, (w - m) * (w - m)];
            for i in 0..3 {
                for j in 0..3 {
                    a[i][j] += x[i] * x[j];
                }
                r[i] += x[i] * s2;
            }
        }
        let Some([b0, b1, b2]) = solve3(a, r) else { return Self::constant(obs) };
        if b2 <= 0.0 {
            return Self::constant(obs);
        }
        // Back to powers of w.
        Self { c: [b0 - b1 * m + b2 * m * m, b1 - 2.0 * b2 * m, b2] }
    }

    /// The thin lens of this quadratic: `K^2 = c2`, `w_f = -c1 / (2 c2)`,
    /// `floor^2 = c0 - c2 w_f^2` (clamped at 0), `K = A f / 4000` (w in 1/m).
    fn lens(&self, focal_px: f64) -> Defocus {
        let [c0, c1, c2] = self.c;
        if c2.is_nan() || c2 <= 0.0 {
            return Defocus::constant(libm::sqrt(c0.max(0.0)));
        }
        // A focus beyond 100 m reads as 100 m (the rig file's limit).
        let wf = (-c1 / (2.0 * c2)).max(0.01);
        let floor_sq = (c0 + c1 * wf + c2 * wf * wf).max(0.0);
        let aperture_mm = 4000.0 * libm::sqrt(c2) / focal_px;
        let d = Defocus { floor_px: libm::sqrt(floor_sq), focus_mm: 1000.0 / wf, aperture_mm };
        if d.is_valid() { d } else { Defocus::constant(libm::sqrt(c0.max(0.0))) }
    }
}

/// `a x = r` for a 3 x 3 system; `None` when singular.
fn solve3(a: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    let scale = a.iter().flatten().map(|v| libm::fabs(*v)).fold(0.0, f64::max);
    if d.is_nan() || libm::fabs(d) <= 1e-12 * scale * scale * scale {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut m = a;
        for i in 0..3 {
            m[i][k] = r[i];
        }
        *xk = det(m) / d;
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests;
