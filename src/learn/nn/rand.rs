//! The trainer's random numbers: action sampling, minibatch shuffles, weight init.
//!
//! SplitMix64: one u64 of state, so a checkpoint can store it and a resumed run draws
//! exactly what an uninterrupted one would have. (The simulator's counter RNG is keyed by
//! factory and step; the trainer's draws have no such structure.)

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    pub state: u64,
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        // Decorrelate small consecutive seeds.
        let mut r = Rng { state: seed ^ 0x5851_f42d_4c95_7f2d };
        r.next_u64();
        r
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in 0..n (n ≥ 1).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.unit();
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A uniformly random permutation of 0..n.
    pub fn permutation(&mut self, n: usize) -> Vec<usize> {
        let mut p: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            p.swap(i, self.below(i + 1));
        }
        p
    }

    /// An index drawn from `probs` (which sum to about 1).
    pub fn categorical(&mut self, probs: &[f32]) -> usize {
        let u = self.unit() as f32 * probs.iter().sum::<f32>();
        let mut acc = 0.0;
        for (i, &p) in probs.iter().enumerate() {
            acc += p;
            if u < acc {
                return i;
            }
        }
        // Rounding left u at the very top: the last action with any mass.
        probs.iter().rposition(|&p| p > 0.0).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn categorical_follows_the_probabilities() {
        let mut r = Rng::new(3);
        let probs = [0.1f32, 0.6, 0.0, 0.3];
        let mut counts = [0usize; 4];
        for _ in 0..100_000 {
            counts[r.categorical(&probs)] += 1;
        }
        assert_eq!(counts[2], 0, "an action of probability 0 was drawn");
        for (c, p) in counts.iter().zip(probs) {
            let f = *c as f32 / 100_000.0;
            assert!((f - p).abs() < 0.01, "frequency {f} for probability {p}");
        }
    }

    #[test]
    fn permutation_is_a_permutation_and_normal_has_unit_variance() {
        let mut r = Rng::new(9);
        let mut p = r.permutation(1000);
        assert_ne!(p, (0..1000).collect::<Vec<_>>());
        p.sort_unstable();
        assert_eq!(p, (0..1000).collect::<Vec<_>>());
        let xs: Vec<f64> = (0..50_000).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.02 && (var - 1.0).abs() < 0.03, "mean {mean} var {var}");
    }
}
