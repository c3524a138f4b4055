//! Tests of [`super`] (`transport`): the random walk, the table format, and the Monte
//! Carlo model against the reference totals, the dipole and itself.
use super::walk::{Tally, WalkSpec, batch_rng, fresnel_internal, isotropic, walk};
use super::*;
use crate::quadrature::{gauss_legendre, integrate_panels};
use crate::rng::XorShift;
use crate::test_support::rel;
use alloc::vec::Vec;
use proptest::prelude::*;

fn mc() -> Model {
    Model::monte_carlo()
}

fn mc_medium(sigma_a: f64, sigma_s_prime: f64) -> Medium {
    Medium::from_coefficients_in(mc(), sigma_a, sigma_s_prime, 1.3).unwrap()
}

/// A small walk of `photons` from `seed` on `spec`.
fn small_walk(spec: WalkSpec, seed: u64, photons: u64) -> McTable {
    let mut tally = Tally::new(&spec);
    walk(&spec, &mut batch_rng(seed, 0), photons, &mut tally);
    McTable::from_tally(spec, seed, &tally)
}

/// An independent Monte Carlo simulation's totals (fraction of the light that entered,
/// eta 1.3; docs/reference-values.md), against
/// the shipped table (4 million photons). The reference's own noise is not stated; we
/// allow three standard errors of ours combined with an equal one of theirs.
#[test]
fn totals_match_the_reference_monte_carlo() {
    for (sa, ss, want) in
        [(0.032, 0.74, 0.4391), (0.48, 1.01, 0.1155), (0.070, 1.59, 0.4365), (0.6707, 0.6648, 0.0630)]
    {
        let m = mc_medium(sa, ss);
        let Model::MonteCarlo(t) = m.model() else { unreachable!() };
        let se = t.rd_total_std_err(m.u());
        let allowed = 3.0 * libm::sqrt(2.0) * se + 5e-5; // + the reference's rounding
        assert!((m.rd() - want).abs() < allowed, "({sa}, {ss}): {} vs {want} (se {se:.1e})", m.rd());
    }
}

/// Where diffusion holds (alpha' > 0.98, beyond three mean free paths) the Monte Carlo
/// profile follows the dipole's shape; near the source and at low albedo it does not.
#[test]
fn agrees_with_the_dipole_where_diffusion_holds() {
    for alpha in [0.985, 0.99, 0.995] {
        let (sa, ss) = (1.0 - alpha, alpha); // sigma_t' = 1/mm: radii in mean free paths
        let (d, m) = (Medium::from_coefficients(sa, ss, 1.3).unwrap(), mc_medium(sa, ss));
        // Shape: normalised by Rd_total (the dipole's total is 2 % off at alpha' 0.99).
        // At 2 mfp the dipole is still 10-12 % high; from 3 mfp on the shapes agree.
        let mut worst: f64 = 0.0;
        for r in [3.0, 4.0, 5.0, 8.0, 12.0] {
            let (a, b) = (m.rd_radial(r) / m.rd(), d.rd_radial(r) / d.rd());
            worst = worst.max(rel(a, b));
        }
        assert!(worst < 0.05, "alpha' {alpha}: shape differs by {worst:.3} beyond 3 mfp");
        assert!(rel(m.rd(), d.rd()) < 0.025, "alpha' {alpha}: totals {} vs {}", m.rd(), d.rd());
    }
    // Male stubble blue (alpha' 0.5): the dipole overstates Rd_total by ~17 %.
    let (d, m) = (Medium::from_coefficients(0.6707, 0.6648, 1.3).unwrap(), mc_medium(0.6707, 0.6648));
    assert!(d.rd() / m.rd() > 1.12, "dipole {} vs Monte Carlo {}", d.rd(), m.rd());
}

/// The profile functions of one medium agree with each other: transfer at 0, disc at
/// infinity and `Rd_total` are one number; the line response integrates to the radial
/// profile's total; the transfer is the cosine transform of the line response.
#[test]
fn profile_functions_are_consistent() {
    let rule = gauss_legendre(12);
    for (sa, ss) in [(0.032, 0.74), (0.48, 1.01), (0.6707, 0.6648)] {
        let m = mc_medium(sa, ss);
        assert!(rel(m.line_transfer(0.0), m.rd()) < 1e-12);
        assert!(rel(m.rd_disc(f64::INFINITY), m.rd()) < 1e-12);
        for a in [0.5, 2.0, 10.0] {
            let d = Medium::from_coefficients(sa, ss, 1.3).unwrap();
            assert!((d.rd_outside(a) - (d.rd() - d.rd_disc(a))).abs() < 1e-12, "dipole outside {a}");
            assert!((m.rd_outside(a) - (m.rd() - m.rd_disc(a))).abs() < 1e-12, "mc outside {a}");
        }
        let far = 900.0 / ss; // inside rho_max = 1000 scattering lengths
        let tabulated = m.rd_disc(far);
        assert!(tabulated <= m.rd() && tabulated > 0.99 * m.rd(), "{tabulated} of {}", m.rd());
        // int L dx = what the bins hold (each bin an annulus of uniform density).
        let z = 1.0 / (sa + ss);
        let line = 2.0 * integrate_panels(&rule, 0.0, far, 0.01 * z, z, far, |x| m.line_response(x));
        assert!(rel(line, tabulated) < 2e-3, "({sa}, {ss}) int L = {line} vs {tabulated}");
        // int Rd(r) 2 pi r dr (log-log interpolated density) = the disc (bins): 2 %.
        let radial = integrate_panels(&rule, 0.0, far, 0.01 * z, z, far, |r| {
            2.0 * core::f64::consts::PI * r * m.rd_radial(r)
        });
        assert!(rel(radial, tabulated) < 0.02, "({sa}, {ss}) int Rd dA = {radial} vs {tabulated}");
        for omega in [0.5, 2.0, 6.0] {
            let quarter = core::f64::consts::PI / (2.0 * omega);
            let want = 2.0
                * integrate_panels(&rule, 0.0, far, 0.01 * z, quarter.min(z), far, |x| {
                    m.line_response(x) * libm::cos(omega * x)
                });
            let got = m.line_transfer(omega);
            assert!((got - want).abs() < 5e-3 * m.rd(), "({sa}, {ss}) omega {omega}: {got} vs {want}");
        }
    }
}

/// Noise: an independent walk (other seed, 40 000 photons) agrees with the shipped
/// table within its standard errors, in totals and in the transfer the fit uses.
#[test]
fn independent_walks_agree_within_noise() {
    let small = small_walk(WalkSpec::standard(1.3), 99, 40_000);
    let Model::MonteCarlo(big) = mc() else { unreachable!() };
    for u in [0.2, 0.5, 1.0, 1.4] {
        let se = libm::hypot(small.rd_total_std_err(u), big.rd_total_std_err(u));
        let d = (small.rd_total(u) - big.rd_total(u)).abs();
        assert!(d < 4.0 * se, "u {u}: {} vs {} (se {se:.1e})", small.rd_total(u), big.rd_total(u));
        for k in [0.1, 1.0, 5.0] {
            let (a, b) = (small.tau(u, k), big.tau(u, k));
            assert!((a - b).abs() < 0.06 * b.max(0.05), "u {u} k {k}: tau {a} vs {b}");
        }
    }
}

/// Resolution, without noise: one walk tallied on a grid twice as fine in `u` (and in
/// radius) gives the values the standard grid interpolates (same photons: the random
/// stream does not depend on the grid).
#[test]
fn grid_resolution_costs_little() {
    let coarse = WalkSpec::standard(1.3);
    let fine_u = WalkSpec { u_nodes: 2 * coarse.u_nodes - 1, ..coarse };
    let fine_r = WalkSpec { bins: 2 * coarse.bins, ..coarse };
    let (c, fu, fr) = (small_walk(coarse, 5, 4000), small_walk(fine_u, 5, 4000), small_walk(fine_r, 5, 4000));
    let (mut total_err, mut tau_u_err, mut tau_r_err): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for j in (1..fine_u.u_nodes - 1).step_by(2) {
        let u = fine_u.u(j); // a mid-point of the coarse grid
        total_err = total_err.max(rel(c.rd_total(u), fu.rd_total(u)));
        for k in [0.3, 1.0, 3.0, 10.0] {
            tau_u_err = tau_u_err.max((c.tau(u, k) - fu.tau(u, k)).abs());
            tau_r_err = tau_r_err.max((c.tau(u, k) - fr.tau(u, k)).abs());
        }
    }
    std::println!(
        "resolution: Rd_total {total_err:.1e}, tau in u {tau_u_err:.1e}, tau in radius {tau_r_err:.1e}"
    );
    assert!(total_err < 2e-4, "Rd_total interpolation in u: {total_err:.1e}");
    assert!(tau_u_err < 1e-3, "tau interpolation in u: {tau_u_err:.1e}");
    assert!(tau_r_err < 1e-3, "tau from 240 vs 480 radial bins: {tau_r_err:.1e}");
}

#[test]
fn media_round_trip_and_refuse_what_the_table_lacks() {
    let m = mc_medium(0.48, 1.01);
    let back = Medium::from_rd_ld_in(mc(), m.rd(), m.ld_mm(), 1.3).unwrap();
    assert!(rel(back.sigma_a(), 0.48) < 1e-9 && rel(back.sigma_s_prime(), 1.01) < 1e-9);
    assert!(matches!(Medium::from_coefficients_in(mc(), 0.5, 1.0, 1.4), Err(MediumError::ModelEta { .. })));
    assert!(matches!(
        Medium::from_coefficients_in(mc(), 1.0, 0.05, 1.3),
        Err(MediumError::AlbedoOutsideModel { .. })
    ));
    assert!(matches!(Medium::from_rd_ld_in(mc(), 0.001, 1.0, 1.3), Err(MediumError::RdOutsideModel { .. })));
    // No absorption: the table's first node, Rd_total 1 (truncated photons escape far away).
    let m = mc_medium(0.0, 1.0);
    assert!(rel(m.rd(), 1.0) < 1e-6 && m.rd_radial(0.5).is_finite());
}

#[test]
fn fresnel_and_directions() {
    let normal = ((1.3 - 1.0) / 2.3f64).powi(2);
    assert!(rel(fresnel_internal(1.0, 1.3), normal) < 1e-12);
    assert_eq!(fresnel_internal(0.5, 1.3), 1.0); // beyond the critical angle (cos 0.64)
    assert!((0.0..1.0).contains(&fresnel_internal(0.7, 1.3)));
    let mut rng = XorShift::new(3);
    let n = 100_000;
    let (mut mean, mut zz) = ([0.0; 3], 0.0);
    for _ in 0..n {
        let d = isotropic(&mut rng);
        assert!((d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1.0).abs() < 1e-12);
        (0..3).for_each(|i| mean[i] += d[i] / n as f64);
        zz += d[2] * d[2] / n as f64;
    }
    assert!(mean.iter().all(|m| m.abs() < 0.01) && (zz - 1.0 / 3.0).abs() < 0.005, "{mean:?} {zz}");
}

/// The generator behind the walk: uniform in 16 x 16 cells of successive pairs
/// (chi-square, 255 degrees of freedom) and without lag-1 correlation.
#[test]
fn generator_is_uniform_in_pairs() {
    let mut rng = XorShift::new(20261213);
    let n = 256_000;
    let mut cells = [0u32; 256];
    let (mut prev, mut corr) = (rng.uniform(), 0.0);
    for _ in 0..n {
        let (a, b) = (rng.uniform(), rng.uniform());
        cells[(a * 16.0) as usize * 16 + (b * 16.0) as usize] += 1;
        corr += (prev - 0.5) * (a - 0.5);
        prev = b;
    }
    let expected = n as f64 / 256.0;
    let chi2: f64 = cells.iter().map(|&c| (f64::from(c) - expected).powi(2) / expected).sum();
    assert!(chi2 < 330.0, "chi-square {chi2} (255 dof; 330 is p ~ 0.001)");
    assert!((corr / n as f64).abs() < 12.0 / 12.0 / libm::sqrt(n as f64), "lag-1 {corr}");
}

#[test]
fn format_round_trips_and_refuses_damage() {
    let Model::MonteCarlo(t) = mc() else { unreachable!() };
    let bytes = t.to_bytes();
    assert_eq!(bytes, SHIPPED_MC_TABLE, "the shipped file is what this code writes");
    let back = McTable::parse(&bytes).unwrap();
    assert_eq!(back.mass(), t.mass());
    let mut flipped = bytes.clone();
    flipped[5000] ^= 4;
    assert_eq!(McTable::parse(&flipped).unwrap_err(), McFormatError::Checksum);
    assert!(matches!(McTable::parse(&bytes[..1000]), Err(McFormatError::Length { .. })));
    assert_eq!(
        McTable::parse(
            b"not a table at all, but long enough to have a header: 0123456789012345678901234567890123456789"
        )
        .unwrap_err(),
        McFormatError::Magic
    );
    let mut version = bytes.clone();
    version[8] = 9;
    assert_eq!(McTable::parse(&version).unwrap_err(), McFormatError::Version(9));
}

proptest! {
    /// Arbitrary bytes after a valid magic and version never panic the reader.
    #[test]
    fn parse_never_panics(tail in proptest::collection::vec(any::<u8>(), 0..400)) {
        let mut bytes: Vec<u8> = format::MAGIC.to_vec();
        bytes.extend_from_slice(&format::VERSION.to_le_bytes());
        bytes.extend_from_slice(&tail);
        let _ = McTable::parse(&bytes);
    }

    /// Over every medium the table covers, every profile function is finite and
    /// non-negative where it must be; NaN only for NaN arguments.
    #[test]
    fn never_nan_over_the_domain(alpha in 0.093f64..1.0, scale in -3.0f64..3.0, r in 0.0f64..1e4, omega in 0.0f64..1e4) {
        let sigma_t = libm::pow(10.0, scale);
        let m = mc_medium((1.0 - alpha) * sigma_t, alpha * sigma_t);
        let values = [m.rd(), m.rd_radial(r), m.rd_disc(r), m.line_response(r)];
        prop_assert!(values.iter().all(|v| v.is_finite() && *v >= 0.0), "{values:?}");
        // The bins' Hankel transform rings slightly at high frequency: bounded.
        let transfer = m.line_transfer(omega);
        prop_assert!(transfer.is_finite() && transfer >= -1e-3 * m.rd() && transfer <= m.rd() * (1.0 + 1e-9), "{transfer}");
        prop_assert!(m.rd_radial_jet(r).iter().all(|v| v.is_finite()));
        prop_assert!(m.rd_radial(f64::NAN).is_nan() && m.line_transfer(f64::NAN).is_nan());
    }
}

/// A whole entry's transfers (normalisation once) are the per-harmonic ones, to the bit
/// for the dipole and to rounding for the Monte Carlo table, from the smallest to the largest table scales; the dipole's are 0
/// only past a harmonic whose transfer is below `TRANSFER_ZERO`, and truly that small.
#[test]
fn transfer_ratios_are_the_per_harmonic_transfers() {
    let mut cut = 0;
    for (sa, ss) in [(0.0032, 0.74), (0.07, 1.4), (2.5, 0.3), (30.0, 90.0)] {
        for m in [Medium::from_coefficients(sa, ss, 1.3).unwrap(), mc_medium(sa, ss)] {
            for d_omega in [0.157, 1.57, 15.7] {
                let mut entry = [0.0f32; 80];
                m.transfer_ratios(d_omega, &mut entry);
                let mut below = false;
                for (n, v) in entry.iter().enumerate() {
                    let one = m.transfer_ratio(d_omega * (n + 1) as f64);
                    if below {
                        assert!(*v == 0.0 && one < TRANSFER_ZERO, "{sa} {ss} n {}: {v} {one}", n + 1);
                        cut += 1;
                    } else if m.model() == Model::Dipole {
                        assert_eq!(*v, one as f32, "{sa} {ss} n {}", n + 1);
                    } else {
                        // The Monte Carlo entry places n k_1 on the k grid by log10 n.
                        let tolerance = 2.0 * f64::from(f32::EPSILON) * one.abs() + 1e-12;
                        assert!((f64::from(*v) - one).abs() <= tolerance, "{sa} {ss} n {}: {v} {one}", n + 1);
                    }
                    below |= m.model() == Model::Dipole && one < TRANSFER_ZERO;
                }
            }
        }
    }
    assert!(cut > 0, "some entry reaches the cut");
}

mod views;

/// The entry's `log10 n`, summed by a series at compile time, is the library's.
#[test]
fn harmonic_logarithms_are_exact() {
    let Model::MonteCarlo(t) = mc() else { unreachable!() };
    for (u, k_1) in [(0.3, 0.05), (1.2, 0.9), (0.0, 0.0011)] {
        let mut entry = [0.0f32; 600];
        t.tau_harmonics(u, k_1, &mut entry);
        for (n, v) in entry.iter().enumerate() {
            let one = t.tau(u, k_1 * (n + 1) as f64);
            assert!(
                (f64::from(*v) - one).abs() <= 2.0 * f64::from(f32::EPSILON) * one.abs() + 1e-12,
                "{u} {k_1} {n}"
            );
        }
    }
}
