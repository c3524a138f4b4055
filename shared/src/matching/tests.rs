//! Tests of [`super`] (`matching`).
use super::*;
use crate::rng::XorShift;
use crate::synth::synthesize_profile;
use crate::table::{Channel, TableSpec};
use crate::{Medium, StripePattern};
use proptest::prelude::*;
use std::sync::OnceLock;

fn table(channel: Channel) -> &'static ScatterTable {
    static TABLES: OnceLock<[ScatterTable; 3]> = OnceLock::new();
    let tables = TABLES.get_or_init(|| {
        [Channel::R, Channel::G, Channel::B]
            .map(|c| ScatterTable::build(TableSpec::for_channel(c, StripePattern::default(), 1.3)).unwrap())
    });
    &tables[channel as usize]
}

fn fit(channel: Channel, rd: f64, pitch_mm: f64, profile: &[f64], column: Option<f64>) -> ProfileFit {
    fit_with(channel, rd, pitch_mm, profile, column, &FitOptions::default())
}

fn fit_with(
    channel: Channel,
    rd: f64,
    pitch_mm: f64,
    profile: &[f64],
    column: Option<f64>,
    options: &FitOptions,
) -> ProfileFit {
    let input =
        ProfileInput { pixel: PixelFootprint::POINT, rd, pitch_mm, profile, column_px: column, blur_px: 0.0 };
    fit_profile(table(channel), &input, options).unwrap()
}

/// The search-free estimator.
const RATIO: FitOptions = FitOptions {
    coarse_step: 32,
    parabolic: true,
    indirect: Indirect::Harmonics,
    domain: MatchDomain::HarmonicRatio,
    start: SearchStart::HarmonicRatio,
};

/// Skin-range media per channel: ld and rd spanning the Table 2 regions.
fn skin_medium() -> impl Strategy<Value = (Channel, f64, f64)> {
    prop_oneof![
        (0.14f64..0.62, 0.65f64..4.8).prop_map(|(rd, ld)| (Channel::R, rd, ld)),
        (0.075f64..0.43, 0.61f64..1.7).prop_map(|(rd, ld)| (Channel::G, rd, ld)),
        (0.06f64..0.34, 0.61f64..1.09).prop_map(|(rd, ld)| (Channel::B, rd, ld)),
    ]
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// Noise-free recovery at random off-grid parameters, pitches and phases: within
    /// 1 % in ld and 2 % in sigma_a and sigma_s'; with and without a known column.
    #[test]
    fn recovers_skin_noise_free((channel, rd, ld) in skin_medium(), pitch in 0.15f64..0.6, u in 0.0f64..40.0, known in any::<bool>()) {
        let truth = Medium::from_rd_ld(rd, ld, 1.3).unwrap();
        let profile = synthesize_profile(&truth, &StripePattern::default(), u, pitch).unwrap();
        let f = fit(channel, rd, pitch, &profile, known.then_some(u));
        let e = f.estimate.expect("an estimate");
        prop_assert!(rel(e.ld_mm, ld) < 0.01, "ld {} vs {ld}, flags {:?}", e.ld_mm, f.flags);
        prop_assert!(rel(e.sigma_a, truth.sigma_a()) < 0.02, "sigma_a {} vs {}", e.sigma_a, truth.sigma_a());
        prop_assert!(rel(e.sigma_s_prime, truth.sigma_s_prime()) < 0.02);
        prop_assert!(f.indirect < 1e-3 * profile.iter().sum::<f64>() / 40.0, "indirect {}", f.indirect);
    }

    /// The fast search (coarse stride, golden section) lands where the exhaustive scan
    /// of every column does, on noisy skin profiles: the error is unimodal along a row.
    #[test]
    fn fast_search_finds_the_global_minimum((channel, rd, ld) in skin_medium(), u in 0.0f64..40.0, seed in 1u64..u64::MAX) {
        let truth = Medium::from_rd_ld(rd, ld, 1.3).unwrap();
        let mut profile = synthesize_profile(&truth, &StripePattern::default(), u, 0.3).unwrap();
        let peak = profile.iter().cloned().fold(0.0, f64::max);
        let mut rng = XorShift::new(seed);
        profile.iter_mut().for_each(|v| *v += 0.02 * peak * rng.gaussian());
        let input = ProfileInput { pixel: PixelFootprint::POINT, rd, pitch_mm: 0.3, profile: &profile, column_px: Some(u), blur_px: 0.0 };
        let fast = fit_profile(table(channel), &input, &FitOptions::default()).unwrap();
        let exhaustive = FitOptions { coarse_step: 1, start: SearchStart::CoarseScan, ..FitOptions::default() };
        let full = fit_profile(table(channel), &input, &exhaustive).unwrap();
        let (a, b) = (fast.estimate.unwrap().ld_mm, full.estimate.unwrap().ld_mm);
        prop_assert!(rel(a, b) < 1e-9, "fast {a} vs exhaustive {b}");
    }

    /// Nothing the input can hold makes the fit panic or return a NaN.
    #[test]
    fn never_nan(rd in prop::num::f64::ANY, pitch in prop::num::f64::ANY, column in prop::option::of(prop::num::f64::ANY),
                 profile in prop::collection::vec(prop::num::f64::ANY, 40)) {
        for (channel, options) in [(Channel::R, FitOptions::default()), (Channel::B, FitOptions::default()), (Channel::G, RATIO)] {
            let f = fit_with(channel, rd, pitch, &profile, column, &options);
            let mut numbers = alloc::vec![f.indirect, f.residual, f.ld_rel_uncertainty, f.confidence, f.column_px];
            if let Some(e) = f.estimate {
                numbers.extend([e.sigma_a, e.sigma_s_prime, e.ld_mm, e.alpha_prime, e.rd]);
            }
            prop_assert!(numbers.iter().all(|v| v.is_finite()), "{f:?}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// `never_nan` rarely reaches the matcher (arbitrary bits are mostly rejected early);
    /// here every case does: finite readings of any sign and magnitude (1e-300 to 1e300),
    /// distorted skin profiles, any valid rd, pitch 1e-9 to 1e9 mm, columns far outside
    /// the period.
    #[test]
    fn never_nan_on_finite_hostile_profiles(
        (channel, rd, ld) in skin_medium(),
        log_scale in -300.0f64..300.0,
        log_pitch in -9.0f64..9.0,
        column in prop::option::of(-1e6f64..1e6),
        distortion in prop::collection::vec(-3.0f64..3.0, 40),
        flip in any::<bool>(),
    ) {
        let truth = Medium::from_rd_ld(rd, ld, 1.3).unwrap();
        let clean = synthesize_profile(&truth, &StripePattern::default(), 7.0, 0.3).unwrap();
        let scale = libm::pow(10.0, log_scale);
        let profile: alloc::vec::Vec<f64> = clean
            .iter()
            .zip(&distortion)
            .map(|(v, d)| scale * (if flip { -1.0 } else { 1.0 } * v + 0.01 * d))
            .collect();
        for options in [FitOptions::default(), RATIO] {
            let f = fit_with(channel, rd, libm::pow(10.0, log_pitch), &profile, column, &options);
            let mut numbers = alloc::vec![f.indirect, f.residual, f.ld_rel_uncertainty, f.confidence, f.column_px];
            if let Some(e) = f.estimate {
                numbers.extend([e.sigma_a, e.sigma_s_prime, e.ld_mm, e.alpha_prime, e.rd]);
            }
            prop_assert!(numbers.iter().all(|v| v.is_finite()), "{f:?}");
        }
    }
}

/// Readings near the top of the f64 range fit like the same readings at unit scale.
#[test]
fn huge_readings_fit_like_small_ones() {
    let truth = Medium::from_rd_ld(0.3, 1.0, 1.3).unwrap();
    let p = synthesize_profile(&truth, &StripePattern::default(), 7.0, 0.3).unwrap();
    let big: alloc::vec::Vec<f64> = p.iter().map(|v| v * 1e307).collect();
    let (a, b) = (fit(Channel::G, 0.3, 0.3, &p, Some(7.0)), fit(Channel::G, 0.3, 0.3, &big, Some(7.0)));
    assert!(rel(a.estimate.unwrap().ld_mm, b.estimate.unwrap().ld_mm) < 1e-9, "{a:?} {b:?}");
    assert!(b.residual < 1e-3);
}

/// A column off by half a period (a convention mistake) is not silently "fitted" with
/// most of the light called indirect.
#[test]
fn wrong_column_is_not_a_good_fit() {
    let truth = Medium::from_rd_ld(0.3, 1.0, 1.3).unwrap();
    let p = synthesize_profile(&truth, &StripePattern::default(), 7.0, 0.3).unwrap();
    let f = fit(Channel::G, 0.3, 0.3, &p, Some(27.0));
    let mean = p.iter().sum::<f64>() / 40.0;
    std::println!("wrong column: {f:?}");
    assert!(f.flags.contains(FitFlags::INDIRECT_DOMINATES) || f.residual > 0.5, "{f:?}");
    assert!(f.indirect < mean, "{f:?}");
}

/// The model profile of the paper's minimum method equals the Fourier synthesis of
/// the same medium (the stored harmonics, nothing stale).
#[test]
fn model_profile_is_the_entry_profile() {
    let t = table(Channel::G);
    for (i, j) in [(10, 200), (150, 40), (60, 120)] {
        let mut flags = FitFlags::empty();
        let mut m = Matcher::new(t);
        m.start(t.rd(i), &[1.0; 40], 3.3, 0, &mut flags);
        // Load a sharp entry first, as the coarse pass does, then the one under test.
        m.load_tau(0.0);
        let got = m.model_profile(&Found { x: j as f64, ssd: 0.0, curvature: 0.0, scale: 1.0 });
        let medium = Medium::from_rd_ld(t.rd(i), t.ld_px(j), 1.3).unwrap();
        let want =
            crate::synth::fourier_profile(&medium, &StripePattern::default(), 3.3, 1.0, t.spec().harmonics)
                .unwrap();
        let sum: f64 = want.iter().sum();
        for k in 0..40 {
            assert!(
                (got[k] - want[k] / sum).abs() < 1e-6 / 40.0,
                "({i}, {j}) k {k}: {} vs {}",
                got[k],
                want[k] / sum
            );
        }
    }
}

/// Median relative errors over a fixed set of skin media with noise or indirect light.
fn median_errors(noise_rel: f64, indirect_rel: f64, indirect: Indirect) -> [f64; 3] {
    median_errors_with(noise_rel, indirect_rel, FitOptions { indirect, ..FitOptions::default() })
}

fn median_errors_with(noise_rel: f64, indirect_rel: f64, options: FitOptions) -> [f64; 3] {
    let mut rng = XorShift::new(0x9e37_79b9_7f4a_7c15);
    let mut errs = [alloc::vec::Vec::new(), alloc::vec::Vec::new(), alloc::vec::Vec::new()];
    for i in 0..60 {
        let channel = [Channel::R, Channel::G, Channel::B][i % 3];
        let (rd, ld) = match channel {
            Channel::R => (0.15 + 0.45 * rng.uniform(), 0.7 + 4.0 * rng.uniform()),
            Channel::G => (0.08 + 0.34 * rng.uniform(), 0.62 + 1.0 * rng.uniform()),
            Channel::B => (0.06 + 0.28 * rng.uniform(), 0.62 + 0.45 * rng.uniform()),
        };
        let truth = Medium::from_rd_ld(rd, ld, 1.3).unwrap();
        let u = 40.0 * rng.uniform();
        let mut profile = synthesize_profile(&truth, &StripePattern::default(), u, 0.3).unwrap();
        let mean = profile.iter().sum::<f64>() / 40.0;
        let peak = profile.iter().cloned().fold(0.0, f64::max);
        for v in &mut profile {
            *v += indirect_rel * mean + noise_rel * peak * rng.gaussian();
        }
        let input = ProfileInput {
            pixel: PixelFootprint::POINT,
            rd,
            pitch_mm: 0.3,
            profile: &profile,
            column_px: Some(u),
            blur_px: 0.0,
        };
        let e = fit_profile(table(channel), &input, &options).unwrap().estimate.unwrap();
        errs[0].push(rel(e.ld_mm, ld));
        errs[1].push(rel(e.sigma_a, truth.sigma_a()));
        errs[2].push(rel(e.sigma_s_prime, truth.sigma_s_prime()));
    }
    errs.map(|mut v| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    })
}

/// 1 % Gaussian noise (of the peak reading): graceful degradation. Measured medians
/// (ld, sigma_a, sigma_s'): see the issue note; the bound leaves room for the draw.
#[test]
fn degrades_gracefully_with_noise() {
    let [ld, sa, ss] = median_errors(0.01, 0.0, Indirect::Harmonics);
    std::println!("1 % noise: median relative error ld {ld:.4}, sigma_a {sa:.4}, sigma_s' {ss:.4}");
    assert!(ld < 0.03 && sa < 0.06 && ss < 0.03, "ld {ld} sigma_a {sa} sigma_s' {ss}");
}

/// Constant indirect light of 10 % of the mean reading: compensated; without
/// compensation the error is several times larger.
#[test]
fn compensates_indirect_light() {
    let with = median_errors(0.0, 0.10, Indirect::Harmonics);
    let without = median_errors(0.0, 0.10, Indirect::Off);
    std::println!("10 % indirect: median ld error {:.4} compensated, {:.4} not", with[0], without[0]);
    assert!(with[0] < 0.01 && with[1] < 0.02, "{with:?}");
    assert!(without[0] > 3.0 * with[0], "compensation must matter: {without:?} vs {with:?}");
}

/// The two ways of handling indirect light, with and without noise (printed for the
/// issue note): both must recover a noise-free profile with 10 % indirect light.
#[test]
fn indirect_estimators_compared() {
    let minima = FitOptions { indirect: Indirect::Minimum { rounds: 2 }, ..FitOptions::default() };
    let harmonics = FitOptions { indirect: Indirect::Harmonics, ..FitOptions::default() };
    for (noise, indirect) in [(0.0, 0.1), (0.01, 0.0), (0.01, 0.1)] {
        let m = median_errors_with(noise, indirect, minima);
        let h = median_errors_with(noise, indirect, harmonics);
        std::println!(
            "noise {noise}, indirect {indirect}: median ld error minima {:.4}, harmonics {:.4}",
            m[0],
            h[0]
        );
        if noise == 0.0 {
            assert!(m[0] < 0.01 && h[0] < 0.01, "{m:?} {h:?}");
        } else {
            // Measured: harmonics 0.90 % vs minima 1.01 % (noise), 0.96 % vs 15 % (both).
            assert!(h[0] <= m[0] * 1.05, "harmonics should not lose to minima: {h:?} vs {m:?}");
        }
    }
}

/// Matching on the magnitudes of the first harmonics against the whole profile
/// (printed for the issue note; the trade-off against time is in the benchmarks).
#[test]
fn magnitude_matching_compared() {
    for (noise, indirect) in [(0.0, 0.0), (0.01, 0.0), (0.01, 0.1)] {
        let full = median_errors_with(noise, indirect, FitOptions::default());
        let mut line =
            std::format!("noise {noise}, indirect {indirect}: median ld error profile {:.4}", full[0]);
        for harmonics in [4, 8, 20] {
            let options =
                FitOptions { domain: MatchDomain::Magnitudes { harmonics }, ..FitOptions::default() };
            let m = median_errors_with(noise, indirect, options);
            line += &std::format!(", {harmonics} magnitudes {:.4}", m[0]);
            if noise == 0.0 && harmonics >= 8 {
                assert!(m[0] < 0.01, "{harmonics} magnitudes, noise-free: {m:?}");
            }
        }
        let ratio = median_errors_with(
            noise,
            indirect,
            FitOptions { domain: MatchDomain::HarmonicRatio, ..FitOptions::default() },
        );
        line += &std::format!(", harmonic ratio {:.4}", ratio[0]);
        if noise == 0.0 {
            // Interpolated between grid columns, aliasing ignored: a small bias, no noise.
            assert!(ratio[0] < 0.01, "harmonic ratio, noise-free: {ratio:?}");
        } else {
            assert!(ratio[0] < 2.0 * full[0], "harmonic ratio: {ratio:?} against {full:?}");
        }
        std::println!("{line}");
    }
}

#[test]
fn hard_cases_give_flags_not_numbers() {
    let truth = Medium::from_rd_ld(0.4, 2.0, 1.3).unwrap();
    let good = synthesize_profile(&truth, &StripePattern::default(), 10.0, 0.3).unwrap();
    let case = |rd: f64, pitch: f64, profile: &[f64]| fit(Channel::R, rd, pitch, profile, None);
    let zeros = [0.0; 40];
    let flat = [0.2; 40];
    let mut negative = good.clone();
    negative.iter_mut().for_each(|v| *v = -*v);
    let mut one_nan = good.clone();
    one_nan[3] = f64::NAN;
    let mut one_inf = good.clone();
    one_inf[3] = f64::INFINITY;
    for (what, f, flag) in [
        ("rd = 0", case(0.0, 0.3, &good), FitFlags::RD_OUT_OF_RANGE),
        ("rd = 1", case(1.0, 0.3, &good), FitFlags::RD_OUT_OF_RANGE),
        ("rd < 0", case(-0.5, 0.3, &good), FitFlags::RD_OUT_OF_RANGE),
        ("rd NaN", case(f64::NAN, 0.3, &good), FitFlags::NON_FINITE_INPUT),
        ("all zero", case(0.4, 0.3, &zeros), FitFlags::LOW_SIGNAL),
        ("flat", case(0.4, 0.3, &flat), FitFlags::NO_MODULATION),
        ("negative", case(0.4, 0.3, &negative), FitFlags::LOW_SIGNAL),
        ("NaN reading", case(0.4, 0.3, &one_nan), FitFlags::NON_FINITE_INPUT),
        ("inf reading", case(0.4, 0.3, &one_inf), FitFlags::NON_FINITE_INPUT),
        ("pitch 0", case(0.4, 0.0, &good), FitFlags::INVALID_PITCH),
        ("pitch NaN", case(0.4, f64::NAN, &good), FitFlags::NON_FINITE_INPUT),
    ] {
        assert!(f.estimate.is_none() && f.flags.contains(flag), "{what}: {f:?}");
    }
    // The table is in projector pixels: a tiny or huge pitch rescales ld_mm, nothing else.
    let at = |pitch: f64| case(0.4, pitch, &good).estimate.unwrap().ld_mm / pitch;
    for pitch in [1e-9, 1e-6, 1e3, 1e9] {
        assert!(rel(at(pitch), at(0.3)) < 1e-9, "pitch {pitch}");
    }
    // Out of the table's reach: an estimate at the edge, flagged.
    let sharp =
        synthesize_profile(&Medium::from_rd_ld(0.4, 0.01, 1.3).unwrap(), &StripePattern::default(), 3.0, 0.3)
            .unwrap();
    let f = case(0.4, 0.3, &sharp);
    assert!(f.flags.contains(FitFlags::LD_AT_TABLE_MIN) && f.estimate.is_some(), "{f:?}");
    let beyond = case(0.9, 0.3, &good);
    assert!(beyond.flags.contains(FitFlags::RD_BEYOND_TABLE) && beyond.estimate.is_some());
    // A translucency far beyond the table: ld = 200 mm at 0.3 mm per pixel.
    let far = synthesize_profile(
        &Medium::from_rd_ld(0.4, 200.0, 1.3).unwrap(),
        &StripePattern::default(),
        3.0,
        0.3,
    )
    .unwrap();
    // Without indirect compensation that is the table's edge. With it, a nearly flat
    // profile is equally well explained by a smaller ld plus constant light: the
    // ambiguity is real, and shows in the estimated indirect light.
    let no_indirect = FitOptions { indirect: Indirect::Off, ..FitOptions::default() };
    let input = ProfileInput {
        pixel: PixelFootprint::POINT,
        rd: 0.4,
        pitch_mm: 0.3,
        profile: &far,
        column_px: None,
        blur_px: 0.0,
    };
    let f = fit_profile(table(Channel::R), &input, &no_indirect).unwrap();
    assert!(f.flags.contains(FitFlags::LD_AT_TABLE_MAX), "{f:?}");
    // Wrong length is the one error.
    let short = ProfileInput {
        pixel: PixelFootprint::POINT,
        rd: 0.4,
        pitch_mm: 0.3,
        profile: &good[..39],
        column_px: None,
        blur_px: 0.0,
    };
    assert_eq!(
        fit_profile(table(Channel::R), &short, &FitOptions::default()),
        Err(WrongLength { expected: 40, got: 39 })
    );
}

#[test]
fn estimates_the_column_from_the_profile() {
    let truth = Medium::from_rd_ld(0.3, 1.0, 1.3).unwrap();
    for u in [0.0, 5.25, 19.9, 39.5] {
        let profile = synthesize_profile(&truth, &StripePattern::default(), u, 0.3).unwrap();
        let f = fit(Channel::G, 0.3, 0.3, &profile, None);
        let d = (f.column_px - u).rem_euclid(40.0);
        assert!(d.min(40.0 - d) < 0.02, "u {u}: estimated {}", f.column_px);
        assert!(f.flags.contains(FitFlags::PHASE_ESTIMATED));
    }
}

/// The grid's stored quadratic forms (`table/forms.rs`) and the data's projection give
/// the same `|M|^2` and `Re <M, D>` as the model built harmonic by harmonic, at any
/// phase, row interpolation and column, for arbitrary readings.
#[test]
fn grid_sums_equal_the_term_by_term_model() {
    let mut rng = XorShift::new(7);
    for channel in [Channel::R, Channel::G, Channel::B] {
        let t = table(channel);
        let mut m = Matcher::new(t);
        let (lo, hi) = (t.spec().rd_min, t.spec().rd_max);
        for _ in 0..40 {
            let rd = lo + (hi - lo) * rng.uniform();
            let column = 40.0 * rng.uniform();
            let profile: Vec<f64> = (0..40).map(|_| 0.1 + rng.uniform()).collect();
            let mut flags = FitFlags::empty();
            m.start(rd, &profile, column, 0, &mut flags);
            for j in [0, 1, 17, 100, 254, 255, (255.0 * rng.uniform()) as usize] {
                let (grid_mm, grid_md) = m.grid_sums(j);
                let (mm, md) = m.exact_sums(j as f64);
                // The term-by-term model drops harmonics below 1e-10.
                assert!(
                    (grid_mm - mm).abs() <= 1e-9 * mm.abs() + 1e-12,
                    "{channel:?} j {j}: {grid_mm} vs {mm}"
                );
                assert!(
                    (grid_md - md).abs() <= 1e-9 * md.abs() + 1e-9,
                    "{channel:?} j {j}: {grid_md} vs {md}"
                );
            }
        }
    }
}

/// The search-free estimator reads constant indirect light off the lower harmonic's
/// scale, as the default reads it off the DC term.
#[test]
fn harmonic_ratio_estimates_indirect_light() {
    for (rd, ld, u) in [(0.3, 1.0, 3.0), (0.5, 3.0, 17.5), (0.2, 0.8, 29.0)] {
        let truth = Medium::from_rd_ld(rd, ld, 1.3).unwrap();
        let clean = synthesize_profile(&truth, &StripePattern::default(), u, 0.3).unwrap();
        let b = 0.1 * clean.iter().sum::<f64>() / 40.0;
        let lit: Vec<f64> = clean.iter().map(|v| v + b).collect();
        let f = fit_with(Channel::R, rd, 0.3, &lit, None, &RATIO);
        let e = f.estimate.unwrap();
        assert!(rel(e.ld_mm, ld) < 0.01, "ld {} vs {ld}", e.ld_mm);
        assert!(rel(f.indirect, b) < 0.05, "indirect {} vs {b}", f.indirect);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The folded DFT (twice folded for even periods, `P = 4m` and `4m + 2` alike)
    /// equals the textbook sum, for any period and readings.
    #[test]
    fn the_folded_dft_is_the_dft(
        (width, gap) in (1u32..12, 1u32..40),
        seed in any::<u64>(),
    ) {
        let stripes = StripePattern::new(width, gap, crate::Orientation::Vertical).unwrap();
        let mut spec = TableSpec::for_channel(Channel::G, stripes, 1.3);
        (spec.rd_steps, spec.ld_steps, spec.harmonics) = (2, 3, 2 * stripes.period_px() as usize);
        let t = ScatterTable::build(spec).unwrap();
        let p = stripes.period_px() as usize;
        let mut rng = XorShift::new(seed);
        let raw: Vec<f64> = (0..p).map(|_| 0.1 + rng.uniform()).collect();
        let mut m = Matcher::new(&t);
        m.start(0.3, &raw, 0.0, 0, &mut FitFlags::empty());
        let sum: f64 = raw.iter().sum();
        for (b, d) in m.data_bins().iter().enumerate() {
            let (mut re, mut im) = (0.0, 0.0);
            for (k, x) in raw.iter().enumerate() {
                let theta = 2.0 * core::f64::consts::PI * ((b + 1) * k) as f64 / p as f64;
                (re, im) = (re + x * libm::cos(theta), im - x * libm::sin(theta));
            }
            prop_assert!((d.0 - re / sum).abs() < 1e-13 && (d.1 - im / sum).abs() < 1e-13, "P {p} bin {b}");
        }
    }
}

/// Other stripe patterns than the default, odd periods included (the data's DFT folds
/// readings k and P - k): noise-free profiles come back exactly, and the grid's forms
/// still equal the term-by-term model.
#[test]
fn odd_and_even_periods_fit_back() {
    for (width, gap) in [(7u32, 30u32), (5, 16), (5, 17), (8, 32)] {
        let stripes = StripePattern::new(width, gap, crate::Orientation::Vertical).unwrap();
        let mut spec = TableSpec::for_channel(Channel::G, stripes, 1.3);
        spec.rd_steps = 40;
        let t = ScatterTable::build(spec).unwrap();
        let p = stripes.period_px() as usize;
        let truth = Medium::from_rd_ld(0.3, 1.2, 1.3).unwrap();
        for u in [0.0, 3.7, p as f64 - 0.4] {
            let profile = synthesize_profile(&truth, &stripes, u, 0.3).unwrap();
            let input = ProfileInput {
                pixel: PixelFootprint::POINT,
                rd: 0.3,
                pitch_mm: 0.3,
                profile: &profile,
                column_px: Some(u),
                blur_px: 0.0,
            };
            for options in [FitOptions::default(), RATIO] {
                let f = fit_profile(&t, &input, &options).unwrap();
                let ld = f.estimate.unwrap().ld_mm;
                assert!(rel(ld, 1.2) < 0.005, "{width}+{gap} u {u}: ld {ld} ({:?})", options.domain);
            }
            let mut m = Matcher::new(&t);
            m.start(0.3, &profile, u, 0, &mut FitFlags::empty());
            for j in [0, 60, 200] {
                let ((grid_mm, grid_md), (mm, md)) = (m.grid_sums(j), m.exact_sums(j as f64));
                assert!(
                    (grid_mm - mm).abs() <= 1e-9 * mm + 1e-12
                        && (grid_md - md).abs() <= 1e-9 * md.abs() + 1e-9
                );
            }
        }
    }
}

#[test]
fn the_flat_confidence_is_the_formula_at_uncertainty_one() {
    assert_eq!(matcher::FLAT_CONFIDENCE, libm::exp(-1.0 / 0.05));
}

/// Readings are scaled by a power of two before the fit, which is exact: a profile
/// times `2^k` fits to the same bits (the indirect light times `2^k`), from the
/// smallest normal readings to the largest finite ones.
#[test]
fn fits_do_not_depend_on_the_readings_scale() {
    let truth = Medium::from_rd_ld(0.35, 1.4, 1.3).unwrap();
    let mut profile = synthesize_profile(&truth, &StripePattern::default(), 11.3, 0.3).unwrap();
    profile.iter_mut().for_each(|v| *v += 0.002); // some indirect light
    for options in [FitOptions::default(), RATIO] {
        let base = fit_with(Channel::G, 0.35, 0.3, &profile, Some(11.3), &options);
        // Largest reading near 2^-1 here: k from near the smallest normals to f64::MAX.
        for k in [-1015, -600, -1, 1, 300, 1021, 1024] {
            let scaled: alloc::vec::Vec<f64> = profile.iter().map(|v| libm::ldexp(*v, k)).collect();
            assert!(scaled.iter().all(|v| v.is_finite() && *v > 0.0), "2^{k}");
            let f = fit_with(Channel::G, 0.35, 0.3, &scaled, Some(11.3), &options);
            assert_eq!(f.estimate, base.estimate, "2^{k} ({:?})", options.domain);
            assert_eq!(f.indirect, libm::ldexp(base.indirect, k), "2^{k}");
            assert_eq!((f.residual, f.confidence, f.flags), (base.residual, base.confidence, base.flags));
        }
    }
}

/// A profile through a Gaussian blur of `sigma` projector pixels, in real space: the
/// blurred pattern lights the point as the sharp one lights points `delta` away, so the
/// reading is the sharp profile averaged over column offsets with the Gaussian's weights
/// (Simpson's rule over +-5 sigma, steps of sigma / 4). Independent of the transfer the matcher uses.
fn blurred_profile(truth: &Medium, u: f64, pitch: f64, sigma: f64) -> Vec<f64> {
    let stripes = StripePattern::default();
    if sigma == 0.0 {
        return synthesize_profile(truth, &stripes, u, pitch).unwrap();
    }
    let steps = 40;
    let h = 10.0 * sigma / f64::from(steps);
    let mut out = vec![0.0; stripes.period_px() as usize];
    let mut total = 0.0;
    for i in 0..=steps {
        let delta = -5.0 * sigma + f64::from(i) * h;
        let simpson = if i == 0 || i == steps {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let w = simpson * libm::exp(-0.5 * (delta / sigma) * (delta / sigma));
        let p = synthesize_profile(truth, &stripes, u + delta, pitch).unwrap();
        out.iter_mut().zip(&p).for_each(|(o, v)| *o += w * v);
        total += w;
    }
    out.iter_mut().for_each(|o| *o /= total);
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// Through a blur of up to 3 projector pixels, given its width, the fit recovers the
    /// skin within 1.5 % in ld and 3 % in sigma_a (every domain and start that models
    /// the blur: the whole profile with a known or estimated column, the magnitudes).
    #[test]
    fn recovers_skin_through_a_known_blur((channel, rd, ld) in skin_medium(), pitch in 0.2f64..0.5,
                                          u in 0.0f64..40.0, sigma in 0.0f64..3.0, known in any::<bool>()) {
        let truth = Medium::from_rd_ld(rd, ld, 1.3).unwrap();
        let profile = blurred_profile(&truth, u, pitch, sigma);
        let input = ProfileInput { pixel: PixelFootprint::POINT, rd, pitch_mm: pitch, profile: &profile, column_px: known.then_some(u), blur_px: sigma };
        let f = fit_profile(table(channel), &input, &FitOptions::default()).unwrap();
        let e = f.estimate.expect("an estimate");
        prop_assert!(rel(e.ld_mm, ld) < 0.015, "ld {} vs {ld}, flags {:?}", e.ld_mm, f.flags);
        prop_assert!(rel(e.sigma_a, truth.sigma_a()) < 0.03, "sigma_a {} vs {}", e.sigma_a, truth.sigma_a());
        prop_assert!(f.indirect < 2e-3 * profile.iter().sum::<f64>() / 40.0, "indirect {}", f.indirect);
    }
}

#[test]
fn a_blur_the_fit_is_not_told_of_reads_as_translucency_and_the_told_one_does_not() {
    // Skin1 green at the default rig's pitch, through 1.5 projector pixels of blur.
    let truth = Medium::from_rd_ld(0.23, 1.37, 1.3).unwrap();
    let profile = blurred_profile(&truth, 7.3, 0.3, 1.5);
    let at = |blur_px: f64, options: &FitOptions| {
        let input = ProfileInput {
            pixel: PixelFootprint::POINT,
            rd: 0.23,
            pitch_mm: 0.3,
            profile: &profile,
            column_px: Some(7.3),
            blur_px,
        };
        fit_profile(table(Channel::G), &input, options).unwrap().estimate.unwrap().ld_mm
    };
    let magnitudes = FitOptions { domain: MatchDomain::Magnitudes { harmonics: 6 }, ..FitOptions::default() };
    let minimum = FitOptions { indirect: Indirect::Minimum { rounds: 3 }, ..FitOptions::default() };
    let ignored = at(0.0, &FitOptions::default());
    assert!(ignored > 1.1 * 1.37, "an untold blur lengthens ld: {ignored}");
    for options in [FitOptions::default(), magnitudes, minimum, RATIO] {
        let told = at(1.5, &options);
        assert!(rel(told, 1.37) < 0.02, "{:?}: {told}", options.domain);
    }
}

#[test]
fn blur_that_washes_out_the_stripes_or_is_not_a_width_is_flagged() {
    let truth = Medium::from_rd_ld(0.3, 1.0, 1.3).unwrap();
    let profile = synthesize_profile(&truth, &StripePattern::default(), 3.0, 0.3).unwrap();
    for (blur_px, flag) in [
        (20.0, FitFlags::BLURRED_OUT),
        (f64::INFINITY, FitFlags::INVALID_BLUR),
        (f64::NAN, FitFlags::INVALID_BLUR),
        (-0.5, FitFlags::INVALID_BLUR),
    ] {
        let input = ProfileInput {
            pixel: PixelFootprint::POINT,
            rd: 0.3,
            pitch_mm: 0.3,
            profile: &profile,
            column_px: Some(3.0),
            blur_px,
        };
        let f = fit_profile(table(Channel::G), &input, &FitOptions::default()).unwrap();
        assert!(f.estimate.is_none() && f.flags.contains(flag), "{blur_px}: {:?}", f.flags);
    }
}

/// The profile a camera pixel records whose footprint spans `footprint` across the
/// stripes: the point profile averaged over it (`camera::pixel_area`).
fn pixel_area_profile(truth: &Medium, u: f64, pitch: f64, footprint: PixelFootprint) -> Vec<f64> {
    let mut profile = synthesize_profile(truth, &StripePattern::default(), u, pitch).unwrap();
    crate::camera::pixel_area::ProfileIntegrator::new(profile.len()).integrate(&mut profile, footprint);
    profile
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// A pixel whose footprint spans up to 4 projector pixels across the stripes (along
    /// both image axes), given the footprint: ld within 1.5 %, sigma_a within 3 %.
    #[test]
    fn recovers_skin_over_a_pixels_area((channel, rd, ld) in skin_medium(), pitch in 0.2f64..0.5,
                                        u in 0.0f64..40.0, a in -4.0f64..4.0, b in -2.0f64..2.0) {
        let truth = Medium::from_rd_ld(rd, ld, 1.3).unwrap();
        let pixel = PixelFootprint { along_x_px: a, along_y_px: b };
        let profile = pixel_area_profile(&truth, u, pitch, pixel);
        let input = ProfileInput { pixel, rd, pitch_mm: pitch, profile: &profile, column_px: Some(u), blur_px: 0.0 };
        let f = fit_profile(table(channel), &input, &FitOptions::default()).unwrap();
        let e = f.estimate.expect("an estimate");
        prop_assert!(rel(e.ld_mm, ld) < 0.015, "ld {} vs {ld}, flags {:?}", e.ld_mm, f.flags);
        prop_assert!(rel(e.sigma_a, truth.sigma_a()) < 0.03, "sigma_a {} vs {}", e.sigma_a, truth.sigma_a());
    }
}

#[test]
fn a_pixels_area_taken_for_a_point_reads_as_translucency_and_a_bad_footprint_is_flagged() {
    // Skin1 blue (ld 0.68 mm) seen by pixels 3.2 projector pixels wide: the published
    // rig's camera at a quarter of its resolution.
    let truth = Medium::from_rd_ld(0.13, 0.68, 1.3).unwrap();
    let pixel = PixelFootprint { along_x_px: 3.2, along_y_px: 0.3 };
    let profile = pixel_area_profile(&truth, 7.3, 0.3, pixel);
    let at = |pixel: PixelFootprint| {
        let input = ProfileInput {
            pixel,
            rd: 0.13,
            pitch_mm: 0.3,
            profile: &profile,
            column_px: Some(7.3),
            blur_px: 0.0,
        };
        fit_profile(table(Channel::B), &input, &FitOptions::default()).unwrap()
    };
    let point = at(PixelFootprint::POINT).estimate.unwrap().ld_mm;
    assert!(point > 1.1 * 0.68, "a point model lengthens ld: {point}");
    let told = at(pixel).estimate.unwrap().ld_mm;
    assert!(rel(told, 0.68) < 0.015, "{told}");
    for (pixel, flag) in [
        (PixelFootprint { along_x_px: f64::NAN, along_y_px: 0.0 }, FitFlags::INVALID_BLUR),
        (PixelFootprint { along_x_px: 0.0, along_y_px: f64::INFINITY }, FitFlags::INVALID_BLUR),
        // A pixel wider than a stripe period sees no stripes.
        (PixelFootprint { along_x_px: 39.0, along_y_px: 0.0 }, FitFlags::BLURRED_OUT),
    ] {
        let f = at(pixel);
        assert!(f.estimate.is_none() && f.flags.contains(flag), "{pixel:?}: {:?}", f.flags);
    }
    // Past the second harmonic's zero (20 pixels) the ratio start must not divide by it.
    let f = at(PixelFootprint { along_x_px: 20.0, along_y_px: 0.0 });
    assert!(f.estimate.is_none_or(|e| e.ld_mm.is_finite()), "{:?}", f.flags);
}

/// Pooling the indirect light over neighbours needs each pixel's estimate unclamped:
/// on noisy translucent profiles with no indirect light, [`Indirect::Free`]'s estimates
/// average near zero, while the clamped [`Indirect::Harmonics`] ones average well above
/// it (the bias a pool of them would inherit).
#[test]
fn free_indirect_estimates_average_to_zero_where_clamped_ones_do_not() {
    let truth = Medium::from_rd_ld(0.5, 3.5, 1.3).unwrap();
    let clean = synthesize_profile(&truth, &StripePattern::default(), 13.3, 0.2).unwrap();
    let mean = clean.iter().sum::<f64>() / 40.0;
    let peak = clean.iter().cloned().fold(0.0, f64::max);
    let mut rng = XorShift::new(0x2545_f491_4f6c_dd1d);
    let (mut free, mut clamped) = (0.0, 0.0);
    let draws = 400;
    for _ in 0..draws {
        let profile: alloc::vec::Vec<f64> = clean.iter().map(|v| v + 0.02 * peak * rng.gaussian()).collect();
        let with = |indirect| {
            let options = FitOptions { indirect, ..FitOptions::default() };
            fit_with(Channel::R, 0.5, 0.2, &profile, Some(13.3), &options).indirect
        };
        free += with(Indirect::Free) / mean;
        clamped += with(Indirect::Harmonics) / mean;
    }
    let (free, clamped) = (free / draws as f64, clamped / draws as f64);
    std::println!(
        "2 % noise, no indirect: mean estimate free {free:.4}, clamped {clamped:.4} of the mean reading"
    );
    assert!(free.abs() < 0.01, "free {free}");
    assert!(clamped > 3.0 * free.abs() && clamped > 0.01, "clamped {clamped} vs free {free}");
}

/// A given indirect light is subtracted before the match: 10 % of the mean reading
/// given exactly is as good as none at all; given as more than the light, nothing is
/// subtracted and the fit says so.
#[test]
fn given_indirect_light_is_removed_before_the_match() {
    let truth = Medium::from_rd_ld(0.45, 2.0, 1.3).unwrap();
    let clean = synthesize_profile(&truth, &StripePattern::default(), 7.0, 0.25).unwrap();
    let b = 0.1 * clean.iter().sum::<f64>() / 40.0;
    let lit: alloc::vec::Vec<f64> = clean.iter().map(|v| v + b).collect();
    let given = FitOptions { indirect: Indirect::Given { per_reading: b }, ..FitOptions::default() };
    let f = fit_with(Channel::R, 0.45, 0.25, &lit, Some(7.0), &given);
    assert!(rel(f.estimate.unwrap().ld_mm, 2.0) < 0.01, "{f:?}");
    assert!(rel(f.indirect, b) < 1e-9, "reported {} vs {b}", f.indirect);
    let too_much =
        FitOptions { indirect: Indirect::Given { per_reading: 20.0 * b }, ..FitOptions::default() };
    let f = fit_with(Channel::R, 0.45, 0.25, &lit, Some(7.0), &too_much);
    assert!(f.flags.contains(FitFlags::INDIRECT_DOMINATES) && f.indirect == 0.0, "{f:?}");
    let nan = FitOptions { indirect: Indirect::Given { per_reading: f64::NAN }, ..FitOptions::default() };
    assert!(
        fit_with(Channel::R, 0.45, 0.25, &lit, Some(7.0), &nan).flags.contains(FitFlags::NON_FINITE_INPUT)
    );
}
