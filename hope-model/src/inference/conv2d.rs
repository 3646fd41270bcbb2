//! 2D convolution as im2col + one matrix product (the `gemm` crate, on all rayon threads), or for
//! 3×3 stride-1 layers Winograd's F(2×2, 3×3) ([`super::winograd`]), with the BatchNorm already
//! folded into its weights and bias; and 2D max pooling.

use burn::nn::conv::Conv2d;
use burn::nn::pool::MaxPool2d;
use burn::nn::PaddingConfig2d;
use rayon::prelude::*;

use super::dense::values;
use super::kernels::{bias_residual_relu, matmul, split_plane, ColumnBlocks, ColumnPhases};
use super::kernels::{Image, Workspace};
use super::winograd::Winograd;
use crate::ModelError;

/// Floats in one block of the im2col matrix (256 KiB: it stays in a core's L2 cache).
const COLS_BLOCK: usize = 1 << 16;
/// Output positions per block, at least.
const MIN_BLOCK: usize = 32;

/// Symmetric padding `(rows, columns)` of an explicit Burn padding.
fn padding(p: &PaddingConfig2d) -> Result<[usize; 2], ModelError> {
    match *p {
        PaddingConfig2d::Valid => Ok([0, 0]),
        PaddingConfig2d::Explicit(top, left, bottom, right) if top == bottom && left == right => {
            Ok([top, left])
        }
        ref other => Err(ModelError::Config(format!(
            "the plain-Rust engine needs symmetric explicit padding, got {other:?}"
        ))),
    }
}

/// Output `[rows, columns]` of a sliding window (convolution or pooling) over `input`.
fn output_size(
    input: [usize; 2],
    kernel: [usize; 2],
    stride: [usize; 2],
    pad: [usize; 2],
) -> [usize; 2] {
    [0, 1].map(|i| (input[i] + 2 * pad[i] - kernel[i]) / stride[i] + 1)
}

/// A convolution with bias (BatchNorm folded in): weights `[out, in · kh · kw]` row-major.
#[derive(Debug, Clone)]
pub(crate) struct ConvLayer {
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
    /// Copies a (folded) Burn convolution; groups and dilation must be 1.
    pub fn new(conv: &Conv2d) -> Result<Self, ModelError> {
        if conv.groups != 1 || conv.dilation != [1, 1] {
            return Err(ModelError::Config(
                "the plain-Rust engine has no grouped or dilated convolution".into(),
            ));
        }
        let [out_c, in_c, kh, kw] = conv.weight.dims();
        let pad = padding(&conv.padding)?;
        let weight = values(conv.weight.val());
        let winograd = ([kh, kw] == [3, 3] && conv.stride == [1, 1] && pad == [1, 1])
            .then(|| Winograd::new(&weight, out_c, in_c));
        Ok(Self {
            out_c,
            in_c,
            kernel: [kh, kw],
            stride: conv.stride,
            pad,
            weight,
            bias: conv
                .bias
                .as_ref()
                .map_or_else(|| vec![0.0; out_c], |b| values(b.val())),
            winograd,
        })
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

/// A max pool's window, `[rows, columns]`: kernel, stride and symmetric padding (padding counts
/// as −∞, as in PyTorch). Shared by the engine's pool and the training one
/// ([`crate::max_pool_train`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PoolWindow {
    pub kernel: [usize; 2],
    pub stride: [usize; 2],
    pub pad: [usize; 2],
}

impl PoolWindow {
    /// The window of `pool`: no dilation, no ceil mode, symmetric explicit (or no) padding.
    pub fn of(pool: &MaxPool2d) -> Result<Self, ModelError> {
        if pool.dilation != [1, 1] || pool.ceil_mode {
            return Err(ModelError::Config(
                "the plain-Rust engine has no dilated or ceil-mode pooling".into(),
            ));
        }
        Ok(Self {
            kernel: pool.kernel_size,
            stride: pool.stride,
            pad: padding(&pool.padding)?,
        })
    }

    /// Output `[rows, columns]` over `[h, w]` planes.
    pub fn output(&self, input: [usize; 2]) -> [usize; 2] {
        output_size(input, self.kernel, self.stride, self.pad)
    }

    /// The input rows (`axis` 0) or columns (1) of output `o`'s window, clipped to `size`.
    pub fn span(&self, o: usize, axis: usize, size: usize) -> std::ops::Range<usize> {
        let start = (o * self.stride[axis]).saturating_sub(self.pad[axis]);
        let end = (o * self.stride[axis] + self.kernel[axis]).saturating_sub(self.pad[axis]);
        start.min(size)..end.min(size)
    }
}

/// Max pooling over one image. A NaN input is passed over (`f32::max`), where Burn's pool and
/// the training one ([`crate::max_pool_train`]) let NaN win its windows.
#[derive(Debug, Clone)]
pub(crate) struct MaxPool {
    window: PoolWindow,
}

impl MaxPool {
    pub fn new(pool: &MaxPool2d) -> Result<Self, ModelError> {
        Ok(Self {
            window: PoolWindow::of(pool)?,
        })
    }

    /// # Shapes
    /// - `x`: `[C, H, W]` → `[C, H', W']`
    pub fn forward(&self, x: &Image, ws: &mut Workspace) -> Image {
        let [oh, ow] = self.window.output([x.h, x.w]);
        let mut data = ws.take(x.c * oh * ow);
        let (s, w) = (self.window.stride[1], x.w);
        data.par_chunks_mut((oh * ow).max(1))
            .enumerate()
            .for_each_init(
                || (vec![f32::NEG_INFINITY; w], vec![0.0; s * w.div_ceil(s)]),
                |(rows, phases), (c, out)| self.plane(x, c, out, rows, phases),
            );
        Image {
            c: x.c,
            h: oh,
            w: ow,
            data,
        }
    }

    /// Plane `c` of the output (`out`, `[H', W']`), with buffers for one row maximum (`rows`,
    /// `w` long) and its column phases (`phases`).
    ///
    /// Separable: the maximum over the window's rows (whole rows at once), then over its
    /// columns of that, one tap at a time over all the output columns it lies inside. The row
    /// maximum is split by column phase, so that each tap reads a contiguous run (window by
    /// window, the stem's pool took ~0.9 ms of a 12–16 ms batch-1 forward).
    fn plane(&self, x: &Image, c: usize, out: &mut [f32], rows: &mut [f32], phases: &mut [f32]) {
        let window = &self.window;
        let ([k, s, p], w) = ([window.kernel[1], window.stride[1], window.pad[1]], x.w);
        let (wq, ow) = (w.div_ceil(s), window.output([x.h, x.w])[1]);
        let plane = x.plane(c);
        for (oy, out) in out.chunks_mut(ow.max(1)).enumerate() {
            rows.fill(f32::NEG_INFINITY);
            for iy in window.span(oy, 0, x.h) {
                let src = &plane[iy * w..(iy + 1) * w];
                rows.iter_mut().zip(src).for_each(|(r, &v)| *r = r.max(v));
            }
            split_plane(rows, phases, [1, w], s);
            out.fill(f32::NEG_INFINITY);
            for kx in 0..k {
                // Input column ox·s + kx − p is inside the row for ox in lo..hi.
                let lo = p.saturating_sub(kx).div_ceil(s).min(ow);
                let hi = (w + p).saturating_sub(kx).div_ceil(s).clamp(lo, ow);
                if lo == hi {
                    continue;
                }
                let first = lo * s + kx - p;
                let taps = &phases[(first % s) * wq + first / s..][..hi - lo];
                for (o, &v) in out[lo..hi].iter_mut().zip(taps) {
                    *o = o.max(v);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::conv::Conv2dConfig;
    use burn::nn::pool::MaxPool2dConfig;
    use burn::prelude::*;
    use burn::tensor::Distribution;

    fn image(c: usize, h: usize, w: usize, dev: &Device) -> (Image, Tensor<4>) {
        let t = Tensor::<4>::random([1, c, h, w], Distribution::Normal(0.0, 1.0), dev);
        let data = values(t.clone());
        (Image { c, h, w, data }, t)
    }

    fn max_err(a: &[f32], b: &[f32]) -> f32 {
        crate::inference::max_error(a, b).0
    }

    #[test]
    fn convolutions_equal_burn() {
        let dev = Device::flex();
        dev.seed(3);
        // (in, out, kernel, stride, padding) as in ResNet: stem, 3×3, strided 3×3, 1×1 (plain and
        // strided); odd sizes exercise the borders.
        for (cin, cout, k, s, p, h, w) in [
            (3, 8, 7, 2, 3, 23, 19),
            (5, 6, 3, 1, 1, 9, 11),
            (5, 6, 3, 2, 1, 9, 12),
            (4, 7, 1, 1, 0, 6, 5),
            (4, 7, 1, 2, 0, 7, 6),
            (3, 4, 5, 3, 2, 11, 13),
        ] {
            let conv = Conv2dConfig::new([cin, cout], [k, k])
                .with_stride([s, s])
                .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
                .init(&dev);
            let (x, xt) = image(cin, h, w, &dev);
            let (r, rt) = {
                let o = (h + 2 * p - k) / s + 1;
                let ow = (w + 2 * p - k) / s + 1;
                image(cout, o, ow, &dev)
            };
            let want = values(burn::tensor::activation::relu(conv.forward(xt) + rt));
            let layer = ConvLayer::new(&conv).unwrap();
            let mut ws = Workspace::default();
            let got = layer.forward(&x, Some(&r), true, &mut ws);
            assert_eq!((got.c, got.h, got.w), (cout, r.h, r.w));
            let err = max_err(&got.data, &want);
            assert!(err < 1e-4, "k{k} s{s} p{p}: {err}");
            // Blocks that end mid-row, inside the left and right padding.
            for width in [1, 2, 3, 5, 7, 64] {
                let blocked = layer.forward_blocks(&x, Some(&r), true, &mut ws, width);
                let err = max_err(&blocked.data, &want);
                assert!(err < 1e-4, "k{k} s{s} p{p}, {width} per block: {err}");
            }
        }
    }

    #[test]
    fn winograd_without_output_channels_gives_an_empty_image() {
        let (x, _) = image(3, 5, 4, &Device::flex());
        let layer = Winograd::new(&[], 0, 3);
        let got = layer.forward(&x, &[], None, true, &mut Workspace::default());
        assert_eq!((got.c, got.h, got.w, got.data.len()), (0, 5, 4, 0));
    }

    /// Both schedules ([`Winograd::forward`] splits large images by tile rows, small ones by
    /// output channels) on 1 and 2 threads, at every size parity.
    #[test]
    fn winograd_equals_burn_on_every_size_parity() {
        let dev = Device::flex();
        dev.seed(5);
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
            let conv = Conv2dConfig::new([cin, cout], [3, 3])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(&dev);
            let layer = ConvLayer::new(&conv).unwrap();
            assert!(layer.winograd.is_some(), "a 3×3 stride-1 convolution");
            let (x, xt) = image(cin, h, w, &dev);
            let (r, rt) = image(cout, h, w, &dev);
            let mut ws = Workspace::default();
            let winograd = layer.winograd.as_ref().unwrap();
            let plain = values(conv.forward(xt.clone()));
            let fused = values(burn::tensor::activation::relu(conv.forward(xt) + rt));
            // Without residual and ReLU, then with both; twice, reusing the workspace.
            for threads in [1, 2, 1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let got = pool.install(|| winograd.forward(&x, &layer.bias, None, false, &mut ws));
                assert_eq!((got.c, got.h, got.w), (cout, h, w));
                let err = max_err(&got.data, &plain);
                assert!(err < 1e-4, "{h}×{w} on {threads} threads: {err}");
                ws.give(got);
                let got =
                    pool.install(|| winograd.forward(&x, &layer.bias, Some(&r), true, &mut ws));
                let err = max_err(&got.data, &fused);
                assert!(
                    err < 1e-4,
                    "{h}×{w} with residual on {threads} threads: {err}"
                );
                ws.give(got);
            }
        }
    }

    #[test]
    fn max_pool_equals_burn() {
        let dev = Device::flex();
        dev.seed(4);
        // (kernel, stride, padding, h, w): ResNet's stem pool on even and odd sizes, and
        // windows whose taps fall in other column phases.
        for (k, s, p, h, w) in [
            (3, 2, 1, 11, 8),
            (3, 2, 1, 8, 11),
            (3, 2, 1, 112, 112),
            (2, 2, 0, 7, 9),
            (3, 1, 1, 5, 6),
            (3, 3, 1, 10, 13),
            (5, 2, 2, 9, 12),
            (3, 2, 1, 4, 1),
            (3, 3, 1, 5, 2),
            (5, 1, 2, 3, 3),
        ] {
            let pool = MaxPool2dConfig::new([k, k])
                .with_strides([s, s])
                .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
                .init();
            let (x, xt) = image(3, h, w, &dev);
            let want = values(pool.forward(xt));
            let got = MaxPool::new(&pool)
                .unwrap()
                .forward(&x, &mut Workspace::default());
            assert_eq!(got.data.len(), want.len(), "{k} {s} {p} {h}×{w}");
            assert_eq!(max_err(&got.data, &want), 0.0, "{k} {s} {p} {h}×{w}");
        }
    }
}
