//! A small deterministic random number generator for synthetic data: noise in
//! profiles and simulated frames, draws of test cases. Reproducible across platforms
//! (xorshift64; Marsaglia 2003), not for cryptography.

/// xorshift64 with uniform and Gaussian draws.
#[derive(Debug, Clone)]
pub struct XorShift(u64);

impl XorShift {
    /// A generator from any `seed`. The seed is scrambled first (splitmix64, Steele et
    /// al. 2014): raw xorshift seeded with a small number starts with tiny outputs, whose
    /// Gaussian draws are wild (seed 1 gave a 6-sigma first draw).
    pub fn new(seed: u64) -> Self {
        let mut z = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        Self(z.max(1)) // the state must not be zero
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller; one value per call).
    pub fn gaussian(&mut self) -> f64 {
        let (a, b) = (self.uniform().max(f64::MIN_POSITIVE), self.uniform());
        libm::sqrt(-2.0 * libm::log(a)) * libm::cos(core::f64::consts::TAU * b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_are_right_and_draws_reproducible() {
        let mut g = XorShift::new(42);
        let n = 200_000;
        let (mut s, mut s2, mut u) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let x = g.gaussian();
            s += x;
            s2 += x * x;
            u += g.uniform();
        }
        let nf = n as f64;
        assert!((s / nf).abs() < 0.01 && (s2 / nf - 1.0).abs() < 0.01 && (u / nf - 0.5).abs() < 0.005);
        assert_eq!(XorShift::new(7).next_u64(), XorShift::new(7).next_u64());
        assert_ne!(XorShift::new(0).next_u64(), XorShift::new(1).next_u64());
        // Small seeds start well mixed: the first draws are ordinary.
        for seed in 0..64 {
            assert!(XorShift::new(seed).gaussian().abs() < 4.5, "seed {seed}");
        }
    }
}
