//! The phase-free part of the matcher's squared error, stored with each entry.
//!
//! For a pixel at stripe phase `phi`, a table entry `tau` turns into the DFT bins
//! `M_j = sum_{n in S_j} c_n tau_n e^{i s_n 2 pi n phi / P}` (`c_n` the box weight,
//! `S_j` the harmonics that land in bin `j`, `s_n = +1` directly, `-1` conjugated;
//! see `matching::matcher`). Its energy `|M|^2 = sum_j w_j |M_j|^2` is a quadratic form
//! in `tau` whose phase enters only through pairs of aliases in one bin, where
//! `s_n n - s_m m` is a multiple `k P` of the period:
//!
//! `|M|^2 = sum_k C_k cos(2 pi k phi)`, `C_k = sum_j w_j sum_{n, m in S_j, |s_n n - s_m m| = kP} c_n c_m tau_n tau_m`.
//!
//! So the table stores, per entry, the `C_k` of the entry itself and the `X_k` of its
//! cross form with the entry one row up (same `ld` column): the energy of the model
//! interpolated between two rows, `(1-f)^2 Q(a) + 2 f (1-f) B(a, b) + f^2 Q(b)`, then
//! costs a few multiply-adds per candidate instead of a pass over every harmonic
//! (the matcher's other term, `Re <M, D>`, is linear in `tau`: one dot product).
//!
//! The forms are computed in `f64` from the stored `f32` values of `tau`, so they are the
//! exact energies of what the table holds, and kept as `f32` pairs `hi + lo` (48 bits)
//! in the same kind of row storage as the entries.

use alloc::vec;
use alloc::vec::Vec;

/// Which harmonics land in which DFT bin, with their box weights: the alias structure
/// shared by [`forms_of`] and the matcher.
#[derive(Debug, Clone)]
pub(crate) struct Aliases {
    /// Per bin `j - 1` (`j = 1..=P/2`): its weight `w_j` (1 for the Nyquist bin, else 2)
    /// and `(n - 1, c_n, slot)` of every harmonic landing there, `slot = s_q q + offset`
    /// (see [`Run`]): harmonics in one bin differ in phase by `s^{slot - slot'}`.
    bins: Vec<(f64, Vec<Landing>)>,
    /// Every landing of a harmonic in a bin, as runs of consecutive bins.
    runs: Vec<Run>,
    /// Number of cosine terms `k = 0..terms`.
    terms: usize,
}

/// `(n - 1, c_n, slot)` of a harmonic in one bin's list.
type Landing = (usize, f64, usize);

/// Harmonics landing in bins `j = 1..=weights.len()` in turn, all directly as
/// `n = q P + j` or all conjugated as `n = q P - j`. Their phase factor at stripe phase
/// `phi` is `s^{+-q} e^{i 2 pi j phi / P}` with `s = e^{i 2 pi phi}`, so
/// `Re(c_n rho_n conj D_j) = c_n Re(s^{+-q} E_j)`, `E_j = conj(D_j) e^{i 2 pi j phi / P}`.
#[derive(Debug, Clone)]
struct Run {
    /// `q`.
    q: usize,
    /// `+1` direct (harmonics `n - 1 = first + (j - 1)`), `-1` conjugated
    /// (`n - 1 = first - (j - 1)`): the sign of `q` in the phase factor.
    sign: f64,
    /// `n - 1` of bin `j = 1`.
    first: usize,
    /// `w_j c_n` per bin (0 where the box weight is).
    weights: Vec<f64>,
}

impl Aliases {
    /// The structure for period `p` and box weights `box_weights[n - 1]`.
    pub(crate) fn new(p: usize, box_weights: &[f64]) -> Self {
        let bins_count = p / 2;
        let harmonics = box_weights.len();
        let offset = harmonics / p.max(1) + 1;
        let weight_of_bin = |bin: usize| if 2 * (bin + 1) == p { 1.0 } else { 2.0 };
        let mut bins: Vec<(f64, Vec<Landing>)> =
            (0..bins_count).map(|j| (weight_of_bin(j), Vec::new())).collect();
        for (harmonic, &c) in box_weights.iter().enumerate() {
            let n = harmonic + 1;
            let r = n % p;
            if r == 0 || c == 0.0 {
                continue;
            }
            if r <= bins_count {
                bins[r - 1].1.push((harmonic, c, offset + (n - r) / p)); // n = q P + j, j = r
            }
            if p - r <= bins_count {
                bins[p - r - 1].1.push((harmonic, c, offset - (n + p - r) / p)); // n = q P - j, j = P - r
            }
        }
        // Runs in the order the harmonics' landings were listed: for each q, the
        // conjugated run (n below q P) before the direct one (n above).
        let mut runs = Vec::new();
        for q in 0..=harmonics / p.max(1) + 1 {
            for sign in [-1.0, 1.0] {
                let n_of =
                    |j: usize| if sign > 0.0 { (q * p + j) as isize } else { (q * p) as isize - j as isize };
                let count =
                    (1..=bins_count).take_while(|&j| (1..=harmonics as isize).contains(&n_of(j))).count();
                if count > 0 {
                    let weights = (1..=count)
                        .map(|j| weight_of_bin(j - 1) * box_weights[n_of(j) as usize - 1])
                        .collect();
                    runs.push(Run { q, sign, first: n_of(1) as usize - 1, weights });
                }
            }
        }
        Self { bins, runs, terms: terms(harmonics, p) }
    }

    /// The data projected on the harmonics, `g_n = sum_j w_j c_n Re(s^{+-q} E_j)` over
    /// the bins `j` harmonic `n` lands in, from `rotated` (`E_j`, `j = 1..`) and
    /// `(cos, sin)(2 pi k phi)` (`k = 0..`), into `out` (one per harmonic; 0 where a
    /// harmonic lands nowhere). Run by run: contiguous, no gathers.
    pub(crate) fn project(&self, rotated: &[(f64, f64)], cos_k: &[f64], sin_k: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for run in &self.runs {
            let (c, s) = (cos_k[run.q], run.sign * sin_k[run.q]);
            let terms = run.weights.iter().zip(rotated).map(|(w, e)| w * (c * e.0 - s * e.1));
            if run.sign > 0.0 {
                out[run.first..].iter_mut().zip(terms).for_each(|(o, t)| *o += t);
            } else {
                out[..=run.first].iter_mut().rev().zip(terms).for_each(|(o, t)| *o += t);
            }
        }
    }

    /// Cosine terms per form (`k = 0..terms`).
    pub(crate) fn terms(&self) -> usize {
        self.terms
    }

    /// `f32` values per entry in the form storage ([`stride`]).
    pub(crate) fn stride(&self) -> usize {
        4 * self.terms
    }

    /// Adds `sum_j w_j sum_{n, m in S_j} c_n c_m a_n b_m` into `out[k]`,
    /// `k = |s_n n - s_m m| / P = |slot_n - slot_m|`: per bin, the correlation of the
    /// slot-indexed `w c a` and `c b`.
    fn accumulate(&self, a: &[f32], b: &[f32], out: &mut [f64], symmetric: bool) {
        let mut va = [(0usize, 0.0f64); MAX_SPAN];
        let mut vb = [(0usize, 0.0f64); MAX_SPAN];
        for (w, members) in &self.bins {
            // Members whose values are 0 in both entries (a dipole entry's far harmonics)
            // add nothing: left out, the other terms add up in the same order.
            let mut count = 0;
            for &(n, c, slot) in members.iter().take(MAX_SPAN) {
                if a[n] == 0.0 && b[n] == 0.0 {
                    continue;
                }
                va[count] = (slot, w * c * f64::from(a[n]));
                vb[count] = (slot, c * f64::from(b[n]));
                count += 1;
            }
            for (x, &(sa, a)) in va[..count].iter().enumerate() {
                if symmetric {
                    // a = b: the pair (n, m) and (m, n) are equal.
                    out[0] += a * vb[x].1;
                    for &(sb, b) in &vb[x + 1..count] {
                        out[sa.abs_diff(sb)] += 2.0 * a * b;
                    }
                } else {
                    for &(sb, b) in &vb[..count] {
                        out[sa.abs_diff(sb)] += a * b;
                    }
                }
            }
        }
    }
}

/// Most slots per bin: `2 (H / P + 1) + 1` for at most
/// [`super::MAX_HARMONICS_PER_PERIOD`] harmonics per period.
const MAX_SPAN: usize = 2 * (super::MAX_HARMONICS_PER_PERIOD + 1) + 1;

/// Cosine terms `k = 0..terms` of a form for `harmonics` stored harmonics of period `p`:
/// `|s_n n - s_m m| / P <= ((H - 1) + (H + P/2)) / P < 2 H / P + 1`.
fn terms(harmonics: usize, p: usize) -> usize {
    2 * harmonics / p.max(1) + 1
}

/// `f32` values per entry in the form storage: `C` and `X`, each as `hi, lo` pairs.
pub(crate) fn stride(harmonics: usize, p: usize) -> usize {
    4 * terms(harmonics, p)
}

/// Writes the forms of one entry `a` (and its cross form with `above`, the entry one
/// row up, if any) into `out` (length [`Aliases::stride`]).
pub(crate) fn forms_of(aliases: &Aliases, a: &[f32], above: Option<&[f32]>, out: &mut [f32]) {
    let k = aliases.terms;
    let mut sums = vec![0.0; 2 * k];
    let (own, cross) = sums.split_at_mut(k);
    aliases.accumulate(a, a, own, true);
    if let Some(b) = above {
        aliases.accumulate(a, b, cross, false);
    }
    for (pair, v) in out.chunks_exact_mut(2).zip(&sums) {
        let hi = *v as f32;
        pair[0] = hi;
        pair[1] = (v - f64::from(hi)) as f32;
    }
}

/// `sum_k form_k cos_k` of one form stored as `hi, lo` pairs.
#[inline]
pub(crate) fn evaluate(pairs: &[f32], cos_k: &[f64]) -> f64 {
    pairs.chunks_exact(2).zip(cos_k).map(|(p, c)| (f64::from(p[0]) + f64::from(p[1])) * c).sum()
}
