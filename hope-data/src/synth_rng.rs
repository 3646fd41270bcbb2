//! The deterministic random numbers of the synthetic trees and the renderer: SplitMix64, so a
//! seed gives the same tree on every machine and in every build (no platform or crate version
//! can change it).

/// SplitMix64 (Steele, Lea & Flood 2014): 64-bit state, one multiply-xorshift per draw.
#[derive(Debug, Clone)]
pub struct SynthRng(u64);

impl SynthRng {
    /// A stream from a seed and the labels of what it is for (subject, sequence, frame, …), so
    /// that independent parts of a tree draw from independent streams.
    pub fn new(seed: u64, labels: &[u64]) -> Self {
        let mut r = SynthRng(seed ^ 0x5851_F42D_4C95_7F2D);
        for &l in labels {
            let mixed = r.next_u64() ^ l.wrapping_mul(0x9E37_79B9_7F4A_7C15);
            r = SynthRng(mixed);
        }
        r
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in [0, n) (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (((self.next_u64() >> 32) * n as u64) >> 32) as usize
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_deterministic_and_distinct() {
        let a: Vec<u64> = (0..4)
            .map(|_| SynthRng::new(7, &[1, 2]).next_u64())
            .collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(
            SynthRng::new(7, &[1, 2]).next_u64(),
            SynthRng::new(7, &[2, 1]).next_u64()
        );
    }

    #[test]
    fn normal_and_uniform_have_their_moments() {
        let mut r = SynthRng::new(3, &[]);
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.02 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
        let below: Vec<usize> = (0..n).map(|_| r.below(10)).collect();
        assert!(below.iter().all(|&b| b < 10));
    }
}
