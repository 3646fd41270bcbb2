//! Convolution + BatchNorm helpers shared by the residual blocks, and inference-time folding.
//! In training the norm uses batch statistics and updates its running ones, as Burn's
//! `BatchNorm` does; the convolutions, norms and pools go through [`crate::ops`].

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

/// `conv(x)`; through [`crate::ops::conv2d`] (hope-kernels on flex, also for the weight
/// gradient in training) for the bias-free, evenly padded and strided convolutions ResNet has;
/// other convolutions are Burn's `Conv2d::forward`.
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
            crate::ops::conv2d(x, conv.weight.val(), conv.stride[0], p)
        }
        _ => conv.forward(x),
    }
}

/// `bn(conv(x))`, or `conv(x)` once the norm has been folded in.
pub fn conv_bn(conv: &Conv2d, bn: &Option<BatchNorm>, x: Tensor<4>) -> Tensor<4> {
    let y = conv_forward(conv, x);
    match bn {
        Some(bn) if training(bn, &y) => forward_train(bn, y),
        Some(bn) => bn.forward(y),
        None => y,
    }
}

/// `relu(bn(conv(x)) + residual)` (without a residual `relu(bn(conv(x)))`; without a norm, once
/// folded, `relu(conv(x) + residual)`). In training on flex the norm, the sum and the ReLU are one
/// fused operation ([`crate::ops::batch_norm_train_relu`]).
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
        Some(bn) if training(bn, &y) => forward_train_relu(bn, y, residual),
        Some(bn) => add_relu(bn.forward(y), residual),
        None => add_relu(y, residual),
    }
}

/// `relu(y + residual)`, or `relu(y)` without a residual.
fn add_relu(y: Tensor<4>, residual: Option<Tensor<4>>) -> Tensor<4> {
    burn::tensor::activation::relu(match residual {
        Some(r) => y + r,
        None => y,
    })
}

/// The norm's training forward with Burn's running-statistics update
/// (`running = (1 − momentum)·running + momentum·batch`, biased variance, as Burn's `BatchNorm`).
///
/// # Shapes
/// - `x`: `[N, C, H, W]` → `[N, C, H, W]`
pub fn forward_train(bn: &BatchNorm, x: Tensor<4>) -> Tensor<4> {
    let (out, mean, variance) =
        crate::ops::batch_norm_train(x, bn.gamma.val(), bn.beta.val(), bn.epsilon);
    update_running(bn, mean, variance);
    out
}

/// `relu(bn(x) + residual)` (`relu(bn(x))` without a residual) in training mode, with the
/// running-statistics update of [`forward_train`].
///
/// # Shapes
/// - `x`, `residual`: `[N, C, H, W]` → `[N, C, H, W]`
pub fn forward_train_relu(bn: &BatchNorm, x: Tensor<4>, residual: Option<Tensor<4>>) -> Tensor<4> {
    let (out, mean, variance) =
        crate::ops::batch_norm_train_relu(x, bn.gamma.val(), bn.beta.val(), residual, bn.epsilon);
    update_running(bn, mean, variance);
    out
}

/// Burn's running-statistics update of `bn` from a batch's mean and variance.
fn update_running(bn: &BatchNorm, mean: Tensor<1>, variance: Tensor<1>) {
    let device = mean.device();
    let m = bn.momentum;
    let running_mean = bn.running_mean.value_sync().to_device(&device);
    let running_var = bn.running_var.value_sync().to_device(&device);
    let running_mean = running_mean.mul_scalar(1.0 - m).add(mean.mul_scalar(m));
    let running_var = running_var.mul_scalar(1.0 - m).add(variance.mul_scalar(m));
    bn.running_mean.update(running_mean.detach());
    bn.running_var.update(running_var.detach());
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::rel;
    use burn::nn::BatchNormConfig;
    use burn::tensor::Distribution;

    /// `relu(bn(x) + residual)` and `relu(bn(x))` equal Burn's norm, sum and ReLU: the output,
    /// the running statistics and the gradients of x, γ, β and the residual (1e-4 relative).
    #[test]
    fn fused_relu_equals_burns_composition() {
        let ad = Device::flex().autodiff();
        ad.seed(9);
        for ([n, c, h, w], with_residual) in [
            ([2, 3, 5, 4], true),
            ([4, 8, 3, 3], false),
            ([1, 2, 7, 1], true),
        ] {
            let x = Tensor::<4>::random([n, c, h, w], Distribution::Normal(0.5, 2.0), &ad);
            let res = Tensor::<4>::random([n, c, h, w], Distribution::Normal(0.0, 1.0), &ad);
            let r = Tensor::<4>::random([n, c, h, w], Distribution::Default, &ad);
            // Two norms with their own running statistics (a clone would share them), the same
            // random γ and β.
            let gamma = Tensor::<1>::random([c], Distribution::Normal(1.0, 0.5), &ad);
            let beta = Tensor::<1>::random([c], Distribution::Normal(0.0, 0.5), &ad);
            let norm = || BatchNorm {
                gamma: Param::from_tensor(gamma.clone()),
                beta: Param::from_tensor(beta.clone()),
                ..BatchNormConfig::new(c).init(&ad)
            };
            let (bn_theirs, bn_ours) = (norm(), norm());
            let (x1, res1) = (x.clone().require_grad(), res.clone().require_grad());
            let y = bn_theirs.forward(x1.clone());
            let y = if with_residual { y + res1.clone() } else { y };
            let theirs = burn::tensor::activation::relu(y);
            let grads1 = (theirs.clone() * r.clone()).sum().backward();
            let (x2, res2) = (x.clone().require_grad(), res.clone().require_grad());
            let ours =
                forward_train_relu(&bn_ours, x2.clone(), with_residual.then(|| res2.clone()));
            let grads2 = (ours.clone() * r.clone()).sum().backward();
            let case = format!("{n}x{c}x{h}x{w} residual {with_residual}");
            assert!(rel(ours.inner(), theirs.inner()) < 1e-4, "{case}: output");
            let running =
                |bn: &BatchNorm| (bn.running_mean.value_sync(), bn.running_var.value_sync());
            let ((m1, v1), (m2, v2)) = (running(&bn_theirs), running(&bn_ours));
            assert!(rel(m2.inner(), m1.inner()) < 1e-4, "{case}: running mean");
            assert!(
                rel(v2.inner(), v1.inner()) < 1e-4,
                "{case}: running variance"
            );
            let grad = |t: &Tensor<4>, g| t.grad(g).unwrap();
            assert!(
                rel(grad(&x2, &grads2), grad(&x1, &grads1)) < 1e-4,
                "{case}: dx"
            );
            let (g1, g2) = (
                bn_theirs.gamma.val().grad(&grads1).unwrap(),
                bn_ours.gamma.val().grad(&grads2).unwrap(),
            );
            assert!(rel(g2, g1) < 1e-4, "{case}: dγ");
            let (b1, b2) = (
                bn_theirs.beta.val().grad(&grads1).unwrap(),
                bn_ours.beta.val().grad(&grads2).unwrap(),
            );
            assert!(rel(b2, b1) < 1e-4, "{case}: dβ");
            if with_residual {
                assert!(
                    rel(grad(&res2, &grads2), grad(&res1, &grads1)) < 1e-4,
                    "{case}: dres"
                );
            } else {
                assert!(
                    res2.grad(&grads2).is_none(),
                    "{case}: no residual, no gradient"
                );
            }
        }
    }
}
