//! Convolution + BatchNorm helpers shared by the residual blocks, and inference-time folding.

use crate::batch_norm_train::add_relu;
use burn::module::Param;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Initializer, PaddingConfig2d};
use burn::prelude::*;

/// torchvision's convolution initialisation: Kaiming normal, fan-out, ReLU gain.
fn kaiming_fan_out() -> Initializer {
    Initializer::KaimingNormal {
        gain: std::f64::consts::SQRT_2,
        fan_out_only: true,
    }
}

/// A bias-free `k`×`k` convolution with padding `k / 2` (torchvision's conv3x3 / conv1x1 / stem).
pub fn conv(
    channels_in: usize,
    channels_out: usize,
    kernel: usize,
    stride: usize,
    device: &Device,
) -> Conv2d {
    let p = kernel / 2;
    Conv2dConfig::new([channels_in, channels_out], [kernel, kernel])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
        .with_bias(false)
        .with_initializer(kaiming_fan_out())
        .init(device)
}

/// BatchNorm with PyTorch's defaults (ε = 1e-5, momentum 0.1; γ = 1, β = 0).
pub fn batch_norm(channels: usize, device: &Device) -> BatchNorm {
    BatchNormConfig::new(channels).init(device)
}

/// `conv(x)`; on flex through [`crate::conv_train::conv2d`] (im2col + GEMM, and so the weight
/// gradient in training), for the bias-free, evenly padded and strided convolutions
/// ResNet has (`conv2d` itself leaves other kernels to Burn).
pub fn conv_forward(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let square = match conv.padding {
        PaddingConfig2d::Explicit(t, l, b, r) => (t == l && l == b && b == r).then_some(t),
        _ => None,
    };
    match square {
        Some(p)
            if conv.bias.is_none()
                && conv.groups == 1
                && conv.dilation == [1, 1]
                && conv.stride[0] == conv.stride[1] =>
        {
            crate::conv_train::conv2d(x, conv.weight.val(), conv.stride[0], p)
        }
        _ => conv.forward(x),
    }
}

/// `bn(conv(x))`, or `conv(x)` once the norm has been folded in.
pub fn conv_bn(conv: &Conv2d, bn: &Option<BatchNorm>, x: Tensor<4>) -> Tensor<4> {
    let y = conv_forward(conv, x);
    match bn {
        Some(bn) if training(bn, &y) => crate::batch_norm_train::forward_train(bn, y),
        Some(bn) => bn.forward(y),
        None => y,
    }
}

/// `relu(bn(conv(x)) + residual)` (without a residual `relu(bn(conv(x)))`; without a norm, once
/// folded, `relu(conv(x) + residual)`). In training on flex the norm, the sum and the ReLU are one
/// fused operation ([`crate::batch_norm_train::forward_train_relu`]).
///
/// # Shapes
/// - `x`: `[B, C_in, H, W]`, `residual`: the output's shape → `[B, C_out, H/s, W/s]`
pub fn conv_bn_relu(
    conv: &Conv2d,
    bn: &Option<BatchNorm>,
    x: Tensor<4>,
    residual: Option<Tensor<4>>,
) -> Tensor<4> {
    let y = conv_forward(conv, x);
    match bn {
        Some(bn) if training(bn, &y) => {
            crate::batch_norm_train::forward_train_relu(bn, y, residual)
        }
        Some(bn) => add_relu(bn.forward(y), residual),
        None => add_relu(y, residual),
    }
}

/// Whether `bn` normalises `y` with batch statistics (training mode with autodiff).
fn training(bn: &BatchNorm, y: &Tensor<4>) -> bool {
    y.is_autodiff() && bn.training.is_enabled()
}

/// [`fold_batch_norm`] when there is a norm left to fold.
pub fn fold_optional(conv: Conv2d, bn: Option<BatchNorm>) -> Conv2d {
    match bn {
        Some(bn) => fold_batch_norm(conv, bn),
        None => conv,
    }
}

/// Fold an inference-mode BatchNorm into the convolution before it:
/// `W' = W · γ/√(σ² + ε)` per output channel and `b' = β − μ · γ/√(σ² + ε)` (+ the old bias
/// scaled likewise). Equal to `bn(conv(x))` with running statistics, up to rounding.
pub fn fold_batch_norm(conv: Conv2d, bn: BatchNorm) -> Conv2d {
    let scale = bn.running_var.value().add_scalar(bn.epsilon).sqrt().recip() * bn.gamma.val(); // [C_out]
    let c = scale.dims()[0];
    let weight = conv.weight.val() * scale.clone().reshape([c, 1, 1, 1]);
    let shift = bn.beta.val() - bn.running_mean.value() * scale.clone();
    let bias = match &conv.bias {
        Some(b) => b.val() * scale + shift,
        None => shift,
    };
    Conv2d {
        weight: Param::from_tensor(weight),
        bias: Some(Param::from_tensor(bias)),
        ..conv
    }
}
