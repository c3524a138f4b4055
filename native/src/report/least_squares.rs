//! Report section: the lookup table against a per-pixel nonlinear least-squares fit of
//! the same model (Levenberg-Marquardt, the `levenberg-marquardt` crate: a port of
//! MINPACK's `lmder`), the alternative the paper rejected as slower.
//!
//! Parameters `x = (ln ld_mm, s, b)`: readings `y_k ~ s m_k(ld) + b`, where `m_k` is the
//! dipole's stripe profile for the pixel's known `rd`, column and pitch, from the exact
//! transfer with as many harmonics as the tables hold (`synth::profile_from_transfer`).
//! The scale and offset enter linearly (analytic Jacobian columns); `ln ld` by a central
//! difference. Start: the middle of the channel's table range, `s = 1`, `b = 0`.

use super::harness::{Case, Config, Outcome, evaluate, summarise};
use super::{Report, pct};
use dipolar_core::rng::XorShift;
use dipolar_core::synth::profile_from_transfer;
use dipolar_core::{Medium, ScatterTable, StripePattern};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DVector, Dyn, OMatrix, Owned, U3, Vector3};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::time::Instant;

struct Profile<'a> {
    readings: &'a [f64],
    rd: f64,
    column: f64,
    pitch_mm: f64,
    stripes: StripePattern,
    harmonics: usize,
    x: Vector3<f64>,
}

impl Profile<'_> {
    /// The model's readings for `ln ld`, unit scale, no offset (`None` if no medium).
    fn model(&self, ln_ld: f64) -> Option<Vec<f64>> {
        let m = Medium::from_rd_ld(self.rd, ln_ld.exp(), 1.3).ok()?;
        let p = f64::from(self.stripes.period_px());
        let mut out = vec![0.0; self.readings.len()];
        let pitch = self.pitch_mm;
        profile_from_transfer(
            &self.stripes,
            self.column,
            self.harmonics,
            |n| m.line_transfer(2.0 * PI * n as f64 / (p * pitch)),
            &mut out,
        );
        Some(out)
    }
}

impl LeastSquaresProblem<f64, Dyn, U3> for Profile<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U3>;
    type ParameterStorage = Owned<f64, U3>;

    fn set_params(&mut self, x: &Vector3<f64>) {
        self.x = *x;
    }
    fn params(&self) -> Vector3<f64> {
        self.x
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        let m = self.model(self.x[0])?;
        Some(DVector::from_iterator(
            m.len(),
            m.iter().zip(self.readings).map(|(m, y)| self.x[1] * m + self.x[2] - y),
        ))
    }
    fn jacobian(&self) -> Option<OMatrix<f64, Dyn, U3>> {
        let h = 1e-5;
        let (m, up, down) = (self.model(self.x[0])?, self.model(self.x[0] + h)?, self.model(self.x[0] - h)?);
        let mut j = OMatrix::<f64, Dyn, U3>::zeros(m.len());
        for k in 0..m.len() {
            j[(k, 0)] = self.x[1] * (up[k] - down[k]) / (2.0 * h);
            j[(k, 1)] = m[k];
            j[(k, 2)] = 1.0;
        }
        Some(j)
    }
}

/// Fits every case by Levenberg-Marquardt on the calling thread; errors as the table's.
fn fit_all(cases: &[Case], tables: &[ScatterTable; 3], noise_of_peak: f64, seed: u64) -> (Outcome, f64) {
    let mut rng = XorShift::new(seed);
    let pitch_mm = 0.3;
    let inputs: Vec<Vec<f64>> = cases
        .iter()
        .map(|c| {
            let peak = c.clean.iter().cloned().fold(0.0, f64::max);
            c.clean.iter().map(|v| v + rng.gaussian() * noise_of_peak * peak).collect()
        })
        .collect();
    let start = Instant::now();
    let mut iterations = 0usize;
    let estimates: Vec<Option<[f64; 3]>> = cases
        .iter()
        .zip(&inputs)
        .map(|(case, readings)| {
            let spec = tables[case.channel as usize].spec();
            let mid_px = (spec.ld_min_px * spec.ld_max_px).sqrt();
            let problem = Profile {
                readings,
                rd: case.truth.rd(),
                column: case.column,
                pitch_mm,
                stripes: spec.stripes,
                harmonics: spec.harmonics,
                x: Vector3::new((mid_px * pitch_mm).ln(), 1.0, 0.0),
            };
            let (solved, report) = LevenbergMarquardt::new().minimize(problem);
            iterations += report.number_of_evaluations;
            let ld = solved.x[0].exp();
            match Medium::from_rd_ld(case.truth.rd(), ld, 1.3) {
                Ok(m) if report.termination.was_successful() && ld.is_finite() => {
                    Some([m.ld_mm(), m.sigma_a(), m.sigma_s_prime()])
                }
                _ => None,
            }
        })
        .collect();
    let seconds_per_profile = start.elapsed().as_secs_f64() / cases.len().max(1) as f64;
    let outcome = summarise(cases.iter().map(|c| &c.truth).zip(estimates), seconds_per_profile);
    (outcome, iterations as f64 / cases.len().max(1) as f64)
}

pub fn against_table(
    r: &mut Report,
    tables: &[ScatterTable; 3],
    cases: &[Case],
    seed: u64,
    quick: bool,
) -> anyhow::Result<()> {
    let cases = &cases[..cases.len().min(if quick { 12 } else { 90 })];
    let _ = writeln!(
        r.md,
        "\n## 2b. The table against per-pixel nonlinear least squares\n\n\
         The paper rejected fitting each pixel by nonlinear least squares as too slow. Here: \
         Levenberg-Marquardt (crate `levenberg-marquardt`, a port of MINPACK) on the same \
         dipole model, evaluated exactly from its transfer with the tables' {} harmonics; \
         parameters ln ld, scale and offset (the table's default fit has the same freedom); \
         `rd` and column known; started at the middle of the table's `ld` range. {} of the \
         cases above, one core.\n\n\
         | fit | noise of the peak | median ld | median sigma_a | p95 ld | failures | time per megapixel | model evaluations per fit |\n\
         |---|---|---|---|---|---|---|---|",
        tables[0].spec().harmonics,
        cases.len()
    );
    for noise in [0.0, 0.01] {
        let table = evaluate(tables, cases, Config { noise_of_peak: noise, ..Config::default() }, seed, 3);
        let (lm, evaluations) = fit_all(cases, tables, noise, seed);
        for (name, o, evals) in [
            ("lookup table (default)", &table, "-".to_string()),
            ("Levenberg-Marquardt", &lm, format!("{evaluations:.0}")),
        ] {
            let _ = writeln!(
                r.md,
                "| {name} | {} | {} | {} | {} | {} | {:.1} s | {evals} |",
                pct(noise),
                pct(o.median[0]),
                pct(o.median[1]),
                pct(o.p95[0]),
                o.failures,
                o.seconds_per_megapixel()
            );
        }
        let _ = writeln!(
            r.md,
            "| (ratio) | | | | | | Levenberg-Marquardt {:.0}x slower | |",
            lm.seconds_per_profile / table.seconds_per_profile
        );
    }
    Ok(())
}
