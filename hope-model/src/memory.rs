//! How the process's allocator treats large freed buffers, which decides what a training step
//! costs on CPU.
//!
//! A HOPE-Net training step allocates and frees tens of buffers of megabytes (activations,
//! gradients, im2col matrices). glibc's `malloc` serves such sizes with `mmap` and returns them
//! to the kernel on `free`, so every step faults every 4 KiB page in again and the kernel clears
//! it: ~13 % of a step's profile at batch 8, 224² on a 2-core machine. [`reuse_freed_memory`]
//! keeps freed memory in the heap for the next step, as PyTorch's CPU allocator does: the
//! process's resident memory stays at its peak instead.

use std::mem::MaybeUninit;

use rayon::prelude::*;

/// Largest allocation glibc's `malloc` serves from the heap after [`reuse_freed_memory`]
/// (bytes); larger ones still get their own `mmap`.
pub const MMAP_THRESHOLD: i32 = 1 << 30;

/// Makes glibc's `malloc` keep freed memory for reuse: allocations up to [`MMAP_THRESHOLD`] come
/// from the heap, and the heap is never trimmed. Returns whether the allocator took the settings
/// (`false` off glibc, where it does nothing).
///
/// Measured on this project's 2-core machine, criterion `hopenet_resnet10/train_step_b8`
/// (`benches/model.rs` calls this first), alternating runs: 502/480/482 ms without it,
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

/// A buffer of `len` values written over rayon's threads: `fill(index, piece)` for each
/// consecutive `chunk`-value piece (the last may be shorter; `chunk` 0 counts as 1), which it
/// receives zeroed (every value `T::default()`).
///
/// What `vec![0; len]` followed by `par_chunks_mut(chunk).enumerate()` computes, but each piece
/// is zeroed on the thread that fills it, just before it does. After [`reuse_freed_memory`],
/// glibc's `calloc` hands out reused heap memory and clears it on the calling thread while the
/// pool's threads wait. In `perf` of criterion `hopenet_resnet10/train_step_b32_64px` the main
/// thread's `memset` was 448 of its 2,193 samples (~3 % of the step's wall time); with this in
/// the training kernels the main thread's share of all samples fell from 10.7 % to 6.7 %.
pub(crate) fn par_chunks_zeroed<T, F>(len: usize, chunk: usize, fill: F) -> Vec<T>
where
    T: Copy + Default + Send + Sync,
    F: Fn(usize, &mut [T]) + Sync + Send,
{
    let mut buffer: Vec<T> = Vec::with_capacity(len);
    buffer.spare_capacity_mut()[..len]
        .par_chunks_mut(chunk.max(1))
        .enumerate()
        .for_each(|(index, piece)| {
            piece.fill(MaybeUninit::new(T::default()));
            // SAFETY: every element of `piece` was initialised on the line above, and
            // `MaybeUninit<T>` has the layout of `T`.
            let piece = unsafe { &mut *(piece as *mut [MaybeUninit<T>] as *mut [T]) };
            fill(index, piece);
        });
    // SAFETY: the pieces cover `..len` and each was initialised. A panic in `fill` leaves
    // `for_each` before this line, with the vector still empty.
    unsafe { buffer.set_len(len) };
    buffer
}

/// A buffer of `len` values computed over rayon's threads, piece by piece: piece `index` (the
/// `chunk` values from `index · chunk`, the last piece possibly shorter) is the first values
/// that `values(index)` yields. Too few values for a piece panic; values past its end are not
/// read.
///
/// [`par_chunks_zeroed`] for outputs whose every value is computed: nothing is zeroed first.
/// `perf` of criterion `hopenet_resnet10/train_step_b8` put ~1.8 % of all samples in zeroing
/// BatchNorm buffers that were then overwritten.
pub(crate) fn par_chunks_from<T, F, I>(len: usize, chunk: usize, values: F) -> Vec<T>
where
    T: Send + Sync,
    F: Fn(usize) -> I + Sync + Send,
    I: Iterator<Item = T>,
{
    let mut buffer: Vec<T> = Vec::with_capacity(len);
    buffer.spare_capacity_mut()[..len]
        .par_chunks_mut(chunk.max(1))
        .enumerate()
        .for_each(|(index, piece)| {
            let mut written = 0;
            for (slot, v) in piece.iter_mut().zip(values(index)) {
                slot.write(v);
                written += 1;
            }
            assert_eq!(written, piece.len(), "values for piece {index}");
        });
    // SAFETY: the pieces cover `..len`, and each was written in full (the assert above panics
    // otherwise, leaving `for_each` before this line with the vector still empty). The values
    // need no drop if the vector is dropped empty: `T` is only leaked then.
    unsafe { buffer.set_len(len) };
    buffer
}

#[cfg(test)]
mod tests {
    #[test]
    fn par_chunks_from_writes_every_piece() {
        for (len, chunk) in [(0, 4), (1, 1), (10, 3), (70_001, 4096)] {
            let v: Vec<usize> =
                super::par_chunks_from(len, chunk, |i| (i * chunk..len).take(chunk));
            assert_eq!(v, (0..len).collect::<Vec<_>>(), "len {len}, chunk {chunk}");
        }
        // Too few values for a piece is an error, not uninitialised memory.
        let short = std::panic::catch_unwind(|| {
            super::par_chunks_from(10, 4, |i| (0..if i == 1 { 3 } else { 4 }).map(|v| v as f32))
        });
        assert!(short.is_err());
    }

    #[test]
    fn par_chunks_zeroed_writes_every_piece_once() {
        for (len, chunk) in [(0, 4), (1, 1), (10, 3), (1000, 64), (70_001, 4096), (5, 0)] {
            // Freed memory of the same size, left non-zero: the allocator is likely to hand it
            // out again, so a piece that skipped its zeroing would show.
            drop(std::hint::black_box(vec![u32::MAX; len]));
            let v: Vec<u32> = super::par_chunks_zeroed(len, chunk, |i, piece| {
                assert!(piece.iter().all(|&x| x == 0), "piece {i} arrives zeroed");
                for (j, x) in piece.iter_mut().enumerate() {
                    *x += (i * chunk.max(1) + j) as u32 + 1;
                }
            });
            let expected: Vec<u32> = (1..=len as u32).collect();
            assert_eq!(v, expected, "len {len}, chunk {chunk}");
        }
    }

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
