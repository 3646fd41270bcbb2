//! A 2D convolution on Burn's flex backend as `im2col` + GEMM (one per image, or per few images
//! where a layer has few output pixels): the forward, and for training the input gradient and
//! the weight gradient `dW += dY · im2col(X)ᵀ`. 3×3 stride-1 layers on images of at least 2²
//! with at most 1,024 input plus output channels (every same-size 3×3 layer of ResNet10/18)
//! take Winograd's F(2×2, 3×3) for all three instead ([`winograd`]), except on 2×2 images,
//! where the layer is one dense matrix product ([`dense2x2`]: the demo's layer 4 at 56² px).
//! Other layers with at most 16 output pixels and a kernel wider than 1 (stride-2 layers on
//! tiny images, 3×3 on 1×1) go output pixel by output pixel, multiplying only the taps inside
//! the image ([`pixels`]).
//!
//! flex (Burn 0.22) does not implement `conv2d_weight_backward`, so Burn's generic fallback runs:
//! a convolution of `X` with `dY` whose "batch" is the input channels, one skinny GEMM per input
//! channel (`N = k·k`), streaming all of `dY` once per channel. Measured on HOPE-Net-ResNet10's
//! layers at batch 8, 224² (this 2-core machine): 386 ms of weight gradients per step against
//! 190 ms for all forward convolutions. [`conv2d`] computes all three itself as `im2col` + GEMM
//! (the forward also without autodiff, e.g. a frozen encoder or validation); on
//! any other device it is Burn's `conv2d`.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::{Autodiff, NodeId};
use burn::backend::flex::FlexTensor;
use burn::backend::Flex;
use burn::prelude::*;
use burn::tensor::ops::ConvOptions;
use burn::tensor::DType;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::inference::kernels::{gemm_into, give_scratch, take_scratch, Operand};
use crate::memory::par_chunks_zeroed;

mod dense2x2;
mod im2col;
mod pixels;
mod products;
#[cfg(test)]
mod reference;
mod winograd;
use im2col::Im2col;
use pixels::Pixels;
use products::sum_transposed;

/// Whether [`conv2d`] takes its own path on flex (the default), or is Burn's `conv2d` everywhere
/// (for comparisons: `benches/model.rs` times both in one run).
static OWN_PATH: AtomicBool = AtomicBool::new(true);

/// Turns the own flex paths of [`conv2d`], [`crate::batch_norm_train`] and
/// [`crate::max_pool_train`] on or off for the whole process.
pub fn set_own_path(enabled: bool) {
    OWN_PATH.store(enabled, Ordering::Relaxed);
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

/// The sum of the threads' partial weight gradients, each a `rows × cols` row-major matrix in a
/// scratch buffer (returned to the pool), added in order: the same result on every run with the
/// same thread count. Transposed to `cols × rows` when `transposed` (the gradient was computed
/// as dWᵀ). Both in parallel pieces of the result; summing and zeroing on the calling thread was
/// ~1 % of a training step at 64² px (`perf`).
fn sum_in_order(partials: Vec<Vec<f32>>, [rows, cols]: [usize; 2], transposed: bool) -> Vec<f32> {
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

/// Whether the own flex paths are on (see [`set_own_path`]).
pub(crate) fn own_path() -> bool {
    OWN_PATH.load(Ordering::Relaxed)
}

/// `conv2d(x, weight)` without bias, square stride and zero padding, dilation 1, one group.
///
/// # Shapes
/// - `x`: `[N, C_in, H, W]`, `weight`: `[C_out, C_in, k, k]` → `[N, C_out, H_out, W_out]` with
///   `H_out = (H + 2·padding − k) / stride + 1`.
pub fn conv2d(x: Tensor<4>, weight: Tensor<4>, stride: usize, padding: usize) -> Tensor<4> {
    let options = ConvOptions::new([stride, stride], [padding, padding], [1, 1], 1);
    let ([_, c, h, w], [_, ci, kh, kw]) = (x.dims(), weight.dims());
    // Anything else (mismatched channels, a non-square or too large kernel) is left to Burn,
    // which reports it.
    let fits = c == ci && kh == kw && h + 2 * padding >= kh && w + 2 * padding >= kw;
    let f32s = fits && own_path() && x.dtype() == DType::F32 && weight.dtype() == DType::F32;
    if f32s && x.is_autodiff() {
        let (xs, ws) = (x.clone(), weight.clone());
        if let (Ok(xp), Ok(wp)) = (
            xs.try_into_primitive::<Autodiff<Flex>>(),
            ws.try_into_primitive::<Autodiff<Flex>>(),
        ) {
            let out = conv2d_autodiff(xp, wp, options);
            return Tensor::from_primitive::<Autodiff<Flex>>(out);
        }
    } else if f32s {
        // Plain flex (validation, a frozen encoder): the same forward, no graph.
        let (xs, ws) = (x.clone(), weight.clone());
        if let (Ok(xp), Ok(wp)) = (
            xs.try_into_primitive::<Flex>(),
            ws.try_into_primitive::<Flex>(),
        ) {
            return Tensor::from_primitive::<Flex>(forward(xp, wp, &options));
        }
    }
    burn::tensor::module::conv2d(x, weight, None, options)
}

type AdTensor = <Autodiff<Flex> as burn::backend::BackendTypes>::FloatTensorPrimitive;

#[derive(Debug)]
struct Conv2dGemmWeightGrad;

impl Backward<Flex, 2> for Conv2dGemmWeightGrad {
    type State = (NodeId, NodeId, ConvOptions<2>);

    fn backward(
        self,
        ops: Ops<Self::State, 2>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let [node_x, node_weight] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        let (x_state, weight_state, options) = ops.state;
        let x = checkpointer.retrieve_node_output::<FlexTensor>(x_state);
        let weight = checkpointer.retrieve_node_output::<FlexTensor>(weight_state);
        if let Some(node) = node_weight {
            let dw = weight_grad(&x, &grad, weight.layout().shape().dims::<4>(), &options);
            grads.register::<Flex>(node.id, dw);
        }
        if let Some(node) = node_x {
            let dx = input_grad(&x, &weight, &grad, &options);
            grads.register::<Flex>(node.id, dx);
        }
    }
}

fn conv2d_autodiff(x: AdTensor, weight: AdTensor, options: ConvOptions<2>) -> AdTensor {
    let prep = Conv2dGemmWeightGrad
        .prepare::<NoCheckpointing>([x.node(), weight.node()])
        .compute_bound()
        .stateful();
    match prep {
        OpsKind::Tracked(mut prep) => {
            let x_state = prep.checkpoint(&x);
            let weight_state = prep.checkpoint(&weight);
            let out = forward(x.into_primitive(), weight.into_primitive(), &options);
            prep.finish((x_state, weight_state, options), out)
        }
        OpsKind::UnTracked(prep) => prep.finish(forward(
            x.into_primitive(),
            weight.into_primitive(),
            &options,
        )),
    }
}

/// `y[n] = W · im2col(x[n])`, images in one contiguous group per rayon thread, each group's
/// GEMMs on its thread with [`images_per_gemm`] images side by side. Faster than flex's conv2d
/// on every ResNet layer measured (batch 8, 224²: the 7×7 stem 24 vs 42 ms, 3×3 layers 12–15 vs
/// 14–24 ms, 1×1 stride-2 1.2 vs 5.7 ms).
fn forward(x: FlexTensor, weight: FlexTensor, options: &ConvOptions<2>) -> FlexTensor {
    let x = x.to_contiguous();
    let weight = weight.to_contiguous();
    let xs: &[f32] = x.as_slice().expect("contiguous f32 input");
    let ws: &[f32] = weight.as_slice().expect("contiguous f32 weight");
    let [n, c, h, w] = x.layout().shape().dims::<4>();
    let [co, _, k, _] = weight.layout().shape().dims::<4>();
    let geometry = Im2col::new([c, h, w], k, options);
    let (kk, p, chw) = (c * k * k, geometry.ho * geometry.wo, c * h * w);
    let (stride, pad) = (options.stride[0], options.padding[0].0);
    if dense2x2::applies([h, w], k, stride, pad) {
        let out = dense2x2::forward(xs, [n, c], ws, co);
        return FlexTensor::from_data(TensorData::new(out, vec![n, co, h, w]));
    }
    if winograd::applies([c, co, h, w], k, stride, pad) {
        let mut out = vec![0f32; n * co * p];
        let u = winograd::filters(ws, co, c, false);
        winograd::conv3x3(xs, [n, c, h, w], &u, co, &mut out);
        give_scratch(u);
        return FlexTensor::from_data(TensorData::new(out, vec![n, co, h, w]));
    }
    if let Some(pixels) = Pixels::of([c, h, w], co, k, stride, pad) {
        let out = pixels.forward(xs, n, ws);
        let shape = vec![n, co, geometry.ho, geometry.wo];
        return FlexTensor::from_data(TensorData::new(out, shape));
    }
    let per = per_group(n);
    let chunk = images_per_gemm(p, per);
    let out = par_chunks_zeroed(n * co * p, per * co * p, |group, ys| {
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
    });
    FlexTensor::from_data(TensorData::new(out, vec![n, co, geometry.ho, geometry.wo]))
}

/// `dW[co, (ci·k + kh)·k + kw] = Σ_n Σ_p dY[n, co, p] · im2col(X[n])[(ci·k + kh)·k + kw, p]`,
/// images in one contiguous group per rayon thread, each with its own partial sum and column
/// buffer.
fn weight_grad(
    x: &FlexTensor,
    dy: &FlexTensor,
    weight_dims: [usize; 4],
    options: &ConvOptions<2>,
) -> FlexTensor {
    let x = x.to_contiguous();
    let dy = dy.to_contiguous();
    let xs: &[f32] = x.as_slice().expect("contiguous f32 input");
    let dys: &[f32] = dy.as_slice().expect("contiguous f32 gradient");
    let xd = x.layout().shape().dims::<4>();
    let yd = dy.layout().shape().dims::<4>();
    let (n, c, h, w) = (xd[0], xd[1], xd[2], xd[3]);
    let (co, k) = (weight_dims[0], weight_dims[2]);
    let (stride, pad) = (options.stride[0], options.padding[0].0);
    if dense2x2::applies([h, w], k, stride, pad) {
        let dw = dense2x2::weight_grad(xs, dys, [n, c], co);
        return FlexTensor::from_data(TensorData::new(dw, weight_dims.to_vec()));
    }
    if winograd::applies([c, co, h, w], k, stride, pad) {
        assert_eq!(
            [h, w],
            [yd[2], yd[3]],
            "a same-size layer's output gradient"
        );
        let dw = winograd::weight_grad(xs, dys, [n, c, h, w], co);
        return FlexTensor::from_data(TensorData::new(dw, weight_dims.to_vec()));
    }
    if let Some(pixels) = Pixels::of([c, h, w], co, k, stride, pad) {
        let dw = pixels.weight_grad(xs, dys, n);
        return FlexTensor::from_data(TensorData::new(dw, weight_dims.to_vec()));
    }
    let geometry = Im2col::new([c, h, w], k, options);
    assert_eq!([geometry.ho, geometry.wo], [yd[2], yd[3]]);
    let (kk, p, chw) = (c * k * k, geometry.ho * geometry.wo, c * h * w);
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
    let sum = sum_in_order(partials, [rows, cols], transposed);
    FlexTensor::from_data(TensorData::new(sum, weight_dims.to_vec()))
}

/// `dX[n] = col2im(Wᵀ · dY[n])`, images spread over rayon's threads.
fn input_grad(
    x: &FlexTensor,
    weight: &FlexTensor,
    dy: &FlexTensor,
    options: &ConvOptions<2>,
) -> FlexTensor {
    let weight = weight.to_contiguous();
    let dy = dy.to_contiguous();
    let ws: &[f32] = weight.as_slice().expect("contiguous f32 weight");
    let dys: &[f32] = dy.as_slice().expect("contiguous f32 gradient");
    let [n, c, h, w] = x.layout().shape().dims::<4>();
    let [co, _, k, _] = weight.layout().shape().dims::<4>();
    let geometry = Im2col::new([c, h, w], k, options);
    let (kk, p) = (c * k * k, geometry.ho * geometry.wo);
    let chw = c * h * w;
    let (stride, pad) = (options.stride[0], options.padding[0].0);
    if dense2x2::applies([h, w], k, stride, pad) {
        let dx = dense2x2::input_grad(dys, [n, co], ws, c);
        return FlexTensor::from_data(TensorData::new(dx, vec![n, c, h, w]));
    }
    if winograd::applies([c, co, h, w], k, stride, pad) {
        let mut dx = vec![0f32; n * chw];
        // The same convolution of dY with the filters flipped and transposed.
        let u = winograd::filters(ws, co, c, true);
        winograd::conv3x3(dys, [n, co, h, w], &u, c, &mut dx);
        give_scratch(u);
        return FlexTensor::from_data(TensorData::new(dx, vec![n, c, h, w]));
    }
    if let Some(pixels) = Pixels::of([c, h, w], co, k, stride, pad) {
        let dx = pixels.input_grad(dys, n, ws);
        return FlexTensor::from_data(TensorData::new(dx, vec![n, c, h, w]));
    }
    let per = per_group(n);
    let chunk = images_per_gemm(p, per);
    let dx = par_chunks_zeroed(n * chw, per * chw, |group, dxs| {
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
    });
    FlexTensor::from_data(TensorData::new(dx, vec![n, c, h, w]))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use burn::tensor::Distribution;

    /// Largest |a − b| relative to the largest |b|.
    pub(crate) fn rel<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        let scale = b
            .clone()
            .abs()
            .max()
            .into_scalar::<f32>()
            .max(f32::MIN_POSITIVE);
        (a - b).abs().max().into_scalar::<f32>() / scale
    }

    /// Output, input gradient and weight gradient equal Burn's own conv2d on the same autodiff
    /// device (1e-4 relative), for ResNet's kernel/stride/padding combinations and odd sizes,
    /// with one and with several images per GEMM.
    #[test]
    fn gradients_equal_burns_autodiff() {
        let ad = Device::flex().autodiff();
        ad.seed(7);
        // Two threads, as on this machine, and one: the images per GEMM depend on the images per
        // thread (`per_group`), so both pools meet other groupings.
        for threads in [2, 1] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| gradients_match(&ad, threads));
        }
    }

    fn gradients_match(ad: &Device, threads: usize) {
        for (n, ci, co, k, s, p, h, w) in [
            (2, 3, 8, 7, 2, 3, 23, 18),
            (3, 5, 4, 3, 1, 1, 9, 11),
            (2, 6, 7, 3, 2, 1, 10, 7),
            (1, 4, 6, 1, 2, 0, 9, 8),
            (2, 3, 5, 1, 1, 0, 5, 6),
            (1, 2, 3, 3, 1, 0, 6, 5),
            // 20×20 outputs on im2col (1,025 channels in and out, past Winograd's gate), three
            // images per GEMM: groups of 4 and 3 (chunks 3 + 1 and 3) on two threads, one group
            // of 7 (chunks 3, 3, 1) on one; five images: 3 + 2.
            (7, 3, 1022, 3, 1, 1, 20, 20),
            (5, 3, 1022, 3, 1, 1, 20, 20),
            // The same sizes on Winograd.
            (7, 3, 4, 3, 1, 1, 20, 20),
            (4, 64, 256, 1, 1, 0, 12, 12),
            (4, 256, 64, 1, 1, 0, 12, 12),
            // Strided layers with several images per GEMM.
            (4, 64, 128, 1, 2, 0, 12, 12),
            (5, 32, 32, 3, 2, 1, 12, 12),
            (4, 512, 512, 3, 1, 1, 3, 3),
            // Same-size 3×3 on 1×1 images (layer 4 at 32² px), by output pixel: one tap inside;
            // on 2×2 (layer 4 at 56² px) as a dense product, 3×3 on Winograd.
            (3, 8, 8, 3, 1, 1, 1, 1),
            (4, 8, 8, 3, 1, 1, 2, 2),
            // Layers with at most 16 output pixels, by output pixel (`pixels`): the demo's
            // stride-2 layers 3 and 4 at 56² px, a 7×7 kernel.
            (3, 16, 40, 3, 2, 1, 4, 4),
            (2, 6, 12, 3, 2, 1, 7, 7),
            (2, 3, 8, 7, 2, 3, 5, 6),
            // Winograd's layers (3×3, stride 1, at least 2² pixels): odd and even sizes, with
            // one image and with several.
            (2, 3, 5, 3, 1, 1, 29, 30),
            (1, 4, 3, 3, 1, 1, 28, 28),
            (3, 2, 2, 3, 1, 1, 33, 27),
            (2, 6, 5, 3, 1, 1, 15, 14),
        ] {
            let x = Tensor::<4>::random([n, ci, h, w], Distribution::Default, ad);
            let wt = Tensor::<4>::random([co, ci, k, k], Distribution::Default, ad);
            let opts = ConvOptions::new([s, s], [p, p], [1, 1], 1);
            let (x1, w1) = (x.clone().require_grad(), wt.clone().require_grad());
            let y1 = burn::tensor::module::conv2d(x1.clone(), w1.clone(), None, opts);
            let r = Tensor::<4>::random(y1.dims(), Distribution::Default, ad);
            let g1 = (y1.clone() * r.clone()).sum().backward();
            let (x2, w2) = (x.clone().require_grad(), wt.clone().require_grad());
            let y2 = conv2d(x2.clone(), w2.clone(), s, p);
            assert_eq!(y2.dims(), y1.dims());
            let g2 = (y2.clone() * r).sum().backward();
            let case = format!("{threads} threads: n{n} {ci}->{co} k{k} s{s} p{p} {h}x{w}");
            assert!(rel(y2.inner(), y1.inner()) < 1e-4, "{case}: output");
            let (dx1, dx2) = (x1.grad(&g1).unwrap(), x2.grad(&g2).unwrap());
            assert!(rel(dx2, dx1) < 1e-4, "{case}: input gradient");
            let (dw1, dw2) = (w1.grad(&g1).unwrap(), w2.grad(&g2).unwrap());
            assert!(rel(dw2, dw1) < 1e-4, "{case}: weight gradient");
        }
    }

    /// A frozen input (no gradient wanted) gets none, and the weight's is still right; without
    /// autodiff the function is Burn's conv2d.
    #[test]
    fn untracked_inputs_and_plain_devices() {
        let ad = Device::flex().autodiff();
        ad.seed(3);
        let x = Tensor::<4>::random([2, 3, 8, 8], Distribution::Default, &ad);
        let wt = Tensor::<4>::random([4, 3, 3, 3], Distribution::Default, &ad).require_grad();
        let g = conv2d(x.clone(), wt.clone(), 1, 1).sum().backward();
        assert!(x.grad(&g).is_none());
        let reference = burn::tensor::module::conv2d(
            x.clone(),
            wt.clone(),
            None,
            ConvOptions::new([1, 1], [1, 1], [1, 1], 1),
        )
        .sum()
        .backward();
        assert!(rel(wt.grad(&g).unwrap(), wt.grad(&reference).unwrap()) < 1e-4);

        let dev = Device::flex();
        let x = Tensor::<4>::random([1, 2, 5, 5], Distribution::Default, &dev);
        let wt = Tensor::<4>::random([3, 2, 3, 3], Distribution::Default, &dev);
        let ours = conv2d(x.clone(), wt.clone(), 2, 1);
        let burns =
            burn::tensor::module::conv2d(x, wt, None, ConvOptions::new([2, 2], [1, 1], [1, 1], 1));
        assert!(rel(ours, burns) < 1e-6);
    }
}
