//! 2D convolution for training and frozen forwards, on row-major `f32` slices: the forward,
//! the input gradient and the weight gradient `dW += dY · im2col(X)ᵀ`, by the one algorithm
//! [`Conv2dPlan::new`] chooses for the layer's shape:
//!
//! - [`ConvPath::Dense2x2`]: 3×3 stride-1 layers on 2×2 images as one dense matrix product
//!   (`dense2x2.rs`: the demo's layer 4 at 56² px);
//! - [`ConvPath::Winograd`]: other 3×3 stride-1 layers on images of at least 2² with at most
//!   1,024 input plus output channels (every same-size 3×3 layer of ResNet10/18), Winograd's
//!   F(2×2, 3×3) (`winograd.rs`);
//! - [`ConvPath::Pixels`]: other layers with at most 16 output pixels and a kernel wider than 1
//!   (stride-2 layers on tiny images, 3×3 on 1×1), output pixel by output pixel, multiplying
//!   only the taps inside the image (`pixels.rs`);
//! - [`ConvPath::Im2col`]: everything else, `im2col` + GEMM (one per image, or per few images
//!   where a layer has few output pixels).
//!
//! flex (Burn 0.22) does not implement `conv2d_weight_backward`, so Burn's generic fallback
//! runs there: a convolution of `X` with `dY` whose "batch" is the input channels, one skinny
//! GEMM per input channel (`N = k·k`), streaming all of `dY` once per channel. Measured on
//! HOPE-Net-ResNet10's layers at batch 8, 224² (this 2-core machine): 386 ms of weight gradients
//! per step against 190 ms for all forward convolutions.
//!
//! Images are spread over rayon's threads in fixed contiguous groups and the partial weight
//! gradients summed in order: the same result on every run with the same thread count.

use rayon::prelude::*;

use crate::gemm::{gemm_into, Operand};
use crate::parallel::par_chunks_zeroed;
use crate::scratch::{give_scratch, take_scratch};

mod dense2x2;
mod im2col;
mod pixels;
mod products;
mod winograd;
use im2col::Im2col;
use pixels::Pixels;
use products::sum_in_order;

/// A convolution's shape: `n` images of `[c, h, w]` and `co` filters of `k × k`, square stride
/// and symmetric zero padding, no bias, no dilation, one group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Conv2dShape {
    /// Images.
    pub n: usize,
    /// Input channels.
    pub c: usize,
    /// Input rows.
    pub h: usize,
    /// Input columns.
    pub w: usize,
    /// Output channels.
    pub co: usize,
    /// Kernel side.
    pub k: usize,
    /// Stride (rows and columns).
    pub stride: usize,
    /// Zero padding on every side.
    pub pad: usize,
}

impl Conv2dShape {
    /// Output `[rows, columns]`, or `None` when the kernel does not fit the padded image or the
    /// stride is 0.
    pub fn output(&self) -> Option<[usize; 2]> {
        let out = |len: usize| {
            (len + 2 * self.pad)
                .checked_sub(self.k)
                .filter(|_| self.stride > 0)
                .map(|d| d / self.stride + 1)
        };
        Some([out(self.h)?, out(self.w)?])
    }
}

/// The algorithm a [`Conv2dPlan`] runs (the forward and both gradients alike).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvPath {
    /// One dense matrix product per call (`dense2x2.rs`).
    Dense2x2,
    /// Winograd's F(2×2, 3×3) (`winograd.rs`).
    Winograd,
    /// Output pixel by output pixel (`pixels.rs`).
    Pixels,
    /// `im2col` + GEMM.
    Im2col,
}

/// A convolution's shape with the algorithm chosen for it, once: [`forward`](Self::forward),
/// [`input_grad`](Self::input_grad) and [`weight_grad`](Self::weight_grad) all run it.
#[derive(Debug, Clone, Copy)]
pub struct Conv2dPlan {
    shape: Conv2dShape,
    path: Path,
}

/// [`ConvPath`] with the geometry the path needs.
#[derive(Debug, Clone, Copy)]
enum Path {
    Dense2x2,
    Winograd,
    Pixels(Pixels),
    Im2col(Im2col),
}

impl Conv2dPlan {
    /// The plan of `shape`: the first of [`ConvPath`]'s algorithms that takes it (in the
    /// order listed there), or `None` when the kernel does not fit the padded image.
    pub fn new(shape: Conv2dShape) -> Option<Self> {
        shape.output()?;
        let Conv2dShape {
            c,
            h,
            w,
            co,
            k,
            stride,
            pad,
            ..
        } = shape;
        let path = if dense2x2::applies([h, w], k, stride, pad) {
            Path::Dense2x2
        } else if winograd::applies([c, co, h, w], k, stride, pad) {
            Path::Winograd
        } else if let Some(pixels) = Pixels::of([c, h, w], co, k, stride, pad) {
            Path::Pixels(pixels)
        } else {
            Path::Im2col(Im2col::new([c, h, w], k, stride, pad))
        };
        Some(Self { shape, path })
    }

    /// The shape planned for.
    pub fn shape(&self) -> Conv2dShape {
        self.shape
    }

    /// The algorithm chosen.
    pub fn path(&self) -> ConvPath {
        match self.path {
            Path::Dense2x2 => ConvPath::Dense2x2,
            Path::Winograd => ConvPath::Winograd,
            Path::Pixels(_) => ConvPath::Pixels,
            Path::Im2col(_) => ConvPath::Im2col,
        }
    }

    /// Lengths of the input, the weight and the output.
    fn lens(&self) -> [usize; 3] {
        let s = self.shape;
        let [ho, wo] = s.output().expect("checked by new");
        [
            s.n * s.c * s.h * s.w,
            s.co * s.c * s.k * s.k,
            s.n * s.co * ho * wo,
        ]
    }

    /// `y = conv(x, weight)`.
    ///
    /// # Shapes
    /// - `x`: `[n, c, h, w]`, `weight`: `[co, c, k, k]` → `[n, co, h_out, w_out]`
    pub fn forward(&self, x: &[f32], weight: &[f32]) -> Vec<f32> {
        let [lx, lw, _] = self.lens();
        assert_eq!((x.len(), weight.len()), (lx, lw), "{:?}", self.shape);
        let Conv2dShape { n, c, h, w, co, .. } = self.shape;
        match &self.path {
            Path::Dense2x2 => dense2x2::forward(x, [n, c], weight, co),
            Path::Winograd => {
                let mut out = vec![0f32; n * co * h * w];
                let u = winograd::filters(weight, co, c, false);
                winograd::conv3x3(x, [n, c, h, w], &u, co, &mut out);
                give_scratch(u);
                out
            }
            Path::Pixels(pixels) => pixels.forward(x, n, weight),
            Path::Im2col(geometry) => im2col_forward(geometry, x, weight, [n, co]),
        }
    }

    /// `dX`, the gradient of `⟨y, dy⟩` with respect to the input.
    ///
    /// # Shapes
    /// - `weight`: `[co, c, k, k]`, `dy`: `[n, co, h_out, w_out]` → `[n, c, h, w]`
    pub fn input_grad(&self, weight: &[f32], dy: &[f32]) -> Vec<f32> {
        let [_, lw, ly] = self.lens();
        assert_eq!((weight.len(), dy.len()), (lw, ly), "{:?}", self.shape);
        let Conv2dShape { n, c, h, w, co, .. } = self.shape;
        match &self.path {
            Path::Dense2x2 => dense2x2::input_grad(dy, [n, co], weight, c),
            Path::Winograd => {
                let mut dx = vec![0f32; n * c * h * w];
                // The same convolution of dY with the filters flipped and transposed.
                let u = winograd::filters(weight, co, c, true);
                winograd::conv3x3(dy, [n, co, h, w], &u, c, &mut dx);
                give_scratch(u);
                dx
            }
            Path::Pixels(pixels) => pixels.input_grad(dy, n, weight),
            Path::Im2col(geometry) => im2col_input_grad(geometry, weight, dy, [n, co]),
        }
    }

    /// `dW`, the gradient of `⟨y, dy⟩` with respect to the weight.
    ///
    /// # Shapes
    /// - `x`: `[n, c, h, w]`, `dy`: `[n, co, h_out, w_out]` → `[co, c, k, k]`
    pub fn weight_grad(&self, x: &[f32], dy: &[f32]) -> Vec<f32> {
        let [lx, _, ly] = self.lens();
        assert_eq!((x.len(), dy.len()), (lx, ly), "{:?}", self.shape);
        let Conv2dShape { n, c, h, w, co, .. } = self.shape;
        match &self.path {
            Path::Dense2x2 => dense2x2::weight_grad(x, dy, [n, c], co),
            Path::Winograd => winograd::weight_grad(x, dy, [n, c, h, w], co),
            Path::Pixels(pixels) => pixels.weight_grad(x, dy, n),
            Path::Im2col(geometry) => im2col_weight_grad(geometry, x, dy, [n, co]),
        }
    }
}

/// Images per group when `n` images are spread over rayon's threads in contiguous groups.
fn per_group(n: usize) -> usize {
    n.div_ceil(rayon::current_num_threads().clamp(1, n.max(1)))
        .max(1)
}

/// Output pixels per GEMM that [`images_per_gemm`] aims for: layers whose images have fewer
/// (a ResNet's later layers, and every layer at the demo's 64² px) put several images side by
/// side in one GEMM, so the weight matrix is packed once for all of them and the weight
/// gradient's inner dimension is not a handful of pixels (at 64², layer 4 has 2×2 outputs: one
/// GEMM per image read and wrote the whole 512 × 4,608 gradient for every 4 pixels).
const GEMM_COLUMNS: usize = 1024;

/// Images in one GEMM for layers with `pixels` output pixels per image, when a thread has
/// `group` images.
fn images_per_gemm(pixels: usize, group: usize) -> usize {
    GEMM_COLUMNS.div_ceil(pixels.max(1)).clamp(1, group.max(1))
}

/// The buffer several images' GEMM output or gradient is gathered in: `len` values when
/// `chunk > 1`, none otherwise (taking an empty buffer from the pool would hold one of its large
/// buffers for the call).
fn wide_scratch(chunk: usize, len: usize) -> Vec<f32> {
    if chunk > 1 {
        take_scratch(len)
    } else {
        Vec::new()
    }
}

/// Copies `images` consecutive `[rows, p]` blocks of `src` side by side into the row-major
/// `rows × (images·p)` matrix `dst` (image `j`'s pixels in columns `j·p..(j+1)·p`).
fn gather_images(src: &[f32], [images, rows, p]: [usize; 3], dst: &mut [f32]) {
    let ld = images * p;
    for j in 0..images {
        for r in 0..rows {
            dst[r * ld + j * p..][..p].copy_from_slice(&src[(j * rows + r) * p..][..p]);
        }
    }
}

/// `images` consecutive `[rows, p]` blocks of `src` as one row-major `rows × (images·p)`
/// matrix: `src` itself for one image, else gathered into `wide`.
fn side_by_side<'a>(
    src: &'a [f32],
    [images, rows, p]: [usize; 3],
    wide: &'a mut [f32],
) -> &'a [f32] {
    if images == 1 {
        return src;
    }
    gather_images(src, [images, rows, p], wide);
    &wide[..rows * images * p]
}

/// The inverse of [`gather_images`].
fn scatter_images(src: &[f32], [images, rows, p]: [usize; 3], dst: &mut [f32]) {
    let ld = images * p;
    for j in 0..images {
        for r in 0..rows {
            dst[(j * rows + r) * p..][..p].copy_from_slice(&src[r * ld + j * p..][..p]);
        }
    }
}

/// `y[n] = W · im2col(x[n])`, images in one contiguous group per rayon thread, each group's
/// GEMMs on its thread with [`images_per_gemm`] images side by side. Faster than flex's conv2d
/// on every ResNet layer measured (batch 8, 224²: the 7×7 stem 24 vs 42 ms, 3×3 layers 12–15 vs
/// 14–24 ms, 1×1 stride-2 1.2 vs 5.7 ms).
fn im2col_forward(geometry: &Im2col, xs: &[f32], ws: &[f32], [n, co]: [usize; 2]) -> Vec<f32> {
    let (c, k) = (geometry.c, geometry.k);
    let (kk, p, chw) = (
        c * k * k,
        geometry.ho * geometry.wo,
        c * geometry.h * geometry.w,
    );
    let per = per_group(n);
    let chunk = images_per_gemm(p, per);
    par_chunks_zeroed(n * co * p, per * co * p, |group, ys| {
        let mut cols = take_scratch(kk * chunk * p);
        let mut wide = wide_scratch(chunk, co * chunk * p);
        for (i, y) in ys.chunks_mut(chunk * co * p).enumerate() {
            let first = group * per + i * chunk;
            let images = y.len() / (co * p);
            let ld = images * p;
            geometry.fill_images(&xs[first * chw..(first + images) * chw], &mut cols);
            // y (co × images·p) = W (co × kk) · cols (kk × images·p)
            let dst = if images > 1 {
                &mut wide[..co * ld]
            } else {
                &mut *y
            };
            gemm_into(
                dst,
                [co, ld, kk],
                Operand::row_major(ws, kk),
                Operand::row_major(&cols, ld),
                false,
            );
            if images > 1 {
                scatter_images(&wide, [images, co, p], y);
            }
        }
        give_scratch(cols);
        give_scratch(wide);
    })
}

/// `dW[co, (ci·k + kh)·k + kw] = Σ_n Σ_p dY[n, co, p] · im2col(X[n])[(ci·k + kh)·k + kw, p]`,
/// images in one contiguous group per rayon thread, each with its own partial sum and column
/// buffer.
fn im2col_weight_grad(geometry: &Im2col, xs: &[f32], dys: &[f32], [n, co]: [usize; 2]) -> Vec<f32> {
    let (c, k) = (geometry.c, geometry.k);
    let (kk, p, chw) = (
        c * k * k,
        geometry.ho * geometry.wo,
        c * geometry.h * geometry.w,
    );
    // Images in fixed contiguous groups, one per thread, summed in order: the same result on
    // every run with the same thread count (training runs are reproducible).
    let per = per_group(n);
    let groups = n.div_ceil(per);
    let chunk = images_per_gemm(p, per);
    // gemm copies (packs) one operand of every product into its own layout: with dW = dy ·
    // colsᵀ that is cols (kk × ld), with dWᵀ = cols · dyᵀ it is dy (co × ld). Pack the smaller:
    // for a 3×3 layer dy is 9 × smaller (packing cols was ~10 % of a training step).
    let transposed = co < kk;
    let partials: Vec<Vec<f32>> = (0..groups)
        .into_par_iter()
        .map(|g| {
            let mut acc = take_scratch(co * kk);
            acc.fill(0.0);
            let mut cols = take_scratch(kk * chunk * p);
            let mut wide = wide_scratch(chunk, co * chunk * p);
            let end = ((g + 1) * per).min(n);
            for first in (g * per..end).step_by(chunk) {
                let images = chunk.min(end - first);
                let ld = images * p;
                geometry.fill_images(&xs[first * chw..(first + images) * chw], &mut cols);
                let dy_imgs = &dys[first * co * p..(first + images) * co * p];
                let dy_wide = side_by_side(dy_imgs, [images, co, p], &mut wide);
                // acc (co × kk) += dy (co × images·p) · colsᵀ (images·p × kk), or transposed:
                // accᵀ (kk × co) += cols (kk × images·p) · dyᵀ (images·p × co)
                let (a, b, [m, n]) = if transposed {
                    (&cols[..], dy_wide, [kk, co])
                } else {
                    (dy_wide, &cols[..], [co, kk])
                };
                let (a, b) = (Operand::row_major(a, ld), Operand::col_major(b, ld));
                gemm_into(&mut acc, [m, n, ld], a, b, true);
            }
            give_scratch(cols);
            give_scratch(wide);
            acc
        })
        .collect();
    let (rows, cols) = if transposed { (kk, co) } else { (co, kk) };
    sum_in_order(partials, [rows, cols], transposed)
}

/// `dX[n] = col2im(Wᵀ · dY[n])`, images spread over rayon's threads.
fn im2col_input_grad(geometry: &Im2col, ws: &[f32], dys: &[f32], [n, co]: [usize; 2]) -> Vec<f32> {
    let (c, k) = (geometry.c, geometry.k);
    let (kk, p, chw) = (
        c * k * k,
        geometry.ho * geometry.wo,
        c * geometry.h * geometry.w,
    );
    let per = per_group(n);
    let chunk = images_per_gemm(p, per);
    par_chunks_zeroed(n * chw, per * chw, |group, dxs| {
        let mut cols = take_scratch(kk * chunk * p);
        let mut wide = wide_scratch(chunk, co * chunk * p);
        for (i, dx) in dxs.chunks_mut(chunk * chw).enumerate() {
            let first = group * per + i * chunk;
            let images = dx.len() / chw;
            let ld = images * p;
            let dy_imgs = &dys[first * co * p..(first + images) * co * p];
            let g = side_by_side(dy_imgs, [images, co, p], &mut wide);
            // cols (kk × images·p) = Wᵀ (kk × co) · g (co × images·p); Wᵀ's element (i, j)
            // is W[j·kk + i].
            gemm_into(
                &mut cols,
                [kk, ld, co],
                Operand::col_major(ws, kk),
                Operand::row_major(g, ld),
                false,
            );
            geometry.scatter_add_images(&cols, dx);
        }
        give_scratch(cols);
        give_scratch(wide);
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{check_on_one_and_two_threads, direct_conv, values};

    /// Every path's forward, input and weight gradient equal the direct convolution (1e-5
    /// relative) on one and two threads, for ResNet's kernel/stride/padding combinations and odd
    /// sizes, with one and with several images per GEMM; and each shape takes the path the
    /// module docs give it.
    #[test]
    fn every_path_equals_the_direct_convolution() {
        use ConvPath::*;
        for (n, c, co, k, s, p, h, w, path) in [
            (2, 3, 8, 7, 2, 3, 23, 18, Im2col),
            (3, 5, 4, 3, 1, 1, 9, 11, Winograd),
            (2, 6, 7, 3, 2, 1, 10, 7, Im2col),
            (1, 4, 6, 1, 2, 0, 9, 8, Im2col),
            (2, 3, 5, 1, 1, 0, 5, 6, Im2col),
            (1, 2, 3, 3, 1, 0, 6, 5, Pixels),
            // 20×20 outputs on im2col (1,025 channels in and out, past Winograd's gate), three
            // images per GEMM.
            (7, 3, 1022, 3, 1, 1, 20, 20, Im2col),
            (7, 3, 4, 3, 1, 1, 20, 20, Winograd),
            (4, 64, 128, 1, 2, 0, 12, 12, Im2col),
            (5, 32, 32, 3, 2, 1, 12, 12, Im2col),
            (4, 512, 512, 3, 1, 1, 3, 3, Winograd),
            // Same-size 3×3 on 1×1 images by output pixel, on 2×2 as a dense product.
            (3, 8, 8, 3, 1, 1, 1, 1, Pixels),
            (4, 8, 8, 3, 1, 1, 2, 2, Dense2x2),
            (3, 16, 40, 3, 2, 1, 4, 4, Pixels),
            (2, 6, 12, 3, 2, 1, 7, 7, Pixels),
            (2, 3, 8, 7, 2, 3, 5, 6, Pixels),
            (2, 3, 5, 3, 1, 1, 29, 30, Winograd),
        ] {
            let shape = Conv2dShape {
                n,
                c,
                h,
                w,
                co,
                k,
                stride: s,
                pad: p,
            };
            let plan = Conv2dPlan::new(shape).unwrap();
            let case = format!("n{n} {c}->{co} k{k} s{s} p{p} {h}x{w}");
            assert_eq!(plan.path(), path, "{case}");
            let [ho, wo] = shape.output().unwrap();
            let x = values(n * c * h * w, 1 + c as u32);
            let wt = values(co * c * k * k, 2 + co as u32);
            let dy = values(n * co * ho * wo, 3 + h as u32);
            let reference = direct_conv(&x, &wt, &dy, [n, c, h, w], [co, k, s, p]);
            check_on_one_and_two_threads(&case, &reference, || {
                [
                    plan.forward(&x, &wt),
                    plan.input_grad(&wt, &dy),
                    plan.weight_grad(&x, &dy),
                ]
            });
        }
    }

    #[test]
    fn a_kernel_wider_than_the_padded_image_has_no_plan() {
        let shape = Conv2dShape {
            n: 1,
            c: 1,
            h: 2,
            w: 2,
            co: 1,
            k: 5,
            stride: 1,
            pad: 1,
        };
        assert!(Conv2dPlan::new(shape).is_none());
        assert!(Conv2dPlan::new(Conv2dShape {
            stride: 0,
            k: 3,
            ..shape
        })
        .is_none());
    }
}
