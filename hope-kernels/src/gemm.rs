//! The matrix products every convolution path runs on (the `gemm` crate): strided operands,
//! products into blocks of a larger matrix, on one thread or all of rayon's, and
//! [`ColumnBlocks`], an output that parallel tasks fill in disjoint column ranges.

/// Products smaller than this many multiply-adds run on one thread.
const PARALLEL_MACS: usize = 1 << 20;

/// `c = a · b` for row-major `a` (`m×k`), `b` (`k×n`) and `c` (`m×n`).
/// `parallel`: on all rayon threads (when large enough).
pub fn matmul(a: &[f32], b: &[f32], c: &mut [f32], m: usize, k: usize, n: usize, parallel: bool) {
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
pub struct Operand<'a> {
    data: &'a [f32],
    row: usize,
    col: usize,
}

impl<'a> Operand<'a> {
    /// A row-major matrix with rows `stride` values apart.
    pub fn row_major(data: &'a [f32], stride: usize) -> Self {
        Self {
            data,
            row: stride,
            col: 1,
        }
    }

    /// A column-major matrix (a row-major one read as its transpose), columns `stride` apart.
    pub fn col_major(data: &'a [f32], stride: usize) -> Self {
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
pub fn gemm_into(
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
pub fn gemm_parallel_into(dst: &mut [f32], [m, n, k]: [usize; 3], lhs: Operand, rhs: Operand) {
    let threads = gemm::Parallelism::Rayon(rayon::current_num_threads());
    gemm_dense(dst, [m, n, k], lhs, rhs, false, threads);
}

/// `dst = lhs · rhs` (or `dst += …` when `accumulate`) on this thread into the `m × n` block of
/// `dst` whose rows are `ldc` values apart (a block of a larger row-major matrix).
pub fn gemm_block_into(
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
pub struct ColumnBlocks<'a> {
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
pub struct ColumnBlock<'a> {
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
