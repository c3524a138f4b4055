//! Tests of [`super`] (`dipole`).
use crate::medium::Medium;
use crate::quadrature::{gauss_legendre, integrate_panels, integrate_tail};
use crate::test_support::*;
use core::f64::consts::PI;
use proptest::prelude::*;

/// `int_-inf^inf Rd(sqrt(x^2 + y^2)) dy` by quadrature.
fn line_by_quadrature(m: &Medium, x: f64) -> f64 {
    let rule = gauss_legendre(12);
    let near = libm::hypot(x, m.z_r_mm());
    2.0 * integrate_tail(&rule, 0.0, near, m.ld_mm(), |y| m.rd_radial(libm::hypot(x, y)))
}

#[test]
fn skin_line_response_matches_quadrature() {
    for (sa, ss) in [(0.032, 0.74), (0.48, 1.01), (0.013, 1.09), (0.6707, 0.6648)] {
        let m = Medium::from_coefficients(sa, ss, 1.3).unwrap();
        for x in [0.0, 1e-3, 0.1, 0.5, 1.0, 3.0, 10.0, 30.0] {
            let want = line_by_quadrature(&m, x);
            let got = m.line_response(x);
            assert!(rel(got, want) < 1e-12, "({sa}, {ss}) L({x}) = {got:e}, quadrature {want:e}");
        }
    }
}

#[test]
fn transfer_matches_cosine_transform() {
    let rule = gauss_legendre(12);
    for (sa, ss) in [(0.032, 0.74), (0.48, 1.01)] {
        let m = Medium::from_coefficients(sa, ss, 1.3).unwrap();
        for omega in [0.0, 0.3, 1.0, 4.0, 12.0] {
            // Panels of at most a quarter period keep the oscillation resolved.
            let decay = m.ld_mm().min(if omega > 0.0 { PI / (2.0 * omega) } else { f64::INFINITY });
            let end = m.z_v_mm() + 60.0 * m.ld_mm();
            let want = 2.0
                * integrate_panels(&rule, 0.0, end, m.z_r_mm(), decay, end, |x| {
                    m.line_response(x) * libm::cos(omega * x)
                });
            let got = m.line_transfer(omega);
            assert!((got - want).abs() < 1e-11 * m.rd(), "({sa}, {ss}) omega {omega}: {got:e} vs {want:e}");
        }
        assert!(rel(m.line_transfer(0.0), m.rd()) < 1e-14);
    }
}

#[test]
fn hard_inputs() {
    let m = Medium::from_coefficients(0.0, 1.0, 1.3).unwrap(); // sigma_a = 0
    assert!(m.rd_radial(0.0).is_finite() && m.line_response(0.0).is_finite());
    assert!(m.line_response(1e6) > 0.0, "no absorption: power-law tail");
    assert_eq!(m.rd_radial(f64::INFINITY), 0.0);
    assert_eq!(m.line_response(f64::NEG_INFINITY), 0.0);
    let m = Medium::from_coefficients(1.0, 0.0, 1.3).unwrap(); // no scattering
    assert_eq!(m.line_response(0.3), 0.0);
    let m = Medium::from_coefficients(1e6, 1e6, 1.3).unwrap(); // opaque, tiny z_r
    assert!(m.rd_radial(0.0).is_finite() && m.line_response(0.0).is_finite());
    assert_eq!(m.line_response(1.0), 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The closed-form Rd_total against quadrature of Rd(r) over the plane and of L(x)
    /// over the line, over the issue's whole domain.
    #[test]
    fn closed_form_total_matches_quadrature((alpha, ld, eta) in albedo_ld_eta()) {
        let m = medium_from_albedo_ld(alpha, ld, eta);
        let rule = gauss_legendre(12);
        let plane = integrate_tail(&rule, 0.0, m.z_r_mm(), m.ld_mm(), |r| 2.0 * PI * r * m.rd_radial(r));
        let line = 2.0 * integrate_tail(&rule, 0.0, m.z_r_mm(), m.ld_mm(), |x| m.line_response(x));
        prop_assert!(rel(plane, m.rd()) < 1e-9, "plane {plane:e} vs {:e}", m.rd());
        prop_assert!(rel(line, m.rd()) < 1e-9, "line {line:e} vs {:e}", m.rd());
    }

    #[test]
    fn line_response_matches_quadrature_everywhere((alpha, ld, eta) in albedo_ld_eta(), t in 0.0f64..1.0) {
        let m = medium_from_albedo_ld(alpha, ld, eta);
        // x from a fraction of z_r out to ten mean free paths.
        let x = m.z_r_mm() * 1e-2 * libm::pow(1e3 * m.ld_mm() / m.z_r_mm(), t);
        let want = line_by_quadrature(&m, x);
        let got = m.line_response(x);
        prop_assert!(got.is_finite() && got >= 0.0);
        if want > 1e-250 {
            prop_assert!(rel(got, want) < 1e-9, "L({x:e}) = {got:e}, quadrature {want:e}");
        }
    }
}

#[test]
fn disc_integral_and_slope_match_quadrature() {
    let rule = gauss_legendre(12);
    for (sa, ss) in [(0.032, 0.74), (0.48, 1.01), (0.013, 1.09), (0.6707, 0.6648)] {
        let m = Medium::from_coefficients(sa, ss, 1.3).unwrap();
        for a in [1e-3, 0.1, 0.5, 2.0, 10.0] {
            let direct = crate::quadrature::integrate_panels(&rule, 0.0, a, m.z_r_mm(), m.ld_mm(), a, |r| {
                2.0 * PI * r * m.rd_radial(r)
            });
            let got = m.rd_disc(a);
            assert!(rel(got, direct) < 1e-10, "({sa}, {ss}) a = {a}: {got:e} vs {direct:e}");
        }
        assert!(rel(m.rd_disc(f64::INFINITY), m.rd()) < 1e-14);
        assert!(rel(m.rd_disc(1e9), m.rd()) < 1e-12);
        assert_eq!(m.rd_radial_slope(0.0), 0.0, "Rd is even in r");
        let h = 1e-4 * m.z_r_mm();
        let at_zero = 2.0 * (m.rd_radial(h) - m.rd_radial(0.0)) / (h * h);
        assert!(rel(m.rd_radial_curvature(0.0), at_zero) < 1e-3, "curvature at 0");
        for r in [0.05, 0.7, 4.0] {
            let h = 1e-5 * r;
            let numeric = (m.rd_radial(r + h) - m.rd_radial(r - h)) / (2.0 * h);
            let curvature = (m.rd_radial_slope(r + h) - m.rd_radial_slope(r - h)) / (2.0 * h);
            let c = m.rd_radial_curvature(r);
            assert!(rel(c, curvature) < 1e-5, "curvature at {r}: {c:e} vs {curvature:e}");
            let jet = m.rd_radial_jet(r);
            assert!(rel(jet[0], m.rd_radial(r)) < 1e-14 && rel(jet[1], m.rd_radial_slope(r)) < 1e-14);
            assert!(rel(jet[2], c) < 1e-14);
            let got = m.rd_radial_slope(r);
            assert!(
                (got - numeric).abs() <= 1e-6 * m.rd_radial(0.0).abs() + 1e-7 * got.abs(),
                "slope at {r}: {got:e} vs {numeric:e}"
            );
        }
    }
    let opaque = Medium::from_coefficients(1e6, 1e6, 1.3).unwrap();
    assert!(
        opaque.rd_disc(0.0) == 0.0
            && opaque.rd_disc(1.0).is_finite()
            && opaque.rd_radial_slope(0.1).is_finite()
    );
}
