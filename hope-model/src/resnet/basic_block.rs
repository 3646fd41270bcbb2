//! torchvision's `BasicBlock` (ResNet10/18).

use burn::nn::conv::Conv2d;
use burn::nn::BatchNorm;
use burn::prelude::*;

use super::conv::{batch_norm, conv, conv_bn_relu, fold_optional};
use super::downsample::Downsample;
use crate::layers::{Conv2dLayer, EncoderLayer};
use crate::ModelError;

/// Two 3×3 convolutions with a residual connection.
#[derive(Module, Debug)]
pub struct BasicBlock {
    /// 3×3, stride `s`.
    pub conv1: Conv2d,
    /// `None` once folded (see [`BasicBlock::fold_batch_norm`]).
    pub bn1: Option<BatchNorm>,
    /// 3×3.
    pub conv2: Conv2d,
    /// Folded like `bn1`.
    pub bn2: Option<BatchNorm>,
    /// 1×1 projection of the identity when the shape changes (PyTorch `downsample.0/1`).
    pub downsample: Option<Downsample>,
}

impl BasicBlock {
    /// Output channels per input "plane" count.
    pub const EXPANSION: usize = 1;

    /// A block from `inplanes` to `planes` channels.
    pub fn new(inplanes: usize, planes: usize, stride: usize, device: &Device) -> Self {
        let downsample = (stride != 1 || inplanes != planes)
            .then(|| Downsample::new(inplanes, planes, stride, device));
        Self {
            conv1: conv(inplanes, planes, 3, stride, device),
            bn1: Some(batch_norm(planes, device)),
            conv2: conv(planes, planes, 3, 1, device),
            bn2: Some(batch_norm(planes, device)),
            downsample,
        }
    }

    /// # Shapes
    /// - `x`: `[B, inplanes, H, W]` → `[B, planes, H/s, W/s]`
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let identity = Downsample::identity(&self.downsample, x.clone());
        let out = conv_bn_relu(&self.conv1, &self.bn1, x, None);
        conv_bn_relu(&self.conv2, &self.bn2, out, Some(identity))
    }

    /// The block as a [`EncoderLayer::Residual`]: `conv1`, then `conv2` plus the identity. Of a
    /// folded block ([`BasicBlock::fold_batch_norm`]): norms still present are not in it.
    pub fn layer(&self) -> Result<EncoderLayer, ModelError> {
        Ok(EncoderLayer::Residual {
            body: vec![
                Conv2dLayer::from_burn(&self.conv1)?,
                Conv2dLayer::from_burn(&self.conv2)?,
            ],
            shortcut: Downsample::layer(&self.downsample)?,
        })
    }

    /// Fold every BatchNorm into its convolution (inference only).
    pub fn fold_batch_norm(self) -> Self {
        Self {
            conv1: fold_optional(self.conv1, self.bn1),
            bn1: None,
            conv2: fold_optional(self.conv2, self.bn2),
            bn2: None,
            downsample: self.downsample.map(Downsample::fold_batch_norm),
        }
    }
}
