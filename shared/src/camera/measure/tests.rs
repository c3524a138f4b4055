//! Tests of measuring the optics: matte profiles, edges and thin lenses against what made them.

use super::*;
use crate::stripes::Orientation;
use proptest::prelude::*;

fn stripes() -> StripePattern {
    StripePattern::new(8, 32, Orientation::Vertical).unwrap()
}

/// What the simulator renders at a point in projector column `c0` of a matte target:
/// the pattern blurred by sampled, normalised Gaussian weights, times `scale`, plus
/// `offset`.
fn blurred_profile(sigma: f64, c0: i64, scale: f64, offset: f64) -> Vec<f64> {
    let s = stripes();
    let reach = (6.0 * sigma).ceil() as i64 + 1;
    let weight = |j: i64| {
        if sigma == 0.0 { f64::from(u8::from(j == 0)) } else { libm::exp(-0.5 * (j as f64 / sigma).powi(2)) }
    };
    let total: f64 = (-reach..=reach).map(weight).sum();
    (0..s.period_px())
        .map(|k| {
            let lit: f64 = (-reach..=reach).filter(|j| s.is_lit(k, c0 - j)).map(weight).sum::<f64>() / total;
            offset + scale * lit
        })
        .collect()
}

#[test]
fn a_matte_profile_gives_back_its_blur() {
    for sigma in [0.0, 0.5, 1.0, 1.6, 2.5, 4.0] {
        for c0 in [0, 13, 37] {
            let m = matte_line_spread(&blurred_profile(sigma, c0, 0.6, 0.02), &stripes()).unwrap();
            // Sampled Gaussians under half a pixel are not Gaussian in their spectrum.
            let tol = if sigma < 0.6 { 0.12 } else { 0.01 };
            assert!((m.sigma_px - sigma).abs() < tol, "sigma {sigma} c0 {c0}: {m:?}");
            if sigma >= 0.6 {
                assert!(m.misfit < 0.01, "sigma {sigma}: {m:?}");
            }
        }
    }
}

#[test]
fn noise_moves_the_blur_little_and_scattering_bends_the_line() {
    // 0.3 % of the peak: the mean blur stays within 2 % (fitting log magnitudes read
    // a 4 px blur 25 % short).
    let mut rng = crate::rng::XorShift::new(7);
    for sigma in [1.2, 4.0] {
        let mut sum = 0.0;
        for _ in 0..50 {
            let p: Vec<f64> =
                blurred_profile(sigma, 5, 0.5, 0.01).iter().map(|v| v + 0.0015 * rng.gaussian()).collect();
            sum += matte_line_spread(&p, &stripes()).unwrap().sigma_px;
        }
        assert!((sum / 50.0 / sigma - 1.0).abs() < 0.02, "{sigma}: {}", sum / 50.0);
    }
    // A target that spreads light inside itself (an exponential kernel of 1.5 px) is
    // not a Gaussian blur: its misfit says so.
    let s = stripes();
    let kernel = |j: i64| libm::exp(-(j as f64).abs() / 1.5);
    let total: f64 = (-30..=30).map(kernel).sum();
    let p: Vec<f64> =
        (0..40).map(|k| (-30..=30).filter(|j| s.is_lit(k, 9 - j)).map(kernel).sum::<f64>() / total).collect();
    let scattering = matte_line_spread(&p, &s).unwrap();
    let gaussian = matte_line_spread(&blurred_profile(1.5, 9, 1.0, 0.0), &s).unwrap();
    assert!(scattering.misfit > 0.04 && gaussian.misfit < 0.01, "{scattering:?} {gaussian:?}");
    // Noise does not read as scattering: the median misfit of noisy Gaussian profiles.
    let mut noisy: Vec<f64> = (0..41)
        .map(|_| {
            let p: Vec<f64> =
                blurred_profile(1.5, 9, 1.0, 0.0).iter().map(|v| v + 0.005 * rng.gaussian()).collect();
            matte_line_spread(&p, &s).unwrap().misfit
        })
        .collect();
    noisy.sort_by(f64::total_cmp);
    assert!(noisy[20] < 0.015, "{noisy:?}");
}

#[test]
fn a_blur_wider_than_the_stripes_or_a_flat_profile_is_not_measured() {
    assert!(matte_line_spread(&blurred_profile(20.0, 0, 1.0, 0.0), &stripes()).is_none());
    assert!(matte_line_spread(&[0.3; 40], &stripes()).is_none());
    assert!(matte_line_spread(&[0.0; 40], &stripes()).is_none());
    assert!(matte_line_spread(&[0.3; 39], &stripes()).is_none());
    let mut p = blurred_profile(1.0, 0, 1.0, 0.0);
    p[3] = f64::NAN;
    assert!(matte_line_spread(&p, &stripes()).is_none());
}

#[test]
fn an_edge_gives_back_its_spread_either_way_round() {
    let phi = |x: f64| 0.5 * (1.0 + libm::erf(x / core::f64::consts::SQRT_2));
    for sigma in [0.7, 1.3, 2.5] {
        let rising: Vec<f64> = (0..24).map(|i| 0.05 + 0.8 * phi((f64::from(i) - 11.3) / sigma)).collect();
        let e = edge_spread(&rising).unwrap();
        // Point samples of an erf: differences are a pixel-integrated Gaussian (+1/12).
        let want = (sigma * sigma + 1.0 / 12.0).sqrt();
        assert!((e.sigma - want).abs() < 0.02, "{sigma}: {e:?}");
        assert!((e.position - 11.3).abs() < 0.05, "{e:?}");
        let falling: Vec<f64> = rising.iter().rev().copied().collect();
        let f = edge_spread(&falling).unwrap();
        assert!((f.sigma - e.sigma).abs() < 1e-12 && (f.position - (23.0 - 11.3)).abs() < 0.05, "{f:?}");
    }
    // A bright side that slopes by 0.3 % per sample (a flat field) barely moves it.
    let sloped: Vec<f64> = (0..24)
        .map(|i| {
            let x = f64::from(i);
            let step = phi((x - 11.3) / 0.7);
            0.8 * step * (1.0 + 0.003 * (x - 11.3))
        })
        .collect();
    let e = edge_spread(&sloped).unwrap();
    assert!((e.sigma - (0.49f64 + 1.0 / 12.0).sqrt()).abs() < 0.03, "{e:?}");
    assert!(edge_spread(&[0.5; 20]).is_none(), "no step");
    assert!(edge_spread(&[1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).is_none(), "step at an end");
}

#[test]
fn a_thin_lens_is_found_from_blur_at_several_distances() {
    let lens = Defocus { floor_px: 0.6, focus_mm: 600.0, aperture_mm: 10.0 };
    let f = 1400.0;
    let measured: Vec<(f64, f64)> = (0..60)
        .map(|i| {
            let z = 420.0 + 6.0 * f64::from(i);
            (z, lens.sigma_px(z, f).powi(2))
        })
        .chain([(500.0, 40.0)]) // an outlier
        .collect();
    let fit = fit_thin_lens(&measured, f).unwrap();
    let d = fit.defocus;
    assert!((d.floor_px - 0.6).abs() < 1e-6 && (d.focus_mm - 600.0).abs() < 1e-3, "{fit:?}");
    assert!((d.aperture_mm - 10.0).abs() < 1e-4 && fit.kept == 60 && fit.given == 61, "{fit:?}");
    // One distance: a constant blur.
    let one = fit_thin_lens(&[(600.0, 0.49), (600.0, 0.49), (600.0, 0.49)], f).unwrap();
    assert_eq!(one.defocus, Defocus::constant(0.7));
    assert!(fit_thin_lens(&[(f64::NAN, 1.0), (-3.0, 1.0)], f).is_none());
    assert!(fit_thin_lens(&[(600.0, 1.0)], f64::NAN).is_none());
}

proptest! {
    #[test]
    fn any_profile_gives_a_finite_blur_or_none(p in prop::collection::vec(prop::num::f64::ANY, 40)) {
        if let Some(m) = matte_line_spread(&p, &stripes()) {
            prop_assert!(m.sigma_px.is_finite() && m.sigma_px >= 0.0 && m.misfit.is_finite());
        }
        if let Some(e) = edge_spread(&p) {
            prop_assert!(e.sigma.is_finite() && e.position.is_finite());
        }
    }

    #[test]
    fn any_measurements_give_a_valid_lens(m in prop::collection::vec((0.0f64..5000.0, 0.0f64..100.0), 0..50)) {
        if let Some(fit) = fit_thin_lens(&m, 1500.0) {
            prop_assert!(fit.defocus.is_valid() && fit.rms_px.is_finite());
        }
    }
}
