//! Seeded Gaussian noise for synthetic data (tests, the worked example, the coverage study):
//! SplitMix64 (Steele, Lea & Flood, OOPSLA 2014) for uniform 64-bit numbers and the Box-Muller
//! transform for standard normal deviates. Deterministic for a seed on every platform; not for
//! cryptography.

/// A seeded standard normal generator.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussianNoise {
    state: u64,
    spare: Option<f64>,
}

impl GaussianNoise {
    /// The generator of `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed,
            spare: None,
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform number in (0, 1) (never 0: the top 53 bits plus one half).
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A standard normal deviate (mean 0, variance 1).
    pub fn standard_normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let a = std::f64::consts::TAU * u2;
        self.spare = Some(r * a.sin());
        r * a.cos()
    }

    /// `values` each plus sigma times a standard normal deviate.
    pub fn add_to(&mut self, values: &[f64], sigma: f64) -> Vec<f64> {
        values
            .iter()
            .map(|v| v + sigma * self.standard_normal())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deviates_have_zero_mean_and_unit_variance_and_repeat_for_a_seed() {
        let mut g = GaussianNoise::new(7);
        let n = 200_000;
        let x: Vec<f64> = (0..n).map(|_| g.standard_normal()).collect();
        let mean = x.iter().sum::<f64>() / n as f64;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        // Standard errors: 1/sqrt(n) = 2.2e-3 for the mean, sqrt(2/n) = 3.2e-3 for the variance.
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.015, "{var}");
        let within = x.iter().filter(|v| v.abs() < 1.96).count() as f64 / n as f64;
        assert!((within - 0.95).abs() < 0.003, "{within}");
        let mut h = GaussianNoise::new(7);
        assert_eq!(h.standard_normal(), x[0]);
        assert_ne!(GaussianNoise::new(8).standard_normal(), x[0]);
    }
}
