//! Reused buffers: the engine's per-forward [`Workspace`] and the process-wide scratch pool of
//! the training kernels ([`take_scratch`], [`give_scratch`]).

use std::sync::Mutex;

use crate::image::Image;

/// Buffers kept between layers and between calls (activations no longer needed), so that layers
/// do not allocate, zero and page-fault megabytes afresh.
#[derive(Debug, Default)]
pub struct Workspace {
    free: Vec<Vec<f32>>,
}

impl Workspace {
    /// No buffers yet (usable in a `static`).
    pub const fn new() -> Self {
        Self { free: Vec::new() }
    }

    /// A buffer of `len` values for a layer that writes every one of them: a reused buffer
    /// keeps its old values (only growth is zeroed), which saves a pass over memory per layer.
    pub fn take(&mut self, len: usize) -> Vec<f32> {
        let fits = self.free.iter().position(|v| v.capacity() >= len);
        let mut v = match fits {
            Some(i) => self.free.swap_remove(i),
            None => self.free.pop().unwrap_or_default(),
        };
        v.truncate(len);
        v.resize(len, 0.0);
        v
    }

    /// Returns an image's buffer for reuse.
    pub fn give(&mut self, image: Image) {
        self.give_buffer(image.data);
    }

    /// Returns a buffer for reuse.
    pub fn give_buffer(&mut self, buffer: Vec<f32>) {
        self.free.push(buffer);
    }
}

/// Scratch buffers (the training step's im2col matrices and weight-gradient partial sums, the
/// Winograd blocks' `V` and `M`) kept from call to call, one per thread at a time: fresh ones,
/// megabytes per layer at 224², fault in every 4 KiB page on every call (page faults and page
/// clearing were ~7 % of a training step's profile).
static SCRATCH: Mutex<Workspace> = Mutex::new(Workspace::new());

/// A scratch buffer of `len` values, holding whatever it held before.
pub fn take_scratch(len: usize) -> Vec<f32> {
    // A poisoned lock only means another call panicked; the buffers are still usable.
    SCRATCH.lock().unwrap_or_else(|e| e.into_inner()).take(len)
}

/// Returns a buffer from [`take_scratch`] (an empty one is dropped).
pub fn give_scratch(buffer: Vec<f32>) {
    if buffer.capacity() == 0 {
        return;
    }
    SCRATCH
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .give_buffer(buffer);
}
