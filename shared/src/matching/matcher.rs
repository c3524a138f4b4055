//! The per-pixel search behind [`super::fit_profile`]: the table row interpolated by
//! `rd`, the model's DFT at the pixel's phase, the squared error (whole profile or
//! harmonic magnitudes, with a fixed or free offset), the search along `ld` and the
//! assembly of the result.

use super::{Estimate, FitFlags, FitOptions, ProfileFit, ProfileInput, TRUNCATION_LIMIT};
use crate::medium::Medium;
use crate::stripes::wrap;
use crate::synth::profile_from_transfer;
use crate::table::ScatterTable;
use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::PI;

/// A minimum found along the row.
#[derive(Debug, Clone, Copy)]
pub(super) struct Found {
    /// Continuous column coordinate of the minimum.
    pub(super) x: f64,
    /// Error at the grid minimum.
    pub(super) ssd: f64,
    /// Second difference of the error around the grid minimum (per column^2); 0 at an edge.
    pub(super) curvature: f64,
    /// Best scale of the model's harmonics (1 unless the offset is free).
    pub(super) scale: f64,
}

/// One stored harmonic's contribution to one DFT bin at this pixel's phase.
#[derive(Debug, Clone, Copy)]
struct Term {
    /// Index into `tau` (harmonic `n - 1`).
    harmonic: usize,
    /// DFT bin `j - 1`, `j = 1..=P/2`.
    bin: usize,
    re: f64,
    im: f64,
}

/// Per-pixel state of the search: row interpolation, phase factors, scratch buffers.
pub(super) struct Matcher<'t> {
    table: &'t ScatterTable,
    rows: (usize, usize, f64),
    terms: Vec<Term>,
    pub(super) column: f64,
    tau: Vec<f64>,
    /// Harmonics of `tau` above [`TAU_NEGLIGIBLE`] for the entry last loaded.
    active: usize,
    /// Entries of `tau` that may be non-zero (written by the last load).
    loaded: usize,
    /// `(cos, sin)(2 pi m / P)`, `m = 0..P`.
    twiddle: &'t [(f64, f64)],
    model: Vec<(f64, f64)>,
    data: Vec<(f64, f64)>,
    /// `|D_j|` of the data, `j = 1..=P/2`.
    data_magnitude: Vec<f64>,
    /// Harmonics compared by magnitude; 0 compares the whole profile.
    magnitudes: usize,
}

/// Below this, a harmonic's transfer changes no fit (readings are normalised to sum 1).
const TAU_NEGLIGIBLE: f64 = 1e-10;

impl<'t> Matcher<'t> {
    /// `magnitudes`: harmonics compared by magnitude, 0 for the whole profile.
    pub(super) fn new(
        table: &'t ScatterTable,
        rd: f64,
        column: f64,
        magnitudes: usize,
        flags: &mut FitFlags,
    ) -> Self {
        let spec = table.spec();
        let p = spec.stripes.period_px() as usize;
        let y = table.rd_coordinate(rd);
        let last = (spec.rd_steps - 1) as f64;
        if !(0.0..=last).contains(&y) {
            *flags |= FitFlags::RD_BEYOND_TABLE;
        }
        let y = y.clamp(0.0, last);
        let i0 = (libm::floor(y) as usize).min(spec.rd_steps - 2);
        let rows = (i0, i0 + 1, y - i0 as f64);
        // A harmonic n of the model, (P/2)(a_n/w) tau_n e^{i 2 pi n phi / P}, lands in DFT
        // bin n mod P and its conjugate in bin P - (n mod P); keep bins 1..=P/2.
        let bins = p / 2;
        let mut matcher = Self {
            table,
            rows,
            terms: Vec::with_capacity(2 * spec.harmonics),
            column,
            tau: vec![0.0; spec.harmonics],
            active: spec.harmonics,
            loaded: 0,
            twiddle: table.twiddle(),
            model: vec![(0.0, 0.0); bins],
            data: vec![(0.0, 0.0); bins],
            data_magnitude: vec![0.0; bins],
            magnitudes,
        };
        if magnitudes == 0 {
            matcher.set_column(column); // magnitudes need no phase factors
        }
        matcher
    }

    /// Rebuilds the phase factors for projector coordinate `column`.
    fn set_column(&mut self, column: f64) {
        let spec = self.table.spec();
        let p = spec.stripes.period_px() as usize;
        let w = f64::from(spec.stripes.width_px());
        let bins = p / 2;
        let phi = 0.5 * w - column;
        self.terms.clear();
        // e^{i 2 pi n phi / P} by rotation, one complex product per harmonic.
        let theta = 2.0 * PI * phi / p as f64;
        let (step_re, step_im) = (libm::cos(theta), libm::sin(theta));
        let (mut rot_re, mut rot_im) = (1.0, 0.0);
        for n in 1..=spec.harmonics {
            (rot_re, rot_im) = (rot_re * step_re - rot_im * step_im, rot_re * step_im + rot_im * step_re);
            let r = n % p;
            let c = self.table.box_weights()[n - 1];
            if r == 0 || c == 0.0 {
                continue; // a_n = 0 at multiples of P/gcd(P, w)
            }
            let (re, im) = (c * rot_re, c * rot_im);
            if r <= bins {
                self.terms.push(Term { harmonic: n - 1, bin: r - 1, re, im });
            }
            if p - r <= bins {
                self.terms.push(Term { harmonic: n - 1, bin: p - r - 1, re, im: -im });
            }
        }
        self.column = column;
    }

    /// Pattern search on the column at fixed `ld` column `x`: steps of 1/2, 1/4, ...
    /// 1/128 pixel, keeping whichever of the three candidates fits best.
    pub(super) fn refine_column(&mut self, x: f64, free_offset: bool) {
        let period = f64::from(self.table.spec().stripes.period_px());
        let mut centre = self.column;
        let mut best = self.ssd(x, free_offset);
        let mut step = 0.5;
        while step >= 1.0 / 128.0 {
            for candidate in [centre - step, centre + step] {
                self.set_column(candidate);
                let e = self.ssd(x, free_offset);
                if e < best {
                    best = e;
                    centre = candidate;
                }
            }
            step *= 0.5;
        }
        self.set_column(wrap(centre, period));
    }

    /// `tau` of continuous column `x`, interpolated linearly between rows and columns.
    pub(super) fn load_tau(&mut self, x: f64) {
        self.load_tau_upto(x, self.tau.len());
    }

    /// [`Self::load_tau`] for the first `count` harmonics only (the rest zero).
    fn load_tau_upto(&mut self, x: f64, count: usize) {
        let (i0, i1, f) = self.rows;
        let last = self.table.spec().ld_steps - 1;
        let j0 = (libm::floor(x).max(0.0) as usize).min(last);
        let j1 = (j0 + 1).min(last);
        let g = (x - j0 as f64).clamp(0.0, 1.0);
        let t = self.table;
        let (a0, b0) = (t.entry(i0, j0), t.entry(i1, j0));
        let lerp = |a: &[f32], b: &[f32], n: usize| f64::from(a[n]) + f * (f64::from(b[n]) - f64::from(a[n]));
        // tau_n falls monotonically with n: stop where it no longer matters.
        self.active = count.min(self.tau.len());
        if g == 0.0 {
            // On a grid column (every step of the search but the last): one column.
            for (n, o) in self.tau.iter_mut().enumerate().take(self.active) {
                *o = lerp(a0, b0, n);
                if *o < TAU_NEGLIGIBLE {
                    self.active = n;
                    break;
                }
            }
        } else {
            let (a1, b1) = (t.entry(i0, j1), t.entry(i1, j1));
            for (n, o) in self.tau.iter_mut().enumerate().take(self.active) {
                let (c0, c1) = (lerp(a0, b0, n), lerp(a1, b1, n));
                *o = c0 + g * (c1 - c0);
                if *o < TAU_NEGLIGIBLE {
                    self.active = n;
                    break;
                }
            }
        }
        // Zero what the previous load left beyond this one's reach.
        let (active, loaded) = (self.active, self.loaded);
        if loaded > active {
            self.tau[active..loaded].fill(0.0);
        }
        self.loaded = active;
    }

    /// DFT bins 1..=P/2 of the area-normalised readings.
    fn load_data(&mut self, raw: &[f64]) {
        let p = raw.len();
        let sum: f64 = raw.iter().sum();
        for (j, d) in self.data.iter_mut().enumerate() {
            let (mut re, mut im) = (0.0, 0.0);
            for (k, v) in raw.iter().enumerate() {
                let (c, s) = self.twiddle[(j + 1) * k % p];
                re += v * c;
                im -= v * s;
            }
            *d = (re / sum, im / sum);
        }
        for (m, d) in self.data_magnitude.iter_mut().zip(&self.data) {
            *m = libm::hypot(d.0, d.1);
        }
    }

    /// Sum of squared differences between the normalised data and column `x`
    /// (Parseval: `sum_k e_k^2 = (1/P) sum_j |E_j|^2`, bins j and P - j conjugate).
    fn ssd(&mut self, x: f64, free_offset: bool) -> f64 {
        self.ssd_and_scale(x, free_offset).0
    }

    /// [`Self::ssd`], and the scale of the model's harmonics: 1 with a fixed offset,
    /// else the least-squares `kappa = Re<M, D> / <M, M>` (the DC term then fits exactly).
    fn ssd_and_scale(&mut self, x: f64, free_offset: bool) -> (f64, f64) {
        if self.magnitudes > 0 {
            return self.magnitude_ssd_and_scale(x, free_offset);
        }
        self.load_tau(x);
        self.model.iter_mut().for_each(|m| *m = (0.0, 0.0));
        for t in &self.terms {
            if t.harmonic >= self.active {
                break; // terms are in harmonic order
            }
            let tau = self.tau[t.harmonic];
            let m = &mut self.model[t.bin];
            m.0 += tau * t.re;
            m.1 += tau * t.im;
        }
        let p = self.table.spec().stripes.period_px() as usize;
        let (mut dd, mut mm, mut md) = (0.0, 0.0, 0.0);
        for (j, (d, m)) in self.data.iter().zip(&self.model).enumerate() {
            let weight = if 2 * (j + 1) == p { 1.0 } else { 2.0 };
            dd += weight * (d.0 * d.0 + d.1 * d.1);
            mm += weight * (m.0 * m.0 + m.1 * m.1);
            md += weight * (m.0 * d.0 + m.1 * d.1);
        }
        Self::scaled_error(dd, mm, md, free_offset, p)
    }

    /// The error `|D - kappa M|^2 / P` from the sums `dd = |D|^2`, `mm = |M|^2`,
    /// `md = Re<M, D>`, with `kappa = 1` or (free offset) the least-squares scale.
    fn scaled_error(dd: f64, mm: f64, md: f64, free_offset: bool, p: usize) -> (f64, f64) {
        if free_offset && md <= 0.0 {
            // The model's harmonics point away from the data's: nothing is explained.
            return (dd / p as f64, 0.0);
        }
        let kappa = if free_offset && mm > 0.0 { md / mm } else { 1.0 };
        let s = dd - 2.0 * kappa * md + kappa * kappa * mm;
        if !s.is_finite() {
            return (f64::INFINITY, kappa);
        }
        (s.max(0.0) / p as f64, kappa)
    }

    /// The error on the magnitudes of the first `self.magnitudes` harmonics: model
    /// `|M_j| = |(P/2) a_j / w| tau_j`, aliasing neglected.
    fn magnitude_ssd_and_scale(&mut self, x: f64, free_offset: bool) -> (f64, f64) {
        let count = self.magnitudes;
        self.load_tau_upto(x, count);
        let p = self.table.spec().stripes.period_px() as usize;
        let weights = self.table.box_weights();
        let (mut dd, mut mm, mut md) = (0.0, 0.0, 0.0);
        let terms = weights.iter().zip(&self.tau).zip(&self.data_magnitude).take(count);
        for (j, ((box_weight, tau), &d)) in terms.enumerate() {
            let weight = if 2 * (j + 1) == p { 1.0 } else { 2.0 };
            let m = box_weight.abs() * tau;
            dd += weight * d * d;
            mm += weight * m * m;
            md += weight * m * d;
        }
        Self::scaled_error(dd, mm, md, free_offset, p)
    }

    /// Coarse pass every `coarse_step` columns, a full pass around the best, then a
    /// parabola through the grid minimum and its neighbours.
    pub(super) fn search(&mut self, raw: &[f64], options: &FitOptions, free_offset: bool) -> Found {
        self.load_data(raw);
        let n = self.table.spec().ld_steps;
        let step = options.coarse_step.clamp(1, n);
        let mut cache = vec![f64::NAN; n];
        let mut eval = |m: &mut Self, j: usize| {
            if cache[j].is_nan() {
                cache[j] = m.ssd(j as f64, free_offset);
            }
            cache[j]
        };
        let mut best = 0;
        let mut coarse: Vec<usize> = (0..n).step_by(step).collect();
        if coarse.last() != Some(&(n - 1)) {
            coarse.push(n - 1);
        }
        for &j in &coarse {
            if eval(self, j) < eval(self, best) {
                best = j;
            }
        }
        // The error is smooth along the row: narrow the bracket around the coarse
        // minimum by golden-section steps on the grid, then scan what is left.
        let (mut lo, mut hi) = (best.saturating_sub(step), (best + step).min(n - 1));
        while hi - lo > 3 {
            let d = ((hi - lo) as f64 * 0.381_966) as usize;
            let (m1, m2) = (lo + d.max(1), hi - d.max(1));
            if eval(self, m1) <= eval(self, m2) {
                hi = m2;
            } else {
                lo = m1;
            }
        }
        for j in lo..=hi {
            if eval(self, j) < eval(self, best) {
                best = j;
            }
        }
        let s0 = eval(self, best);
        if best == 0 || best == n - 1 {
            let scale = self.ssd_and_scale(best as f64, free_offset).1;
            return Found { x: best as f64, ssd: s0, curvature: 0.0, scale };
        }
        let (sm, sp) = (eval(self, best - 1), eval(self, best + 1));
        let curvature = sm - 2.0 * s0 + sp;
        let mut x = best as f64;
        if options.parabolic && curvature > 0.0 {
            x += (0.5 * (sm - sp) / curvature).clamp(-0.5, 0.5);
        }
        let (ssd, scale) = self.ssd_and_scale(x, free_offset);
        Found { x, ssd: ssd.min(s0), curvature, scale }
    }

    /// The area-normalised model profile (sum 1) at `found`, in real space.
    pub(super) fn model_profile(&mut self, found: &Found) -> Vec<f64> {
        self.load_tau(found.x);
        let spec = *self.table.spec();
        let mut out = vec![0.0; spec.stripes.period_px() as usize];
        let tau = &self.tau;
        profile_from_transfer(
            &spec.stripes,
            self.column,
            spec.harmonics,
            |n| if n == 0 { 1.0 } else { tau[n - 1] },
            &mut out,
        );
        let w = f64::from(spec.stripes.width_px());
        out.iter_mut().for_each(|v| *v /= w);
        out
    }

    pub(super) fn finish(
        &self,
        found: Found,
        input: &ProfileInput<'_>,
        indirect: f64,
        column: f64,
        mut flags: FitFlags,
    ) -> ProfileFit {
        let table = self.table;
        let spec = table.spec();
        let p = spec.stripes.period_px() as f64;
        let last = (spec.ld_steps - 1) as f64;
        if found.x <= 0.0 {
            flags |= FitFlags::LD_AT_TABLE_MIN;
        } else if found.x >= last {
            flags |= FitFlags::LD_AT_TABLE_MAX;
        }
        let ld_px = libm::exp(table.ln_ld_px(found.x));
        let (i0, i1, f) = self.rows;
        let u_row = table.row_medium(i0).0 + f * (table.row_medium(i1).0 - table.row_medium(i0).0);
        if table.truncation_bound(u_row, ld_px) > TRUNCATION_LIMIT {
            flags |= FitFlags::MODEL_TRUNCATED;
        }
        let ssd = found.ssd.max(0.0);
        let residual = libm::sqrt(ssd * p);
        // Least squares: var(x) = 2 s^2 / (d^2 SSD / dx^2), s^2 = SSD / (P - 2).
        let ld_rel_uncertainty = if found.curvature > 0.0 {
            let var = 2.0 * ssd / (p - 2.0).max(1.0) / found.curvature;
            (libm::sqrt(var) * table.ln_ld_step()).min(1.0)
        } else {
            flags |= FitFlags::FLAT_MINIMUM;
            1.0
        };
        let estimate = Medium::from_rd_ld_in(spec.model, input.rd, ld_px * input.pitch_mm, spec.eta)
            .ok()
            .map(|m| Estimate {
                sigma_a: m.sigma_a(),
                sigma_s_prime: m.sigma_s_prime(),
                ld_mm: m.ld_mm(),
                alpha_prime: m.alpha_prime(),
                rd: m.rd(),
            });
        let estimate = estimate.filter(|e| {
            [e.sigma_a, e.sigma_s_prime, e.ld_mm, e.alpha_prime, e.rd].iter().all(|v| v.is_finite())
        });
        if estimate.is_none() {
            flags |= FitFlags::NO_ESTIMATE;
        }
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        ProfileFit {
            estimate,
            indirect: finite(indirect),
            residual: finite(residual),
            ld_rel_uncertainty: if ld_rel_uncertainty.is_finite() { ld_rel_uncertainty } else { 1.0 },
            confidence: finite(libm::exp(-ld_rel_uncertainty / 0.05)),
            column_px: finite(column),
            flags,
        }
    }
}
