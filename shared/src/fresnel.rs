//! Boundary terms of the dipole model (docs/method.md section 2).

/// Smallest relative index of refraction accepted (a matched boundary).
///
/// Below 1 the Egan-Hilgeman fit of `Fdr` turns negative: it is a fit for light
/// inside a denser medium, which skin is.
pub const ETA_MIN: f64 = 1.0;
/// Largest relative index of refraction accepted; the fit is not meant for more.
pub const ETA_MAX: f64 = 3.0;

/// Whether `eta` lies in the range the boundary model is valid for, `[ETA_MIN, ETA_MAX]`.
pub fn eta_is_valid(eta: f64) -> bool {
    (ETA_MIN..=ETA_MAX).contains(&eta)
}

/// Diffuse Fresnel reflectance, Egan-Hilgeman fit:
/// `Fdr(eta) = -1.440/eta^2 + 0.710/eta + 0.668 + 0.0636 eta` (docs/method.md section 2).
pub fn fdr(eta: f64) -> f64 {
    -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta
}

/// Internal reflection term `A = (1 + Fdr) / (1 - Fdr)` (docs/method.md section 2).
pub fn a_term(eta: f64) -> f64 {
    let f = fdr(eta);
    (1.0 + f) / (1.0 - f)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/reference-values.md, "Fresnel terms".
    #[test]
    fn reference_values() {
        for (eta, fdr_ref, a_ref) in [(1.3, 0.444763, 2.602064), (1.4, 0.529489, 3.250697)] {
            assert!((fdr(eta) - fdr_ref).abs() < 5e-7, "Fdr({eta}) = {}", fdr(eta));
            assert!((a_term(eta) - a_ref).abs() < 5e-6, "A({eta}) = {}", a_term(eta));
        }
    }

    #[test]
    fn valid_range_has_a_physical_boundary() {
        let mut eta = ETA_MIN;
        while eta <= ETA_MAX {
            let f = fdr(eta);
            assert!((0.0..1.0).contains(&f), "Fdr({eta}) = {f}");
            assert!(a_term(eta) >= 1.0);
            eta += 0.01;
        }
        assert!(!eta_is_valid(0.99) && !eta_is_valid(f64::NAN) && !eta_is_valid(3.01));
    }
}
