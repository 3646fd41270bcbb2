//! [`super`]'s convolutions of layers with few output pixels (at most [`MAX_PIXELS`]), output
//! pixel by output pixel, multiplying only the taps that fall inside the image: the demo's
//! stride-2 layers 3 and 4 at 56² px (7² → 4² and 4² → 2², of whose taps 69 % are inside)
//! and, at the quick demo's 32² px, layer 4's 1×1 images (one tap of 9). `im2col` multiplies
//! the padding too, and its GEMMs' inner dimension is a handful of pixels per image.
//!
//! The images are copied channel-last (`[n, h·w, c]`) and the weights as `[c, k·k, c_out]`,
//! so every product reads its operands in place, with the images as the GEMM's rows:
//! - forward, per output pixel `q` and tap `t` inside the image (joining it to input pixel
//!   `p`): `y_q (n × c_out) += x_p (n × c) · W_t (c × c_out)`;
//! - input gradient, the same pairs: `dx_p (n × c) += dy_q (n × c_out) · W_tᵀ`;
//! - weight gradient, per output pixel and kernel row `ky`: `dW_{ky, kx…} (kx·c × c_out) +=
//!   x_{row}ᵀ · dy_q`, with `kx…` the row's taps inside the image (consecutive input pixels, so
//!   consecutive channel-last values).
//!
//! Each rayon thread computes its own range of the result's columns (output channels, or input
//! channels for the input gradient) for all images, so each packs only its part of the weights
//! and no partial sums are added; every value is summed in the same order on every run with the
//! same thread count.

use rayon::prelude::*;

use crate::gemm::{gemm_block_into, Operand};
use crate::scratch::{give_scratch, take_scratch};

/// Most output pixels per image for which [`Pixels::of`] takes a layer. At 56² px ResNet's
/// layer 2 has 7² outputs, 91 % of whose stride-2 taps are inside: left to `im2col`.
pub(super) const MAX_PIXELS: usize = 16;

/// Columns of a thread's range are a multiple of this (whole SIMD registers).
const COLUMN_ALIGN: usize = 16;

/// The geometry of a layer taken by this module.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pixels {
    c: usize,
    co: usize,
    h: usize,
    w: usize,
    k: usize,
    stride: usize,
    pad: usize,
    ho: usize,
    wo: usize,
}

impl Pixels {
    /// The geometry of a `k×k` convolution of `[c, h, w]` images to `co` channels, when it has
    /// at most [`MAX_PIXELS`] output pixels and more than one tap (a 1×1 layer has no padding
    /// to skip).
    pub(super) fn of(
        [c, h, w]: [usize; 3],
        co: usize,
        k: usize,
        stride: usize,
        pad: usize,
    ) -> Option<Self> {
        let out = |len: usize| {
            (len + 2 * pad)
                .checked_sub(k)
                .map(|d| d / stride.max(1) + 1)
        };
        let (ho, wo) = (out(h)?, out(w)?);
        (k > 1 && stride > 0 && ho * wo <= MAX_PIXELS).then_some(Self {
            c,
            co,
            h,
            w,
            k,
            stride,
            pad,
            ho,
            wo,
        })
    }

    /// Output pixels per image.
    fn pixels(&self) -> usize {
        self.ho * self.wo
    }

    /// The kernel indices `lo..hi` of output index `o` whose input index `o·stride + t − pad`
    /// lies in `0..len`.
    fn taps(&self, o: usize, len: usize) -> (usize, usize) {
        let start = o * self.stride;
        let lo = self.pad.saturating_sub(start).min(self.k);
        let hi = (len + self.pad).saturating_sub(start).min(self.k);
        (lo, hi.max(lo))
    }

    /// Every output pixel's inside kernel rows, each as `(q, ky, input pixel of kernel column
    /// kx0, kx0..kx1)`, in a fixed order.
    fn rows(&self) -> Vec<(usize, usize, usize, (usize, usize))> {
        let mut rows = Vec::new();
        for oy in 0..self.ho {
            let (ky0, ky1) = self.taps(oy, self.h);
            for ox in 0..self.wo {
                let (kx0, kx1) = self.taps(ox, self.w);
                if kx0 == kx1 {
                    continue;
                }
                for ky in ky0..ky1 {
                    let iy = oy * self.stride + ky - self.pad;
                    let ix = ox * self.stride + kx0 - self.pad;
                    rows.push((oy * self.wo + ox, ky, iy * self.w + ix, (kx0, kx1)));
                }
            }
        }
        rows
    }

    /// `y = conv(x, W)`.
    ///
    /// # Shapes
    /// - `x`: `[n, c, h, w]`, `weight`: `[co, c, k, k]` → `[n, co, ho, wo]`
    pub(super) fn forward(&self, x: &[f32], n: usize, weight: &[f32]) -> Vec<f32> {
        let (c, co, p) = (self.c, self.co, self.pixels());
        let (hw, kk) = (self.h * self.w, self.k * self.k);
        let xt = channels_last(x, [n, c, hw]);
        let rows = self.rows();
        let ranges = column_ranges(co);
        let parts: Vec<Vec<f32>> = ranges
            .par_iter()
            .map(|&(o0, o1)| {
                let m = o1 - o0;
                // This thread's output channels of W, `[kk, c, m]`.
                let wt = weight_block(
                    weight,
                    [co, c, kk],
                    [(o0, o1), (0, c)],
                    (|i, t| t * c + i, m),
                );
                let mut part = take_scratch(n * p * m);
                part.fill(0.0);
                for &(q, ky, at, (kx0, kx1)) in &rows {
                    let kw = (kx1 - kx0) * c;
                    let lhs = Operand::row_major(&xt[at * c..], hw * c);
                    let rhs = Operand::row_major(&wt[(ky * self.k + kx0) * c * m..], m);
                    gemm_block_into(&mut part[q * m..], p * m, [n, m, kw], lhs, rhs, true);
                }
                give_scratch(wt);
                part
            })
            .collect();
        let y = from_parts(&parts, &ranges, [n, co, p], |b, q, j, m| {
            (b * p + q) * m + j
        });
        finish(xt, parts);
        y
    }

    /// `dx` of [`Self::forward`] from `dy`.
    ///
    /// # Shapes
    /// - `dy`: `[n, co, ho, wo]`, `weight`: `[co, c, k, k]` → `[n, c, h, w]`
    pub(super) fn input_grad(&self, dy: &[f32], n: usize, weight: &[f32]) -> Vec<f32> {
        let (c, co, p, hw) = (self.c, self.co, self.pixels(), self.h * self.w);
        let kk = self.k * self.k;
        let dyt = channels_last(dy, [n, co, p]);
        let rows = self.rows();
        let ranges = column_ranges(c);
        let parts: Vec<Vec<f32>> = ranges
            .par_iter()
            .map(|&(i0, i1)| {
                let m = i1 - i0;
                // This thread's input channels of W, `[kk, m, co]`.
                let wt = weight_block(
                    weight,
                    [co, c, kk],
                    [(0, co), (i0, i1)],
                    (|i, t| t * m + i - i0, co),
                );
                let mut part = take_scratch(n * hw * m);
                part.fill(0.0);
                for &(q, ky, at, (kx0, kx1)) in &rows {
                    let lhs = Operand::row_major(&dyt[q * co..], p * co);
                    // W_{ky, kx…}ᵀ (co × kx·m): element (o, r) is wt[(t0·m + r)·co + o].
                    let rhs = Operand::col_major(&wt[(ky * self.k + kx0) * m * co..], co);
                    let kw = (kx1 - kx0) * m;
                    let dst = &mut part[at * m..];
                    gemm_block_into(dst, hw * m, [n, kw, co], lhs, rhs, true);
                }
                give_scratch(wt);
                part
            })
            .collect();
        let dx = from_parts(&parts, &ranges, [n, c, hw], |b, q, j, m| {
            (b * hw + q) * m + j
        });
        finish(dyt, parts);
        dx
    }

    /// `dW` of [`Self::forward`] from `x` and `dy`.
    ///
    /// # Shapes
    /// - `x`: `[n, c, h, w]`, `dy`: `[n, co, ho, wo]` → `[co, c, k, k]`
    pub(super) fn weight_grad(&self, x: &[f32], dy: &[f32], n: usize) -> Vec<f32> {
        let (c, co, p, hw, kk) = (
            self.c,
            self.co,
            self.pixels(),
            self.h * self.w,
            self.k * self.k,
        );
        let xt = channels_last(x, [n, c, hw]);
        let dyt = channels_last(dy, [n, co, p]);
        let rows = self.rows();
        let ranges = column_ranges(co);
        let parts: Vec<Vec<f32>> = ranges
            .par_iter()
            .map(|&(o0, o1)| {
                let m = o1 - o0;
                // dWᵀ's rows (tap, input channel), the columns this thread's output channels.
                let mut part = take_scratch(kk * c * m);
                part.fill(0.0);
                for &(q, ky, at, (kx0, kx1)) in &rows {
                    let kw = (kx1 - kx0) * c;
                    // x_rowᵀ (kw × n): element (r, b) is xt[b·hw·c + at·c + r].
                    let lhs = Operand::col_major(&xt[at * c..], hw * c);
                    let rhs = Operand::row_major(&dyt[q * co + o0..], p * co);
                    let dst = &mut part[(ky * self.k + kx0) * c * m..];
                    gemm_block_into(dst, m, [kw, m, n], lhs, rhs, true);
                }
                part
            })
            .collect();
        // dW[o][i][t] is part[(t·c + i)·m + o − o0] of the range holding o: read a line of
        // part at a time (its rows' stride is a power of two), for COLUMN_ALIGN filters (one
        // range holds them all: ranges start at multiples of COLUMN_ALIGN).
        let mut dw = vec![0f32; co * c * kk];
        dw.par_chunks_mut((COLUMN_ALIGN * c * kk).max(1))
            .enumerate()
            .for_each(|(block, filters)| {
                let first = block * COLUMN_ALIGN;
                let r = ranges.partition_point(|&(_, o1)| o1 <= first);
                let ((o0, o1), part) = (ranges[r], &parts[r]);
                let m = o1 - o0;
                for i in 0..c {
                    for t in 0..kk {
                        let row = &part[(t * c + i) * m + first - o0..];
                        for (j, filter) in filters.chunks_exact_mut(c * kk).enumerate() {
                            filter[i * kk + t] = row[j];
                        }
                    }
                }
            });
        give_scratch(dyt);
        finish(xt, parts);
        dw
    }
}

/// Contiguous ranges of `len` columns, one per rayon thread (fewer when `len` is small), each a
/// multiple of [`COLUMN_ALIGN`] but the last.
fn column_ranges(len: usize) -> Vec<(usize, usize)> {
    let threads = rayon::current_num_threads().max(1);
    let step = len.div_ceil(threads).next_multiple_of(COLUMN_ALIGN).max(1);
    (0..len)
        .step_by(step)
        .map(|a| (a, (a + step).min(len)))
        .collect()
}

/// `[n, c, p]` as `[n, p, c]`, in a scratch buffer.
fn channels_last(src: &[f32], [n, c, p]: [usize; 3]) -> Vec<f32> {
    assert_eq!(src.len(), n * c * p, "a [n, c, pixels] tensor");
    let mut dst = take_scratch(n * c * p);
    dst.par_chunks_mut((c * p).max(1))
        .zip(src.par_chunks((c * p).max(1)))
        .for_each(|(d, s)| {
            for (i, plane) in s.chunks_exact(p.max(1)).enumerate() {
                for (q, &v) in plane.iter().enumerate() {
                    d[q * c + i] = v;
                }
            }
        });
    dst
}

/// Output channels `o0..o1` and input channels `i0..i1` of the weights `[co, c, kk]` (all
/// taps) as a matrix with rows `ld` values apart: value `(o, i, t)` in row `row(i, t)`, column
/// `o − o0`, in a scratch buffer. [`COLUMN_ALIGN`] filters at a time, tap by tap, so that the
/// writes are runs of consecutive values in consecutive rows (filter by filter, the writes'
/// stride of a power of two kept too few cache sets: 4.5 ms a thread at 256 × 512 channels;
/// input channel by input channel, 1.5 ms).
fn weight_block(
    weight: &[f32],
    [co, c, kk]: [usize; 3],
    [(o0, o1), (i0, i1)]: [(usize, usize); 2],
    (row, ld): (impl Fn(usize, usize) -> usize, usize),
) -> Vec<f32> {
    assert_eq!(weight.len(), co * c * kk, "weights [co, c, k, k]");
    let mut block = take_scratch((o1 - o0) * (i1 - i0) * kk);
    let filter_len = c * kk;
    for first in (o0..o1).step_by(COLUMN_ALIGN) {
        let count = COLUMN_ALIGN.min(o1 - first);
        let filters = &weight[first * filter_len..(first + count) * filter_len];
        for t in 0..kk {
            for i in i0..i1 {
                let at = row(i, t) * ld + first - o0;
                let dst = &mut block[at..at + count];
                let src = filters[i * kk + t..].iter().step_by(filter_len);
                dst.iter_mut().zip(src).for_each(|(d, &v)| *d = v);
            }
        }
    }
    block
}

/// The `[n, cols, p]` result (channel-first) from the threads' parts: column `j` of range `r`
/// (of width `m`) for image `b` and pixel `q` is `parts[r][at(b, q, j, m)]`.
fn from_parts(
    parts: &[Vec<f32>],
    ranges: &[(usize, usize)],
    [n, cols, p]: [usize; 3],
    at: impl Fn(usize, usize, usize, usize) -> usize + Sync,
) -> Vec<f32> {
    let mut out = vec![0f32; n * cols * p];
    out.par_chunks_mut((cols * p).max(1))
        .enumerate()
        .for_each(|(b, image)| {
            for (part, &(c0, c1)) in parts.iter().zip(ranges) {
                let m = c1 - c0;
                for j in 0..m {
                    for (q, v) in image[(c0 + j) * p..][..p].iter_mut().enumerate() {
                        *v = part[at(b, q, j, m)];
                    }
                }
            }
        });
    out
}

/// Returns a call's scratch buffers to the pool.
fn finish(input: Vec<f32>, parts: Vec<Vec<f32>>) {
    std::iter::once(input).chain(parts).for_each(give_scratch);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{check_on_one_and_two_threads, direct_conv, values};

    /// The forward, the input gradient and the weight gradient equal the direct convolution's
    /// on one thread and on two: the demo's stride-2 layer shapes (7² → 4², 4² → 2²), 3×3 on
    /// 1×1 images, odd sizes, a 7×7 kernel, padding wider than the image, and channel counts
    /// that split into ranges of 16 and a remainder.
    #[test]
    fn equals_the_direct_convolution() {
        for (n, c, co, k, s, pad, h, w) in [
            (3, 5, 7, 3, 2, 1, 7, 7),
            (2, 16, 40, 3, 2, 1, 4, 4),
            (2, 40, 24, 3, 2, 1, 4, 4),
            (4, 8, 33, 3, 1, 1, 1, 1),
            (2, 3, 6, 3, 2, 1, 7, 5),
            (1, 4, 20, 3, 1, 0, 5, 4),
            (2, 3, 5, 7, 2, 3, 5, 6),
            (2, 2, 3, 3, 1, 2, 1, 2),
        ] {
            let g = Pixels::of([c, h, w], co, k, s, pad).expect("few output pixels");
            let (x, wt, dy) = (
                values(n * c * h * w, 1),
                values(co * c * k * k, 2),
                values(n * co * g.pixels(), 3),
            );
            let reference = direct_conv(&x, &wt, &dy, [n, c, h, w], [co, k, s, pad]);
            let case = format!("n{n} {c}->{co} k{k} s{s} p{pad} {h}x{w}");
            check_on_one_and_two_threads(&case, &reference, || {
                [
                    g.forward(&x, n, &wt),
                    g.input_grad(&dy, n, &wt),
                    g.weight_grad(&x, &dy, n),
                ]
            });
        }
    }

    /// The layers taken: few output pixels and a kernel wider than 1; the demo's layer 2 (7²
    /// outputs) and its 1×1 downsampling are not.
    #[test]
    fn takes_small_outputs_of_wide_kernels() {
        assert!(Pixels::of([256, 4, 4], 512, 3, 2, 1).is_some());
        assert!(Pixels::of([128, 7, 7], 256, 3, 2, 1).is_some());
        assert!(Pixels::of([64, 14, 14], 128, 3, 2, 1).is_none());
        assert!(Pixels::of([128, 7, 7], 256, 1, 2, 0).is_none());
        assert!(Pixels::of([3, 1, 1], 8, 3, 1, 0).is_none());
    }

    /// The taps inside the image: layer 3's 7² → 4² keeps 10 of 12 per axis, 100 of 144 in all.
    #[test]
    fn counts_the_taps_inside() {
        let g = Pixels::of([1, 7, 7], 1, 3, 2, 1).unwrap();
        let per_axis: usize = (0..4).map(|o| g.taps(o, 7)).map(|(a, b)| b - a).sum();
        assert_eq!(per_axis, 10);
        let taps: usize = g.rows().iter().map(|&(_, _, _, (a, b))| b - a).sum();
        assert_eq!(taps, 100);
    }
}
