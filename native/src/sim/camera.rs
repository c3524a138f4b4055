//! Camera formation: from radiance on the sensor to the frame the camera delivers, for
//! one exposure (docs/method.md section 4).
//!
//! Values are fractions of full scale. The signal is `radiance x exposure x
//! exposure_gain` of the full well, on top of the camera's black level (always there:
//! it is part of the camera, and the capture manifest records it). The scene's effects
//! add, only when declared:
//! - `noise`: shot noise (Poisson in electrons, exact below 30 expected electrons,
//!   Gaussian above), read noise (Gaussian, `read_noise` of full scale), and
//!   quantisation to `bit_depth` bits;
//! - `saturation`: clipping at full scale (the full well), which makes HDR bracketing
//!   matter. Without it nothing clips, so values above 1 stay above 1.

use crate::scene::{Camera, Effects};
use dipolar_core::rng::XorShift;
use std::sync::atomic::{AtomicU64, Ordering};

/// Work done per effect.
#[derive(Debug, Default)]
pub struct Counters {
    /// Random draws for shot and read noise.
    pub noise_draws: AtomicU64,
    /// Pixels clipped at full scale.
    pub clipped: AtomicU64,
}

/// One frame of `radiance` (row-major) at `exposure`, noise drawn from `seed`.
pub fn expose(
    radiance: &[f64],
    exposure: f64,
    camera: &Camera,
    effects: &Effects,
    seed: u64,
    counters: &Counters,
) -> Vec<f32> {
    let well = camera.full_well_e;
    let levels = f64::from((1u32 << camera.bit_depth) - 1);
    let mut rng = XorShift::new(seed);
    let mut draws = 0u64;
    let mut clipped = 0u64;
    let frame = radiance
        .iter()
        .map(|&l| {
            let mut electrons = (l.max(0.0) * exposure * camera.exposure_gain * well).max(0.0);
            if effects.noise {
                electrons = poisson(&mut rng, electrons) + camera.read_noise * well * rng.gaussian();
                draws += 2;
            }
            let mut v = camera.black_level + electrons / well;
            if effects.saturation && v > 1.0 {
                v = 1.0;
                clipped += 1;
            }
            if effects.noise {
                // The ADC: codes 0 ..= 2^bits - 1 (negative readings clamp at 0).
                v = (v * levels).round().clamp(0.0, if effects.saturation { levels } else { f64::INFINITY })
                    / levels;
            }
            v as f32
        })
        .collect();
    counters.noise_draws.fetch_add(draws, Ordering::Relaxed);
    counters.clipped.fetch_add(clipped, Ordering::Relaxed);
    frame
}

/// A Poisson draw of mean `mean`: exact (Knuth) below 30, Gaussian above, where the
/// two agree to well under the read noise of any real camera.
fn poisson(rng: &mut XorShift, mean: f64) -> f64 {
    if mean <= 0.0 {
        return 0.0;
    }
    if mean < 30.0 {
        let limit = (-mean).exp();
        let (mut k, mut p) = (0.0, 1.0);
        loop {
            p *= rng.uniform();
            if p <= limit {
                return k;
            }
            k += 1.0;
        }
    }
    (mean + mean.sqrt() * rng.gaussian()).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene;
    use std::path::Path;

    fn camera(extra: &str) -> Camera {
        let text = format!(
            "format = \"dipolar-scene/1\"\n[head]\nmesh = \"builtin\"\n[skin]\npreset = \"female\"\n\
             [camera]\nresolution = [8, 8]\nfov_deg = 20.0\nposition_mm = [0.0, 0.0, 600.0]\nlook_at_mm = [0.0, 0.0, 0.0]\n{extra}\n\
             [projector]\nresolution = [8, 8]\nfov_deg = 20.0\nposition_mm = [0.0, 0.0, 600.0]\nlook_at_mm = [0.0, 0.0, 0.0]\n"
        );
        scene::parse(&text, Path::new("c.toml")).unwrap().scene.camera
    }

    fn effects(noise: bool, saturation: bool) -> Effects {
        Effects { noise, saturation, ..Effects::default() }
    }

    #[test]
    fn without_effects_the_camera_is_linear_and_never_clips() {
        let cam = camera("black_level = 0.02\nexposure_gain = 0.5");
        let counters = Counters::default();
        let radiance = [0.0, 0.5, 1.0, 3.0];
        let frame = expose(&radiance, 2.0, &cam, &effects(false, false), 1, &counters);
        for (l, v) in radiance.iter().zip(&frame) {
            assert!((f64::from(*v) - (0.02 + l * 2.0 * 0.5)).abs() < 1e-6);
        }
        assert!(frame[3] > 1.0, "no saturation declared: no clipping");
        assert_eq!(counters.noise_draws.load(Ordering::Relaxed), 0);
        assert_eq!(counters.clipped.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn saturation_clips_at_full_scale_and_bracketing_recovers_it() {
        let cam = camera("");
        let counters = Counters::default();
        let radiance = [0.2, 1.0, 2.0];
        let long = expose(&radiance, 1.0, &cam, &effects(false, true), 1, &counters);
        let short = expose(&radiance, 0.25, &cam, &effects(false, true), 1, &counters);
        assert_eq!(long[2], 1.0, "2 x 0.8 of full scale clips");
        assert!(
            short[2] < 1.0 && (f64::from(short[2]) - 2.0 * 0.25 * 0.8).abs() < 1e-6,
            "the short exposure keeps it"
        );
        assert_eq!(counters.clipped.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn noise_has_the_right_statistics_and_quantises() {
        let cam = camera("bit_depth = 12\nread_noise = 0.001\nfull_well_e = 10000.0");
        let counters = Counters::default();
        let radiance = vec![0.5; 20_000];
        let frame = expose(&radiance, 1.0, &cam, &effects(true, true), 7, &counters);
        let n = frame.len() as f64;
        let mean = frame.iter().map(|v| f64::from(*v)).sum::<f64>() / n;
        let var = frame.iter().map(|v| (f64::from(*v) - mean).powi(2)).sum::<f64>() / n;
        // 0.4 of a 10000 e- well: 4000 e-, shot sigma 63 e- = 0.0063; read 0.001; quantisation 1/4095/sqrt(12).
        let expected = (4000.0 / 1e8) + 1e-6 + (1.0 / 4095.0f64).powi(2) / 12.0;
        assert!((mean - 0.4).abs() < 2e-4, "{mean}");
        assert!((var / expected - 1.0).abs() < 0.05, "variance {var} vs {expected}");
        assert!(
            frame.iter().all(|v| ((f64::from(*v) * 4095.0) - (f64::from(*v) * 4095.0).round()).abs() < 1e-3)
        );
        assert_eq!(counters.noise_draws.load(Ordering::Relaxed), 40_000);
        // Reproducible from the seed.
        assert_eq!(frame, expose(&radiance, 1.0, &cam, &effects(true, true), 7, &Counters::default()));
    }

    #[test]
    fn dim_pixels_get_exact_poisson_counts() {
        let mut rng = XorShift::new(3);
        let draws: Vec<f64> = (0..50_000).map(|_| poisson(&mut rng, 2.5)).collect();
        let mean = draws.iter().sum::<f64>() / 5e4;
        let var = draws.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 5e4;
        assert!((mean - 2.5).abs() < 0.03 && (var - 2.5).abs() < 0.08, "{mean} {var}");
        assert!(draws.iter().all(|v| v.fract() == 0.0 && *v >= 0.0));
    }
}
