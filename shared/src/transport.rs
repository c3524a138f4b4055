//! Transport models: where a [`Medium`]'s profiles come from.
//!
//! For given `sigma_a`, `sigma_s_prime` and `eta` a model supplies the radial profile
//! `Rd(r)` (with its slope, curvature and disc integral), the line response `L(x)`, its
//! Fourier transform `L^(omega)` and `Rd_total`. Every caller (tables, simulator,
//! renderers, the sum-of-Gaussians fit) asks the [`Medium`], and the medium asks its
//! [`Model`]:
//!
//! - [`Model::Dipole`]: the closed forms of [`crate::dipole`] (docs/method.md section 2);
//! - [`Model::MonteCarlo`]: an [`McTable`] walked by [`walk`] for the medium's `eta`,
//!   evaluated with the white Monte Carlo scaling (lengths in `1 / sigma_s'`, absorption
//!   as `exp(-sigma_a L)`).
//!
//! Both keep `ld = 1 / sigma_tr = 1 / sqrt(3 sigma_a sigma_t')` as the definition of
//! translucency and `u = sqrt(3 (1 - alpha'))` as the albedo coordinate; only
//! `Rd_total(u)` and the shapes differ. The model travels inside the medium (it is a
//! `Copy` reference), so a table built for a model yields media of that model.

pub mod format;
pub mod mc;
pub mod walk;

pub use format::McFormatError;
pub use mc::{Exit, McTable};

use crate::dipole;
use crate::medium::{Medium, MediumError, invert_rd_total_near, rd_total_from_u};
use core::fmt;

/// The transport model of a medium.
#[derive(Clone, Copy)]
pub enum Model {
    /// The dipole diffusion approximation (Jensen et al. 2001), any `eta`.
    Dipole,
    /// A tabulated Monte Carlo random walk for one `eta` (isotropic scattering after the
    /// similarity relation). Tables live for the program: see [`Model::monte_carlo`].
    MonteCarlo(&'static McTable),
}

impl PartialEq for Model {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Self::Dipole, Self::Dipole) => true,
            (Self::MonteCarlo(a), Self::MonteCarlo(b)) => core::ptr::eq(*a, *b),
            _ => false,
        }
    }
}

impl fmt::Debug for Model {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Dipole => write!(f, "Dipole"),
            Self::MonteCarlo(t) => match t.exit() {
                mc::Exit::AllDirections => write!(f, "MonteCarlo(eta {}, {} photons)", t.eta(), t.photons()),
                mc::Exit::Toward(mu) => {
                    write!(f, "MonteCarlo(eta {}, {} photons, toward cos {mu})", t.eta(), t.photons())
                }
            },
        }
    }
}

/// The shipped Monte Carlo table, `eta = 1.3`, as `dipolar-mc-table/2` bytes
/// (regenerate with `dipolar mc-table`; docs/mc-table-format.md).
pub const SHIPPED_MC_TABLE: &[u8] = include_bytes!("../data/mc-eta1.3.mct");

/// `eta` of [`SHIPPED_MC_TABLE`].
pub const SHIPPED_MC_ETA: f64 = 1.3;

impl Model {
    /// `"dipole"` or `"mc"`: the name the command line, scene files and bundles use.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Dipole => "dipole",
            Self::MonteCarlo(_) => "mc",
        }
    }

    /// The Monte Carlo model of the shipped table, parsed once per program. Without
    /// `std`, parse [`SHIPPED_MC_TABLE`] with [`McTable::parse`] and keep the table
    /// (e.g. `Box::leak`) for [`Model::MonteCarlo`].
    #[cfg(feature = "std")]
    pub fn monte_carlo() -> Self {
        static TABLE: std::sync::OnceLock<McTable> = std::sync::OnceLock::new();
        Self::MonteCarlo(TABLE.get_or_init(|| {
            McTable::parse(SHIPPED_MC_TABLE).expect("the shipped table is checked by its tests")
        }))
    }

    /// `Err` unless the model serves `eta`.
    pub(crate) fn check_eta(&self, eta: f64) -> Result<(), MediumError> {
        match self {
            Self::MonteCarlo(t) if (t.eta() - eta).abs() > 1e-9 => {
                Err(MediumError::ModelEta { model: t.eta(), eta })
            }
            _ => Ok(()),
        }
    }

    /// `Err` unless the model covers albedo coordinate `u`.
    pub(crate) fn check_u(&self, u: f64, alpha_prime: f64) -> Result<(), MediumError> {
        match self {
            Self::MonteCarlo(t) if u > t.u_max() || u.is_nan() => {
                Err(MediumError::AlbedoOutsideModel { alpha_prime, min: 1.0 - t.u_max() * t.u_max() / 3.0 })
            }
            _ => Ok(()),
        }
    }

    /// `Rd_total` at albedo coordinate `u` (`a = A(eta)` for the dipole).
    pub(crate) fn rd_total(&self, u: f64, a: f64) -> f64 {
        match self {
            Self::Dipole => rd_total_from_u(u, a),
            Self::MonteCarlo(t) => t.rd_total(u),
        }
    }

    /// `(u, alpha')` with `Rd_total = rd`; the dipole's root is searched from `u_start`
    /// where given (the tabulated Monte Carlo totals need no start).
    pub(crate) fn invert_rd_total(
        &self,
        rd: f64,
        a: f64,
        u_start: Option<f64>,
    ) -> Result<(f64, f64), MediumError> {
        match self {
            Self::Dipole => invert_rd_total_near(rd, a, u_start).ok_or(MediumError::InvalidRd(rd)),
            Self::MonteCarlo(t) => {
                let u = t.invert_rd_total(rd).ok_or(MediumError::RdOutsideModel {
                    rd,
                    range: (t.rd_total(t.u_max()), t.rd_total(0.0)),
                })?;
                Ok((u, crate::medium::alpha_prime_from_u(u)))
            }
        }
    }

    /// Largest albedo coordinate `u` the model covers (`sqrt 3`, `alpha' = 0`, for the dipole).
    pub fn u_max(&self) -> f64 {
        match self {
            Self::Dipole => crate::medium::U_MAX,
            Self::MonteCarlo(t) => t.u_max(),
        }
    }

    /// Range of `Rd_total` the model reaches: `(0, 1)` for the dipole.
    pub fn rd_range(&self) -> (f64, f64) {
        match self {
            Self::Dipole => (0.0, 1.0),
            Self::MonteCarlo(t) => (t.rd_total(t.u_max()), t.rd_total(0.0)),
        }
    }
}

impl Medium {
    /// Radial diffuse reflectance `Rd(r)` in 1/mm^2: the fraction of a unit impulse,
    /// entering at distance `r_mm`, that leaves per unit area ([`dipole::rd_radial`], or
    /// `sigma_s'^2 R(u, r sigma_s')` from the Monte Carlo table). Even in `r`.
    pub fn rd_radial(&self, r_mm: f64) -> f64 {
        match self.model() {
            Model::Dipole => dipole::rd_radial(self, r_mm),
            Model::MonteCarlo(_) => self.rd_radial_jet(r_mm)[0],
        }
    }

    /// `[Rd, dRd/dr, d^2Rd/dr^2]` at `r_mm` (1/mm^2, 1/mm^3, 1/mm^4), for first- and
    /// second-order corrections of sums over patches ([`dipole::rd_radial_jet`]).
    pub fn rd_radial_jet(&self, r_mm: f64) -> [f64; 3] {
        match self.model() {
            Model::Dipole => dipole::rd_radial_jet(self, r_mm),
            Model::MonteCarlo(t) => {
                if r_mm.is_infinite() {
                    return [0.0; 3];
                }
                let s = self.sigma_s_prime();
                let [r, d1, d2] = t.density_jet(self.u(), r_mm * s);
                let sign = if r_mm < 0.0 { -1.0 } else { 1.0 };
                [s * s * r, sign * s * s * s * d1, s * s * s * s * d2]
            }
        }
    }

    /// Slope `dRd/dr` in 1/mm^3 ([`Medium::rd_radial_jet`]).
    pub fn rd_radial_slope(&self, r_mm: f64) -> f64 {
        self.rd_radial_jet(r_mm)[1]
    }

    /// Curvature `d^2 Rd / dr^2` in 1/mm^4 ([`Medium::rd_radial_jet`]).
    pub fn rd_radial_curvature(&self, r_mm: f64) -> f64 {
        self.rd_radial_jet(r_mm)[2]
    }

    /// Disc integral `int_{|r| < a} Rd(r) dA`, dimensionless: the fraction of light
    /// entering at a point that leaves within `a_mm` of it; `Rd_total` at infinity
    /// ([`dipole::rd_disc`]).
    pub fn rd_disc(&self, a_mm: f64) -> f64 {
        match self.model() {
            Model::Dipole => dipole::rd_disc(self, a_mm),
            Model::MonteCarlo(t) => t.disc(self.u(), a_mm * self.sigma_s_prime()),
        }
    }

    /// What leaves beyond radius `a_mm`, `Rd_total - rd_disc(a)`, without the
    /// cancellation of that difference for the dipole: `alpha'/2 sum_z z e^{-sigma_tr d}/d`,
    /// `d = sqrt(a^2 + z^2)` (the closed form behind [`dipole::rd_disc`]).
    pub fn rd_outside(&self, a_mm: f64) -> f64 {
        match self.model() {
            Model::Dipole => {
                let t = |z: f64| {
                    let d = libm::hypot(a_mm, z);
                    z * libm::exp(-self.sigma_tr() * d) / d
                };
                0.5 * self.alpha_prime() * (t(self.z_r_mm()) + t(self.z_v_mm()))
            }
            Model::MonteCarlo(_) => (self.rd() - self.rd_disc(a_mm)).max(0.0),
        }
    }

    /// Line-source response `L(x)` in 1/mm: the radiant exitance at distance `x_mm` from
    /// an infinite line of unit irradiance, `int Rd(sqrt(x^2 + y^2)) dy`
    /// ([`dipole::line_response`]).
    pub fn line_response(&self, x_mm: f64) -> f64 {
        match self.model() {
            Model::Dipole => dipole::line_response(self, x_mm),
            Model::MonteCarlo(t) => {
                if x_mm.is_infinite() {
                    return 0.0;
                }
                let s = self.sigma_s_prime();
                s * t.line(self.u(), x_mm * s)
            }
        }
    }

    /// Fourier transform of the line response, `int L(x) e^{i omega x} dx`, at angular
    /// frequency `omega` in rad/mm; equally the 2-D Fourier transform of `Rd(r)` at
    /// `|k| = omega`. Dimensionless; `line_transfer(0) = Rd_total` ([`dipole::line_transfer`]).
    pub fn line_transfer(&self, omega_per_mm: f64) -> f64 {
        match self.model() {
            Model::Dipole => dipole::line_transfer(self, omega_per_mm),
            Model::MonteCarlo(t) => self.rd() * t.tau(self.u(), omega_per_mm / self.sigma_s_prime()),
        }
    }
}

/// A normalised transfer below which a table entry's later harmonics are stored as 0:
/// twenty orders of magnitude under what the matcher uses (`table::TAU_NEGLIGIBLE`,
/// 1e-10), so no sum it enters changes.
pub const TRANSFER_ZERO: f64 = 1e-30;

impl Medium {
    /// Normalised transfer `tau = L^(omega) / L^(0)` (what the lookup table stores),
    /// computed without forming two tiny numbers: for the dipole
    /// `[e^{-z_r (q - sigma_tr)} + e^{-z_v q + z_r sigma_tr}] / [1 + e^{-(z_v - z_r) sigma_tr}]`,
    /// `q = sqrt(sigma_tr^2 + omega^2)`; for the Monte Carlo table its `tau(u, omega / sigma_s')`.
    pub fn transfer_ratio(&self, omega_per_mm: f64) -> f64 {
        match self.model() {
            Model::Dipole => self.dipole_transfer()(omega_per_mm),
            Model::MonteCarlo(t) => t.tau(self.u(), omega_per_mm / self.sigma_s_prime()),
        }
    }

    /// The dipole's transfer as a function of `omega` (per mm), its normalisation
    /// computed once (the formula of [`Self::transfer_ratio`]).
    fn dipole_transfer(&self) -> impl Fn(f64) -> f64 {
        let (sigma_tr, z_r, z_v) = (self.sigma_tr(), self.z_r_mm(), self.z_v_mm());
        let norm = 1.0 + libm::exp(-(z_v - z_r) * sigma_tr);
        move |omega| {
            let q = libm::hypot(sigma_tr, omega);
            (libm::exp(-z_r * (q - sigma_tr)) + libm::exp(-z_v * q + z_r * sigma_tr)) / norm
        }
    }

    /// [`Self::transfer_ratio`] at `omega = n d_omega`, `n = 1..=out.len()` (a table
    /// entry), with the dipole's normalisation computed once instead of per harmonic
    /// (two exponentials per harmonic instead of three). The dipole's transfer falls
    /// with `omega` (both terms do, `q` grows): once it is below [`TRANSFER_ZERO`] the
    /// rest of the entry is 0.
    pub fn transfer_ratios(&self, d_omega_per_mm: f64, out: &mut [f32]) {
        let omega = |n: usize| d_omega_per_mm * (n + 1) as f64;
        match self.model() {
            Model::Dipole => {
                let transfer = self.dipole_transfer();
                let mut rest = out.iter_mut().enumerate();
                for (n, v) in rest.by_ref() {
                    let tau = transfer(omega(n));
                    *v = tau as f32;
                    if tau < TRANSFER_ZERO {
                        break;
                    }
                }
                rest.for_each(|(_, v)| *v = 0.0);
            }
            // One albedo: interpolated in u once per k node (to rounding the values of
            // transfer_ratio per harmonic).
            Model::MonteCarlo(t) => t.tau_harmonics(self.u(), d_omega_per_mm / self.sigma_s_prime(), out),
        }
    }
}

#[cfg(test)]
mod tests;
