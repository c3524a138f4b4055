//! Gauss-Legendre quadrature, the workhorse of the numeric checks and of the
//! real-space profile synthesis.

use alloc::vec::Vec;

/// Nodes and weights of the `n`-point Gauss-Legendre rule on `[-1, 1]`.
///
/// Roots of the Legendre polynomial `P_n` by Newton's method from the Chebyshev
/// estimate `cos(pi (i - 1/4) / (n + 1/2))`; weights `2 / ((1 - x^2) P_n'(x)^2)`.
/// The rule is exact for polynomials of degree `2n - 1`.
pub fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut rule = Vec::with_capacity(n);
    let nf = n as f64;
    for i in 0..n {
        let mut x = libm::cos(core::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5));
        let mut dp = 1.0;
        for _ in 0..100 {
            // Three-term recurrence for P_n(x) and P_{n-1}(x).
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 {
                1.0
            } else if n == 1 {
                x
            } else {
                p1
            };
            let pn_1 = if n == 1 { 1.0 } else { p0 };
            dp = nf * (x * pn - pn_1) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        rule.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    rule
}

/// `int_a^b f` with a fixed `rule` from [`gauss_legendre`].
pub fn integrate(rule: &[(f64, f64)], a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
    let half = 0.5 * (b - a);
    let mid = 0.5 * (a + b);
    rule.iter().map(|&(x, w)| w * f(mid + half * x)).sum::<f64>() * half
}

/// `int_a^inf f` for a non-negative `f` that varies on the length scale `max(x, near)`
/// and decays at least like `exp(-x / decay)` (`decay` may be infinite: then at
/// least like `x^-2`, which geometric panels handle).
///
/// Panels grow geometrically (`0.5 max(x, near)`) up to `decay / 2` and end 60 decay
/// lengths out, or once a panel adds less than 1e-17 of the running sum.
pub fn integrate_tail(
    rule: &[(f64, f64)],
    a: f64,
    near: f64,
    decay: f64,
    mut f: impl FnMut(f64) -> f64,
) -> f64 {
    let mut x = a;
    let mut sum = 0.0;
    let end = a + 60.0 * decay;
    let mut panels = 0;
    while x < end && panels < 100_000 {
        let len = (0.5 * x.max(near)).min(0.5 * decay);
        let v = integrate(rule, x, x + len, &mut f);
        sum += v;
        x += len;
        panels += 1;
        if v <= 1e-17 * sum && x > a + 1e3 * near {
            break;
        }
    }
    sum
}

/// `int_a^b f` for `0 <= a <= b`, with the panels of [`integrate_tail`]: at most
/// `0.5 max(x, near)` and `decay / 2` long. Beyond `far` (where `f` is known to be
/// below the precision of interest) nothing is evaluated.
pub fn integrate_panels(
    rule: &[(f64, f64)],
    a: f64,
    b: f64,
    near: f64,
    decay: f64,
    far: f64,
    mut f: impl FnMut(f64) -> f64,
) -> f64 {
    let b = b.min(far);
    let mut x = a;
    let mut sum = 0.0;
    while x < b {
        let len = (0.5 * x.max(near)).min(0.5 * decay).min(b - x);
        sum += integrate(rule, x, x + len, &mut f);
        x += len;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_for_polynomials_and_weights_sum_to_two() {
        for n in [2, 5, 8, 16, 32] {
            let rule = gauss_legendre(n);
            let total: f64 = rule.iter().map(|r| r.1).sum();
            assert!((total - 2.0).abs() < 1e-13, "n = {n}");
            // int_0^1 x^(2n-1) = 1/(2n)
            let p = (2 * n - 1) as i32;
            let v = integrate(&rule, 0.0, 1.0, |x| libm::pow(x, p as f64));
            assert!((v - 1.0 / (2.0 * n as f64)).abs() < 1e-13, "n = {n}: {v}");
        }
    }

    #[test]
    fn smooth_integrand() {
        let rule = gauss_legendre(16);
        let v = integrate(&rule, 0.0, core::f64::consts::PI, libm::sin);
        assert!((v - 2.0).abs() < 1e-14);
    }
}
