//! The operations HOPE-Net's encoder trains with, on hope-kernels where that is faster and on
//! Burn's own ops everywhere else. The functions here are the one place that chooses: on flex
//! (with or without autodiff) they call the [`HopeOps`] backend extension, which runs
//! hope-kernels and its backward passes; on any other device (wgpu, CUDA), for another dtype,
//! or for options the kernels do not cover, they are Burn's ops.
//!
//! - [`conv2d`]: bias-free convolutions with square stride and padding (ResNet's), one
//!   algorithm per layer shape for the forward, `dX` and `dW` (flex has no
//!   `conv2d_weight_backward` of its own; Burn's fallback was 386 ms of a 580 ms step's
//!   convolutions at batch 8, 224²).
//! - [`batch_norm_train`], [`batch_norm_train_relu`]: training-mode BatchNorm as one pass pair,
//!   with the residual sum and ReLU fused.
//! - [`max_pool2d`]: the stem's pool with `u32` argmax offsets.

mod batch_norm;
mod conv2d;
mod extension;
mod max_pool;

use std::sync::atomic::{AtomicBool, Ordering};

use burn::backend::{Dispatch, DispatchDevice};
use burn::nn::pool::MaxPool2d;
use burn::nn::PaddingConfig2d;
use burn::prelude::*;
use burn::tensor::ops::ConvOptions;
use burn::tensor::DType;
pub use extension::HopeOps;
use hope_kernels::pool::PoolWindow;

/// Whether flex runs hope-kernels (the default) or Burn's ops, for the whole process.
static OWN_KERNELS: AtomicBool = AtomicBool::new(true);

/// Runs flex on Burn's own ops (`false`) or on hope-kernels (`true`, the default), for the whole
/// process: the benchmarks time both in one run (`benches/model.rs`, `cargo xtask bench model`).
pub fn set_own_kernels(enabled: bool) {
    OWN_KERNELS.store(enabled, Ordering::Relaxed);
}

/// Whether `t` runs on hope-kernels: float32 on flex (autodiff or not), own kernels on.
fn on_kernels<const D: usize>(t: &Tensor<D>) -> bool {
    OWN_KERNELS.load(Ordering::Relaxed)
        && t.dtype() == DType::F32
        && matches!(t.device().inner().as_dispatch(), DispatchDevice::Flex(_))
}

/// `conv2d(x, weight)` without bias, square `stride` and zero `padding` on every side, dilation
/// 1, one group.
///
/// # Shapes
/// - `x`: `[N, C_in, H, W]`, `weight`: `[C_out, C_in, k, k]` → `[N, C_out, H_out, W_out]` with
///   `H_out = (H + 2·padding − k) / stride + 1`.
pub fn conv2d(x: Tensor<4>, weight: Tensor<4>, stride: usize, padding: usize) -> Tensor<4> {
    let fits = conv2d::shape(x.dims(), weight.dims(), stride, padding).is_some();
    if fits && on_kernels(&x) && on_kernels(&weight) {
        let y = <Dispatch as HopeOps>::hope_conv2d(
            x.into_dispatch(),
            weight.into_dispatch(),
            stride,
            padding,
        );
        return Tensor::from_dispatch(y);
    }
    let options = ConvOptions::new([stride, stride], [padding, padding], [1, 1], 1);
    burn::tensor::module::conv2d(x, weight, None, options)
}

/// Whether the kernels take a norm of `x` with `gamma` and `beta` (shapes Burn would refuse are
/// left to it, which reports them).
fn norm_fits(x: &Tensor<4>, gamma: &Tensor<1>, beta: &Tensor<1>) -> bool {
    let c = x.dims()[1];
    gamma.dims() == [c]
        && beta.dims() == [c]
        && on_kernels(x)
        && on_kernels(gamma)
        && on_kernels(beta)
}

/// `(γ·(x − μ)/√(σ² + ε) + β, μ, σ²)` with the batch statistics over `N, H, W` per channel
/// (biased variance); the statistics are detached.
///
/// # Shapes
/// - `x`: `[N, C, H, W]`, `gamma`, `beta`: `[C]` → (`[N, C, H, W]`, `[C]`, `[C]`)
pub fn batch_norm_train(
    x: Tensor<4>,
    gamma: Tensor<1>,
    beta: Tensor<1>,
    epsilon: f64,
) -> (Tensor<4>, Tensor<1>, Tensor<1>) {
    if norm_fits(&x, &gamma, &beta) {
        let (out, mean, variance) = <Dispatch as HopeOps>::hope_batch_norm(
            x.into_dispatch(),
            gamma.into_dispatch(),
            beta.into_dispatch(),
            epsilon,
            false,
        );
        return (
            Tensor::from_dispatch(out),
            Tensor::from_dispatch(mean),
            Tensor::from_dispatch(variance),
        );
    }
    let r = burn::tensor::module::batch_norm_train(x, gamma, beta, epsilon);
    (r.output, r.mean, r.variance)
}

/// `relu(bn(x) + residual)` (`relu(bn(x))` without a residual) in training mode, with the batch
/// statistics as [`batch_norm_train`]: one operation on flex, Burn's norm, sum and ReLU
/// elsewhere.
///
/// # Shapes
/// - `x`, `residual`: `[N, C, H, W]`, `gamma`, `beta`: `[C]` → (`[N, C, H, W]`, `[C]`, `[C]`)
pub fn batch_norm_train_relu(
    x: Tensor<4>,
    gamma: Tensor<1>,
    beta: Tensor<1>,
    residual: Option<Tensor<4>>,
    epsilon: f64,
) -> (Tensor<4>, Tensor<1>, Tensor<1>) {
    let residual_fits = residual
        .as_ref()
        .is_none_or(|r| r.dims() == x.dims() && on_kernels(r));
    if residual_fits && norm_fits(&x, &gamma, &beta) {
        let (x, gamma, beta) = (
            x.into_dispatch(),
            gamma.into_dispatch(),
            beta.into_dispatch(),
        );
        let (out, mean, variance) = match residual {
            None => <Dispatch as HopeOps>::hope_batch_norm(x, gamma, beta, epsilon, true),
            Some(r) => <Dispatch as HopeOps>::hope_batch_norm_add_relu(
                x,
                gamma,
                beta,
                r.into_dispatch(),
                epsilon,
            ),
        };
        return (
            Tensor::from_dispatch(out),
            Tensor::from_dispatch(mean),
            Tensor::from_dispatch(variance),
        );
    }
    let r = burn::tensor::module::batch_norm_train(x, gamma, beta, epsilon);
    let y = match residual {
        Some(residual) => r.output + residual,
        None => r.output,
    };
    (burn::tensor::activation::relu(y), r.mean, r.variance)
}

/// The window of `pool` over `[h, w]` planes, when the kernels cover it: no dilation, no ceil
/// mode, symmetric explicit (or no) padding, and a window that [fits](PoolWindow::fits).
pub fn pool_window(pool: &MaxPool2d, [h, w]: [usize; 2]) -> Option<PoolWindow> {
    let pad = match pool.padding {
        PaddingConfig2d::Valid => [0, 0],
        PaddingConfig2d::Explicit(top, left, bottom, right) if top == bottom && left == right => {
            [top, left]
        }
        _ => return None,
    };
    let simple = pool.dilation == [1, 1] && !pool.ceil_mode;
    let window = PoolWindow::new(pool.kernel_size, pool.stride, pad);
    (simple && window.fits([h, w])).then_some(window)
}

/// `pool.forward(x)`: on flex with hope-kernels' pool and backward.
///
/// # Shapes
/// - `x`: `[N, C, H, W]` → `[N, C, H', W']`
pub fn max_pool2d(pool: &MaxPool2d, x: Tensor<4>) -> Tensor<4> {
    let [_, _, h, w] = x.dims();
    match pool_window(pool, [h, w]).filter(|_| on_kernels(&x)) {
        Some(window) => Tensor::from_dispatch(<Dispatch as HopeOps>::hope_max_pool2d(
            x.into_dispatch(),
            window,
        )),
        None => pool.forward(x),
    }
}

/// Largest |a − b| relative to the largest |b|: the ops' tests compare with Burn by this.
#[cfg(test)]
pub(crate) fn rel<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
    let scale = b
        .clone()
        .abs()
        .max()
        .into_scalar::<f32>()
        .max(f32::MIN_POSITIVE);
    (a - b).abs().max().into_scalar::<f32>() / scale
}
