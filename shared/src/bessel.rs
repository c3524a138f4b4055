//! The modified Bessel function of the second kind, order one, in the forms the
//! line response needs: `x K1(x)` (which tends to 1 as `x -> 0`) and its
//! exponentially scaled twin `x K1(x) e^x` (finite where `K1` underflows).
//!
//! Two evaluations, both derived here from textbook identities:
//! - `x <= 2`: the ascending series (Abramowitz and Stegun 9.6.11)
//!   `K1(x) = 1/x + ln(x/2) I1(x) - (x/4) sum_k [psi(k+1) + psi(k+2)] (x^2/4)^k / (k! (k+1)!)`;
//! - `x > 2`: the integral `K1(x) = int_0^inf exp(-x cosh t) cosh t dt` (A&S 9.6.24)
//!   by the trapezoidal rule, which converges geometrically for this entire,
//!   rapidly decaying integrand; the step shrinks like `1/sqrt(x)` with the peak.
//!
//! Both agree with 30-digit references to about 1e-15 relative (see the tests).

/// Euler-Mascheroni constant.
const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;

/// `x K1(x)` for `x >= 0`; 1 at `x = 0`, 0 for `x = inf`, NaN for NaN or `x < 0`.
pub fn x_k1(x: f64) -> f64 {
    if x <= 2.0 {
        x_k1_series(x)
    } else if x > 746.0 {
        0.0 // below the smallest subnormal
    } else {
        x_k1_scaled(x) * libm::exp(-x)
    }
}

/// `x K1(x) e^x` for `x >= 0`: finite for every finite `x` (grows like `sqrt(pi x / 2)`).
pub fn x_k1_scaled(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x <= 2.0 {
        return x_k1_series(x) * libm::exp(x);
    }
    if x == f64::INFINITY {
        return f64::INFINITY;
    }
    // Trapezoid on int_0^inf exp(-2 x sinh^2(t/2)) cosh t dt; the integrand's width is
    // ~ 1/sqrt(x), so the step scales with it: the error is about
    // exp(x - pi^2 / h) for small x and exp(-2 pi^2 / (h^2 x)) for large x, both < 1e-16.
    let h = (0.6 / libm::sqrt(x)).min(0.2);
    let mut sum = 0.5; // half the t = 0 node, where the integrand is 1
    let mut j = 1.0;
    loop {
        let t = j * h;
        let s = libm::sinh(0.5 * t);
        let exponent = 2.0 * x * s * s;
        if exponent > 45.0 {
            break;
        }
        sum += libm::exp(-exponent) * libm::cosh(t);
        j += 1.0;
    }
    x * h * sum
}

fn x_k1_series(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 {
        return 1.0;
    }
    let q = 0.25 * x * x; // x^2 / 4
    let mut t = 1.0; // (x^2/4)^k / (k! (k+1)!)
    let mut harmonic_k = 0.0; // H_k
    let mut sum_i = 0.0; // sum t_k           -> I1(x) = (x/2) sum_i
    let mut sum_psi = 0.0; // sum (psi(k+1) + psi(k+2)) t_k
    let mut k = 0.0;
    while k < 40.0 {
        let harmonic_k1 = harmonic_k + 1.0 / (k + 1.0);
        sum_i += t;
        sum_psi += (harmonic_k + harmonic_k1 - 2.0 * EULER_GAMMA) * t;
        t *= q / ((k + 1.0) * (k + 2.0));
        harmonic_k = harmonic_k1;
        k += 1.0;
        if t < 1e-18 * sum_i {
            break;
        }
    }
    // x K1 = 1 + x ln(x/2) I1(x) - (x^2/4) sum_psi
    1.0 + libm::log(0.5 * x) * 2.0 * q * sum_i - q * sum_psi
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `x K1(x)` and `x K1(x) e^x` from mpmath at 30 digits.
    #[expect(clippy::excessive_precision, reason = "kept as printed by the reference")]
    const REFERENCE: [(f64, f64, f64); 13] = [
        (1e-8, 0.999999999999999048169387, 1.000000009999999098169378),
        (1e-3, 0.9999962381560855742778072, 1.000996734559068452453005),
        (0.1, 0.9853844780870606121375607, 1.089018268304969661976586),
        (0.5, 0.8282205600016504468482227, 1.365504854105892852679577),
        (1.0, 0.60190723019723457473754, 1.636153486263258246513311),
        (1.999, 0.2799596343121422310085402, 2.066569839899195736307504),
        (2.0, 0.2797317636330448545691976, 2.066953694137377146350714),
        (2.001, 0.2795040587918368625265638, 2.067337474441867740753413),
        (5.0, 0.02022306722726082104182511, 3.001369293941562914680228),
        (10.0, 0.0001864877345382558459681686, 4.107665705957887511300469),
        (50.0, 1.722051113358777806295927e-21, 8.928327927940778730030284),
        (200.0, 2.457484746945971624089182e-86, 17.75772031700073595285171),
        (700.0, 3.271177557695576276353003e-303, 33.17733135744618089614498),
    ];

    #[test]
    fn matches_high_precision_reference() {
        for (x, xk1, xk1e) in REFERENCE {
            let got = x_k1(x);
            assert!((got - xk1).abs() <= 2e-15 * xk1, "x K1({x}) = {got:e}, want {xk1:e}");
            let got = x_k1_scaled(x);
            assert!((got - xk1e).abs() <= 2e-15 * xk1e, "x K1({x}) e^x = {got:e}, want {xk1e:e}");
        }
    }

    #[test]
    fn continuous_across_the_switch_and_monotone() {
        let below = x_k1(2.0);
        let above = x_k1(2.0 + 1e-12);
        assert!((below - above).abs() < 1e-12);
        let mut prev = 1.0;
        let mut x = 1e-6;
        while x < 700.0 {
            let v = x_k1(x);
            assert!(v <= prev && v >= 0.0, "x K1 must fall monotonically, at {x}");
            prev = v;
            x *= 1.01;
        }
    }

    #[test]
    fn edges() {
        assert_eq!(x_k1(0.0), 1.0);
        assert_eq!(x_k1(f64::INFINITY), 0.0);
        assert_eq!(x_k1(1e6), 0.0);
        assert!(x_k1(f64::NAN).is_nan() && x_k1(-1.0).is_nan());
        assert!(x_k1_scaled(1e300).is_finite());
    }
}
