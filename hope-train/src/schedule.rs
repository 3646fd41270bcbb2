//! PyTorch's `StepLR`, stepped once per epoch as the official `HOPE.py` does.
//!
//! Burn's own step scheduler counts `step()` calls; the official code calls
//! `scheduler.step()` once per epoch, so the paper's "every 100 steps" are epochs. Here the rate
//! is a pure function of the epoch, so a resumed run continues with exactly the rate the
//! uninterrupted one would have (the official resume restarts it).

use hope_model::burn::prelude::*;

/// Multiply the learning rate by `gamma` every `step_size` epochs.
#[derive(Config, Debug, PartialEq)]
pub struct StepLr {
    /// Epochs between decays.
    pub step_size: usize,
    /// Decay factor.
    pub gamma: f64,
}

impl StepLr {
    /// The rate used during `epoch` (0-based) from the initial rate `base`.
    ///
    /// Computed as PyTorch's chainable form does it, one multiplication per decay
    /// (`lr ← lr · γ` at epochs `step_size`, `2·step_size`, …), so the float64 values equal
    /// `get_last_lr()` exactly rather than `base · γ^k`, which can differ in the last bit.
    pub fn lr(&self, base: f64, epoch: usize) -> f64 {
        let decays = epoch / self.step_size.max(1);
        (0..decays).fold(base, |lr, _| lr * self.gamma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decays_every_step_size_epochs() {
        let s = StepLr::new(100, 0.9);
        assert_eq!(s.lr(1e-3, 0), 1e-3);
        assert_eq!(s.lr(1e-3, 99), 1e-3);
        assert_eq!(s.lr(1e-3, 100), 1e-3 * 0.9);
        assert_eq!(s.lr(1e-3, 250), 1e-3 * 0.9 * 0.9);
    }
}
