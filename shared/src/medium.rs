//! A homogeneous medium for one colour channel, and the (`rd`, `ld`) parametrisation
//! (docs/method.md section 2).
//!
//! The derived quantities are computed once at construction, so a [`Medium`] is a
//! cheap `Copy` value that the dipole formulas read from.

use crate::fresnel;
use crate::transport::Model;
use core::fmt;

/// Why a medium could not be built. Every variant names the offending value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MediumError {
    /// A coefficient is NaN, infinite or negative.
    InvalidCoefficient {
        /// `"sigma_a"` or `"sigma_s_prime"`.
        name: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// `sigma_a + sigma_s_prime = 0`: no medium at all.
    NoExtinction,
    /// `eta` outside `[fresnel::ETA_MIN, fresnel::ETA_MAX]` or not finite.
    InvalidEta(f64),
    /// Total diffuse reflectance outside the open interval (0, 1) or not finite.
    InvalidRd(f64),
    /// Translucency not a finite positive length.
    InvalidLd(f64),
    /// `sigma_a + sigma_s_prime` too large to compute with.
    TooLarge(f64),
    /// The transport model was tabulated for another `eta`.
    ModelEta {
        /// The model's `eta`.
        model: f64,
        /// The medium's `eta`.
        eta: f64,
    },
    /// The reduced albedo lies below what the transport model tabulates.
    AlbedoOutsideModel {
        /// The medium's `alpha'`.
        alpha_prime: f64,
        /// Smallest `alpha'` the model covers.
        min: f64,
    },
    /// The total diffuse reflectance lies outside what the transport model reaches.
    RdOutsideModel {
        /// The requested `rd`.
        rd: f64,
        /// The model's range of `Rd_total`.
        range: (f64, f64),
    },
}

impl fmt::Display for MediumError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::InvalidCoefficient { name, value } => {
                write!(f, "{name} = {value} 1/mm: must be finite and >= 0")
            }
            Self::NoExtinction => write!(f, "sigma_a + sigma_s_prime = 0: the medium must scatter or absorb"),
            Self::InvalidEta(eta) => write!(
                f,
                "eta = {eta}: the boundary model needs {} <= eta <= {}",
                fresnel::ETA_MIN,
                fresnel::ETA_MAX
            ),
            Self::InvalidRd(rd) => {
                write!(f, "rd = {rd}: total diffuse reflectance must lie in (0, 1)")
            }
            Self::InvalidLd(ld) => write!(f, "ld = {ld} mm: translucency must be finite and > 0"),
            Self::TooLarge(t) => write!(f, "sigma_a + sigma_s_prime = {t} 1/mm: too large (at most ~1e307)"),
            Self::ModelEta { model, eta } => {
                write!(f, "eta = {eta}: the Monte Carlo table was walked for eta = {model}")
            }
            Self::AlbedoOutsideModel { alpha_prime, min } => {
                write!(f, "alpha' = {alpha_prime}: the Monte Carlo table covers reduced albedos >= {min:.4}")
            }
            Self::RdOutsideModel { rd, range } => write!(
                f,
                "rd = {rd}: the Monte Carlo model's total diffuse reflectance spans ({:.4}, {:.4}]",
                range.0, range.1
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for MediumError {}

/// One colour channel of a homogeneous, semi-infinite scattering medium, with the
/// transport [`Model`] its profiles come from.
///
/// Construct it with [`Medium::from_coefficients`] or [`Medium::from_rd_ld`] (the
/// dipole), or their `_in` forms for any model.
/// `sigma_a = 0` is allowed and gives `ld = inf`, `rd = 1`; `sigma_s_prime = 0`
/// gives `rd = 0` (the dipole; the Monte Carlo model covers `alpha'` down to its table's end).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Medium {
    sigma_a: f64,
    sigma_s_prime: f64,
    eta: f64,
    a: f64,
    sigma_t_prime: f64,
    alpha_prime: f64,
    /// `u = sqrt(3 (1 - alpha'))`, the variable `Rd_total` is inverted in.
    u: f64,
    sigma_tr: f64,
    z_r: f64,
    z_v: f64,
    model: Model,
}

impl Medium {
    /// From absorption `sigma_a` and reduced scattering `sigma_s_prime` (1/mm) and the
    /// relative index of refraction `eta`, under the dipole.
    pub fn from_coefficients(sigma_a: f64, sigma_s_prime: f64, eta: f64) -> Result<Self, MediumError> {
        Self::from_coefficients_in(Model::Dipole, sigma_a, sigma_s_prime, eta)
    }

    /// [`Medium::from_coefficients`] under transport model `model`.
    pub fn from_coefficients_in(
        model: Model,
        sigma_a: f64,
        sigma_s_prime: f64,
        eta: f64,
    ) -> Result<Self, MediumError> {
        model.check_eta(eta)?;
        check_coefficient("sigma_a", sigma_a)?;
        check_coefficient("sigma_s_prime", sigma_s_prime)?;
        let a = a_for(eta)?;
        let sigma_t_prime = sigma_a + sigma_s_prime;
        if sigma_t_prime <= 0.0 {
            return Err(MediumError::NoExtinction);
        }
        if !(3.0 * sigma_t_prime).is_finite() {
            return Err(MediumError::TooLarge(sigma_t_prime));
        }
        let alpha_prime = sigma_s_prime / sigma_t_prime;
        // u^2 = 3 (1 - alpha') = 3 sigma_a / sigma_t': written without the subtraction.
        let u = libm::sqrt(3.0 * sigma_a / sigma_t_prime);
        model.check_u(u, alpha_prime)?;
        Ok(Self::assemble(model, sigma_a, sigma_s_prime, eta, a, sigma_t_prime, alpha_prime, u))
    }

    /// From total diffuse reflectance `rd` in (0, 1) and translucency `ld_mm` > 0, under
    /// the dipole.
    ///
    /// Inverts `Rd_total` (see [`u_from_rd`]), then `sigma_t' = 1 / (ld u)`,
    /// `sigma_s' = alpha' sigma_t'`, `sigma_a = (1 - alpha') sigma_t'` (docs/method.md section 2).
    pub fn from_rd_ld(rd: f64, ld_mm: f64, eta: f64) -> Result<Self, MediumError> {
        Self::from_rd_ld_in(Model::Dipole, rd, ld_mm, eta)
    }

    /// [`Medium::from_rd_ld`] under transport model `model`: `Rd_total` is the model's,
    /// `ld = 1 / sigma_tr` keeps its definition.
    pub fn from_rd_ld_in(model: Model, rd: f64, ld_mm: f64, eta: f64) -> Result<Self, MediumError> {
        Self::from_rd_ld_near(model, rd, ld_mm, eta, None)
    }

    /// [`Medium::from_rd_ld_in`] with `Rd_total` inverted from a guess `u_start` of
    /// `u` (a table row's, interpolated: see [`u_from_rd_near`]); the result is the
    /// same to rounding, only found in fewer steps.
    pub fn from_rd_ld_near(
        model: Model,
        rd: f64,
        ld_mm: f64,
        eta: f64,
        u_start: Option<f64>,
    ) -> Result<Self, MediumError> {
        model.check_eta(eta)?;
        let a = a_for(eta)?;
        if !(ld_mm.is_finite() && ld_mm > 0.0) {
            return Err(MediumError::InvalidLd(ld_mm));
        }
        let (u, alpha_prime) = model.invert_rd_total(rd, a, u_start)?;
        let sigma_t_prime = 1.0 / (ld_mm * u);
        // (1 - alpha') sigma_t' = (u^2 / 3) / (ld u) = u / (3 ld).
        let sigma_a = u / (3.0 * ld_mm);
        let sigma_s_prime = alpha_prime * sigma_t_prime;
        Ok(Self::assemble(model, sigma_a, sigma_s_prime, eta, a, sigma_t_prime, alpha_prime, u))
    }

    #[expect(
        clippy::too_many_arguments,
        reason = "every derived quantity of a medium, computed once by its two constructors"
    )]
    fn assemble(
        model: Model,
        sigma_a: f64,
        sigma_s_prime: f64,
        eta: f64,
        a: f64,
        sigma_t_prime: f64,
        alpha_prime: f64,
        u: f64,
    ) -> Self {
        // sigma_tr = sqrt(3 sigma_a sigma_t') = u sigma_t'.
        let sigma_tr = u * sigma_t_prime;
        let z_r = 1.0 / sigma_t_prime;
        let z_v = z_r * (1.0 + 4.0 * a / 3.0);
        Self { sigma_a, sigma_s_prime, eta, a, sigma_t_prime, alpha_prime, u, sigma_tr, z_r, z_v, model }
    }

    /// The same medium with every length scaled by `1 / length_mm`: coefficients
    /// become per `length_mm` (e.g. per projector pixel when `length_mm` is the pitch).
    pub fn in_units_of(&self, length_mm: f64) -> Result<Self, MediumError> {
        Self::from_coefficients_in(
            self.model,
            self.sigma_a * length_mm,
            self.sigma_s_prime * length_mm,
            self.eta,
        )
    }

    /// The transport model the profiles come from.
    pub fn model(&self) -> Model {
        self.model
    }

    /// Absorption coefficient, 1/mm.
    pub fn sigma_a(&self) -> f64 {
        self.sigma_a
    }
    /// Reduced scattering coefficient, 1/mm.
    pub fn sigma_s_prime(&self) -> f64 {
        self.sigma_s_prime
    }
    /// Relative index of refraction.
    pub fn eta(&self) -> f64 {
        self.eta
    }
    /// Internal reflection term `A(eta)`.
    pub fn a(&self) -> f64 {
        self.a
    }
    /// Diffuse Fresnel reflectance `Fdr(eta)`.
    pub fn fdr(&self) -> f64 {
        fresnel::fdr(self.eta)
    }
    /// Reduced extinction `sigma_t' = sigma_a + sigma_s'`, 1/mm.
    pub fn sigma_t_prime(&self) -> f64 {
        self.sigma_t_prime
    }
    /// Reduced albedo `alpha' = sigma_s' / sigma_t'`.
    pub fn alpha_prime(&self) -> f64 {
        self.alpha_prime
    }
    /// `u = sqrt(3 (1 - alpha'))`.
    pub fn u(&self) -> f64 {
        self.u
    }
    /// Effective transport coefficient `sigma_tr = sqrt(3 sigma_a sigma_t')`, 1/mm.
    pub fn sigma_tr(&self) -> f64 {
        self.sigma_tr
    }
    /// Diffuse mean free path ("translucency") `ld = 1 / sigma_tr`, mm; infinite when `sigma_a = 0`.
    pub fn ld_mm(&self) -> f64 {
        1.0 / self.sigma_tr
    }
    /// Depth of the real source `z_r = 1 / sigma_t'`, mm.
    pub fn z_r_mm(&self) -> f64 {
        self.z_r
    }
    /// Height of the virtual source `z_v = z_r (1 + 4A/3)`, mm.
    pub fn z_v_mm(&self) -> f64 {
        self.z_v
    }
    /// Total diffuse reflectance `Rd_total`: the dipole's closed form (Jensen and Buhler
    /// 2002) or the Monte Carlo table's.
    pub fn rd(&self) -> f64 {
        self.model.rd_total(self.u, self.a)
    }
}

fn check_coefficient(name: &'static str, value: f64) -> Result<(), MediumError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(MediumError::InvalidCoefficient { name, value })
    }
}

fn a_for(eta: f64) -> Result<f64, MediumError> {
    if fresnel::eta_is_valid(eta) { Ok(fresnel::a_term(eta)) } else { Err(MediumError::InvalidEta(eta)) }
}

/// `u = sqrt(3)`: the value of `u` at `alpha' = 0`.
pub const U_MAX: f64 = 1.732_050_807_568_877_2;

/// `alpha' = 1 - u^2 / 3`; near `u = sqrt 3` written as `(sqrt3 - u)(sqrt3 + u) / 3`
/// to keep what relative precision `u` still carries.
pub fn alpha_prime_from_u(u: f64) -> f64 {
    let alpha = if u < 1.0 { 1.0 - u * u / 3.0 } else { (U_MAX - u) * (U_MAX + u) / 3.0 };
    alpha.clamp(0.0, 1.0)
}

/// Total diffuse reflectance in the variable `u = sqrt(3 (1 - alpha'))`:
/// `Rd = alpha'/2 (1 + exp(-(4/3) A u)) exp(-u)` (Jensen and Buhler 2002).
pub fn rd_total_from_u(u: f64, a: f64) -> f64 {
    0.5 * alpha_prime_from_u(u) * (1.0 + libm::exp(-4.0 / 3.0 * a * u)) * libm::exp(-u)
}

/// Total diffuse reflectance as a function of the reduced albedo.
pub fn rd_total(alpha_prime: f64, a: f64) -> f64 {
    let u = libm::sqrt(3.0 * (1.0 - alpha_prime).max(0.0));
    0.5 * alpha_prime * (1.0 + libm::exp(-4.0 / 3.0 * a * u)) * libm::exp(-u)
}

/// `d Rd_total / du` at `u` (negative on `(0, sqrt 3)`).
pub fn rd_total_slope_from_u(u: f64, a: f64) -> f64 {
    rd_and_derivatives(u, a).1
}

/// [`rd_total_from_u`] and its first two derivatives in `u` (the first always < 0 on
/// (0, sqrt 3)) from the same two exponentials: what a Newton step and its error need.
/// `Rd = alpha s e / 2` with `alpha = 1 - u^2/3`, `s = 1 + exp(-k u)`, `e = exp(-u)`,
/// `k = 4A/3`; product rule.
fn rd_and_derivatives(u: f64, a: f64) -> (f64, f64, f64) {
    let k = 4.0 / 3.0 * a;
    let e = libm::exp(-u);
    let e_k = libm::exp(-k * u);
    let (alpha, d_alpha, dd_alpha) = (alpha_prime_from_u(u), -2.0 * u / 3.0, -2.0 / 3.0);
    let (s, d_s, dd_s) = (1.0 + e_k, -k * e_k, k * k * e_k);
    let rd = 0.5 * alpha * s * e;
    let d_rd = 0.5 * e * (d_alpha * s + alpha * d_s - alpha * s);
    let dd_rd = 0.5
        * e
        * (dd_alpha * s + alpha * dd_s + alpha * s + 2.0 * (d_alpha * d_s - d_alpha * s - alpha * d_s));
    (rd, d_rd, dd_rd)
}

/// Below this `rd` the inverse is solved in `alpha'` rather than in `u`: `u` near
/// `sqrt 3` no longer carries `alpha'` to full relative precision.
const RD_SOLVE_IN_ALPHA: f64 = 0.02;

/// Inverts `Rd_total`: returns `(u, alpha')` with `Rd_total = rd`, both to full precision.
///
/// For `rd >= 0.02` the root is found in `u` ([`u_from_rd`]); below, where
/// `alpha' < 0.2` and `Rd / alpha'` varies slowly, by the fixed point
/// `alpha' = rd / g(alpha')`, `g = (1 + exp(-(4/3) A u)) exp(-u) / 2`, which contracts
/// at a rate below 0.2 (at `rd = 0.02`, `eta = 1.3`; less for smaller `rd`). Returns `None` unless `0 < rd < 1` and `a >= 1`.
pub fn invert_rd_total(rd: f64, a: f64) -> Option<(f64, f64)> {
    invert_rd_total_near(rd, a, None)
}

/// [`invert_rd_total`] with the root searched from `u_start` where it is given (see
/// [`u_from_rd_near`]; below `rd = 0.02` the fixed point needs no start).
pub fn invert_rd_total_near(rd: f64, a: f64, u_start: Option<f64>) -> Option<(f64, f64)> {
    if rd >= RD_SOLVE_IN_ALPHA {
        let u = match u_start {
            Some(start) => u_from_rd_near(rd, a, start)?,
            None => u_from_rd(rd, a)?,
        };
        return Some((u, alpha_prime_from_u(u)));
    }
    if !(rd > 0.0 && a.is_finite() && a >= 1.0) {
        return None;
    }
    let g = |alpha: f64| {
        let u = libm::sqrt(3.0 * (1.0 - alpha));
        0.5 * (1.0 + libm::exp(-4.0 / 3.0 * a * u)) * libm::exp(-u)
    };
    let mut alpha = rd / g(0.0);
    for _ in 0..100 {
        let next = rd / g(alpha);
        let done = (next - alpha).abs() <= 1e-16 * next;
        alpha = next;
        if done {
            break;
        }
    }
    Some((libm::sqrt(3.0 * (1.0 - alpha)), alpha))
}

/// Inverts `Rd_total` in `u`: the `u = sqrt(3 (1 - alpha'))` with `rd_total_from_u(u, a) = rd`.
///
/// `Rd_total` falls monotonically from 1 at `u = 0` to 0 at `u = sqrt 3`; the root is
/// found by Newton steps safeguarded by bisection inside that bracket, to a relative
/// accuracy of a few ulps in `u`. Returns `None` unless `0 < rd < 1` and `a >= 1`.
/// For small `rd` prefer [`invert_rd_total`], which keeps `alpha'` precise.
pub fn u_from_rd(rd: f64, a: f64) -> Option<f64> {
    // Near alpha' = 1, Rd ~ 1 - (2 + 4A/3)/2 u: a good start; elsewhere the middle.
    u_from_rd_near(rd, a, ((1.0 - rd) / (1.0 + 2.0 * a / 3.0)).clamp(0.0, U_MAX * 0.5))
}

/// [`u_from_rd`] from the starting guess `u_start` (clamped into `[0, sqrt 3]`): a
/// start within 1e-4 of the root (a table row's `u` interpolated) takes two Newton
/// steps, against four to seven from the generic start.
pub fn u_from_rd_near(rd: f64, a: f64, u_start: f64) -> Option<f64> {
    if !(rd > 0.0 && rd < 1.0 && a.is_finite() && a >= 1.0) {
        return None;
    }
    let (mut lo, mut hi) = (0.0_f64, U_MAX);
    let mut u = if u_start.is_finite() { u_start.clamp(0.0, U_MAX) } else { 0.5 * U_MAX };
    for _ in 0..100 {
        let (rd_u, d, dd) = rd_and_derivatives(u, a);
        let f = rd_u - rd;
        if f.abs() <= 2.0 * f64::EPSILON * rd {
            return Some(u); // the residual is at rounding level
        }
        if f > 0.0 {
            lo = u; // Rd too large: u must grow.
        } else {
            hi = u;
        }
        let newton = u - f / d;
        let is_newton = d < 0.0 && newton > lo && newton < hi;
        let next = if is_newton { newton } else { 0.5 * (lo + hi) };
        // Newton's next error is `|Rd'' / 2 Rd'| step^2`: once that is at rounding
        // level, `next` is the root (no further evaluation needed).
        let step = next - u;
        let next_error = (0.5 * dd / d).abs() * step * step;
        if (is_newton && next_error <= 0.5 * f64::EPSILON * next)
            || step.abs() <= f64::EPSILON * u.max(1e-300)
            || hi - lo <= 4.0 * f64::EPSILON * hi
        {
            return Some(next);
        }
        u = next;
    }
    Some(u)
}

#[cfg(test)]
mod tests;
