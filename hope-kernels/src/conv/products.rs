//! The in-order sum and tiled transpose of a weight gradient computed as dWᵀ (the strided GEMM
//! operands and the single-threaded gemm call are [`crate::gemm::gemm_into`]'s).

use crate::parallel::par_chunks_zeroed;
use crate::scratch::give_scratch;

/// `Σ_k parts[k]` of row-major `rows × cols` matrices (each at least `rows · cols` long), added
/// in order, as the `cols × rows` transpose: in parallel bands of rows of the result and
/// `TILE`-sided tiles (element by element, a layer-4 weight gradient's transpose took as long
/// as the packing it saves). Zeros when `parts` is empty.
fn sum_transposed(parts: &[Vec<f32>], rows: usize, cols: usize) -> Vec<f32> {
    /// Side of the square tiles the transpose reads and writes.
    const TILE: usize = 32;
    for part in parts {
        assert!(part.len() >= rows * cols, "a {rows} × {cols} partial sum");
    }
    par_chunks_zeroed(rows * cols, TILE * rows, |band, out| {
        let j0 = band * TILE;
        let jn = out.len() / rows;
        for i0 in (0..rows).step_by(TILE) {
            for i in i0..(i0 + TILE).min(rows) {
                for (k, part) in parts.iter().enumerate() {
                    let src = &part[i * cols + j0..][..jn];
                    if k == 0 {
                        for (dj, &v) in src.iter().enumerate() {
                            out[dj * rows + i] = v;
                        }
                    } else {
                        for (dj, &v) in src.iter().enumerate() {
                            out[dj * rows + i] += v;
                        }
                    }
                }
            }
        }
    })
}

/// The sum of the threads' partial weight gradients, each a `rows × cols` row-major matrix in a
/// scratch buffer (returned to the pool), added in order: the same result on every run with the
/// same thread count. Transposed to `cols × rows` when `transposed` (the gradient was computed
/// as dWᵀ). Both in parallel pieces of the result; summing and zeroing on the calling thread was
/// ~1 % of a training step at 64² px (`perf`).
pub(super) fn sum_in_order(
    partials: Vec<Vec<f32>>,
    [rows, cols]: [usize; 2],
    transposed: bool,
) -> Vec<f32> {
    let sum = if transposed {
        sum_transposed(&partials, rows, cols)
    } else {
        par_chunks_zeroed(rows * cols, SUM_PIECE, |piece, out| {
            let at = piece * SUM_PIECE;
            let mut parts = partials.iter();
            if let Some(first) = parts.next() {
                out.copy_from_slice(&first[at..at + out.len()]);
            }
            for part in parts {
                out.iter_mut().zip(&part[at..]).for_each(|(a, b)| *a += b);
            }
        })
    };
    partials.into_iter().for_each(give_scratch);
    sum
}

/// Values per parallel piece of [`sum_in_order`]'s untransposed sum.
const SUM_PIECE: usize = 1 << 14;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_in_order_and_transposes_every_element() {
        for (rows, cols) in [(1, 1), (3, 70), (33, 65), (64, 576)] {
            for parts in 0..4 {
                // Values whose float sums depend on the order, and parts longer than needed
                // (scratch buffers are).
                let part = |k: usize| -> Vec<f32> {
                    (0..rows * cols + 7)
                        .map(|v| ((v * 31 + k * 17) % 97) as f32 * 1e-3 + 1e4 * k as f32)
                        .collect()
                };
                let m: Vec<Vec<f32>> = (0..parts).map(part).collect();
                let t = sum_transposed(&m, rows, cols);
                assert_eq!(t.len(), rows * cols);
                for i in 0..rows {
                    for j in 0..cols {
                        let mut expected = m.first().map_or(0.0, |p| p[i * cols + j]);
                        for p in m.iter().skip(1) {
                            expected += p[i * cols + j];
                        }
                        assert_eq!(
                            t[j * rows + i].to_bits(),
                            expected.to_bits(),
                            "{parts} parts, {rows}×{cols} at ({i}, {j})"
                        );
                    }
                }
            }
        }
    }
}
