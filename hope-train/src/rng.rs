//! Counter-based random streams: every random choice of a run (the data order of an epoch, the
//! noise of a step) is a pure function of `(seed, stage, epoch, step)`.
//!
//! The data-order RNG "state" saved in a checkpoint is therefore just those counters: a resumed
//! run draws exactly the numbers the uninterrupted one would have, with nothing to serialise that
//! could drift.

/// SplitMix64's finaliser: a bijective 64-bit mix.
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A SplitMix64 stream.
#[derive(Debug, Clone)]
pub struct Stream {
    state: u64,
}

/// What a stream is for (keeps the streams of one step apart).
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
pub enum Purpose {
    /// The order of an epoch's frames.
    Order = 1,
    /// The Gaussian noise on a step's 2D input.
    Noise = 2,
    /// Noise of the robustness experiment in evaluation.
    Eval = 3,
}

impl Stream {
    /// The stream for `purpose` at the given counters.
    pub fn new(seed: u64, purpose: Purpose, counters: &[u64]) -> Self {
        let state = counters
            .iter()
            .fold(mix(seed ^ mix(purpose as u64)), |s, &c| mix(s ^ mix(c)));
        Self { state }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix(self.state.wrapping_sub(0x9e37_79b9_7f4a_7c15))
    }

    /// Uniform in `(0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Uniform in `0..n` (n > 0), by rejection (no modulo bias).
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

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// The order of `n` frames in epoch `epoch` of stage `stage` (Fisher–Yates).
pub fn permutation(n: usize, seed: u64, stage: usize, epoch: usize) -> Vec<usize> {
    let mut s = Stream::new(seed, Purpose::Order, &[stage as u64, epoch as u64]);
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        order.swap(i, s.below(i + 1));
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permutations_are_pure_functions_of_their_counters() {
        let a = permutation(50, 1, 0, 3);
        assert_eq!(a, permutation(50, 1, 0, 3));
        assert_ne!(a, permutation(50, 1, 0, 4));
        assert_ne!(a, permutation(50, 2, 0, 3));
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..50).collect::<Vec<_>>());
    }

    #[test]
    fn normal_has_unit_variance() {
        let mut s = Stream::new(9, Purpose::Noise, &[0]);
        let v: Vec<f64> = (0..20_000).map(|_| s.normal()).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }
}
