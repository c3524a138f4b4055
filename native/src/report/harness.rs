//! Synthetic cases with ground truth, and timing of fits over them.

use dipolar_core::rng::XorShift;
use dipolar_core::synth::synthesize_profile;
use dipolar_core::{Channel, FitOptions, Medium, ProfileInput, ScatterTable, StripePattern, fit_profile};
use rayon::prelude::*;
use std::time::Instant;

/// One pixel and channel with a known medium.
pub struct Case {
    pub channel: Channel,
    pub truth: Medium,
    /// Noise-free readings.
    pub clean: Vec<f64>,
    pub column: f64,
}

/// Per-channel ranges spanning the Table 2 regions and Jensen's skins: (rd, ld mm).
const RANGES: [((f64, f64), (f64, f64)); 3] =
    [((0.14, 0.62), (0.65, 4.8)), ((0.075, 0.43), (0.61, 1.7)), ((0.06, 0.34), (0.61, 1.09))];

/// `n` cases, channels in turn, rd and ld uniform in each channel's range, random
/// phase; readings by real-space quadrature (independent of the tables).
pub fn make_cases(n: usize, stripes: StripePattern, pitch_mm: f64, seed: u64) -> Vec<Case> {
    let mut rng = XorShift::new(seed);
    let draws: Vec<(usize, f64, f64, f64)> = (0..n)
        .map(|i| {
            let c = i % 3;
            let ((r0, r1), (l0, l1)) = RANGES[c];
            let (rd, ld) = (r0 + (r1 - r0) * rng.uniform(), l0 + (l1 - l0) * rng.uniform());
            (c, rd, ld, f64::from(stripes.period_px()) * rng.uniform())
        })
        .collect();
    draws
        .into_par_iter()
        .map(|(c, rd, ld, column)| {
            let truth = Medium::from_rd_ld(rd, ld, 1.3).expect("ranges are valid media");
            let clean = synthesize_profile(&truth, &stripes, column, pitch_mm).expect("valid geometry");
            Case { channel: [Channel::R, Channel::G, Channel::B][c], truth, clean, column }
        })
        .collect()
}

/// How a set of cases is perturbed and fitted.
#[derive(Clone, Copy)]
pub struct Config {
    /// Gaussian noise, standard deviation relative to each profile's peak reading.
    pub noise_of_peak: f64,
    /// Gaussian noise, standard deviation relative to the fully lit reading (`Rd`):
    /// the same absolute noise whatever the stripe width.
    pub noise_of_full: f64,
    /// Constant indirect light, relative to the mean reading.
    pub indirect: f64,
    /// Whether the fit is told the column.
    pub column_known: bool,
    pub options: FitOptions,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            noise_of_peak: 0.0,
            noise_of_full: 0.0,
            indirect: 0.0,
            column_known: true,
            options: FitOptions::default(),
        }
    }
}

/// Errors and time of one configuration.
pub struct Outcome {
    /// Median relative error of ld, sigma_a, sigma_s'.
    pub median: [f64; 3],
    /// 95th percentile of the same.
    pub p95: [f64; 3],
    /// Fitting time per profile (one channel of one pixel), one thread.
    pub seconds_per_profile: f64,
    /// Cases without an estimate.
    pub failures: usize,
}

impl Outcome {
    /// Seconds to fit one megapixel of three channels on one core.
    pub fn seconds_per_megapixel(&self) -> f64 {
        self.seconds_per_profile * 3e6
    }
}

/// Fits every case with `config` against `tables` (indexed by channel); only the
/// fitting is timed, on the calling thread, best of `repeats`.
pub fn evaluate(
    tables: &[ScatterTable; 3],
    cases: &[Case],
    config: Config,
    seed: u64,
    repeats: usize,
) -> Outcome {
    let mut rng = XorShift::new(seed);
    let inputs: Vec<(usize, Vec<f64>)> = cases
        .iter()
        .map(|case| {
            let p = case.clean.len() as f64;
            let peak = case.clean.iter().cloned().fold(0.0, f64::max);
            let mean = case.clean.iter().sum::<f64>() / p;
            let full = case.truth.rd();
            let noisy = case
                .clean
                .iter()
                .map(|v| {
                    v + config.indirect * mean
                        + rng.gaussian() * (config.noise_of_peak * peak + config.noise_of_full * full)
                })
                .collect();
            (case.channel as usize, noisy)
        })
        .collect();
    let pitch_mm = 0.3;
    let mut best = f64::INFINITY;
    let mut fits = Vec::new();
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        fits = cases
            .iter()
            .zip(&inputs)
            .map(|(case, (c, profile))| {
                let input = ProfileInput {
                    pixel: dipolar_core::camera::pixel_area::PixelFootprint::POINT,
                    rd: case.truth.rd(),
                    pitch_mm,
                    profile,
                    column_px: config.column_known.then_some(case.column),
                    blur_px: 0.0,
                };
                fit_profile(&tables[*c], &input, &config.options).expect("lengths match")
            })
            .collect();
        best = best.min(start.elapsed().as_secs_f64());
    }
    let results = cases
        .iter()
        .zip(&fits)
        .map(|(case, fit)| (&case.truth, fit.estimate.map(|e| [e.ld_mm, e.sigma_a, e.sigma_s_prime])));
    summarise(results, best / cases.len().max(1) as f64)
}

/// Median and 95th percentile of the relative errors of estimated `[ld, sigma_a,
/// sigma_s']` against each truth (`None`: no estimate, counted as a failure).
pub fn summarise<'a>(
    results: impl IntoIterator<Item = (&'a Medium, Option<[f64; 3]>)>,
    seconds_per_profile: f64,
) -> Outcome {
    let mut errors = [Vec::new(), Vec::new(), Vec::new()];
    let mut failures = 0;
    for (truth, estimate) in results {
        match estimate {
            Some(e) => {
                let want = [truth.ld_mm(), truth.sigma_a(), truth.sigma_s_prime()];
                for q in 0..3 {
                    errors[q].push((e[q] - want[q]).abs() / want[q]);
                }
            }
            None => failures += 1,
        }
    }
    let quantile = |v: &mut Vec<f64>, q: f64| {
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q).round() as usize]
    };
    let mut median = [0.0; 3];
    let mut p95 = [0.0; 3];
    for i in 0..3 {
        median[i] = quantile(&mut errors[i], 0.5);
        p95[i] = quantile(&mut errors[i], 0.95);
    }
    Outcome { median, p95, seconds_per_profile, failures }
}
