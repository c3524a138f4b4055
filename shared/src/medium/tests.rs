//! Tests of [`super`] (`medium`).
use super::*;
use crate::test_support::*;
use proptest::prelude::*;

/// docs/reference-values.md: Jensen's Skin1 and Skin2 at eta = 1.3.
#[test]
fn jensen_skin_derived_values() {
    #[rustfmt::skip]
    let cases = [
        // sigma_a, sigma_s', alpha', ld, Rd_total
        (0.032, 0.74, 0.958549, 3.6733, 0.435956),
        (0.17, 0.88, 0.838095, 1.3665, 0.227331),
        (0.48, 1.01, 0.677852, 0.6827, 0.130999),
        (0.013, 1.09, 0.988214, 4.8215, 0.622631),
        (0.070, 1.59, 0.957831, 1.6937, 0.433271),
        (0.145, 1.79, 0.925065, 1.0900, 0.343458),
    ];
    for (sigma_a, sigma_s_prime, alpha_ref, ld_ref, rd_ref) in cases {
        let m = Medium::from_coefficients(sigma_a, sigma_s_prime, 1.3).unwrap();
        assert!(rel(m.alpha_prime(), alpha_ref) < 1e-5, "alpha' {}", m.alpha_prime());
        // ld is printed to four decimals, so the reference carries it to about 1e-5
        // relative for ld > 5 only: compare to the printed digits (half a last digit),
        // and the closed form 1/sqrt(3 sigma_a sigma_t') to 1e-13.
        let direct = 1.0 / libm::sqrt(3.0 * sigma_a * (sigma_a + sigma_s_prime));
        assert!(rel(m.ld_mm(), direct) < 1e-13);
        assert!((m.ld_mm() - ld_ref).abs() <= 0.5e-4, "ld {}", m.ld_mm());
        assert!(rel(m.rd(), rd_ref) < 1e-5, "Rd {} vs {rd_ref}", m.rd());
    }
}

/// A Table 2 row: name, sigma_a, sigma_s', printed ld (R, G, B).
type Region = (&'static str, [f64; 3], [f64; 3], [f64; 3]);

/// docs/reference-values.md, Table 2 of Tariq et al.: every region's `ld` follows from its
/// coefficients to the printed digits. The coefficients are themselves printed to four
/// decimals, so the check is that the printed `ld` (+- half its last digit) overlaps the
/// range of `ld` over coefficients within half a last digit of the printed ones.
/// The mean and standard-deviation rows are statistics over whole faces, not
/// coefficient sets, and are not expected to satisfy the relation.
#[test]
fn tariq_table2_ld_from_coefficients() {
    #[rustfmt::skip]
    let rows: [Region; 6] = [
        ("female lips", [0.0657, 0.2505, 0.2835], [1.102, 0.9084, 0.7982], [2.0844, 1.0716, 1.0424]),
        ("female forehead", [0.0836, 0.1774, 0.2554], [1.3079, 1.5042, 1.1741], [1.6928, 1.0571, 0.9555]),
        ("female cheek", [0.0525, 0.1653, 0.2216], [1.2814, 1.5000, 1.1248], [2.1817, 1.1004, 1.0569]),
        ("male lips", [0.3227, 0.6631, 0.6833], [0.7819, 0.6710, 0.5209], [0.9670, 0.6139, 0.6364]),
        ("male forehead", [0.4761, 0.3163, 0.442], [1.1415, 1.2267, 0.8851], [0.6578, 0.8264, 0.7538]),
        ("male stubble", [0.4056, 0.6024, 0.6707], [0.9237, 0.8621, 0.6648], [0.7863, 0.6147, 0.6100]),
    ];
    const HALF_DIGIT: f64 = 0.5e-4;
    for (name, sa, ss, ld) in rows {
        for c in 0..3 {
            let mut lo = f64::INFINITY;
            let mut hi = 0.0f64;
            for da in [-HALF_DIGIT, HALF_DIGIT] {
                for ds in [-HALF_DIGIT, HALF_DIGIT] {
                    let l = Medium::from_coefficients(sa[c] + da, ss[c] + ds, 1.3).unwrap().ld_mm();
                    lo = lo.min(l);
                    hi = hi.max(l);
                }
            }
            let exact = Medium::from_coefficients(sa[c], ss[c], 1.3).unwrap().ld_mm();
            assert!(
                ld[c] + HALF_DIGIT >= lo && ld[c] - HALF_DIGIT <= hi,
                "{name} channel {c}: printed ld {} outside [{lo}, {hi}] (exact {exact})",
                ld[c]
            );
            // And the exact value is within two units of the last printed digit.
            assert!((exact - ld[c]).abs() < 2.0e-4, "{name} channel {c}: {exact} vs {}", ld[c]);
        }
    }
}

#[test]
fn hard_cases_are_typed_errors_or_documented_limits() {
    // sigma_a = 0: infinitely translucent, everything that enters comes back.
    let m = Medium::from_coefficients(0.0, 1.0, 1.3).unwrap();
    assert_eq!(m.ld_mm(), f64::INFINITY);
    assert_eq!(m.rd(), 1.0);
    assert_eq!(m.sigma_tr(), 0.0);
    // sigma_s' = 0: nothing comes back.
    let m = Medium::from_coefficients(1.0, 0.0, 1.3).unwrap();
    assert_eq!(m.rd(), 0.0);
    assert!(m.ld_mm().is_finite());
    assert_eq!(Medium::from_coefficients(0.0, 0.0, 1.3), Err(MediumError::NoExtinction));
    for bad in [f64::NAN, f64::INFINITY, -1.0] {
        assert!(Medium::from_coefficients(bad, 1.0, 1.3).is_err());
        assert!(Medium::from_coefficients(0.1, bad, 1.3).is_err());
        assert!(Medium::from_rd_ld(0.5, bad, 1.3).is_err());
    }
    for bad_rd in [0.0, 1.0, -0.1, 1.5, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(Medium::from_rd_ld(bad_rd, 1.0, 1.3), Err(MediumError::InvalidRd(_))),
            "rd {bad_rd}"
        );
    }
    for bad_eta in [0.5, 0.999, 3.5, 1e9, f64::NAN, -1.3] {
        assert!(
            matches!(Medium::from_coefficients(0.1, 1.0, bad_eta), Err(MediumError::InvalidEta(_))),
            "eta {bad_eta}"
        );
    }
}

#[test]
fn rd_inverse_is_monotone_and_exact_at_the_ends() {
    let a = fresnel::a_term(1.3);
    let mut prev = 0.0;
    for i in 1..1000 {
        let rd = i as f64 / 1000.0;
        let u = u_from_rd(rd, a).unwrap();
        assert!(rel(rd_total_from_u(u, a), rd) < 1e-13);
        if i > 1 {
            assert!(u < prev, "u must fall as rd grows");
        }
        prev = u;
    }
    for rd in [1e-300, 1e-12, 1e-5, 0.0199, 0.02, 0.5, 1.0 - 1e-15] {
        let (u, alpha) = invert_rd_total(rd, a).unwrap();
        assert!(rel(rd_total(alpha, a), rd) < 1e-12, "rd {rd}: {}", rd_total(alpha, a));
        assert!((u * u / 3.0 - (1.0 - alpha)).abs() < 1e-15, "rd {rd}: u and alpha' disagree");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// A start anywhere (a table row's `u`, a wild guess, NaN) finds the root the
    /// generic start finds, to rounding, for every `rd` solved in `u` and every `eta`.
    #[test]
    fn the_rd_inverse_does_not_depend_on_its_start(
        rd in 0.02f64..(1.0 - 1e-12),
        eta in 1.0f64..3.0,
        offset in prop_oneof![-1e-4f64..1e-4, -2.0f64..2.0, Just(f64::NAN), Just(f64::INFINITY)],
    ) {
        let a = fresnel::a_term(eta);
        let u = u_from_rd(rd, a).unwrap();
        let near = u_from_rd_near(rd, a, u + offset).unwrap();
        // The root is defined to rounding of `Rd` (`eps rd / |Rd'|`) and of `u`.
        let slope = rd_and_derivatives(u, a).1;
        let ulps = f64::EPSILON * (u + rd / slope.abs());
        prop_assert!((near - u).abs() <= 4.0 * ulps, "{near} vs {u}");
        prop_assert!(rel(rd_total_from_u(near, a), rd) < 1e-13);
        let (u2, alpha) = invert_rd_total_near(rd, a, Some(u + offset)).unwrap();
        prop_assert!(u2 == near && alpha == alpha_prime_from_u(near));
    }

    #[test]
    fn coefficients_round_trip_through_rd_ld((alpha, ld, eta) in albedo_ld_eta()) {
        // Build from (alpha', ld) coefficients directly, go to (rd, ld) and back.
        let m = medium_from_albedo_ld(alpha, ld, eta);
        let back = Medium::from_rd_ld(m.rd(), m.ld_mm(), eta).unwrap();
        prop_assert!(rel(back.sigma_a(), m.sigma_a()) < 1e-9, "sigma_a {} vs {}", back.sigma_a(), m.sigma_a());
        prop_assert!(rel(back.sigma_s_prime(), m.sigma_s_prime()) < 1e-9);
        prop_assert!(rel(back.ld_mm(), m.ld_mm()) < 1e-9);
        prop_assert!(rel(back.alpha_prime(), m.alpha_prime()) < 1e-9);
    }

    #[test]
    fn rd_ld_round_trip(rd in 1e-6f64..0.999_999, log_ld in -3.0f64..3.0, eta in 1.0f64..3.0) {
        let ld = libm::pow(10.0, log_ld);
        let m = Medium::from_rd_ld(rd, ld, eta).unwrap();
        let back = Medium::from_coefficients(m.sigma_a(), m.sigma_s_prime(), eta).unwrap();
        prop_assert!(rel(back.rd(), rd) < 1e-9, "rd {} vs {rd}", back.rd());
        prop_assert!(rel(back.ld_mm(), ld) < 1e-9);
    }
}
