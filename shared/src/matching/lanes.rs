//! Reductions over a profile's readings in four independent lanes. A plain fold over
//! 40 readings waits on each addition in turn (the adder's latency): four partial
//! results let the additions overlap and vectorise.

const LANES: usize = 4;

/// `sum f(x)`: four partial sums, combined pairwise.
fn sum_of(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let chunks = x.chunks_exact(LANES);
    let tail: f64 = chunks.remainder().iter().map(|&v| f(v)).sum();
    let mut acc = [0.0; LANES];
    for c in chunks {
        for l in 0..LANES {
            acc[l] += f(c[l]);
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `sum x`.
pub(crate) fn sum(x: &[f64]) -> f64 {
    sum_of(x, |v| v)
}

/// Whether every value is finite, without a branch per value: `v * 0` is `+-0` for a
/// finite `v` and NaN for an infinite or NaN one, and NaN survives the sum.
pub(crate) fn all_finite(x: &[f64]) -> bool {
    sum_of(x, |v| v * 0.0) == 0.0
}

/// `(min x, max x)` of finite values; `(inf, -inf)` for none.
pub(crate) fn min_max(x: &[f64]) -> (f64, f64) {
    let chunks = x.chunks_exact(LANES);
    let (mut lo, mut hi) = ([f64::INFINITY; LANES], [f64::NEG_INFINITY; LANES]);
    for c in chunks.clone() {
        for l in 0..LANES {
            lo[l] = if c[l] < lo[l] { c[l] } else { lo[l] };
            hi[l] = if c[l] > hi[l] { c[l] } else { hi[l] };
        }
    }
    let (mut lo, mut hi) =
        (lo.into_iter().fold(f64::INFINITY, f64::min), hi.into_iter().fold(f64::NEG_INFINITY, f64::max));
    for &v in chunks.remainder() {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The lanes agree with the plain folds: the sum to its rounding, the extremes
        /// and the finiteness exactly, whatever the length.
        #[test]
        fn lanes_agree_with_plain_folds(x in proptest::collection::vec(-1e6f64..1e6, 0..50), bad in 0usize..60) {
            let plain: f64 = x.iter().sum();
            let bound = 1e-15 * x.len() as f64 * x.iter().map(|v| v.abs()).sum::<f64>();
            prop_assert!((sum(&x) - plain).abs() <= bound);
            let lo = x.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = x.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            prop_assert_eq!(min_max(&x), (lo, hi));
            prop_assert!(all_finite(&x));
            for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut y = x.clone();
                y.insert(bad.min(y.len()), v);
                prop_assert!(!all_finite(&y));
            }
        }
    }
}
