//! The lock around Burn's random generator.
//!
//! Burn keeps one random generator per backend for the whole process, and a network's
//! parameters are drawn from it lazily, on first use: by `init`, and also while a checkpoint is
//! loaded over a freshly built network (the loader reads every parameter's shape, which draws
//! it). [`lock`] is held around such draws, here while a checkpoint loads ([`crate::checkpoint`])
//! and by whoever seeds the generator before drawing (hope-train's runs), so that a run started
//! beside another run or beside a load (tests, sweeps, `cargo xtask demo`'s two Graph U-Nets)
//! still gets the weights of its own seed. Measured before the loads took it: a HOPE-Net run
//! started while another thread loaded checkpoints in a loop ended with 118 of its tensors
//! other than alone, in 4 of 4 tries.

use std::sync::{Mutex, MutexGuard};

static GENERATOR: Mutex<()> = Mutex::new(());

/// Holds Burn's random generator for the caller until the guard is dropped: seed it and draw
/// (build a network, then touch every parameter) under one guard. Not reentrant: a checkpoint
/// load takes it itself.
pub fn lock() -> MutexGuard<'static, ()> {
    // A poisoned lock only means a panic while drawing; the generator is still usable.
    GENERATOR.lock().unwrap_or_else(|e| e.into_inner())
}
