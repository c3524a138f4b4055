//! The model at any continuous column, built harmonic by harmonic: what the grid's
//! stored forms cannot give. Used by the column refinement (phase unknown), the
//! paper's minimum method (the model profile in real space), the magnitude domain and
//! any off-grid error.

use super::{Found, Matcher, bin_weight, scaled_error};
use crate::stripes::wrap;
use crate::synth::profile_from_transfer;
use crate::table::TAU_NEGLIGIBLE;
use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::PI;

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

/// Buffers of the harmonic-by-harmonic model.
pub(super) struct Exact {
    /// Terms at the matcher's column; empty until needed after a column change.
    terms: Vec<Term>,
    terms_valid: bool,
    tau: Vec<f64>,
    /// Harmonics of `tau` above [`TAU_NEGLIGIBLE`] for the entry last loaded.
    active: usize,
    /// Entries of `tau` that may be non-zero (written by the last load).
    loaded: usize,
    model: Vec<(f64, f64)>,
}

impl Exact {
    pub(super) fn new(harmonics: usize, bins: usize) -> Self {
        Self {
            terms: Vec::with_capacity(2 * harmonics),
            terms_valid: false,
            tau: vec![0.0; harmonics],
            active: harmonics,
            loaded: 0,
            model: vec![(0.0, 0.0); bins],
        }
    }

    /// The column changed: terms are rebuilt when next needed.
    pub(super) fn invalidate(&mut self) {
        self.terms_valid = false;
    }
}

impl Matcher<'_> {
    /// The terms of every stored harmonic at the current column.
    fn ensure_terms(&mut self) {
        if self.exact.terms_valid {
            return;
        }
        let spec = self.table.spec();
        let p = spec.stripes.period_px() as usize;
        let w = f64::from(spec.stripes.width_px());
        let bins = p / 2;
        let phi = 0.5 * w - self.column;
        let terms = &mut self.exact.terms;
        terms.clear();
        // A harmonic n of the model, (P/2)(a_n/w) tau_n e^{i 2 pi n phi / P}, lands in DFT
        // bin n mod P and its conjugate in bin P - (n mod P); keep bins 1..=P/2.
        let theta = 2.0 * PI * phi / p as f64;
        let (step_re, step_im) = (libm::cos(theta), libm::sin(theta));
        let (mut rot_re, mut rot_im) = (1.0, 0.0);
        for n in 1..=spec.harmonics {
            (rot_re, rot_im) = (rot_re * step_re - rot_im * step_im, rot_re * step_im + rot_im * step_re);
            let r = n % p;
            // The stripes' box weight, through the optics' blur.
            let c = self.table.box_weights()[n - 1] * self.transfer[n - 1];
            if r == 0 || c == 0.0 {
                continue; // a_n = 0 at multiples of P/gcd(P, w)
            }
            let (re, im) = (c * rot_re, c * rot_im);
            if r <= bins {
                terms.push(Term { harmonic: n - 1, bin: r - 1, re, im });
            }
            if p - r <= bins {
                terms.push(Term { harmonic: n - 1, bin: p - r - 1, re, im: -im });
            }
        }
        self.exact.terms_valid = true;
    }

    /// Pattern search on the column at fixed `ld` column `x`: steps of 1/2, 1/4, ...
    /// 1/128 pixel, keeping whichever of the three candidates fits best.
    pub(in crate::matching) fn refine_column(&mut self, x: f64, free_offset: bool) {
        let period = f64::from(self.table.spec().stripes.period_px());
        let mut centre = self.column;
        let mut best = self.exact_error(x, free_offset);
        let mut step = 0.5;
        while step >= 1.0 / 128.0 {
            for candidate in [centre - step, centre + step] {
                self.set_column(candidate);
                let e = self.exact_error(x, free_offset);
                if e < best {
                    best = e;
                    centre = candidate;
                }
            }
            step *= 0.5;
        }
        self.set_column(wrap(centre, period));
    }

    fn exact_error(&mut self, x: f64, free_offset: bool) -> f64 {
        let p = self.table.spec().stripes.period_px() as usize;
        let (mm, md) = self.exact_sums(x);
        scaled_error(self.dd, mm, md, free_offset, p).0
    }

    /// `tau` of continuous column `x`, interpolated linearly between rows and columns.
    pub(in crate::matching) fn load_tau(&mut self, x: f64) {
        self.load_tau_upto(x, self.exact.tau.len());
    }

    /// [`Self::load_tau`] for the first `count` harmonics only (the rest zero).
    fn load_tau_upto(&mut self, x: f64, count: usize) {
        let (i0, i1, f) = self.rows;
        let last = self.table.spec().ld_steps - 1;
        let j0 = (libm::floor(x).max(0.0) as usize).min(last);
        let j1 = (j0 + 1).min(last);
        let g = (x - j0 as f64).clamp(0.0, 1.0);
        let t = self.table;
        let e = &mut self.exact;
        let (a0, b0) = (t.entry(i0, j0), t.entry(i1, j0));
        let lerp = |a: &[f32], b: &[f32], n: usize| f64::from(a[n]) + f * (f64::from(b[n]) - f64::from(a[n]));
        // tau_n falls monotonically with n: stop where it no longer matters.
        e.active = count.min(e.tau.len());
        if g == 0.0 {
            for (n, o) in e.tau.iter_mut().enumerate().take(e.active) {
                *o = lerp(a0, b0, n);
                if *o < TAU_NEGLIGIBLE {
                    e.active = n;
                    break;
                }
            }
        } else {
            let (a1, b1) = (t.entry(i0, j1), t.entry(i1, j1));
            for (n, o) in e.tau.iter_mut().enumerate().take(e.active) {
                let (c0, c1) = (lerp(a0, b0, n), lerp(a1, b1, n));
                *o = c0 + g * (c1 - c0);
                if *o < TAU_NEGLIGIBLE {
                    e.active = n;
                    break;
                }
            }
        }
        // Zero what the previous load left beyond this one's reach.
        let (active, loaded) = (e.active, e.loaded);
        if loaded > active {
            e.tau[active..loaded].fill(0.0);
        }
        e.loaded = active;
    }

    /// `(|M|^2, Re <M, D>)` of continuous column `x`, the model's DFT built term by term.
    pub(in crate::matching) fn exact_sums(&mut self, x: f64) -> (f64, f64) {
        self.ensure_terms();
        self.load_tau(x);
        let e = &mut self.exact;
        e.model.iter_mut().for_each(|m| *m = (0.0, 0.0));
        for t in &e.terms {
            if t.harmonic >= e.active {
                break; // terms are in harmonic order
            }
            let tau = e.tau[t.harmonic];
            let m = &mut e.model[t.bin];
            m.0 += tau * t.re;
            m.1 += tau * t.im;
        }
        let p = self.table.spec().stripes.period_px() as usize;
        let (mut mm, mut md) = (0.0, 0.0);
        for (j, (d, m)) in self.data.iter().zip(&e.model).enumerate() {
            mm += bin_weight(j, p) * (m.0 * m.0 + m.1 * m.1);
            md += bin_weight(j, p) * (m.0 * d.0 + m.1 * d.1);
        }
        (mm, md)
    }

    /// `(|M|^2, <|M|, |D|>)` on the magnitudes of the first `self.magnitudes`
    /// harmonics: model `|M_j| = |(P/2) a_j / w| tau_j`, aliasing neglected.
    pub(super) fn magnitude_sums(&mut self, x: f64) -> (f64, f64) {
        let count = self.magnitudes;
        self.load_tau_upto(x, count);
        let p = self.table.spec().stripes.period_px() as usize;
        let weights = self.table.box_weights();
        let (mut mm, mut md) = (0.0, 0.0);
        let terms =
            weights.iter().zip(&self.transfer).zip(&self.exact.tau).zip(&self.data_magnitude).take(count);
        for (j, (((box_weight, transfer), tau), &d)) in terms.enumerate() {
            let m = box_weight.abs() * transfer * tau;
            mm += bin_weight(j, p) * m * m;
            md += bin_weight(j, p) * m * d;
        }
        (mm, md)
    }

    /// The area-normalised model profile (sum 1) at `found`, in real space.
    pub(in crate::matching) fn model_profile(&mut self, found: &Found) -> Vec<f64> {
        self.load_tau(found.x);
        let spec = *self.table.spec();
        let mut out = vec![0.0; spec.stripes.period_px() as usize];
        let (tau, transfer) = (&self.exact.tau, &self.transfer);
        profile_from_transfer(
            &spec.stripes,
            self.column,
            spec.harmonics,
            |n| if n == 0 { 1.0 } else { tau[n - 1] * transfer[n - 1] },
            &mut out,
        );
        let w = f64::from(spec.stripes.width_px());
        out.iter_mut().for_each(|v| *v /= w);
        out
    }
}
