//! PyTorch's `StepLR`, stepped once per epoch as the official `HOPE.py` does; and an optional
//! per-step [`Anneal`] on top of it within a stage.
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

/// A per-step factor on a stage's rate, on top of its per-epoch [`StepLr`].
///
/// Like the rest of the schedule it is a pure function of the step's place in the stage, so a
/// resumed run continues with the rate the uninterrupted one would have had.
#[derive(Config, Debug, PartialEq, Copy)]
pub enum Anneal {
    /// `½·(1 + cos(π·t/T))` at step `t` (0-based) of the stage's `T` steps: 1 at its first step,
    /// falling to near 0 at its last (PyTorch's `CosineAnnealingLR` with `eta_min = 0` and
    /// `T_max = T`, stepped per batch). For short budgets: a constant rate ends an epoch with
    /// the noise of its rate; annealing to 0 removes it.
    Cosine,
}

impl Anneal {
    /// The factor at step `step` (0-based) of a stage of `steps` steps.
    pub fn factor(&self, step: usize, steps: usize) -> f64 {
        match self {
            Anneal::Cosine => {
                let t = step.min(steps) as f64 / steps.max(1) as f64;
                0.5 * (1.0 + (std::f64::consts::PI * t).cos())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cosine_anneal_falls_from_one_towards_zero_over_the_stage() {
        let steps = 10;
        let f: Vec<f64> = (0..steps)
            .map(|t| Anneal::Cosine.factor(t, steps))
            .collect();
        assert_eq!(f[0], 1.0);
        assert!((f[5] - 0.5).abs() < 1e-12, "half way: {}", f[5]);
        assert!(f.windows(2).all(|w| w[1] < w[0]), "{f:?}");
        assert!(f[9] > 0.0 && f[9] < 0.03, "last step: {}", f[9]);
    }

    #[test]
    fn decays_every_step_size_epochs() {
        let s = StepLr::new(100, 0.9);
        assert_eq!(s.lr(1e-3, 0), 1e-3);
        assert_eq!(s.lr(1e-3, 99), 1e-3);
        assert_eq!(s.lr(1e-3, 100), 1e-3 * 0.9);
        assert_eq!(s.lr(1e-3, 250), 1e-3 * 0.9 * 0.9);
    }
}
