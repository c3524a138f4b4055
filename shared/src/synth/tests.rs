//! Tests of [`super`] (`synth`).
use super::*;
use crate::test_support::*;
use proptest::prelude::*;

fn skin1_red() -> Medium {
    Medium::from_coefficients(0.032, 0.74, 1.3).unwrap()
}

#[test]
fn peak_sits_where_the_stripe_is_centred_on_the_point() {
    let s = StripePattern::default();
    for u in [0.5, 20.0, 20.5, 33.25] {
        let p = synthesize_profile(&skin1_red(), &s, u, 0.3).unwrap();
        let k_max = (0..40).max_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap() as f64;
        // Image k lights [k, k + 8): centred on u when k = u - 4 (mod 40).
        let want = (u - 4.0).rem_euclid(40.0);
        let d = (k_max - want).rem_euclid(40.0);
        assert!(d.min(40.0 - d) <= 0.5, "u = {u}: peak at {k_max}, want {want}");
    }
}

#[test]
fn fourier_and_real_space_agree() {
    let s = StripePattern::default();
    for (sa, ss, pitch) in [(0.032, 0.74, 0.3), (0.48, 1.01, 0.3), (0.145, 1.79, 0.15), (0.6707, 0.6648, 0.5)]
    {
        let m = Medium::from_coefficients(sa, ss, 1.3).unwrap();
        for u in [0.0, 0.37, 19.5] {
            let real = synthesize_profile(&m, &s, u, pitch).unwrap();
            let fourier = fourier_profile(&m, &s, u, pitch, 4000).unwrap();
            let peak = real.iter().cloned().fold(0.0, f64::max);
            for k in 0..40 {
                assert!(
                    (real[k] - fourier[k]).abs() < 2e-7 * peak,
                    "({sa}, {ss}) u {u} k {k}: real {} fourier {}",
                    real[k],
                    fourier[k]
                );
            }
        }
    }
}

#[test]
fn refuses_bad_geometry() {
    let s = StripePattern::default();
    let m = skin1_red();
    for pitch in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(synthesize_profile(&m, &s, 0.0, pitch).is_err());
    }
    assert!(matches!(synthesize_profile(&m, &s, f64::NAN, 0.3), Err(SynthError::InvalidColumn(_))));
    // Periodic in u: a huge coordinate is the same point modulo P.
    let a = synthesize_profile(&m, &s, 3.5, 0.3).unwrap();
    let b = synthesize_profile(&m, &s, 3.5 + 40.0 * 1e6, 0.3).unwrap();
    for k in 0..40 {
        assert!((a[k] - b[k]).abs() < 1e-9 * a[k]);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(120))]

    /// `sum_k p_k = w Rd_total` over the whole domain, for any pitch and phase.
    #[test]
    fn readings_sum_to_w_times_rd_total(
        (alpha, ld, eta) in albedo_ld_eta(),
        log_pitch in -2.0f64..1.0,
        u in 0.0f64..40.0,
        w in 1u32..12,
        g in 1u32..40,
    ) {
        let m = medium_from_albedo_ld(alpha, ld, eta);
        let s = StripePattern::new(w, g, crate::Orientation::Vertical).unwrap();
        let p = synthesize_profile(&m, &s, u, libm::pow(10.0, log_pitch)).unwrap();
        let sum: f64 = p.iter().sum();
        prop_assert!(p.iter().all(|v| v.is_finite() && *v >= 0.0));
        prop_assert!(rel(sum, f64::from(w) * m.rd()) < 1e-9, "sum {sum:e} vs {:e}", f64::from(w) * m.rd());
    }
}
