//! What a camera records: the walk's exit bands, the tables derived toward one
//! direction, and both against an independent walk and another lab's figures.
use super::super::walk::{Tally, WalkSpec, batch_rng, fresnel_internal, isotropic, walk};
use super::super::*;
use crate::rng::XorShift;
use crate::transport::mc::Exit;
use alloc::vec::Vec;

fn walked(spec: WalkSpec, seed: u64, photons: u64) -> McTable {
    let mut tally = Tally::new(&spec);
    walk(&spec, &mut batch_rng(seed, 0), photons, &mut tally);
    McTable::from_tally(spec, seed, &tally)
}

/// A coarse albedo grid (cheap walks for tests): `u` in steps of 0.15.
fn coarse(eta: f64) -> WalkSpec {
    WalkSpec { u_nodes: 12, ..WalkSpec::standard(eta) }
}

/// The exitance is the bands' sum, and the same photons walked without bands give it
/// again (the bands take nothing from the random stream).
#[test]
fn exit_bands_sum_to_the_exitance() {
    let banded = walked(coarse(1.3), 7, 3000);
    let plain = walked(WalkSpec { views: 1, ..coarse(1.3) }, 7, 3000);
    assert_eq!(banded.spec().views, 8);
    for (a, b) in banded.mass().iter().zip(plain.mass()) {
        assert!((a - b).abs() <= 1e-6 * b.max(1e-3), "{a} vs {b}");
    }
    for u in [0.0, 0.4, 1.2] {
        assert!((banded.rd_total(u) / plain.rd_total(u) - 1.0).abs() < 1e-5);
    }
}

/// Averaged over the projected solid angle (uniform in `mu^2`), what the cameras of
/// every direction record is the exitance, up to what the linear continuation of the
/// end intervals to `mu^2 = 0` and `1` adds: exactly `(m_last - m_before) / (8 views)`
/// at the normal's end and `-(m_1 - m_0) / (8 views)` at the grazing one (between band
/// centres the interpolant's integral telescopes to the bands' mean).
#[test]
fn every_direction_together_is_the_exitance() {
    let t = walked(coarse(1.3), 11, 3000);
    let views = t.spec().views;
    // Trapezoids on a grid through every band centre and edge: exact for the piecewise
    // linear interpolant.
    let steps = 16 * views;
    let mut sum = alloc::vec![0.0f64; t.mass().len()];
    for i in 0..=steps {
        let mu2 = i as f64 / steps as f64;
        let weight = if i == 0 || i == steps { 0.5 } else { 1.0 } / steps as f64;
        let seen = t.toward(libm::sqrt(mu2).max(1e-9)).unwrap();
        assert_eq!(seen.exit(), Exit::Toward(libm::sqrt(mu2).max(1e-9)));
        for (s, m) in sum.iter_mut().zip(seen.mass()) {
            *s += weight * f64::from(*m);
        }
    }
    let row = t.spec().bins + 1;
    let node_len = views * row;
    let mut checked = 0;
    for (i, (s, m)) in sum.iter().zip(t.mass()).enumerate() {
        // This bin's band values (each band holding `1 / views` of the projected solid
        // angle reads `views` times its share).
        let (node, bin) = (i / row, i % row);
        let band = |v: usize| views as f64 * f64::from(t.view_mass()[node * node_len + v * row + bin]);
        let (top, bottom) = (1.5 * band(views - 1) - 0.5 * band(views - 2), 1.5 * band(0) - 0.5 * band(1));
        if top < 0.0 || bottom < 0.0 {
            continue; // an end clamped at zero (a sparse bin): no longer linear there
        }
        checked += 1;
        let ends = (band(views - 1) - band(views - 2) - (band(1) - band(0))) / (8.0 * views as f64);
        let want = f64::from(*m) + ends;
        let tolerance = 2e-6 * f64::from(*m).max(1e-4) + 1e-6 * ends.abs();
        assert!((s - want).abs() <= tolerance, "{s} vs {want} ({m} + {ends})");
    }
    assert!(checked > t.mass().len() / 2, "{checked} of {} bins checked", t.mass().len());
    assert!(t.toward(0.0).is_none() && t.toward(1.5).is_none() && t.toward(f64::NAN).is_none());
    let derived = t.toward(0.9).unwrap();
    assert!(derived.toward(0.9).is_none(), "a derived table has no bands left");
    // It round-trips through the format with what it measures.
    let back = McTable::parse(&derived.to_bytes()).unwrap();
    assert_eq!(back.exit(), Exit::Toward(0.9));
    assert_eq!(back.mass(), derived.mass());
}

/// Normalised transfer of the line response toward the bands `mu^2 > mu2_min` at
/// `omegas` (rad/mm), by a walk of its own: real absorption (the photon's weight falls
/// by `alpha'` per scattering event, MCML's implicit capture) instead of the tables'
/// white scaling, the line response read from each escape's `x` (the line along `y`)
/// and transformed per escape, no radial bins, no interpolation.
fn direct_walk(
    sigma_a: f64,
    sigma_s_prime: f64,
    eta: f64,
    mu2_min: f64,
    omegas: &[f64],
    photons: u64,
) -> Vec<f64> {
    let mut rng = XorShift::new(0xd1ec7);
    let sigma_t = sigma_a + sigma_s_prime;
    let albedo = sigma_s_prime / sigma_t;
    let mut sums = alloc::vec![0.0f64; omegas.len() + 1];
    for _ in 0..photons {
        let (mut x, mut z) = (0.0f64, 0.0f64);
        let [mut dx, mut dy, mut dz] = [0.0, 0.0, 1.0];
        let mut w = 1.0f64;
        while w > 1e-6 {
            let s = -libm::log(1.0 - rng.uniform()) / sigma_t;
            if dz < 0.0 && z + s * dz <= 0.0 {
                x += -z / dz * dx;
                z = 0.0;
                let r = fresnel_internal(-dz, eta);
                let mu2_out = 1.0 - eta * eta * (1.0 - dz * dz);
                if r < 1.0 && mu2_out >= mu2_min {
                    let out = w * (1.0 - r);
                    sums[0] += out;
                    for (sum, omega) in sums[1..].iter_mut().zip(omegas) {
                        *sum += out * libm::cos(omega * x);
                    }
                }
                w *= r;
                dz = -dz;
            } else {
                x += s * dx;
                z += s * dz;
                w *= albedo;
                [dx, dy, dz] = isotropic(&mut rng);
            }
            let _ = dy;
        }
    }
    sums[1..].iter().map(|s| s / sums[0]).collect()
}

/// Skin1 red (`sigma_a` 0.032, `sigma_s'` 0.74 per mm) index-matched: the first four
/// harmonics of the default stripes (8 lit of 40 pixels) as another lab's own Monte
/// Carlo found them (with the independent path tracer's captures): 0.631 0.337 0.166 0.062 for the exitance, 0.640 0.369
/// 0.202 0.083 toward a camera on the normal; each is the stripe box's own harmonic
/// (`sin(pi n w / P) / (pi n w / P)`) times the medium's normalised transfer. The
/// stripe frequency is not stated there: it is read off the exitance's first harmonic,
/// and everything else must follow. Our walk (tabulated, then derived toward the band
/// nearest the normal) and a direct walk of the same band agree with each other and
/// with those figures.
#[test]
fn toward_the_camera_matches_an_independent_monte_carlo() {
    let (sigma_a, sigma_s_prime) = (0.032, 0.74);
    let table: &'static McTable =
        alloc::boxed::Box::leak(alloc::boxed::Box::new(walked(coarse(1.0), 5, 120_000)));
    let all = Medium::from_coefficients_in(Model::MonteCarlo(table), sigma_a, sigma_s_prime, 1.0).unwrap();
    // The stripe box's harmonics, 1 for a sharp profile.
    let stripes = crate::StripePattern::default();
    let box_n = |n: usize| {
        let x =
            core::f64::consts::PI * n as f64 * f64::from(stripes.width_px()) / f64::from(stripes.period_px());
        libm::sin(x) / x
    };
    // The frequency with box_1 tau(omega) = 0.631 (tau falls with omega), by bisection.
    let (mut lo, mut hi) = (0.01, 5.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if box_n(1) * all.transfer_ratio(mid) > 0.631 { lo = mid } else { hi = mid }
    }
    let omega = 0.5 * (lo + hi);
    let omegas: Vec<f64> = (1..=4).map(|n| omega * n as f64).collect();
    let views = table.spec().views as f64;
    let band_centre = libm::sqrt(1.0 - 0.5 / views);
    let seen: &'static McTable =
        alloc::boxed::Box::leak(alloc::boxed::Box::new(table.toward(band_centre).unwrap()));
    let toward = Medium::from_coefficients_in(Model::MonteCarlo(seen), sigma_a, sigma_s_prime, 1.0).unwrap();
    let harmonic = |m: &Medium, n: usize| box_n(n + 1) * m.transfer_ratio(omegas[n]);
    let exitance: Vec<f64> = (0..4).map(|n| harmonic(&all, n)).collect();
    let radiance: Vec<f64> = (0..4).map(|n| harmonic(&toward, n)).collect();
    let direct: Vec<f64> = direct_walk(sigma_a, sigma_s_prime, 1.0, 1.0 - 1.0 / views, &omegas, 60_000)
        .iter()
        .enumerate()
        .map(|(n, t)| box_n(n + 1) * t)
        .collect();
    std::println!(
        "Skin1 red, eta 1: omega {omega:.3}/mm; exitance {exitance:.3?}; toward the normal {radiance:.3?}; direct walk {direct:.3?}"
    );
    for (n, ((e, r), d)) in exitance.iter().zip(&radiance).zip(&direct).enumerate() {
        let their_e = [0.631, 0.337, 0.166, 0.062][n];
        let their_r = [0.640, 0.369, 0.202, 0.083][n];
        assert!((e - their_e).abs() < 0.005, "harmonic {}: exitance {e:.3} vs {their_e}", n + 1);
        assert!((r - their_r).abs() < 0.01, "harmonic {}: toward the normal {r:.3} vs {their_r}", n + 1);
        assert!((r - d).abs() < 0.012, "harmonic {}: tabulated {r:.3} vs direct {d:.3}", n + 1);
        assert!(r > e, "harmonic {}: a camera sees a sharper profile than the exitance", n + 1);
    }
}

/// A `dipolar-mc-table/1` file (no exit bands, written before them) still reads, as
/// the exitance it holds; it cannot say what a camera sees.
#[test]
fn version_1_files_still_read() {
    let t = walked(WalkSpec { views: 1, ..coarse(1.3) }, 3, 500);
    let s = t.spec();
    let mut v1: Vec<u8> = format::MAGIC.to_vec();
    v1.extend_from_slice(&1u32.to_le_bytes());
    v1.extend_from_slice(&(s.u_nodes as u32).to_le_bytes());
    v1.extend_from_slice(&(s.bins as u32).to_le_bytes());
    for v in [s.eta, 0.0, s.u_max, s.rho_min, s.rho_max, s.max_path] {
        v1.extend_from_slice(&v.to_le_bytes());
    }
    v1.extend_from_slice(&t.photons().to_le_bytes());
    v1.extend_from_slice(&t.seed().to_le_bytes());
    for v in t.mass().iter().chain(t.total_std_errs()) {
        v1.extend_from_slice(&v.to_le_bytes());
    }
    let sum =
        v1.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3));
    v1.extend_from_slice(&sum.to_le_bytes());
    let back = McTable::parse(&v1).unwrap();
    assert_eq!(back.mass(), t.mass());
    assert_eq!(back.exit(), Exit::AllDirections);
    assert!(back.toward(1.0).is_none());
    assert_eq!(back.spec(), t.spec());
}

/// The shipped table toward any angle, ends continued linearly included, still has
/// totals that fall with `u` (what inverting `rd` to an albedo relies on).
#[test]
fn toward_every_angle_the_totals_still_fall() {
    let t = McTable::parse(crate::transport::SHIPPED_MC_TABLE).unwrap();
    for mu2 in [1e-6, 0.01, 0.03, 0.0625, 0.5, 0.9375, 0.97, 0.99, 1.0] {
        assert!(t.toward(libm::sqrt(mu2)).unwrap().totals_fall(), "cos^2 {mu2}");
    }
}
