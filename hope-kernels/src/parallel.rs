//! Buffers written in parallel pieces, each zeroed (or written) on the thread that fills it.
//!
//! A training step allocates and frees tens of buffers of megabytes; once the allocator keeps
//! freed memory for reuse (hope-train's `memory::reuse_freed_memory`), `calloc` clears reused
//! heap memory on the calling thread while the pool's threads wait. These helpers move that work
//! onto the threads that fill the pieces.

use std::mem::MaybeUninit;

use rayon::prelude::*;

/// A buffer of `len` values written over rayon's threads: `fill(index, piece)` for each
/// consecutive `chunk`-value piece (the last may be shorter; `chunk` 0 counts as 1), which it
/// receives zeroed (every value `T::default()`).
///
/// What `vec![0; len]` followed by `par_chunks_mut(chunk).enumerate()` computes, but each piece
/// is zeroed on the thread that fills it, just before it does. After hope-train's `reuse_freed_memory`,
/// glibc's `calloc` hands out reused heap memory and clears it on the calling thread while the
/// pool's threads wait. In `perf` of criterion `hopenet_resnet10/train_step_b32_64px` the main
/// thread's `memset` was 448 of its 2,193 samples (~3 % of the step's wall time); with this in
/// the training kernels the main thread's share of all samples fell from 10.7 % to 6.7 %.
pub fn par_chunks_zeroed<T, F>(len: usize, chunk: usize, fill: F) -> Vec<T>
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
pub fn par_chunks_from<T, F, I>(len: usize, chunk: usize, values: F) -> Vec<T>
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
}
