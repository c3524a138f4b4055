//! Helpers shared by the unit tests of several modules.

use crate::medium::Medium;
use proptest::prelude::*;

/// Relative difference `|a - b| / |b|`.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// A medium of reduced albedo `alpha` and translucency `ld` mm.
pub fn medium_from_albedo_ld(alpha: f64, ld: f64, eta: f64) -> Medium {
    let u = libm::sqrt(3.0 * (1.0 - alpha));
    let sigma_t = 1.0 / (ld * u);
    Medium::from_coefficients((1.0 - alpha) * sigma_t, alpha * sigma_t, eta).unwrap()
}

/// The whole domain: albedo 1e-4 .. 1 - 1e-9 (dense at both ends), ld 1e-3 .. 1e3 mm,
/// eta 1 .. 2.
pub fn albedo_ld_eta() -> impl Strategy<Value = (f64, f64, f64)> {
    let alpha = prop_oneof![
        (-4.0f64..0.0).prop_map(|l| libm::pow(10.0, l)),
        (-9.0f64..-1.0).prop_map(|l| 1.0 - libm::pow(10.0, l)),
    ];
    (alpha, -3.0f64..3.0, 1.0f64..2.0)
        .prop_map(|(a, log_ld, eta)| (a.clamp(1e-4, 1.0 - 1e-9), libm::pow(10.0, log_ld), eta))
}
