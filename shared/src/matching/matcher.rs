//! The per-pixel search behind [`super::fit_profile`]: the table row interpolated by
//! `rd`, the data's DFT and its projection at the pixel's phase, the squared error of a
//! candidate column (whole profile or harmonic magnitudes, with a fixed or free
//! offset), the search along `ld` and the assembly of the result.
//!
//! A grid column costs one dot product per row with the projected data plus the
//! table's stored quadratic forms (`table/forms.rs`); off the grid (the column
//! refinement, the paper's minimum method) [`exact`] builds the model's DFT itself.

use super::{Estimate, FitFlags, FitOptions, ProfileFit, ProfileInput, SearchStart, lanes};
use crate::camera::pixel_area::{self, PixelFootprint};
use crate::medium::Medium;
use crate::table::{ScatterTable, evaluate_form};
use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::PI;

mod dft;
mod exact;

use dft::{Dft, fold_mirror};

/// A minimum found along the row.
#[derive(Debug, Clone, Copy)]
pub(super) struct Found {
    /// Continuous column coordinate of the minimum.
    pub(super) x: f64,
    /// Error at the minimum (the parabola's vertex value, at most the grid minimum's).
    pub(super) ssd: f64,
    /// Second difference of the error around the grid minimum (per column^2); 0 at an edge.
    pub(super) curvature: f64,
    /// Best scale of the model's harmonics (1 unless the offset is free).
    pub(super) scale: f64,
}

/// Per-profile state of the search, its buffers reused from profile to profile.
pub(super) struct Matcher<'t> {
    table: &'t ScatterTable,
    rows: (usize, usize, f64),
    pub(super) column: f64,
    /// Harmonics compared by magnitude; 0 compares the whole profile.
    magnitudes: usize,
    /// DFT bins `j = 1..=P/2` of the area-normalised readings.
    data: Vec<(f64, f64)>,
    /// `|D_j|`, for the magnitude domain only.
    data_magnitude: Vec<f64>,
    /// `|D|^2` (bins weighted 2, the Nyquist bin 1).
    dd: f64,
    /// `sum |D_j|^2` over the compared magnitudes (weighted alike), for that domain.
    dd_magnitudes: f64,
    /// The readings' DFT.
    dft: Dft,
    /// `(cos, sin)(2 pi k phi)`, `k = 0..`: phase factors of aliases and stored forms.
    cos_k: Vec<f64>,
    sin_k: Vec<f64>,
    /// `g_n` with `Re <M, D> = sum_n tau_n g_n` at this phase and data.
    projection: Vec<f64>,
    /// `E_j = conj(D_j) e^{i 2 pi j phi / P}`, the projection's per-bin factor.
    rotated: Vec<(f64, f64)>,
    /// Per grid column at this row, data and phase: its sums and errors, valid where
    /// stamped with the current `stamp`.
    cache: Vec<Column>,
    stamp: u32,
    /// The off-grid model's state.
    exact: exact::Exact,
    /// The optics' transfer of harmonic `n` at index `n - 1` (all 1 when sharp).
    transfer: Vec<f64>,
    /// The optics' blur, projector pixels (0: sharp; the grid's stored forms then apply).
    blur_px: f64,
    /// The camera pixel's footprint (a point: the stored forms apply).
    pixel: PixelFootprint,
    /// Its transfer per harmonic (a buffer of [`Self::set_blur`]).
    pixel_transfer: Vec<f64>,
}

impl<'t> Matcher<'t> {
    /// Buffers for profiles against `table`.
    pub(super) fn new(table: &'t ScatterTable) -> Self {
        let spec = table.spec();
        let bins = spec.stripes.period_px() as usize / 2;
        let terms = table.aliases().terms();
        Self {
            table,
            rows: (0, 1, 0.0),
            column: 0.0,
            magnitudes: 0,
            data: vec![(0.0, 0.0); bins],
            data_magnitude: vec![0.0; bins],
            dd: 0.0,
            dd_magnitudes: 0.0,
            dft: Dft::new(spec.stripes.period_px() as usize, table.dft_rows()),
            cos_k: vec![0.0; terms],
            sin_k: vec![0.0; terms],
            projection: vec![0.0; spec.harmonics],
            rotated: vec![(0.0, 0.0); bins],
            cache: vec![Column::default(); spec.ld_steps],
            stamp: 0,
            exact: exact::Exact::new(spec.harmonics, bins),
            transfer: vec![1.0; spec.harmonics],
            blur_px: 0.0,
            pixel: PixelFootprint::POINT,
            pixel_transfer: vec![1.0; spec.harmonics],
        }
    }

    /// The optics' line spread for the next profile (Gaussian, `sigma_px` projector
    /// pixels) and the camera pixel's footprint (`pixel`): every model harmonic `n` is
    /// multiplied by their transfer. A blurred model is built harmonic by harmonic
    /// ([`exact`]): the stored forms hold the sharp point-sampled one.
    pub(super) fn set_blur(&mut self, sigma_px: f64, pixel: PixelFootprint) {
        if sigma_px == self.blur_px && pixel == self.pixel {
            return;
        }
        self.blur_px = sigma_px;
        self.pixel = pixel;
        let period = f64::from(self.table.spec().stripes.period_px());
        crate::camera::defocus::gaussian_transfers(sigma_px, period, &mut self.transfer);
        pixel_area::transfers(pixel, period, &mut self.pixel_transfer);
        for (t, p) in self.transfer.iter_mut().zip(&self.pixel_transfer) {
            *t *= p;
        }
        self.exact.invalidate();
        self.invalidate_sums();
    }

    /// Whether the model is blurred (and so built harmonic by harmonic).
    fn blurred(&self) -> bool {
        self.blur_px > 0.0 || self.pixel != PixelFootprint::POINT
    }

    /// Starts a profile: its row by `rd`, its readings, its projector coordinate
    /// `column`; `magnitudes`: harmonics compared by magnitude, 0 for the whole profile.
    pub(super) fn start(
        &mut self,
        rd: f64,
        raw: &[f64],
        column: f64,
        magnitudes: usize,
        flags: &mut FitFlags,
    ) {
        self.set_row(rd, flags);
        self.magnitudes = magnitudes;
        self.load_data(raw);
        self.set_column(column);
    }

    /// The two rows around `rd` and the weight between them.
    fn set_row(&mut self, rd: f64, flags: &mut FitFlags) {
        self.invalidate_sums();
        let spec = self.table.spec();
        let y = self.table.rd_coordinate(rd);
        let last = (spec.rd_steps - 1) as f64;
        if !(0.0..=last).contains(&y) {
            *flags |= FitFlags::RD_BEYOND_TABLE;
        }
        let y = y.clamp(0.0, last);
        let i0 = (libm::floor(y) as usize).min(spec.rd_steps - 2);
        self.rows = (i0, i0 + 1, y - i0 as f64);
    }

    /// The pixel's projector coordinate: phase factors and the data's projection.
    pub(super) fn set_column(&mut self, column: f64) {
        self.column = column;
        self.exact.invalidate();
        self.invalidate_sums();
        if self.magnitudes > 0 {
            return; // magnitudes need no phase
        }
        let spec = self.table.spec();
        let p = spec.stripes.period_px() as usize;
        let phi = 0.5 * f64::from(spec.stripes.width_px()) - column;
        // E_j = conj(D_j) z^j, z = e^{i 2 pi phi / P}: the powers by four interleaved
        // chains (one chain would wait on each product in turn).
        let theta = 2.0 * PI * phi / p as f64;
        let z = (libm::cos(theta), libm::sin(theta));
        let z2 = complex_mul(z, z);
        let z4 = complex_mul(z2, z2);
        let mut powers = [z, z2, complex_mul(z2, z), z4];
        for (es, ds) in self.rotated.chunks_mut(4).zip(self.data.chunks(4)) {
            for ((e, d), w) in es.iter_mut().zip(ds).zip(&mut powers) {
                *e = (d.0 * w.0 + d.1 * w.1, d.0 * w.1 - d.1 * w.0);
                *w = complex_mul(*w, z4);
            }
        }
        // s^k = e^{i 2 pi k phi} by rotation, s = z^P.
        let step = complex_pow(z, p);
        let mut power = (1.0, 0.0);
        for (c, s) in self.cos_k.iter_mut().zip(self.sin_k.iter_mut()) {
            (*c, *s) = power;
            power = complex_mul(power, step);
        }
        self.table.aliases().project(&self.rotated, &self.cos_k, &self.sin_k, &mut self.projection);
    }

    /// Marks every cached grid sum stale (the row, data or phase changed).
    fn invalidate_sums(&mut self) {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            // Wrapped: no entry may look current.
            self.cache.fill(Column::default());
            self.stamp = 1;
        }
    }

    /// DFT bins `j = 1..=P/2` of the area-normalised readings (tests).
    #[cfg(test)]
    pub(super) fn data_bins(&self) -> &[(f64, f64)] {
        &self.data
    }

    /// Replaces the readings (same pixel, same phase).
    pub(super) fn load(&mut self, raw: &[f64]) {
        self.load_data(raw);
        let column = self.column;
        self.set_column(column);
    }

    fn load_data(&mut self, raw: &[f64]) {
        let p = raw.len();
        let sum = lanes::sum(raw);
        self.dft.run(raw);
        self.dd = 0.0;
        let per_sum = 1.0 / sum;
        for (j, (d, pair)) in self.data.iter_mut().zip(self.dft.bins.chunks_exact(2)).enumerate() {
            *d = (pair[0] * per_sum, pair[1] * per_sum);
            self.dd += bin_weight(j, p) * (d.0 * d.0 + d.1 * d.1);
        }
        if self.magnitudes > 0 {
            for (m, d) in self.data_magnitude.iter_mut().zip(&self.data) {
                *m = libm::hypot(d.0, d.1);
            }
            let compared = self.data_magnitude.iter().take(self.magnitudes).enumerate();
            self.dd_magnitudes = compared.map(|(j, d)| bin_weight(j, p) * d * d).sum();
        }
    }

    /// `(|D|^2, |M|^2, Re <M, D>)` of grid column `j` in the compared domain (whole
    /// profile, or the first harmonics' magnitudes), computed once per row, data and
    /// phase.
    fn sums(&mut self, j: usize) -> (f64, f64, f64) {
        let dd = if self.magnitudes > 0 { self.dd_magnitudes } else { self.dd };
        let Column { sums: (mm, md), sums_stamp, .. } = self.cache[j];
        if sums_stamp == self.stamp {
            return (dd, mm, md);
        }
        let (mm, md) = if self.magnitudes > 0 {
            self.magnitude_sums(j as f64)
        } else if self.blurred() {
            self.exact_sums(j as f64)
        } else {
            self.grid_sums(j)
        };
        (self.cache[j].sums, self.cache[j].sums_stamp) = ((mm, md), self.stamp);
        (dd, mm, md)
    }

    /// `(|M|^2, Re <M, D>)` of grid column `j` (rows interpolated): the stored forms at
    /// this phase and one dot product with the projected data per row (table/forms.rs).
    pub(super) fn grid_sums(&self, j: usize) -> (f64, f64) {
        let (i0, i1, f) = self.rows;
        let t = self.table;
        // Harmonics below 1e-10 in both rows add nothing to Re <M, D>.
        let n = t.active(i0, j).max(t.active(i1, j));
        let g = &self.projection[..n];
        let (own0, cross0) = t.forms(i0, j);
        let (q0, md0) = (evaluate_form(own0, &self.cos_k), dot(&t.entry(i0, j)[..n], g));
        if f == 0.0 {
            return (q0, md0);
        }
        let (own1, _) = t.forms(i1, j);
        let (q1, md1) = (evaluate_form(own1, &self.cos_k), dot(&t.entry(i1, j)[..n], g));
        let cross = evaluate_form(cross0, &self.cos_k);
        let h = 1.0 - f;
        (h * h * q0 + 2.0 * f * h * cross + f * f * q1, h * md0 + f * md1)
    }

    /// Sum of squared differences between the normalised data and grid column `j`
    /// (Parseval: `sum_k e_k^2 = (1/P) sum_j |E_j|^2`, bins j and P - j conjugate), and
    /// the scale of the model's harmonics: 1 with a fixed offset, else the
    /// least-squares `kappa = Re<M, D> / <M, M>` (the DC term then fits exactly).
    /// Kept per column (the search compares a column's error several times).
    fn eval(&mut self, j: usize, free_offset: bool) -> (f64, f64) {
        let mode = usize::from(free_offset);
        let cached = self.cache[j];
        if cached.error_stamps[mode] == self.stamp {
            return cached.errors[mode];
        }
        let (dd, mm, md) = self.sums(j);
        let error = scaled_error(dd, mm, md, free_offset, self.table.spec().stripes.period_px() as usize);
        let column = &mut self.cache[j];
        (column.errors[mode], column.error_stamps[mode]) = (error, self.stamp);
        error
    }

    fn error(&mut self, j: usize, free_offset: bool) -> f64 {
        self.eval(j, free_offset).0
    }

    /// The magnitudes of the optics' and the pixel's transfer at harmonics `a` and `b`;
    /// `None` where either is too near a zero of the pixel's box to divide by.
    fn low_transfers(&self, a: usize, b: usize) -> Option<(f64, f64)> {
        let (ta, tb) = (libm::fabs(self.transfer[a]), libm::fabs(self.transfer[b]));
        (ta > 1e-3 && tb > 1e-3).then_some((ta, tb))
    }

    /// [`Self::ratio_column`] of the data: the search's start. `None` when the data's
    /// lower harmonic is empty or the pattern lacks two low harmonics.
    fn ratio_guess(&self) -> Option<f64> {
        let (a, b) = self.table.low_harmonics()?;
        // The table's ratio is the sharp model's: undo the blur's share of the data's.
        let (ta, tb) = self.low_transfers(a, b)?;
        self.ratio_column(magnitude(self.data[a]) / ta, magnitude(self.data[b]) / tb)
    }

    /// [`MatchDomain::HarmonicRatio`](super::MatchDomain::HarmonicRatio): the row of
    /// `rd`, then from two DFT bins the continuous column of the data's ratio and the
    /// scale `kappa = |D_a| / |M_a|` of the model there (the stripes' share of the light).
    pub(super) fn ratio_only(&mut self, rd: f64, raw: &[f64], flags: &mut FitFlags) -> Option<(f64, f64)> {
        self.set_row(rd, flags);
        let (a, b) = self.table.low_harmonics()?;
        let bins = self.data.len();
        let sum = lanes::sum(raw);
        // Readings k and P - k folded, as in the full DFT.
        let (mut da, mut db) = ((0.0, 0.0), (0.0, 0.0));
        let rows = self.table.dft_rows().chunks_exact(2 * bins);
        for (k, row) in rows.take(raw.len() / 2 + 1).enumerate() {
            let (even, odd) = fold_mirror(raw, k);
            da = (da.0 + even * row[2 * a], da.1 + odd * row[2 * a + 1]);
            db = (db.0 + even * row[2 * b], db.1 + odd * row[2 * b + 1]);
        }
        // The table's ratio is the sharp model's: undo the blur's share of the data's.
        let (ta, tb) = self.low_transfers(a, b)?;
        let (da, db) = (magnitude(da) / sum / ta, magnitude(db) / sum / tb);
        let x = self.ratio_column(da, db)?;
        // tau_a at (row, x), bilinear like every entry.
        let (i0, i1, f) = self.rows;
        let t = self.table;
        let j0 = (libm::floor(x) as usize).min(t.spec().ld_steps - 1);
        let j1 = (j0 + 1).min(t.spec().ld_steps - 1);
        let tau = |j: usize| {
            let (p, q) = (f64::from(t.entry(i0, j)[a]), f64::from(t.entry(i1, j)[a]));
            p + f * (q - p)
        };
        let tau_a = tau(j0) + (x - j0 as f64) * (tau(j1) - tau(j0));
        let model = t.box_weights()[a].abs() * tau_a;
        let kappa = if model > 0.0 { da / model } else { 0.0 };
        Some((x, if kappa.is_finite() { kappa } else { 0.0 }))
    }

    /// The continuous column where the model's ratio of the two lowest harmonics
    /// (`|c_b| tau_b / |c_a| tau_a`, rows interpolated, falling with `ld`) meets the
    /// data's `|D_b| / |D_a|`: offset and scale free, aliasing neglected. Clamped to the
    /// row; `None` when `|D_a|` is 0 or not finite.
    fn ratio_column(&self, da: f64, db: f64) -> Option<f64> {
        if !(da > 0.0 && da.is_finite() && db.is_finite()) {
            return None;
        }
        let target = db / da;
        let (i0, i1, f) = self.rows;
        let t = self.table;
        let ratio = |j: usize| {
            let (x, y) = (t.low_ratio(i0, j).unwrap_or(0.0), t.low_ratio(i1, j).unwrap_or(0.0));
            x + f * (y - x)
        };
        let (mut lo, mut hi) = (0, t.spec().ld_steps - 1);
        if ratio(lo) <= target {
            return Some(0.0);
        }
        if ratio(hi) > target {
            return Some(hi as f64);
        }
        // ratio(lo) > target >= ratio(hi).
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if ratio(mid) <= target {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let (r0, r1) = (ratio(lo), ratio(hi));
        Some(lo as f64 + ((r0 - target) / (r0 - r1)).clamp(0.0, 1.0))
    }

    /// From the grid column nearest `x`, steps downhill (1, 1, 2, 4, ... columns: the
    /// start is mostly within a column of the minimum) until the error rises again: a
    /// bracket `(lo, hi)` around a grid minimum. The neighbour on `x`'s side is tried
    /// first: when the minimum lies there, three sums find it and its parabola.
    fn walk_downhill(&mut self, x: f64, free_offset: bool) -> (usize, usize) {
        let last = self.table.spec().ld_steps - 1;
        let start = (libm::round(x).max(0.0) as usize).min(last);
        let e0 = self.error(start, free_offset);
        let mut lower =
            |j: Option<usize>| j.filter(|&j| j <= last).is_some_and(|j| self.error(j, free_offset) < e0);
        let (above, below) = (Some(start + 1), start.checked_sub(1));
        let (up, down) = if x < start as f64 {
            let down = lower(below);
            (!down && lower(above), down)
        } else {
            let up = lower(above);
            (up, !up && lower(below))
        };
        if !up && !down {
            return (start.saturating_sub(1), (start + 1).min(last));
        }
        let next_of = |j: usize, step: usize| if up { (j + step).min(last) } else { j.saturating_sub(step) };
        let (mut prev, mut cur, mut step) = (start, next_of(start, 1), 1);
        loop {
            let next = next_of(cur, step);
            if next == cur || self.error(next, free_offset) >= self.error(cur, free_offset) {
                return if up { (prev, next) } else { (next, prev) };
            }
            (prev, cur) = (cur, next);
            step *= 2;
        }
    }

    /// The grid minimum along the row, then a parabola through it and its neighbours.
    /// Start: `near` (a column known to be close), else as `options.start` says — the
    /// harmonic-ratio guess and a downhill walk, or a coarse pass every `coarse_step`
    /// columns; either way a golden-section narrowing on the grid and a scan of what is
    /// left.
    pub(super) fn search(&mut self, options: &FitOptions, free_offset: bool, near: Option<f64>) -> Found {
        let n = self.table.spec().ld_steps;
        let guess = match (near, options.start) {
            (Some(x), _) => Some(x),
            (None, SearchStart::HarmonicRatio) if self.magnitudes == 0 => self.ratio_guess(),
            _ => None,
        };
        let (mut lo, mut hi) = match guess {
            Some(x) => self.walk_downhill(x, free_offset),
            None => {
                let step = options.coarse_step.clamp(1, n);
                let mut best = 0;
                for j in (0..n).step_by(step).chain(core::iter::once(n - 1)) {
                    if self.error(j, free_offset) < self.error(best, free_offset) {
                        best = j;
                    }
                }
                (best.saturating_sub(step), (best + step).min(n - 1))
            }
        };
        // The error is smooth along the row: narrow the bracket by golden-section steps
        // on the grid, then scan what is left.
        while hi - lo > 3 {
            let d = ((hi - lo) as f64 * 0.381_966) as usize;
            let (m1, m2) = (lo + d.max(1), hi - d.max(1));
            if self.error(m1, free_offset) <= self.error(m2, free_offset) {
                hi = m2;
            } else {
                lo = m1;
            }
        }
        let mut best = lo;
        for j in lo..=hi {
            if self.error(j, free_offset) < self.error(best, free_offset) {
                best = j;
            }
        }
        let (s0, k0) = self.eval(best, free_offset);
        if best == 0 || best == n - 1 {
            return Found { x: best as f64, ssd: s0, curvature: 0.0, scale: k0 };
        }
        let (sm, km) = self.eval(best - 1, free_offset);
        let (sp, kp) = self.eval(best + 1, free_offset);
        let curvature = sm - 2.0 * s0 + sp;
        if !(options.parabolic && curvature > 0.0) {
            return Found { x: best as f64, ssd: s0, curvature, scale: k0 };
        }
        // The vertex, and the error and scale there on the parabolas through the three.
        let d = (0.5 * (sm - sp) / curvature).clamp(-0.5, 0.5);
        let on_parabola = |m: f64, o: f64, p: f64| o + 0.5 * d * (p - m) + 0.5 * d * d * (m - 2.0 * o + p);
        let ssd = on_parabola(sm, s0, sp).clamp(0.0, s0);
        Found { x: best as f64 + d, ssd, curvature, scale: on_parabola(km, k0, kp) }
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
        let (i0, _, f) = self.rows;
        if table.is_truncated(i0, f, found.x) {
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
        // The rows' `u` interpolated: one Newton step from the root.
        let u_start = table.u_near(i0, f);
        let estimate =
            Medium::from_rd_ld_near(spec.model, input.rd, ld_px * input.pitch_mm, spec.eta, Some(u_start))
                .ok()
                .map(|m| Estimate {
                    sigma_a: m.sigma_a(),
                    sigma_s_prime: m.sigma_s_prime(),
                    ld_mm: m.ld_mm(),
                    alpha_prime: m.alpha_prime(),
                    rd: input.rd, // what the medium was solved to reproduce (to rounding)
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
            // exp(-1 / 0.05) where the minimum is flat (no exponential needed).
            confidence: if ld_rel_uncertainty >= 1.0 {
                FLAT_CONFIDENCE
            } else {
                finite(libm::exp(-ld_rel_uncertainty / 0.05))
            },
            column_px: finite(column),
            flags,
        }
    }
}

/// What the matcher keeps of one grid column between candidates of one profile: the
/// searches with a free and a fixed offset (the indirect light's fallback) share the
/// sums.
#[derive(Debug, Clone, Copy, Default)]
struct Column {
    /// `(|M|^2, Re <M, D>)`, valid when `sums_stamp` is the matcher's stamp.
    sums: (f64, f64),
    sums_stamp: u32,
    /// `(error, kappa)` of [`Matcher::eval`] with the offset fixed (index 0) and free (1),
    /// each valid when its stamp is the matcher's.
    errors: [(f64, f64); 2],
    error_stamps: [u32; 2],
}

/// `exp(-20)`: the confidence of a flat minimum (relative uncertainty 1).
pub(super) const FLAT_CONFIDENCE: f64 = 2.061_153_622_438_558e-9;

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

/// Parseval's weight of DFT bin `j` (frequency `j + 1`) of `p` readings: 2 for a bin
/// and its conjugate, 1 for the Nyquist bin.
pub(super) fn bin_weight(j: usize, p: usize) -> f64 {
    if 2 * (j + 1) == p { 1.0 } else { 2.0 }
}

/// `a b` of complex numbers as `(re, im)`.
#[inline]
fn complex_mul(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}

/// `z^n` by repeated squaring.
fn complex_pow(mut z: (f64, f64), mut n: usize) -> (f64, f64) {
    let mut out = (1.0, 0.0);
    while n > 0 {
        if n & 1 == 1 {
            out = complex_mul(out, z);
        }
        z = complex_mul(z, z);
        n >>= 1;
    }
    out
}

/// `|d|` of a normalised DFT bin (at most `P`: the squares cannot overflow).
fn magnitude(d: (f64, f64)) -> f64 {
    libm::sqrt(d.0 * d.0 + d.1 * d.1)
}

/// `sum_n a_n g_n` in `f64`, four lanes.
#[inline]
fn dot(a: &[f32], g: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 4];
    let (a4, g4) = (a.chunks_exact(4), g.chunks_exact(4));
    let tail: f64 = a4.remainder().iter().zip(g4.remainder()).map(|(x, y)| f64::from(*x) * y).sum();
    for (x, y) in a4.zip(g4) {
        for l in 0..4 {
            lanes[l] += f64::from(x[l]) * y[l];
        }
    }
    lanes.iter().sum::<f64>() + tail
}
