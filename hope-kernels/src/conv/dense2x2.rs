//! [`super`]'s 3×3 stride-1 convolutions (padding 1) of 2×2 images as one dense matrix product
//! each: every output pixel of a 2×2 image sees every input pixel through one of the 9 taps, so
//! the layer is the linear map `y (n × 4·out) = x (n × 4·in) · Tᵀ` with
//! `T[(o, q), (i, p)] = W[o, i, a − y + 1, b − x + 1]` for input pixel `p = (a, b)` and output
//! pixel `q = (y, x)`. `x` and `y` are the images as they lie in memory (`[n, c, 2, 2]` is
//! `[n, 4c]`), and `T` holds each weight as often as it is used (4 × 4 of the 9 taps per
//! channel pair): no padding is multiplied, and the forward, the input gradient (`dx = dy · T`)
//! and the weight gradient (`dT = dyᵀ · x`, folded back onto the taps) are one large GEMM each.
//!
//! The demo's layer 4 (512 channels at 2² at its 56² px input) took 8.1–8.4 ms forward by
//! Winograd's F(2×2, 3×3), whose transforms of one tile per image cost more than its GEMMs
//! (split in a variant that ran the batch as one block: filters 1.8 ms, input transform 2.4 on
//! one thread, GEMMs 3.3, output transform 1.2). `T` has `16 · out · in` values (16 MB at 512
//! channels), built on every call as Winograd's filters are.

use rayon::prelude::*;

use crate::gemm::{gemm_parallel_into, Operand};
use crate::parallel::par_chunks_zeroed;
use crate::scratch::{give_scratch, take_scratch};

/// Pixels of a 2×2 image.
const PIXELS: usize = 4;

/// Whether [`forward`], [`input_grad`] and [`weight_grad`] compute this convolution: a 3×3
/// kernel, stride 1, padding 1, on 2×2 images.
pub(super) fn applies([h, w]: [usize; 2], k: usize, stride: usize, padding: usize) -> bool {
    k == 3 && stride == 1 && padding == 1 && h == 2 && w == 2
}

/// The tap of a 3×3 kernel that joins input pixel `p` to output pixel `q` of a 2×2 image
/// (row-major pixels, row-major taps).
fn tap(p: usize, q: usize) -> usize {
    let ((a, b), (y, x)) = ((p / 2, p % 2), (q / 2, q % 2));
    (a + 1 - y) * 3 + (b + 1 - x)
}

/// `T` (`[4·out, 4·in]`, row-major, in a scratch buffer) from the weights `[out, in, 3, 3]`:
/// output channel by output channel in parallel, each reading its own filters once.
fn dense_filters(weight: &[f32], co: usize, c: usize) -> Vec<f32> {
    assert_eq!(weight.len(), co * c * 9, "3×3 weights");
    let mut t = take_scratch(PIXELS * co * PIXELS * c);
    // At least 1: filters without inputs have no values to write.
    t.par_chunks_mut((PIXELS * PIXELS * c).max(1))
        .enumerate()
        .for_each(|(o, rows)| {
            for (q, row) in rows.chunks_exact_mut(PIXELS * c).enumerate() {
                for (i, values) in row.chunks_exact_mut(PIXELS).enumerate() {
                    let filter = &weight[(o * c + i) * 9..][..9];
                    for (p, v) in values.iter_mut().enumerate() {
                        *v = filter[tap(p, q)];
                    }
                }
            }
        });
    t
}

/// `dst (n × m) = (lhs · rhs)ᵀ` for `lhs` (`m × k`, read in place) and `rhs` (`k × n`).
fn product_transposed(dst: &mut [f32], [m, n, k]: [usize; 3], lhs: Operand, rhs: Operand) {
    let mut t = take_scratch(m * n);
    gemm_parallel_into(&mut t, [m, n, k], lhs, rhs);
    let tr = &t;
    dst.par_chunks_mut(m.max(1))
        .enumerate()
        .for_each(|(j, row)| {
            for (i, v) in row.iter_mut().enumerate() {
                *v = tr[i * n + j];
            }
        });
    give_scratch(t);
}

/// `y = conv3x3(x, W)`.
///
/// # Shapes
/// - `x`: `[n, c, 2, 2]`, `weight`: `[co, c, 3, 3]` → `[n, co, 2, 2]`
pub(super) fn forward(x: &[f32], [n, c]: [usize; 2], weight: &[f32], co: usize) -> Vec<f32> {
    assert_eq!(x.len(), n * c * PIXELS, "input [n, c, 2, 2]");
    let t = dense_filters(weight, co, c);
    let (k, m) = (PIXELS * c, PIXELS * co);
    let mut y = vec![0f32; n * m];
    // yᵀ (4co × n) = T (4co × 4c) · xᵀ (4c × n).
    product_transposed(
        &mut y,
        [m, n, k],
        Operand::row_major(&t, k),
        Operand::col_major(x, k),
    );
    give_scratch(t);
    y
}

/// `dx` of [`forward`] from `dy`.
///
/// # Shapes
/// - `dy`: `[n, co, 2, 2]`, `weight`: `[co, c, 3, 3]` → `[n, c, 2, 2]`
pub(super) fn input_grad(dy: &[f32], [n, co]: [usize; 2], weight: &[f32], c: usize) -> Vec<f32> {
    assert_eq!(dy.len(), n * co * PIXELS, "output gradient [n, co, 2, 2]");
    let t = dense_filters(weight, co, c);
    let (k, m) = (PIXELS * co, PIXELS * c);
    let mut dx = vec![0f32; n * m];
    // dxᵀ (4c × n) = Tᵀ (4c × 4co, column-major: T row-major) · dyᵀ (4co × n).
    product_transposed(
        &mut dx,
        [m, n, k],
        Operand::col_major(&t, m),
        Operand::col_major(dy, k),
    );
    give_scratch(t);
    dx
}

/// `dW` of [`forward`] from `x` and `dy`: `dT = dyᵀ · x`, then each tap's weight gradient is
/// the sum of the (input, output) pixel pairs it joins, added in a fixed order.
///
/// # Shapes
/// - `x`: `[n, c, 2, 2]`, `dy`: `[n, co, 2, 2]` → `[co, c, 3, 3]`
pub(super) fn weight_grad(x: &[f32], dy: &[f32], [n, c]: [usize; 2], co: usize) -> Vec<f32> {
    assert_eq!(x.len(), n * c * PIXELS, "input [n, c, 2, 2]");
    assert_eq!(dy.len(), n * co * PIXELS, "output gradient [n, co, 2, 2]");
    let (rows, cols) = (PIXELS * co, PIXELS * c);
    let mut dt = take_scratch(rows * cols);
    // dT (4co × 4c) = dyᵀ (4co × n) · x (n × 4c).
    gemm_parallel_into(
        &mut dt,
        [rows, cols, n],
        Operand::col_major(dy, rows),
        Operand::row_major(x, cols),
    );
    let dts = &dt;
    let dw = par_chunks_zeroed(co * c * 9, c * 9, |o, dw| {
        for q in 0..PIXELS {
            let row = &dts[(o * PIXELS + q) * cols..][..cols];
            for (filter, values) in dw.chunks_exact_mut(9).zip(row.chunks_exact(PIXELS)) {
                for (p, &v) in values.iter().enumerate() {
                    filter[tap(p, q)] += v;
                }
            }
        }
    });
    give_scratch(dt);
    dw
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{check_on_one_and_two_threads, direct_conv, values};

    /// The forward, the input gradient and the weight gradient equal the direct convolution's,
    /// on one thread and on two, with input and output channels that differ.
    #[test]
    fn equals_the_direct_convolution() {
        for [n, c, co] in [[3, 5, 7], [1, 2, 1], [6, 16, 9]] {
            let (x, w, dy) = (
                values(n * c * 4, 1),
                values(co * c * 9, 2),
                values(n * co * 4, 3),
            );
            let reference = direct_conv(&x, &w, &dy, [n, c, 2, 2], [co, 3, 1, 1]);
            check_on_one_and_two_threads(&format!("n{n} {c}->{co}"), &reference, || {
                [
                    forward(&x, [n, c], &w, co),
                    input_grad(&dy, [n, co], &w, c),
                    weight_grad(&x, &dy, [n, c], co),
                ]
            });
        }
    }

    /// Every (input, output) pixel pair of a 2×2 image has its own tap: 16 pairs on 9 taps, the
    /// centre tap joining each pixel to itself.
    #[test]
    fn taps_join_every_pixel_pair() {
        let mut uses = [0; 9];
        for p in 0..PIXELS {
            for q in 0..PIXELS {
                uses[tap(p, q)] += 1;
            }
            assert_eq!(tap(p, p), 4);
        }
        assert_eq!(uses, [1, 2, 1, 2, 4, 2, 1, 2, 1]);
    }
}
