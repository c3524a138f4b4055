//! Tests of [`super`] (`table`).
use super::*;
use crate::synth::{fourier_profile, profile_from_transfer, synthesize_profile};
use crate::{Medium, Orientation};

fn small_spec() -> TableSpec {
    let mut spec = TableSpec::for_channel(Channel::R, StripePattern::default(), 1.3);
    spec.rd_steps = 9;
    spec.ld_steps = 17;
    spec
}

fn normalised(v: &[f64]) -> alloc::vec::Vec<f64> {
    let s: f64 = v.iter().sum();
    v.iter().map(|x| x / s).collect()
}

/// Every kind of entry reproduces the real-space profile (independent quadrature) of
/// the medium it stands for, at any phase and pitch.
#[test]
fn entries_match_real_space_synthesis() {
    let table = ScatterTable::build(small_spec()).unwrap();
    let stripes = table.spec().stripes;
    let w = f64::from(stripes.width_px());
    for i in [0, 4, 8] {
        for j in [2, 8, 16] {
            let (u_row, _) = table.row_medium(i);
            let ld_px = table.ld_px(j);
            if table.truncation_bound(u_row, ld_px) > 1e-6 {
                continue;
            }
            for (pitch, u) in [(0.3, 0.0), (0.11, 17.3)] {
                let m = Medium::from_rd_ld(table.rd(i), ld_px * pitch, 1.3).unwrap();
                let want = normalised(&synthesize_profile(&m, &stripes, u, pitch).unwrap());
                let tau = table.entry(i, j);
                let mut got = alloc::vec![0.0; 40];
                profile_from_transfer(
                    &stripes,
                    u,
                    tau.len(),
                    |n| if n == 0 { 1.0 } else { f64::from(tau[n - 1]) },
                    &mut got,
                );
                for k in 0..40 {
                    let g = got[k] / w;
                    assert!(
                        (g - want[k]).abs() < 2e-6 * 40.0 * want[k].max(1.0 / 40.0),
                        "({i}, {j}) k {k}: {g} vs {}",
                        want[k]
                    );
                }
            }
        }
    }
}

/// The truncation bound bounds the real error of the sharpest entries.
#[test]
fn truncation_bound_is_an_upper_bound() {
    let table = ScatterTable::build(small_spec()).unwrap();
    let stripes = table.spec().stripes;
    let mut checked = 0;
    for i in [0, 8] {
        for j in [0, 1, 2, 4] {
            let (u_row, _) = table.row_medium(i);
            let ld_px = table.ld_px(j);
            let bound = table.truncation_bound(u_row, ld_px);
            let m = Medium::from_rd_ld(table.rd(i), ld_px, 1.3).unwrap();
            let exact = normalised(&fourier_profile(&m, &stripes, 0.4, 1.0, 40_000).unwrap());
            let cut = normalised(&fourier_profile(&m, &stripes, 0.4, 1.0, table.spec().harmonics).unwrap());
            let err = exact.iter().zip(&cut).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) * 40.0;
            assert!(err <= bound * 1.0001 + 1e-12, "({i}, {j}): error {err:e} > bound {bound:e}");
            checked += 1;
        }
    }
    assert_eq!(checked, 8);
}

#[test]
fn refuses_bad_specs() {
    let good = small_spec();
    let mut s = good;
    s.rd_max = 1.0;
    assert!(matches!(ScatterTable::build(s), Err(TableError::RdRange(..))));
    let mut s = good;
    s.ld_min_px = 0.0;
    assert!(matches!(ScatterTable::build(s), Err(TableError::LdRange(..))));
    let mut s = good;
    s.ld_max_px = f64::NAN;
    assert!(matches!(ScatterTable::build(s), Err(TableError::LdRange(..))));
    let mut s = good;
    s.rd_steps = 1;
    assert!(matches!(ScatterTable::build(s), Err(TableError::Size { .. })));
    let mut s = good;
    s.rd_steps = usize::MAX;
    assert!(matches!(ScatterTable::build(s), Err(TableError::Size { .. })));
    let mut s = good;
    s.eta = 0.5;
    assert!(matches!(ScatterTable::build(s), Err(TableError::Eta(_))));
}

#[test]
fn default_ranges_cover_the_reference_skins() {
    let stripes = StripePattern::new(8, 32, Orientation::Vertical).unwrap();
    for (c, channel) in [Channel::R, Channel::G, Channel::B].into_iter().enumerate() {
        let spec = TableSpec::for_channel(channel, stripes, 1.3);
        // Skin1 and the male stubble: the extremes of docs/reference-values.md.
        for (sa, ss) in
            [([0.032, 0.17, 0.48], [0.74, 0.88, 1.01]), ([0.4056, 0.6024, 0.6707], [0.9237, 0.8621, 0.6648])]
        {
            let m = Medium::from_coefficients(sa[c], ss[c], 1.3).unwrap();
            assert!(spec.rd_min < m.rd() && m.rd() < spec.rd_max, "{channel:?} rd {}", m.rd());
            let (pmin, pmax) = DEFAULT_PITCH_RANGE_MM;
            assert!(spec.ld_min_px < m.ld_mm() / pmax && m.ld_mm() / pmin < spec.ld_max_px);
        }
    }
}

/// The per-row truncation thresholds say what the bound says at every entry.
#[test]
fn truncation_thresholds_agree_with_the_bound() {
    let table = ScatterTable::build(small_spec()).unwrap();
    let mut truncated = 0;
    for i in 0..table.spec().rd_steps {
        let (u, _) = table.row_medium(i);
        for j in 0..table.spec().ld_steps {
            let bound = table.truncation_bound(u, table.ld_px(j)) > TRUNCATION_LIMIT;
            assert_eq!(table.is_truncated(i, 0.0, j as f64), bound, "row {i} column {j}");
            truncated += usize::from(bound);
        }
    }
    assert!(truncated > 0, "the small table's sharpest entries are truncated");
}

/// Between rows, [`ScatterTable::u_near`] (cubic Hermite in `rd`) is within 1e-8 of the
/// exact inverse of `Rd_total` on every default channel's rows (measured: under 3e-9;
/// linear interpolation errs by up to 4e-5), so one Newton step finishes the inverse.
#[test]
fn u_near_is_one_newton_step_from_the_inverse() {
    for channel in [Channel::R, Channel::G, Channel::B] {
        let mut spec = TableSpec::for_channel(channel, StripePattern::default(), 1.3);
        spec.ld_steps = 3; // only the rows matter here
        let t = ScatterTable::build(spec).unwrap();
        let steps = 4000;
        for k in 0..steps {
            let y = (spec.rd_steps - 1) as f64 * (k as f64 + 0.5) / steps as f64;
            let i0 = (y as usize).min(spec.rd_steps - 2);
            let rd = spec.rd_min + (spec.rd_max - spec.rd_min) * y / (spec.rd_steps - 1) as f64;
            let exact = crate::medium::invert_rd_total(rd, t.a()).unwrap().0;
            let near = t.u_near(i0, y - i0 as f64);
            assert!((near - exact).abs() <= 1e-8 * exact, "{channel:?} rd {rd}: {near} vs {exact}");
        }
    }
}

/// The default `rd` rows follow the index: every reference skin is inside with margin at
/// any skin index and index-matched (eta 1.0: Skin2 red reflects 0.737, past the 0.75 of
/// a range fixed at eta 1.3 with noise), and the rows stay below the physical maximum 1.
#[test]
fn default_rd_rows_cover_the_reference_skins_at_every_index() {
    for eta in [1.0, 1.2, 1.3, 1.4, 1.45, 1.6, 2.0] {
        for channel in [Channel::R, Channel::G, Channel::B] {
            let spec = TableSpec::for_channel(channel, StripePattern::default(), eta);
            let (lo, hi) = reference_rd_range(channel, eta);
            assert!(lo > 0.0 && hi < 1.0 && lo < hi, "{channel:?} at {eta}: {lo}..{hi}");
            assert!(spec.rd_min <= 0.5 * lo + 1e-12, "{channel:?} at {eta}: {} vs {lo}", spec.rd_min);
            assert!(
                spec.rd_max >= 1.1 * hi && spec.rd_max < 1.0,
                "{channel:?} at {eta}: {} vs {hi}",
                spec.rd_max
            );
            assert!(ScatterTable::build(TableSpec { rd_steps: 3, ld_steps: 3, ..spec }).is_ok());
            let all = TableSpec::all_channels(StripePattern::default(), eta);
            assert!(all.rd_min <= spec.rd_min && all.rd_max >= spec.rd_max);
        }
    }
    // Skin2 red index-matched: the dipole says 0.728, a path tracer measured 0.737.
    let skin2 = crate::presets::preset("skin2").unwrap();
    let alpha = skin2.sigma_s_prime[0] / (skin2.sigma_a[0] + skin2.sigma_s_prime[0]);
    let rd = crate::medium::rd_total(alpha, crate::fresnel::a_term(1.0));
    assert!((rd - 0.728).abs() < 0.001, "{rd}");
    assert!(TableSpec::for_channel(Channel::R, StripePattern::default(), 1.0).rd_max > 1.15 * 0.737);
}
