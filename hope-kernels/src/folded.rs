//! The inference engine's convolution: BatchNorm already folded into its weights and bias, the
//! epilogue (bias, residual, ReLU) fused, on one image at a time with every rayon thread. 3×3
//! stride-1 layers run Winograd's F(2×2, 3×3) (`winograd`), 1×1 stride-1 layers one
//! matrix product, the others im2col + GEMM in blocks of output positions that stay in cache.

use rayon::prelude::*;

use crate::epilogue::bias_residual_relu;
use crate::gemm::{matmul, ColumnBlocks};
use crate::image::{ColumnPhases, Image};
use crate::scratch::Workspace;
use crate::winograd::Winograd;

/// Floats in one block of the im2col matrix (256 KiB: it stays in a core's L2 cache).
const COLS_BLOCK: usize = 1 << 16;
/// Output positions per block, at least.
const MIN_BLOCK: usize = 32;

/// Output `[rows, columns]` of a sliding window (convolution or pooling) over `input`.
pub fn output_size(
    input: [usize; 2],
    kernel: [usize; 2],
    stride: [usize; 2],
    pad: [usize; 2],
) -> [usize; 2] {
    [0, 1].map(|i| (input[i] + 2 * pad[i] - kernel[i]) / stride[i] + 1)
}

/// A convolution with bias (BatchNorm folded in): weights `[out, in · kh · kw]` row-major.
#[derive(Debug, Clone)]
pub struct ConvLayer {
    out_c: usize,
    in_c: usize,
    kernel: [usize; 2],
    stride: [usize; 2],
    pad: [usize; 2],
    weight: Vec<f32>,
    bias: Vec<f32>,
    /// The transformed filters, for a 3×3 convolution with stride 1 and padding 1: such layers
    /// use Winograd's F(2×2, 3×3) at every size (at 224×224 input, the first version took
    /// ResNet10 from 32.6 ms to 29.5 ms on the 56², 28² and 14² stages, to 28.1 ms on all four;
    /// `cargo bench -p hope-model --bench model`).
    winograd: Option<Winograd>,
}

impl ConvLayer {
    /// A convolution of `in_c` channels to `out_c` with `kernel` (`[kh, kw]`), `stride` and
    /// symmetric zero padding `pad` (`[rows, columns]`); `weight` is `[out_c, in_c, kh, kw]`
    /// row-major and `bias` `[out_c]` (the BatchNorm folded in). One group, no dilation.
    ///
    /// # Panics
    /// If the weight or bias has another length, or a stride is 0.
    pub fn new(
        weight: Vec<f32>,
        bias: Vec<f32>,
        [out_c, in_c, kh, kw]: [usize; 4],
        stride: [usize; 2],
        pad: [usize; 2],
    ) -> Self {
        assert_eq!(
            weight.len(),
            out_c * in_c * kh * kw,
            "a [{out_c}, {in_c}, {kh}, {kw}] weight"
        );
        assert_eq!(bias.len(), out_c, "a bias per output channel");
        assert!(stride[0] > 0 && stride[1] > 0, "a stride of 0");
        let winograd = ([kh, kw] == [3, 3] && stride == [1, 1] && pad == [1, 1])
            .then(|| Winograd::new(&weight, out_c, in_c));
        Self {
            out_c,
            in_c,
            kernel: [kh, kw],
            stride,
            pad,
            weight,
            bias,
            winograd,
        }
    }

    /// `relu?(conv(x) + bias + residual?)`, with buffers from `ws`.
    ///
    /// # Shapes
    /// - `x`: `[in, H, W]` → `[out, H', W']`; `residual`, if any: `[out, H', W']`
    pub fn forward(
        &self,
        x: &Image,
        residual: Option<&Image>,
        relu: bool,
        ws: &mut Workspace,
    ) -> Image {
        if let Some(winograd) = &self.winograd {
            return winograd.forward(x, &self.bias, residual, relu, ws);
        }
        let k = self.in_c * self.kernel[0] * self.kernel[1];
        self.forward_blocks(x, residual, relu, ws, (COLS_BLOCK / k).max(MIN_BLOCK))
    }

    /// [`forward`](Self::forward) with `width` output positions per im2col block.
    fn forward_blocks(
        &self,
        x: &Image,
        residual: Option<&Image>,
        relu: bool,
        ws: &mut Workspace,
        width: usize,
    ) -> Image {
        assert_eq!(x.c, self.in_c, "input channels");
        let [oh, ow] = output_size([x.h, x.w], self.kernel, self.stride, self.pad);
        let (m, k, n) = (
            self.out_c,
            self.in_c * self.kernel[0] * self.kernel[1],
            oh * ow,
        );
        let mut data = ws.take(m * n);
        // Over `columns` of the output's row `c`.
        let epilogue = |c: usize, row: &mut [f32], columns: std::ops::Range<usize>| {
            let r = residual.map(|r| &r.data[c * n + columns.start..c * n + columns.end]);
            bias_residual_relu(row, self.bias[c], r, relu);
        };
        if self.kernel == [1, 1] && self.stride == [1, 1] && self.pad == [0, 0] {
            // The input is its own im2col matrix.
            matmul(&self.weight, &x.data, &mut data, m, k, n, true);
            data.par_chunks_mut(n)
                .enumerate()
                .for_each(|(c, row)| epilogue(c, row, 0..n));
        } else {
            // Blocks of output positions, each im2col'd into a buffer that stays in cache and
            // multiplied on one thread, the blocks in parallel.
            let width = width.clamp(1, n);
            let starts: Vec<usize> = (0..n).step_by(width).collect();
            // A strided layer reads its input by column phase (see `im2col`).
            let phased = (self.stride[1] > 1).then(|| {
                let (shape, s) = ([x.c, x.h, x.w], self.stride[1]);
                let buffer = ws.take(ColumnPhases::buffer_len(shape, s));
                ColumnPhases::new(&x.data, shape, s, buffer, true)
            });
            let blocks = ColumnBlocks::new(&mut data, m, n, &starts);
            (0..starts.len())
                .into_par_iter()
                .for_each_init(Vec::new, |cols, i| {
                    let mut block = blocks.take(i);
                    let (start, nb) = (block.start(), block.width());
                    cols.resize(k * nb, 0.0);
                    self.im2col(x, phased.as_ref(), ow, start, &mut cols[..k * nb]);
                    block.matmul(&self.weight, &cols[..k * nb], k);
                    for c in 0..m {
                        epilogue(c, block.row_mut(c), start..start + nb);
                    }
                });
            if let Some(phased) = phased {
                ws.give_buffer(phased.into_buffer());
            }
        }
        Image {
            c: self.out_c,
            h: oh,
            w: ow,
            data,
        }
    }

    /// The im2col matrix for output positions `start..start + nb` (`nb = cols.len() / k`):
    /// row `(c · kh + ky) · kw + kx` is input plane `c` shifted by `(ky, kx)` and sampled with
    /// the stride, zero outside the image, so that `weight · cols` is the convolution. With a
    /// column stride `s > 1`, `phased` is `x` split by [`ColumnPhases`], from which each strided
    /// row segment is one contiguous copy (the stem's im2col, gathered element by element, was
    /// ~10 % of a ResNet10 forward at batch 1).
    fn im2col(
        &self,
        x: &Image,
        phased: Option<&ColumnPhases>,
        ow: usize,
        start: usize,
        cols: &mut [f32],
    ) {
        let [kh, kw] = self.kernel;
        let [sy, sx] = self.stride;
        let [py, px] = self.pad;
        let nb = cols.len() / (self.in_c * kh * kw);
        for (row, out) in cols.chunks_mut(nb).enumerate() {
            let (c, ky, kx) = (row / (kh * kw), (row / kw) % kh, row % kw);
            let plane = x.plane(c);
            // Output positions p = oy · ow + ox, a row segment at a time.
            let mut p = start;
            let mut out = &mut out[..];
            while !out.is_empty() {
                let (oy, ox0) = (p / ow, p % ow);
                let len = (ow - ox0).min(out.len());
                let (dst, rest) = out.split_at_mut(len);
                out = rest;
                p += len;
                let iy = (oy * sy + ky).wrapping_sub(py);
                if iy >= x.h {
                    dst.fill(0.0);
                    continue;
                }
                let src = &plane[iy * x.w..(iy + 1) * x.w];
                // ix = ox · sx + kx − px is inside the row for ox in lo..hi.
                let lo = px.saturating_sub(kx).div_ceil(sx).clamp(ox0, ox0 + len);
                let hi = (x.w + px)
                    .saturating_sub(kx)
                    .div_ceil(sx)
                    .clamp(lo, ox0 + len);
                let (l, h) = (lo - ox0, hi - ox0);
                dst[..l].fill(0.0);
                dst[h..].fill(0.0);
                if l == h {
                    continue;
                }
                let first = lo * sx + kx - px;
                if sx == 1 {
                    dst[l..h].copy_from_slice(&src[first..first + h - l]);
                } else {
                    let phased = phased.expect("column phases of a strided layer");
                    dst[l..h].copy_from_slice(phased.segment(c, iy, first, h - l));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{direct_conv, max_rel, values};

    fn image(c: usize, h: usize, w: usize, seed: u32) -> Image {
        Image {
            c,
            h,
            w,
            data: values(c * h * w, seed),
        }
    }

    /// `relu(conv(x) + bias + residual)` in f64.
    fn reference(x: &Image, layer: &ConvLayer, residual: Option<&Image>, relu: bool) -> Vec<f64> {
        let [k, _] = layer.kernel;
        let [oh, ow] = output_size([x.h, x.w], layer.kernel, layer.stride, layer.pad);
        let dy = vec![0f32; layer.out_c * oh * ow];
        let [y, _, _] = direct_conv(
            &x.data,
            &layer.weight,
            &dy,
            [1, x.c, x.h, x.w],
            [layer.out_c, k, layer.stride[0], layer.pad[0]],
        );
        y.iter()
            .enumerate()
            .map(|(i, v)| {
                let v = v
                    + f64::from(layer.bias[i / (oh * ow)])
                    + residual.map_or(0.0, |r| f64::from(r.data[i]));
                if relu {
                    v.max(0.0)
                } else {
                    v
                }
            })
            .collect()
    }

    fn layer(cin: usize, cout: usize, k: usize, s: usize, p: usize, seed: u32) -> ConvLayer {
        ConvLayer::new(
            values(cout * cin * k * k, seed),
            values(cout, seed + 1),
            [cout, cin, k, k],
            [s, s],
            [p, p],
        )
    }

    #[test]
    fn convolutions_equal_the_direct_convolution() {
        // (in, out, kernel, stride, padding) as in ResNet: stem, 3×3, strided 3×3, 1×1 (plain and
        // strided); odd sizes exercise the borders.
        for (i, (cin, cout, k, s, p, h, w)) in [
            (3, 8, 7, 2, 3, 23, 19),
            (5, 6, 3, 1, 1, 9, 11),
            (5, 6, 3, 2, 1, 9, 12),
            (4, 7, 1, 1, 0, 6, 5),
            (4, 7, 1, 2, 0, 7, 6),
            (3, 4, 5, 3, 2, 11, 13),
        ]
        .into_iter()
        .enumerate()
        {
            let seed = 10 * i as u32 + 1;
            let layer = layer(cin, cout, k, s, p, seed);
            let x = image(cin, h, w, seed + 2);
            let [oh, ow] = output_size([h, w], [k, k], [s, s], [p, p]);
            let r = image(cout, oh, ow, seed + 3);
            let want = reference(&x, &layer, Some(&r), true);
            let mut ws = Workspace::default();
            let got = layer.forward(&x, Some(&r), true, &mut ws);
            assert_eq!((got.c, got.h, got.w), (cout, oh, ow));
            let err = max_rel(&got.data, &want);
            assert!(err < 1e-5, "k{k} s{s} p{p}: {err}");
            // Blocks that end mid-row, inside the left and right padding.
            for width in [1, 2, 3, 5, 7, 64] {
                let blocked = layer.forward_blocks(&x, Some(&r), true, &mut ws, width);
                let err = max_rel(&blocked.data, &want);
                assert!(err < 1e-5, "k{k} s{s} p{p}, {width} per block: {err}");
            }
        }
    }

    #[test]
    fn winograd_without_output_channels_gives_an_empty_image() {
        let x = image(3, 5, 4, 1);
        let layer = Winograd::new(&[], 0, 3);
        let got = layer.forward(&x, &[], None, true, &mut Workspace::default());
        assert_eq!((got.c, got.h, got.w, got.data.len()), (0, 5, 4, 0));
    }

    /// Both schedules ([`Winograd::forward`] splits large images by tile rows, small ones by
    /// output channels) on 1 and 2 threads, at every size parity.
    #[test]
    fn winograd_equals_the_direct_convolution_on_every_size_parity() {
        for (h, w) in [
            (1, 1),
            (1, 2),
            (2, 3),
            (3, 3),
            (4, 4),
            (5, 8),
            (7, 7),
            (8, 5),
            (24, 23),
            (33, 31),
        ] {
            let (cin, cout) = (3, 5);
            let layer = layer(cin, cout, 3, 1, 1, (h * 100 + w) as u32);
            assert!(layer.winograd.is_some(), "a 3×3 stride-1 convolution");
            let x = image(cin, h, w, 7);
            let r = image(cout, h, w, 8);
            let zero = ConvLayer {
                bias: vec![0.0; cout],
                ..layer.clone()
            };
            let plain = reference(&x, &zero, None, false);
            let fused = reference(&x, &layer, Some(&r), true);
            let mut ws = Workspace::default();
            let winograd = layer.winograd.as_ref().unwrap();
            // Without bias, residual and ReLU, then with all three; twice, reusing the
            // workspace.
            for threads in [1, 2, 1, 2] {
                let pool = crate::testing::pool(threads);
                let got = pool.install(|| winograd.forward(&x, &zero.bias, None, false, &mut ws));
                assert_eq!((got.c, got.h, got.w), (cout, h, w));
                let err = max_rel(&got.data, &plain);
                assert!(err < 1e-5, "{h}×{w} on {threads} threads: {err}");
                ws.give(got);
                let got =
                    pool.install(|| winograd.forward(&x, &layer.bias, Some(&r), true, &mut ws));
                let err = max_rel(&got.data, &fused);
                assert!(
                    err < 1e-5,
                    "{h}×{w} with residual on {threads} threads: {err}"
                );
                ws.give(got);
            }
        }
    }
}
