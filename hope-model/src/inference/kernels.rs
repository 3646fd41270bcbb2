//! What the convolutions share (`conv2d`'s direct and im2col paths, `winograd`): the
//! channels-first [`Image`], the [`Workspace`] of reused buffers, the splits of rows by column
//! parity and phase, the row-major GEMM and the bias/residual/ReLU epilogue. Both import from
//! here, so neither imports the other.

use std::sync::Mutex;

/// Products smaller than this many multiply-adds run on one thread.
const PARALLEL_MACS: usize = 1 << 20;

/// One image, channels first: `data[(c · h + y) · w + x]`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Image {
    pub c: usize,
    pub h: usize,
    pub w: usize,
    pub data: Vec<f32>,
}

impl Image {
    pub fn plane(&self, c: usize) -> &[f32] {
        &self.data[c * self.h * self.w..(c + 1) * self.h * self.w]
    }
}

/// Buffers kept between layers and between calls (activations no longer needed), so that layers
/// do not allocate, zero and page-fault megabytes afresh.
#[derive(Debug, Default)]
pub(crate) struct Workspace {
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
pub(crate) fn take_scratch(len: usize) -> Vec<f32> {
    // A poisoned lock only means another call panicked; the buffers are still usable.
    SCRATCH.lock().unwrap_or_else(|e| e.into_inner()).take(len)
}

/// Returns a buffer from [`take_scratch`] (an empty one is dropped).
pub(crate) fn give_scratch(buffer: Vec<f32>) {
    if buffer.capacity() == 0 {
        return;
    }
    SCRATCH
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .give_buffer(buffer);
}

/// An image's (`[c, h, w]`) columns split by phase for a column stride `s`, laid out
/// `[c][q][h][⌈w / s⌉]`: phase `q` of a row holds its columns `q, q + s, q + 2s, …`, zero past
/// the row's end. A strided im2col row segment is then one contiguous copy ([`Self::segment`]).
pub(crate) struct ColumnPhases {
    data: Vec<f32>,
    h: usize,
    s: usize,
    wq: usize,
}

impl ColumnPhases {
    /// Values the phases of a `[c, h, w]` image take.
    pub fn buffer_len([c, h, w]: [usize; 3], s: usize) -> usize {
        c * s * h * w.div_ceil(s)
    }

    /// Splits `image` into `buffer` (any old contents; every value is written). With
    /// `parallel`, its planes on all threads when the image has at least
    /// [`PARALLEL_PHASE_VALUES`] values (the engine's batch-1 forward, which split its stem's
    /// and strided layers' inputs on the calling thread alone); without, on this thread (the
    /// training step's im2col, already one group of images per thread).
    pub fn new(
        image: &[f32],
        [c, h, w]: [usize; 3],
        s: usize,
        mut buffer: Vec<f32>,
        parallel: bool,
    ) -> Self {
        assert!(s > 0, "a column stride of 0");
        let wq = w.div_ceil(s);
        assert_eq!(image.len(), c * h * w, "a [{c}, {h}, {w}] image");
        buffer.resize(Self::buffer_len([c, h, w], s), 0.0);
        let plane_len = (h * w).max(1);
        let phases_len = (s * h * wq).max(1);
        let split = |(plane, phases): (&[f32], &mut [f32])| split_plane(plane, phases, [h, w], s);
        if parallel && image.len() >= PARALLEL_PHASE_VALUES {
            use rayon::prelude::*;
            image
                .par_chunks(plane_len)
                .zip(buffer.par_chunks_mut(phases_len))
                .for_each(split);
        } else {
            image
                .chunks(plane_len)
                .zip(buffer.chunks_mut(phases_len))
                .for_each(split);
        }
        Self {
            data: buffer,
            h,
            s,
            wq,
        }
    }

    /// Input columns `first, first + s, …` (`len` of them) of row `iy` of channel `c`.
    pub fn segment(&self, c: usize, iy: usize, first: usize, len: usize) -> &[f32] {
        let row = ((c * self.s + first % self.s) * self.h + iy) * self.wq + first / self.s;
        &self.data[row..row + len]
    }

    /// The buffer, for reuse.
    pub fn into_buffer(self) -> Vec<f32> {
        self.data
    }
}

/// Images with at least this many values are split by [`ColumnPhases::new`] on all threads.
const PARALLEL_PHASE_VALUES: usize = 1 << 16;

/// One `[h, w]` plane's rows split by column phase into `phases` (`[s][h][⌈w / s⌉]`). Stride 2
/// (every strided layer of ResNet) is [`deinterleave`], pairs of values at a time, which the
/// compiler turns into vector shuffles; the gather by `step_by` it replaced was ~3 % of a
/// batch-1 forward and of a training step.
pub(crate) fn split_plane(plane: &[f32], phases: &mut [f32], [h, w]: [usize; 2], s: usize) {
    let wq = w.div_ceil(s);
    for (iy, src) in plane.chunks_exact(w.max(1)).enumerate() {
        if s == 2 {
            let (even, odd) = phases.split_at_mut(h * wq);
            deinterleave(src, &mut even[iy * wq..][..wq], &mut odd[iy * wq..][..wq]);
        } else {
            for q in 0..s {
                let dst = &mut phases[(q * h + iy) * wq..][..wq];
                let taken = src.iter().skip(q).step_by(s);
                let n = taken.len();
                dst.iter_mut().zip(taken).for_each(|(d, &v)| *d = v);
                dst[n..].fill(0.0);
            }
        }
    }
}

/// A row's columns `2t` into `at_even[t]` and `2t + 1` into `at_odd[t]`, each zero past the
/// row's end.
pub(crate) fn deinterleave(src: &[f32], at_even: &mut [f32], at_odd: &mut [f32]) {
    let w = src.len();
    let pairs = src.chunks_exact(2);
    if let [last] = pairs.remainder() {
        at_even[w / 2] = *last;
    }
    for ((e, o), pair) in at_even.iter_mut().zip(at_odd.iter_mut()).zip(pairs) {
        (*e, *o) = (pair[0], pair[1]);
    }
    at_even[w.div_ceil(2)..].fill(0.0);
    at_odd[w / 2..].fill(0.0);
}

/// `c = a · b` for row-major `a` (`m×k`), `b` (`k×n`) and `c` (`m×n`).
/// `parallel`: on all rayon threads (when large enough).
pub(crate) fn matmul(
    a: &[f32],
    b: &[f32],
    c: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    parallel: bool,
) {
    assert!(c.len() == m * n, "gemm output of the wrong size");
    let parallelism = if parallel && m * n * k >= PARALLEL_MACS {
        gemm::Parallelism::Rayon(rayon::current_num_threads())
    } else {
        gemm::Parallelism::None
    };
    let (a, b) = (dense(a, m, k), dense(b, k, n));
    // SAFETY: the assert above keeps the `m × n` values gemm writes (rows `n` apart) inside
    // `c`, and `gemm_at` checks `a` and `b`; `c` does not alias them (it is borrowed mutably).
    unsafe { gemm_at(c.as_mut_ptr(), n, [m, n, k], a, b, false, parallelism) }
}

/// A GEMM operand: `data[i·row + j·col]` is element `(i, j)`.
#[derive(Clone, Copy)]
pub(crate) struct Operand<'a> {
    data: &'a [f32],
    row: usize,
    col: usize,
}

impl<'a> Operand<'a> {
    /// A row-major matrix with rows `stride` values apart.
    pub(crate) fn row_major(data: &'a [f32], stride: usize) -> Self {
        Self {
            data,
            row: stride,
            col: 1,
        }
    }

    /// A column-major matrix (a row-major one read as its transpose), columns `stride` apart.
    pub(crate) fn col_major(data: &'a [f32], stride: usize) -> Self {
        Self {
            data,
            row: 1,
            col: stride,
        }
    }

    /// Whether every element of an `rows × cols` matrix lies in `data`.
    fn covers(&self, rows: usize, cols: usize) -> bool {
        rows == 0 || cols == 0 || (rows - 1) * self.row + (cols - 1) * self.col < self.data.len()
    }
}

/// A dense row-major `rows × cols` operand, checked to be exactly that size.
fn dense(data: &[f32], rows: usize, cols: usize) -> Operand<'_> {
    assert_eq!(data.len(), rows * cols, "gemm operand of the wrong size");
    Operand::row_major(data, cols)
}

/// `dst = lhs · rhs` (or `dst += lhs · rhs` when `accumulate`) on this thread, `dst` row-major
/// `m × n`, `lhs` `m × k`, `rhs` `k × n`.
pub(crate) fn gemm_into(
    dst: &mut [f32],
    [m, n, k]: [usize; 3],
    lhs: Operand,
    rhs: Operand,
    accumulate: bool,
) {
    gemm_dense(
        dst,
        [m, n, k],
        lhs,
        rhs,
        accumulate,
        gemm::Parallelism::None,
    );
}

/// [`gemm_into`] (without accumulating) on all rayon threads (gemm splits the product between
/// them): for one large product that is the whole layer.
pub(crate) fn gemm_parallel_into(
    dst: &mut [f32],
    [m, n, k]: [usize; 3],
    lhs: Operand,
    rhs: Operand,
) {
    let threads = gemm::Parallelism::Rayon(rayon::current_num_threads());
    gemm_dense(dst, [m, n, k], lhs, rhs, false, threads);
}

/// `dst = lhs · rhs` (or `dst += …` when `accumulate`) on this thread into the `m × n` block of
/// `dst` whose rows are `ldc` values apart (a block of a larger row-major matrix).
pub(crate) fn gemm_block_into(
    dst: &mut [f32],
    ldc: usize,
    [m, n, k]: [usize; 3],
    lhs: Operand,
    rhs: Operand,
    accumulate: bool,
) {
    gemm_block(
        dst,
        ldc,
        [m, n, k],
        lhs,
        rhs,
        accumulate,
        gemm::Parallelism::None,
    );
}

/// [`gemm_block`] into a row-major `m × n` slice (rows `n` values apart).
fn gemm_dense(
    dst: &mut [f32],
    [m, n, k]: [usize; 3],
    lhs: Operand,
    rhs: Operand,
    accumulate: bool,
    parallelism: gemm::Parallelism,
) {
    gemm_block(dst, n, [m, n, k], lhs, rhs, accumulate, parallelism);
}

/// [`gemm_at`] into the `m × n` block of `dst` whose rows are `ldc` values apart, checked to
/// lie in `dst`.
fn gemm_block(
    dst: &mut [f32],
    ldc: usize,
    [m, n, k]: [usize; 3],
    lhs: Operand,
    rhs: Operand,
    accumulate: bool,
    parallelism: gemm::Parallelism,
) {
    assert!(
        m == 0 || n == 0 || (m - 1) * ldc + n <= dst.len(),
        "gemm output block out of bounds"
    );
    // SAFETY: the assert keeps every element gemm writes (dst at i·ldc + j, i < m, j < n) in
    // bounds, and `gemm_at` checks the operands; dst is borrowed mutably, so it aliases neither.
    unsafe {
        gemm_at(
            dst.as_mut_ptr(),
            ldc,
            [m, n, k],
            lhs,
            rhs,
            accumulate,
            parallelism,
        )
    }
}

/// `c = lhs · rhs` (or `c += …` when `accumulate`) into `c`, whose rows are `ldc` values
/// apart: the one gemm call that [`matmul`], [`gemm_into`] and [`ColumnBlock::matmul`] share.
///
/// # Safety
/// `c + i·ldc + j` must be valid for writes (and, with `accumulate`, for reads of initialised
/// values) for i < m, j < n, not alias `lhs` or `rhs`, and not be accessed by anything else
/// meanwhile.
unsafe fn gemm_at(
    c: *mut f32,
    ldc: usize,
    [m, n, k]: [usize; 3],
    lhs: Operand,
    rhs: Operand,
    accumulate: bool,
    parallelism: gemm::Parallelism,
) {
    assert!(
        lhs.covers(m, k) && rhs.covers(k, n),
        "gemm operands of the wrong size"
    );
    // SAFETY: `lhs` is read at `i·row + p·col` and `rhs` at `p·row + j·col`, in bounds (the
    // assert); `c` is written at `i·ldc + j` as the caller guarantees.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c,
            1,
            ldc as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.col as isize,
            lhs.row as isize,
            rhs.data.as_ptr(),
            rhs.col as isize,
            rhs.row as isize,
            if accumulate { 1.0 } else { 0.0 },
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// A row-major `m × n` output that parallel tasks fill in disjoint ranges of columns (the
/// im2col path's blocks of output positions): gemm writes each block straight into place, so no
/// block needs a buffer of its own to zero and copy back (~4 MB of each at 224², a batch-1
/// forward's largest memset and memmove).
pub(crate) struct ColumnBlocks<'a> {
    ptr: *mut f32,
    n: usize,
    m: usize,
    /// Column ranges, one per block, disjoint and ascending.
    starts: &'a [usize],
    taken: Vec<std::sync::atomic::AtomicBool>,
    _data: std::marker::PhantomData<&'a mut [f32]>,
}

// SAFETY: the blocks handed out ([`ColumnBlocks::take`]) cover disjoint columns, and each is
// handed out once, so threads holding different blocks never touch the same element.
unsafe impl Send for ColumnBlocks<'_> {}
// SAFETY: as for `Send`: shared use only hands out disjoint blocks.
unsafe impl Sync for ColumnBlocks<'_> {}

impl<'a> ColumnBlocks<'a> {
    /// `data` (`m × n`) split at `starts` (ascending, the first 0): block `i` is columns
    /// `starts[i] .. starts[i + 1]` (the last to `n`).
    pub fn new(data: &'a mut [f32], m: usize, n: usize, starts: &'a [usize]) -> Self {
        assert_eq!(data.len(), m * n, "an {m}×{n} output");
        assert!(
            starts.first() == Some(&0)
                && starts.windows(2).all(|w| w[0] < w[1])
                && starts.last() < Some(&n),
            "ascending block starts from 0 within {n} columns"
        );
        Self {
            ptr: data.as_mut_ptr(),
            n,
            m,
            starts,
            taken: starts
                .iter()
                .map(|_| std::sync::atomic::AtomicBool::new(false))
                .collect(),
            _data: std::marker::PhantomData,
        }
    }

    /// Block `i`, once.
    ///
    /// # Panics
    /// If block `i` was taken before.
    pub fn take(&self, i: usize) -> ColumnBlock<'_> {
        let again = self.taken[i].swap(true, std::sync::atomic::Ordering::Relaxed);
        assert!(!again, "block {i} taken twice");
        let start = self.starts[i];
        let end = self.starts.get(i + 1).copied().unwrap_or(self.n);
        ColumnBlock {
            blocks: self,
            start,
            width: end - start,
        }
    }
}

/// Columns `start .. start + width` of every row of a [`ColumnBlocks`] output.
pub(crate) struct ColumnBlock<'a> {
    blocks: &'a ColumnBlocks<'a>,
    start: usize,
    width: usize,
}

impl ColumnBlock<'_> {
    /// Columns in the block.
    pub fn width(&self) -> usize {
        self.width
    }

    /// First column.
    pub fn start(&self) -> usize {
        self.start
    }

    /// `block = a · b` for row-major `a` (`m × k`) and `b` (`k × width`), on this thread.
    pub fn matmul(&mut self, a: &[f32], b: &[f32], k: usize) {
        let (m, n, w) = (self.blocks.m, self.blocks.n, self.width);
        // SAFETY: the output is written at `ptr + i·n + start + j` for i < m, j < width, inside
        // the `m × n` buffer (`start + width ≤ n`) and in this block's columns only, which no
        // other block covers; `a` and `b` are checked by `gemm_at` and cannot alias the
        // output, which `ColumnBlocks` borrows mutably.
        let (a, b) = (dense(a, m, k), dense(b, k, w));
        unsafe {
            gemm_at(
                self.blocks.ptr.add(self.start),
                n,
                [m, w, k],
                a,
                b,
                false,
                gemm::Parallelism::None,
            );
        }
    }

    /// Row `c`'s columns of the block.
    pub fn row_mut(&mut self, c: usize) -> &mut [f32] {
        assert!(c < self.blocks.m, "row {c} of {}", self.blocks.m);
        // SAFETY: `c · n + start + width ≤ m · n`: in bounds; these columns belong to this
        // block alone, and `&mut self` keeps one row borrowed at a time.
        unsafe {
            std::slice::from_raw_parts_mut(
                self.blocks.ptr.add(c * self.blocks.n + self.start),
                self.width,
            )
        }
    }
}

/// `relu?(row + bias + residual?)` in place: a convolution's epilogue on a run of one output
/// channel.
pub(crate) fn bias_residual_relu(row: &mut [f32], bias: f32, residual: Option<&[f32]>, relu: bool) {
    match residual {
        Some(r) => row.iter_mut().zip(r).for_each(|(v, &r)| *v += bias + r),
        None => row.iter_mut().for_each(|v| *v += bias),
    }
    if relu {
        row.iter_mut().for_each(|v| *v = v.max(0.0));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_blocks_fill_their_own_columns() {
        // a (2×2) · b (2×5), the output split into blocks of columns 0..2, 2..3, 3..5.
        let (a, b) = ([1., 2., 3., 4.], [1., 0., 2., 1., 0., 0., 1., 3., 1., 2.]);
        let mut expected = vec![0.0; 10];
        matmul(&a, &b, &mut expected, 2, 2, 5, false);
        let mut out = vec![f32::NAN; 10];
        let starts = [0, 2, 3];
        let blocks = ColumnBlocks::new(&mut out, 2, 5, &starts);
        for i in [2, 0, 1] {
            let mut block = blocks.take(i);
            let cols: Vec<f32> = (0..2)
                .flat_map(|p| b[p * 5 + block.start()..][..block.width()].to_vec())
                .collect();
            block.matmul(&a, &cols, 2);
            block.row_mut(1)[0] += 100.0;
        }
        // Each block's first column of row 1.
        for start in starts {
            expected[5 + start] += 100.0;
        }
        assert_eq!(out, expected);
        assert!(std::panic::catch_unwind(|| {
            let mut out = vec![0.0; 10];
            let blocks = ColumnBlocks::new(&mut out, 2, 5, &starts);
            let _first = blocks.take(1);
            let _again = blocks.take(1);
        })
        .is_err());
    }

    #[test]
    fn column_phases_hold_every_column_of_every_phase() {
        // Strides 1–3, widths even and odd, a 1-column plane, and images on both sides of
        // the parallel threshold; the old buffer's contents must not show through.
        for (c, h, w, s) in [
            (2, 3, 5, 2),
            (1, 4, 6, 2),
            (3, 2, 7, 3),
            (2, 2, 4, 1),
            (1, 3, 1, 2),
            (2, 2, 2, 3),
            (1, 3, 9, 4),
            (4, 130, 129, 2),
            (3, 130, 129, 2),
        ] {
            let image: Vec<f32> = (0..c * h * w).map(|i| i as f32 + 1.0).collect();
            let stale = vec![f32::NAN; ColumnPhases::buffer_len([c, h, w], s) + 3];
            let phases = ColumnPhases::new(&image, [c, h, w], s, stale, c > 2);
            let wq = w.div_ceil(s);
            for ci in 0..c {
                for iy in 0..h {
                    for first in 0..s {
                        let got = phases.segment(ci, iy, first, wq);
                        for (j, &v) in got.iter().enumerate() {
                            let x = first + j * s;
                            let want = if x < w {
                                image[(ci * h + iy) * w + x]
                            } else {
                                0.0
                            };
                            assert_eq!(v, want, "{c}×{h}×{w}, s {s}: {ci},{iy},{x}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn matmul_is_row_major() {
        // [[1, 2], [3, 4], [5, 6]] · [[1, 0, 2], [0, 1, 3]]
        let mut c = vec![0.0; 9];
        matmul(
            &[1., 2., 3., 4., 5., 6.],
            &[1., 0., 2., 0., 1., 3.],
            &mut c,
            3,
            2,
            3,
            false,
        );
        assert_eq!(c, vec![1., 2., 8., 3., 4., 18., 5., 6., 28.]);
    }
}
