//! The tiled transpose of a weight gradient computed as dWᵀ (the strided GEMM operands and the
//! single-threaded gemm call are [`crate::inference::kernels::gemm_into`]'s).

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
