//! The identity projection of a residual block (torchvision `downsample = Sequential(conv1x1, bn)`).

use burn::nn::conv::Conv2d;
use burn::nn::BatchNorm;
use burn::prelude::*;

use super::conv::{batch_norm, conv, conv_bn, fold_optional};
use crate::layers::Conv2dLayer;
use crate::ModelError;

/// 1×1 convolution with stride, then BatchNorm. PyTorch keys `downsample.0` / `downsample.1`
/// are remapped to `downsample.conv` / `downsample.bn` when loading.
#[derive(Module, Debug)]
pub struct Downsample {
    /// 1×1, stride `s`.
    pub conv: Conv2d,
    /// `None` once folded.
    pub bn: Option<BatchNorm>,
}

impl Downsample {
    /// From `channels_in` to `channels_out` with `stride`.
    pub fn new(channels_in: usize, channels_out: usize, stride: usize, device: &Device) -> Self {
        Self {
            conv: conv(channels_in, channels_out, 1, stride, device),
            bn: Some(batch_norm(channels_out, device)),
        }
    }

    /// # Shapes
    /// - `x`: `[B, C_in, H, W]` → `[B, C_out, H/s, W/s]`
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        conv_bn(&self.conv, &self.bn, x)
    }

    /// Fold the BatchNorm into the convolution (inference only).
    pub fn fold_batch_norm(self) -> Self {
        Self {
            conv: fold_optional(self.conv, self.bn),
            bn: None,
        }
    }

    /// A folded projection's convolution, if the block has one (a residual block's
    /// [`crate::layers::EncoderLayer::Residual::shortcut`]).
    pub fn layer(downsample: &Option<Self>) -> Result<Option<Conv2dLayer>, ModelError> {
        downsample
            .as_ref()
            .map(|d| Conv2dLayer::from_burn(&d.conv))
            .transpose()
    }

    /// The identity branch of a residual block: `x` itself, or its projection.
    pub fn identity(downsample: &Option<Self>, x: Tensor<4>) -> Tensor<4> {
        match downsample {
            Some(d) => d.forward(x),
            None => x,
        }
    }
}
