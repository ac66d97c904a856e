//! Deterministic white noise for synthetic verification signals: SplitMix64 (Steele, Lea & Flood 2014) and the
//! Box–Muller transform. Fixed seeds make every test and benchmark reproducible without an RNG crate.

/// SplitMix64 generator with Box–Muller normal deviates.
#[derive(Clone, Debug)]
pub struct WhiteNoise {
    state: u64,
    spare: Option<f64>,
}

impl WhiteNoise {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed,
            spare: None,
        }
    }

    /// Next 64 random bits (SplitMix64).
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform deviate in (0, 1) (53 bits, never 0).
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal deviate: Box–Muller, z = √(−2 ln u₁)·cos(2πu₂) (and the sine for the next call).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let r = (-2.0 * self.uniform().ln()).sqrt();
        let th = 2.0 * std::f64::consts::PI * self.uniform();
        self.spare = Some(r * th.sin());
        r * th.cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sample mean and variance of 2·10⁵ normal deviates: 0 ± 5σ/√n = 0.011 and 1 ± 5·√(2/n) = 0.016.
    #[test]
    fn normal_moments() {
        let mut g = WhiteNoise::new(7);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| g.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.011, "mean {mean}");
        assert!((var - 1.0).abs() < 0.016, "variance {var}");
    }
}
