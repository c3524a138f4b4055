//! The readings' DFT bins `j = 1..=P/2` against the table's rows of twiddles
//! (`dft_rows`: row `k`, bin `j`: `(cos, -sin)(2 pi j k / P)`).
//!
//! Readings `k` and `P - k` share the cosine and negate the sine, so they are folded
//! (sum `e_k`, difference `o_k`) and rows `0..=P/2` run. For an even `P` they fold once
//! more: row `P/2 - k` is row `k` times `(-1)^j` on the cosine and `-(-1)^j` on the
//! sine, so folded readings `k` and `P/2 - k` combine by the parity of bin `j` and rows
//! `0..=P/4` run. Either way each row contributes four lanes to a block of two bins
//! (`(re, im)` of bin `j` odd, then of `j + 1`), and a block's four sums stay in
//! registers over all rows (the twiddles regrouped block by block): the sums come out
//! in the same order as row by row, so the bins are the same to the bit.

use alloc::vec::Vec;

/// The folded readings and the regrouped twiddles of one period.
pub(super) struct Dft {
    /// `(re, im)` of bins `j = 1..=P/2`, interleaved: the last transform.
    pub(super) bins: Vec<f64>,
    /// Per row used: the four lanes a block of two bins takes from it.
    lanes: Vec<[f64; 4]>,
    /// Block `c` (bins `2c + 1`, `2c + 2`), row `k`: the rows' four twiddles there.
    blocks: Vec<[f64; 4]>,
    /// Row `k` of the odd last bin's `(re, im)` when `P/2` is odd.
    last: Vec<[f64; 2]>,
}

impl Dft {
    /// For `p` readings; `rows`: the table's `dft_rows` (`p` rows of `2 (p / 2)`).
    pub(super) fn new(p: usize, rows: &[f64]) -> Self {
        let width = 2 * (p / 2);
        let used = if p.is_multiple_of(2) { p / 4 + 1 } else { p / 2 + 1 };
        let row = |k: usize| &rows[k * width..(k + 1) * width];
        let split = width / 4 * 4;
        let blocks = (0..split / 4)
            .flat_map(|c| (0..used).map(move |k| [0, 1, 2, 3].map(|l| row(k)[4 * c + l])))
            .collect();
        let last = if split < width {
            (0..used).map(|k| [row(k)[split], row(k)[split + 1]]).collect()
        } else {
            Vec::new()
        };
        Self { bins: alloc::vec![0.0; width], lanes: alloc::vec![[0.0; 4]; used], blocks, last }
    }

    /// Transforms `raw` (length `p`) into [`Self::bins`].
    pub(super) fn run(&mut self, raw: &[f64]) {
        let p = raw.len();
        for (k, lane) in self.lanes.iter_mut().enumerate() {
            let (e, o) = fold_mirror(raw, k);
            *lane = if p.is_multiple_of(2) {
                let partner = p / 2 - k;
                let (e2, o2) = if partner == k { (0.0, 0.0) } else { fold_mirror(raw, partner) };
                // Bin j odd takes (e - e2, o + o2), bin j + 1 even (e + e2, o - o2).
                [e - e2, o + o2, e + e2, o - o2]
            } else {
                [e, o, e, o]
            };
        }
        let used = self.lanes.len();
        let split = self.blocks.len() / used.max(1) * 4;
        let (pairs, tail) = self.bins.split_at_mut(split);
        for (out, block) in pairs.chunks_exact_mut(4).zip(self.blocks.chunks_exact(used)) {
            let mut acc = [0.0; 4];
            for (lane, m) in self.lanes.iter().zip(block) {
                for l in 0..4 {
                    acc[l] += lane[l] * m[l];
                }
            }
            out.copy_from_slice(&acc);
        }
        if let [re, im] = tail {
            // An odd bin count's last bin, j odd.
            let (mut a, mut b) = (0.0, 0.0);
            for (lane, m) in self.lanes.iter().zip(&self.last) {
                a += lane[0] * m[0];
                b += lane[1] * m[1];
            }
            (*re, *im) = (a, b);
        }
    }
}

/// Readings `k` and `P - k` folded: `(x_k + x_{P-k}, x_k - x_{P-k})`; `(x_k, 0)` for
/// `k = 0` and `k = P/2`, which have no partner (their sine is 0). `k <= P/2`.
pub(super) fn fold_mirror(raw: &[f64], k: usize) -> (f64, f64) {
    let mirror = if k == 0 { 0 } else { raw.len() - k };
    if mirror == k { (raw[k], 0.0) } else { (raw[k] + raw[mirror], raw[k] - raw[mirror]) }
}
