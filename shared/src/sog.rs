//! Sum-of-Gaussians approximation of the radial profile for real-time rendering
//! (d'Eon and Luebke 2007; docs/method.md section 7).
//!
//! `Rd(r) ~ sum_j w_j G(v_j, r)` with `G(v, r) = exp(-r^2 / (2v)) / (2 pi v)`, each
//! normalised so that `int G 2 pi r dr = 1`: the weights sum to the reflectance the
//! approximation returns. The variances `v_j` are shared by every texel (so the
//! renderer needs one blur per Gaussian); the weights are fitted per medium by
//! non-negative least squares on `int (Rd - sum_j w_j G_j)^2 2 pi r dr`.

pub mod table;

use crate::medium::Medium;
use crate::quadrature::gauss_legendre;
use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::PI;
use core::fmt;
pub use table::SogTable;

/// d'Eon and Luebke's six variances for skin, mm^2.
pub const DEON_SKIN_VARIANCES_MM2: [f64; 6] = [0.0064, 0.0484, 0.187, 0.567, 1.99, 7.41];

/// A set of shared Gaussian variances.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianBasis {
    variances_mm2: Vec<f64>,
}

/// Why a basis was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BasisError {
    /// Between 1 and [`GaussianBasis::MAX_GAUSSIANS`] Gaussians are allowed.
    Count(usize),
    /// Variances must be finite, positive and strictly increasing.
    Variances,
}

impl fmt::Display for BasisError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Count(n) => write!(f, "{n} Gaussians: need 1 to {}", GaussianBasis::MAX_GAUSSIANS),
            Self::Variances => write!(f, "Gaussian variances must be finite, > 0 and increasing"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for BasisError {}

impl GaussianBasis {
    /// Most Gaussians a basis may have.
    pub const MAX_GAUSSIANS: usize = 16;

    /// A basis of the given variances (mm^2, strictly increasing).
    pub fn new(variances_mm2: Vec<f64>) -> Result<Self, BasisError> {
        if variances_mm2.is_empty() || variances_mm2.len() > Self::MAX_GAUSSIANS {
            return Err(BasisError::Count(variances_mm2.len()));
        }
        let increasing = variances_mm2.windows(2).all(|w| w[0] < w[1]);
        if !increasing || variances_mm2.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(BasisError::Variances);
        }
        Ok(Self { variances_mm2 })
    }

    /// `count` variances in geometric progression from `min_mm2` to `max_mm2`.
    pub fn geometric(count: usize, min_mm2: f64, max_mm2: f64) -> Result<Self, BasisError> {
        if count == 1 {
            return Self::new(vec![min_mm2]);
        }
        let ratio = libm::pow(max_mm2 / min_mm2, 1.0 / (count as f64 - 1.0));
        Self::new((0..count).map(|i| min_mm2 * libm::pow(ratio, i as f64)).collect())
    }

    /// The default for skin: d'Eon and Luebke's six plus one wider Gaussian (30 mm^2),
    /// since the dipole's red profile of translucent skin (ld up to 5 mm) reaches
    /// further than their multipole fit did.
    pub fn skin() -> Self {
        let mut v = DEON_SKIN_VARIANCES_MM2.to_vec();
        v.push(30.0);
        Self { variances_mm2: v }
    }

    /// The variances, mm^2.
    pub fn variances_mm2(&self) -> &[f64] {
        &self.variances_mm2
    }
}

/// `G(v, r) = exp(-r^2 / (2v)) / (2 pi v)`, 1/mm^2.
pub fn gaussian(variance_mm2: f64, r_mm: f64) -> f64 {
    libm::exp(-r_mm * r_mm / (2.0 * variance_mm2)) / (2.0 * PI * variance_mm2)
}

/// Fitted weights and how well they fit.
#[derive(Debug, Clone, PartialEq)]
pub struct SogFit {
    /// Non-negative weight per Gaussian of the basis.
    pub weights: Vec<f64>,
    /// `sqrt(int (Rd - fit)^2 2 pi r dr / int Rd^2 2 pi r dr)`.
    pub rel_l2_error: f64,
    /// `(sum w_j - Rd_total) / Rd_total`: the reflectance error of the approximation.
    pub total_rel_error: f64,
}

impl SogFit {
    /// The fitted profile at `r_mm`, 1/mm^2.
    pub fn eval(&self, basis: &GaussianBasis, r_mm: f64) -> f64 {
        basis.variances_mm2.iter().zip(&self.weights).map(|(v, w)| w * gaussian(*v, r_mm)).sum()
    }
}

/// Fits non-negative weights of `basis` to the medium's `Rd(r)`, weighted by `2 pi r`.
pub fn fit_sum_of_gaussians(medium: &Medium, basis: &GaussianBasis) -> SogFit {
    let n = basis.variances_mm2.len();
    // Quadrature nodes of int_0^R f 2 pi r dr on geometric panels: fine near the source
    // (z_r), reaching past both the widest Gaussian and 30 mean free paths.
    let rule = gauss_legendre(8);
    let widest = libm::sqrt(basis.variances_mm2[n - 1]);
    let r_end = (8.0 * widest).max(medium.z_v_mm() + 30.0 * medium.ld_mm().min(1e3));
    let mut nodes: Vec<(f64, f64)> = Vec::new(); // (r, weight including 2 pi r)
    let mut a = 0.0;
    let smallest = libm::sqrt(basis.variances_mm2[0]).min(medium.z_r_mm());
    // Within 30 mean free paths panels also resolve e^{-r/ld}; beyond, Rd is negligible
    // and only the Gaussians need resolving, so panels grow geometrically.
    let near = medium.z_v_mm() + 30.0 * medium.ld_mm();
    while a < r_end {
        let decay_cap = if a < near { 0.25 * medium.ld_mm() } else { f64::INFINITY };
        let len = (0.25 * a.max(smallest)).min(r_end - a).min(decay_cap).max(1e-12);
        let (mid, half) = (a + 0.5 * len, 0.5 * len);
        for &(x, w) in &rule {
            let r = mid + half * x;
            nodes.push((r, w * half * 2.0 * PI * r));
        }
        a += len;
    }
    // Normal equations G w = c.
    let mut g = vec![0.0; n * n];
    let mut c = vec![0.0; n];
    let mut rd_norm = 0.0;
    let mut basis_at = vec![0.0; n];
    for &(r, wt) in &nodes {
        let target = medium.rd_radial(r);
        rd_norm += wt * target * target;
        for (j, v) in basis.variances_mm2.iter().enumerate() {
            basis_at[j] = gaussian(*v, r);
        }
        for j in 0..n {
            c[j] += wt * basis_at[j] * target;
            for k in 0..n {
                g[j * n + k] += wt * basis_at[j] * basis_at[k];
            }
        }
    }
    let weights = nnls(&g, &c, n);
    // Residual from the normal equations: |Aw - b|^2 = w'Gw - 2c'w + b'b.
    let mut err = rd_norm;
    for j in 0..n {
        err -= 2.0 * c[j] * weights[j];
        for k in 0..n {
            err += weights[j] * g[j * n + k] * weights[k];
        }
    }
    let rd = medium.rd();
    let total: f64 = weights.iter().sum();
    SogFit {
        weights,
        rel_l2_error: if rd_norm > 0.0 { libm::sqrt(err.max(0.0) / rd_norm) } else { 0.0 },
        total_rel_error: if rd > 0.0 { (total - rd) / rd } else { 0.0 },
    }
}

/// Non-negative least squares on normal equations `G x = c` (Lawson and Hanson's
/// active-set method), for the small, possibly ill-conditioned systems of a basis.
fn nnls(g: &[f64], c: &[f64], n: usize) -> Vec<f64> {
    let mut x = vec![0.0; n];
    let mut passive = vec![false; n];
    // Indices that entered and were released at once: rounding, not progress.
    let mut rejected = vec![false; n];
    let scale = (0..n).map(|i| g[i * n + i]).fold(0.0, f64::max).max(1e-300);
    for _ in 0..(3 * n + 10) {
        // Negative gradient of 0.5 x'Gx - c'x.
        let grad: Vec<f64> =
            (0..n).map(|i| c[i] - (0..n).map(|k| g[i * n + k] * x[k]).sum::<f64>()).collect();
        let candidate =
            (0..n).filter(|&i| !passive[i] && !rejected[i]).max_by(|&a, &b| grad[a].total_cmp(&grad[b]));
        let entering = match candidate {
            Some(t) if grad[t] > 1e-14 * scale * x.iter().map(|v| v.abs()).sum::<f64>().max(1.0) => t,
            _ => break,
        };
        passive[entering] = true;
        for _ in 0..(3 * n + 10) {
            let s = solve_passive(g, c, n, &passive, scale);
            if (0..n).filter(|&i| passive[i]).all(|i| s[i] > 0.0) {
                x = s;
                break;
            }
            // Step back to the boundary and release the variables that hit zero.
            let mut alpha = 1.0f64;
            for i in (0..n).filter(|&i| passive[i] && s[i] <= 0.0) {
                alpha = alpha.min(x[i] / (x[i] - s[i]));
            }
            for i in 0..n {
                x[i] += alpha * (s[i] - x[i]);
                if passive[i] && x[i] <= 1e-300 {
                    passive[i] = false;
                    x[i] = 0.0;
                }
            }
        }
        if !passive[entering] {
            rejected[entering] = true;
        }
    }
    x
}

/// Solves the passive block of `G x = c` by Cholesky with a relative ridge of 1e-13.
fn solve_passive(g: &[f64], c: &[f64], n: usize, passive: &[bool], scale: f64) -> Vec<f64> {
    let idx: Vec<usize> = (0..n).filter(|&i| passive[i]).collect();
    let m = idx.len();
    let mut l = vec![0.0; m * m];
    for a in 0..m {
        for b in 0..=a {
            let mut sum = g[idx[a] * n + idx[b]];
            if a == b {
                sum += 1e-13 * scale;
            }
            for k in 0..b {
                sum -= l[a * m + k] * l[b * m + k];
            }
            l[a * m + b] = if a == b { libm::sqrt(sum.max(1e-300)) } else { sum / l[b * m + b] };
        }
    }
    let mut y = vec![0.0; m];
    for a in 0..m {
        let mut sum = c[idx[a]];
        for k in 0..a {
            sum -= l[a * m + k] * y[k];
        }
        y[a] = sum / l[a * m + a];
    }
    let mut out = vec![0.0; n];
    for a in (0..m).rev() {
        let mut sum = y[a];
        for k in a + 1..m {
            sum -= l[k * m + a] * out[idx[k]];
        }
        out[idx[a]] = sum / l[a * m + a];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Medium;
    use crate::quadrature::integrate;

    const SKINS: [(&str, [f64; 3], [f64; 3]); 5] = [
        ("Skin1", [0.032, 0.17, 0.48], [0.74, 0.88, 1.01]),
        ("Skin2", [0.013, 0.070, 0.145], [1.09, 1.59, 1.79]),
        ("female cheek", [0.0525, 0.1653, 0.2216], [1.2814, 1.5000, 1.1248]),
        ("male lips", [0.3227, 0.6631, 0.6833], [0.7819, 0.6710, 0.5209]),
        ("male stubble", [0.4056, 0.6024, 0.6707], [0.9237, 0.8621, 0.6648]),
    ];

    /// Fit error of the default basis over the skin range (printed: see the issue note).
    #[test]
    fn skin_basis_fits_skin_profiles() {
        let basis = GaussianBasis::skin();
        let mut worst: f64 = 0.0;
        for (name, sa, ss) in SKINS {
            for c in 0..3 {
                let m = Medium::from_coefficients(sa[c], ss[c], 1.3).unwrap();
                let fit = fit_sum_of_gaussians(&m, &basis);
                std::println!(
                    "{name} ch{c}: rel L2 {:.4}, total {:+.4}",
                    fit.rel_l2_error,
                    fit.total_rel_error
                );
                assert!(fit.weights.iter().all(|w| *w >= 0.0 && w.is_finite()));
                assert!(fit.total_rel_error.abs() < 0.01, "{name} ch{c}: total {}", fit.total_rel_error);
                worst = worst.max(fit.rel_l2_error);
            }
        }
        assert!(worst < 0.02, "worst relative L2 error {worst}");
        // What the seventh, wider Gaussian buys over d'Eon and Luebke's six.
        let deon = GaussianBasis::new(DEON_SKIN_VARIANCES_MM2.to_vec()).unwrap();
        let m = Medium::from_coefficients(0.013, 1.09, 1.3).unwrap(); // Skin2 red, ld 4.8 mm
        let six = fit_sum_of_gaussians(&m, &deon);
        std::println!(
            "Skin2 red with d'Eon's six: rel L2 {:.4}, total {:+.4}",
            six.rel_l2_error,
            six.total_rel_error
        );
        assert!(six.total_rel_error.abs() > fit_sum_of_gaussians(&m, &basis).total_rel_error.abs());
    }

    /// More Gaussians never fit worse (nested bases), and the NNLS optimum beats
    /// perturbed weights.
    #[test]
    fn nnls_is_optimal_and_nested_bases_improve() {
        let m = Medium::from_coefficients(0.032, 0.74, 1.3).unwrap();
        let small = GaussianBasis::geometric(3, 0.01, 25.0).unwrap();
        let large = GaussianBasis::geometric(5, 0.01, 25.0).unwrap();
        let (fs, fl) = (fit_sum_of_gaussians(&m, &small), fit_sum_of_gaussians(&m, &large));
        assert!(fl.rel_l2_error <= fs.rel_l2_error + 1e-9, "{} vs {}", fl.rel_l2_error, fs.rel_l2_error);
        // Perturbing any weight (within the non-negative cone) raises the error.
        let err = |w: &[f64]| {
            let rule = gauss_legendre(8);
            let mut e = 0.0;
            let mut x: f64 = 0.0;
            while x < 60.0 {
                let len = (0.25 * x.max(0.05)).min(2.0);
                e += integrate(&rule, x, x + len, |r| {
                    let d = m.rd_radial(r)
                        - small.variances_mm2().iter().zip(w).map(|(v, w)| w * gaussian(*v, r)).sum::<f64>();
                    d * d * 2.0 * PI * r
                });
                x += len;
            }
            e
        };
        let base = err(&fs.weights);
        for j in 0..3 {
            for d in [-0.01, 0.01] {
                let mut w = fs.weights.clone();
                w[j] = (w[j] * (1.0 + d)).max(0.0) + if w[j] == 0.0 { 1e-4 } else { 0.0 };
                assert!(err(&w) >= base * (1.0 - 1e-9), "weight {j} {d}");
            }
        }
    }

    /// An opaque medium (ld ~ 4e-7 mm) fits quickly and with bounded memory.
    #[test]
    fn opaque_medium_is_cheap() {
        let m = Medium::from_coefficients(1e6, 1e6, 1.3).unwrap();
        let fit = fit_sum_of_gaussians(&m, &GaussianBasis::skin());
        assert!(fit.weights.iter().all(|w| w.is_finite() && *w >= 0.0));
        assert!(fit.rel_l2_error.is_finite() && fit.total_rel_error.is_finite());
    }

    #[test]
    fn refuses_bad_bases() {
        assert_eq!(GaussianBasis::new(vec![]), Err(BasisError::Count(0)));
        assert_eq!(GaussianBasis::new(vec![1.0, 0.5]), Err(BasisError::Variances));
        assert_eq!(GaussianBasis::new(vec![f64::NAN]), Err(BasisError::Variances));
        assert!(GaussianBasis::geometric(17, 0.01, 1.0).is_err());
    }
}
