//! The workspace's random numbers: one module, one implementation of each generator, so a seed
//! names the same numbers on every machine and in every build (no platform or crate version can
//! change them).
//!
//! - [`SplitMix64`] (Steele, Lea & Flood 2014): 64-bit state, one multiply-xorshift per draw.
//!   Training draws from it with counter-based seeding ([`SplitMix64::from_counters`]:
//!   hope-train's data order and noise are pure functions of `(seed, stage, epoch, step)`), the
//!   synthetic trees and the renderer through [`SynthRng`], which seeds it from labels.
//! - [`Lcg64`]: Knuth's MMIX linear congruential generator, the FPHA tree's synthetic hand
//!   motion; [`XorShift64`]: Marsaglia's xorshift, the demo's noisy prediction. Both kept as
//!   they are because every tree and report made so far depends on their exact numbers.

/// SplitMix64's increment (the golden ratio in 64 bits).
const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

/// SplitMix64's output function of a state.
fn finalize(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// SplitMix64's one step as a hash: a bijective 64-bit mix of `z`.
pub fn mix(z: u64) -> u64 {
    finalize(z.wrapping_add(GOLDEN))
}

/// A SplitMix64 stream.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// The stream whose state is `state`.
    pub const fn from_state(state: u64) -> Self {
        Self { state }
    }

    /// A stream named by counters: `seed` and `purpose` mixed, then each counter in turn, so
    /// that the streams of different purposes and counters are independent.
    pub fn from_counters(seed: u64, purpose: u64, counters: &[u64]) -> Self {
        let state = counters
            .iter()
            .fold(mix(seed ^ mix(purpose)), |s, &c| mix(s ^ mix(c)));
        Self { state }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN);
        finalize(self.state)
    }

    /// Uniform in `[0, 1)`, 53 bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `(0, 1)`, 53 bits (the centre of each of the `2⁵³` cells).
    pub fn open_unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Uniform in `0..n` (`n > 0`), by rejection (no modulo bias).
    pub fn below(&mut self, n: usize) -> usize {
        let n = n as u64;
        let zone = u64::MAX - u64::MAX % n;
        loop {
            let v = self.next_u64();
            if v < zone {
                return (v % n) as usize;
            }
        }
    }

    /// Standard normal: Box–Muller on two [`open_unit`](Self::open_unit) draws.
    pub fn normal(&mut self) -> f64 {
        let (a, b) = (self.open_unit(), self.open_unit());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// The synthetic trees' and the renderer's stream: [`SplitMix64`] seeded from a seed and the
/// labels of what it is for (subject, sequence, frame, …), with the distributions every
/// synthetic tree was made with.
#[derive(Debug, Clone)]
pub struct SynthRng(SplitMix64);

impl SynthRng {
    /// A stream from a seed and labels, so that independent parts of a tree draw from
    /// independent streams.
    pub fn new(seed: u64, labels: &[u64]) -> Self {
        let mut r = SplitMix64::from_state(seed ^ 0x5851_F42D_4C95_7F2D);
        for &l in labels {
            let mixed = r.next_u64() ^ l.wrapping_mul(GOLDEN);
            r = SplitMix64::from_state(mixed);
        }
        Self(r)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0.unit()
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in [0, n) (n > 0), by a multiply and a shift (a bias below 2⁻³²·n).
    pub fn below(&mut self, n: usize) -> usize {
        (((self.next_u64() >> 32) * n as u64) >> 32) as usize
    }

    /// Standard normal (Box–Muller on `1 − uniform` and `uniform`).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Knuth's MMIX linear congruential generator, drawing in `[-1, 1)`.
#[derive(Debug, Clone)]
pub struct Lcg64(u64);

impl Lcg64 {
    /// The generator at `state`.
    pub const fn new(state: u64) -> Self {
        Self(state)
    }

    /// The next value in `[-1, 1)`.
    pub fn next_signed(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Marsaglia's xorshift64 (shifts 13, 7, 17).
#[derive(Debug, Clone)]
pub struct XorShift64(u64);

impl XorShift64 {
    /// The stream seeded by `seed` (0 counts as 1: xorshift's state must not be zero).
    pub const fn new(seed: u64) -> Self {
        Self(if seed == 0 { 1 } else { seed })
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// Standard normal: Box–Muller on two draws uniform in `(0, 1)`.
    pub fn normal(&mut self) -> f64 {
        let mut u = || ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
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
        assert_ne!(
            SplitMix64::from_counters(1, 2, &[3]).next_u64(),
            SplitMix64::from_counters(1, 2, &[4]).next_u64()
        );
    }

    /// SplitMix64's published first outputs from state 0 (Vigna's reference `splitmix64.c`), the
    /// first value of MMIX's LCG from 1, and xorshift64's from 1.
    #[test]
    fn generators_give_their_reference_values() {
        let mut s = SplitMix64::from_state(0);
        assert_eq!(s.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(s.next_u64(), 0x6e78_9e6a_a1b9_65f4);
        let mut l = Lcg64::new(1);
        let want = (6364136223846793005u64.wrapping_add(1442695040888963407) >> 11) as f64
            / (1u64 << 52) as f64
            - 1.0;
        assert_eq!(l.next_signed(), want);
        let mut x = XorShift64::new(1);
        let mut y = 1u64;
        y ^= y << 13;
        y ^= y >> 7;
        y ^= y << 17;
        assert_eq!(x.next_u64(), y);
        assert_eq!(XorShift64::new(0).next_u64(), XorShift64::new(1).next_u64());
    }

    #[test]
    fn normal_and_uniform_have_their_moments() {
        let n = 100_000;
        let moments = |xs: &[f64]| {
            let mean = xs.iter().sum::<f64>() / xs.len() as f64;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
            (mean, var)
        };
        let mut r = SynthRng::new(3, &[]);
        let mut s = SplitMix64::from_counters(9, 2, &[0]);
        let mut x = XorShift64::new(5);
        for xs in [
            (0..n).map(|_| r.normal()).collect::<Vec<_>>(),
            (0..n).map(|_| s.normal()).collect(),
            (0..n).map(|_| x.normal()).collect(),
        ] {
            let (mean, var) = moments(&xs);
            assert!(
                mean.abs() < 0.02 && (var - 1.0).abs() < 0.02,
                "{mean} {var}"
            );
        }
        assert!((0..n).all(|_| r.below(10) < 10 && s.below(7) < 7));
        assert!((0..n).map(|_| s.open_unit()).all(|u| u > 0.0 && u < 1.0));
    }
}
