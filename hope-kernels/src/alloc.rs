//! How the process's allocator treats large freed buffers, which decides what a training step
//! costs on CPU.
//!
//! A HOPE-Net training step allocates and frees tens of buffers of megabytes (activations,
//! gradients, im2col matrices). glibc's `malloc` serves such sizes with `mmap` and returns them
//! to the kernel on `free`, so every step faults every 4 KiB page in again and the kernel clears
//! it: ~13 % of a step's profile at batch 8, 224² on a 2-core machine. [`reuse_freed_memory`]
//! keeps freed memory in the heap for the next step, as PyTorch's CPU allocator does: the
//! process's resident memory stays at its peak instead.

/// Largest allocation glibc's `malloc` serves from the heap after [`reuse_freed_memory`]
/// (bytes); larger ones still get their own `mmap`.
pub const MMAP_THRESHOLD: i32 = 1 << 30;

/// Makes glibc's `malloc` keep freed memory for reuse: allocations up to [`MMAP_THRESHOLD`] come
/// from the heap, and the heap is never trimmed. Returns whether the allocator took the settings
/// (`false` off glibc, where it does nothing).
///
/// Measured on this project's 2-core machine, criterion `hopenet_resnet10/train_step_b8`
/// (`benches/model.rs` then; now hope-train's `benches/train_step.rs`, which calls this first),
/// alternating runs: 502/480/482 ms without it,
/// 441/467/450 ms with it.
///
/// glibc documents `mallopt` as unsafe to call while other threads allocate: call this at the
/// start of `main`, before starting threads (`cargo xtask` and the benches do).
pub fn reuse_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: `mallopt` only sets two allocator parameters; the caller runs it before other
        // threads allocate (see above).
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn glibc_takes_the_settings() {
        assert!(super::reuse_freed_memory());
        // Memory still works: a buffer under the threshold, freed and allocated again.
        let v = vec![1u8; 64 << 20];
        assert_eq!(v.iter().map(|&b| b as usize).sum::<usize>(), 64 << 20);
        drop(v);
        assert_eq!(vec![0u8; 64 << 20].len(), 64 << 20);
    }
}
