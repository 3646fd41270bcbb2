//! The backend extension that reaches hope-kernels from Burn's tensors: one trait, implemented
//! for flex (forward only: validation, frozen parts) and for autodiff on flex (with the backward
//! passes), through Burn's `#[backend_extension]`. Every other backend runs Burn's own ops:
//! [`super`]'s functions, the one place that chooses, never call this trait there.

use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::Autodiff;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Backend, Flex};
use hope_kernels::pool::PoolWindow;

use super::{batch_norm, conv2d, max_pool};

/// The operations hope-kernels computes, on a backend's primitives. Shapes and preconditions are
/// [`super`]'s functions', which check them before calling.
#[backend_extension(Flex, Autodiff)]
pub trait HopeOps: Backend {
    /// `conv2d(x, weight)`: no bias, square `stride`, zero `padding` on every side.
    fn hope_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self>;

    /// Training-mode BatchNorm, then a ReLU when `relu`: `(output, batch mean, biased batch
    /// variance)`.
    fn hope_batch_norm(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
        relu: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);

    /// `relu(bn(x) + residual)` in training mode, with the batch statistics as
    /// [`HopeOps::hope_batch_norm`].
    fn hope_batch_norm_add_relu(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        residual: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);

    /// 2D max pooling over `window`.
    fn hope_max_pool2d(x: FloatTensor<Self>, window: PoolWindow) -> FloatTensor<Self>;
}

impl HopeOps for Flex {
    fn hope_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        conv2d::forward(x, weight, stride, padding)
    }

    fn hope_batch_norm(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
        relu: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        batch_norm::forward(x, gamma, beta, None, epsilon, relu)
    }

    fn hope_batch_norm_add_relu(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        residual: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        batch_norm::forward(x, gamma, beta, Some(residual), epsilon, true)
    }

    fn hope_max_pool2d(x: FloatTensor<Self>, window: PoolWindow) -> FloatTensor<Self> {
        max_pool::forward(x, window)
    }
}

impl<C: CheckpointStrategy> HopeOps for Autodiff<Flex, C> {
    fn hope_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        conv2d::autodiff::<C>(x, weight, stride, padding)
    }

    fn hope_batch_norm(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
        relu: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        batch_norm::autodiff::<C>(x, gamma, beta, epsilon, relu)
    }

    fn hope_batch_norm_add_relu(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        residual: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        batch_norm::autodiff_add_relu::<C>(x, gamma, beta, residual, epsilon)
    }

    fn hope_max_pool2d(x: FloatTensor<Self>, window: PoolWindow) -> FloatTensor<Self> {
        max_pool::autodiff::<C>(x, window)
    }
}
