//! The matrix products of [`super`]'s convolution: strided operands, one single-threaded gemm
//! call, and the tiled transpose of a weight gradient computed as dWᵀ.

use rayon::prelude::*;

/// The `cols × rows` transpose of the row-major `rows × cols` matrix `m`, in parallel bands of
/// rows of the result and `TILE`-sided tiles (element by element, a layer-4 weight gradient's
/// transpose took as long as the packing it saves).
pub(super) fn transpose(m: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    /// Side of the square tiles the transpose reads and writes.
    const TILE: usize = 32;
    assert_eq!(m.len(), rows * cols);
    let mut t = vec![0f32; m.len()];
    t.par_chunks_mut(TILE * rows)
        .enumerate()
        .for_each(|(band, out)| {
            let j0 = band * TILE;
            let jn = out.len() / rows;
            for i0 in (0..rows).step_by(TILE) {
                for i in i0..(i0 + TILE).min(rows) {
                    let src = &m[i * cols + j0..][..jn];
                    for (dj, &v) in src.iter().enumerate() {
                        out[dj * rows + i] = v;
                    }
                }
            }
        });
    t
}

/// A GEMM operand: `data[i·row + j·col]` is element `(i, j)`.
#[derive(Clone, Copy)]
pub(super) struct Operand<'a> {
    data: &'a [f32],
    row: usize,
    col: usize,
}

impl<'a> Operand<'a> {
    /// A row-major matrix with rows `stride` values apart.
    pub(super) fn row_major(data: &'a [f32], stride: usize) -> Self {
        Self {
            data,
            row: stride,
            col: 1,
        }
    }

    /// A column-major matrix (a row-major one read as its transpose), columns `stride` apart.
    pub(super) fn col_major(data: &'a [f32], stride: usize) -> Self {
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

/// `dst = lhs · rhs` (or `dst += lhs · rhs` when `accumulate`) on this thread, `dst` row-major
/// `m × n`, `lhs` `m × k`, `rhs` `k × n`.
pub(super) fn gemm_into(
    dst: &mut [f32],
    [m, n, k]: [usize; 3],
    lhs: Operand,
    rhs: Operand,
    accumulate: bool,
) {
    assert!(dst.len() >= m * n && lhs.covers(m, k) && rhs.covers(k, n));
    // SAFETY: the assert keeps every element gemm reads (lhs (i, p), rhs (p, j) for i < m,
    // p < k, j < n) and writes (dst at i·n + j) in bounds; dst is borrowed mutably, so it
    // aliases neither operand.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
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
            gemm::Parallelism::None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transpose_moves_every_element() {
        for (rows, cols) in [(1, 1), (3, 70), (33, 65), (64, 576)] {
            let m: Vec<f32> = (0..rows * cols).map(|v| v as f32).collect();
            let t = transpose(&m, rows, cols);
            for i in 0..rows {
                for j in 0..cols {
                    assert_eq!(
                        t[j * rows + i],
                        m[i * cols + j],
                        "{rows}×{cols} at ({i}, {j})"
                    );
                }
            }
        }
    }
}
