//! Counter-based random streams: every random choice of a run (the data order of an epoch, the
//! noise of a step) is a pure function of `(seed, stage, epoch, step)`.
//!
//! The data-order RNG "state" saved in a checkpoint is therefore just those counters: a resumed
//! run draws exactly the numbers the uninterrupted one would have, with nothing to serialise that
//! could drift.

pub use hope_data::rng::SplitMix64;

/// A counter-based SplitMix64 stream (hope-data's [`SplitMix64`]: the workspace's one).
pub type Stream = SplitMix64;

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

impl Purpose {
    /// The stream for this purpose at the given counters.
    pub fn stream(self, seed: u64, counters: &[u64]) -> Stream {
        Stream::from_counters(seed, self as u64, counters)
    }
}

/// The order of `n` frames in epoch `epoch` of stage `stage` (Fisher–Yates).
pub fn permutation(n: usize, seed: u64, stage: usize, epoch: usize) -> Vec<usize> {
    let mut s = Purpose::Order.stream(seed, &[stage as u64, epoch as u64]);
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
        let mut s = Purpose::Noise.stream(9, &[0]);
        let v: Vec<f64> = (0..20_000).map(|_| s.normal()).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }
}
