//! torchvision's `Bottleneck` (ResNet50).

use burn::nn::conv::Conv2d;
use burn::nn::BatchNorm;
use burn::prelude::*;

use super::conv::{batch_norm, conv, conv_bn_relu, fold_optional};
use super::downsample::Downsample;
use crate::layers::{Conv2dLayer, EncoderLayer};
use crate::ModelError;

/// 1×1 reduce, 3×3 (stride here, as torchvision v1.5), 1×1 expand ×4, residual connection.
#[derive(Module, Debug)]
pub struct Bottleneck {
    /// 1×1.
    pub conv1: Conv2d,
    /// `None` once folded.
    pub bn1: Option<BatchNorm>,
    /// 3×3, stride `s`.
    pub conv2: Conv2d,
    /// Folded like `bn1`.
    pub bn2: Option<BatchNorm>,
    /// 1×1 to `4 · planes`.
    pub conv3: Conv2d,
    /// Folded like `bn1`.
    pub bn3: Option<BatchNorm>,
    /// Projection of the identity when the shape changes.
    pub downsample: Option<Downsample>,
}

impl Bottleneck {
    /// Output channels per "plane".
    pub const EXPANSION: usize = 4;

    /// A block from `inplanes` to `4 · planes` channels.
    pub fn new(inplanes: usize, planes: usize, stride: usize, device: &Device) -> Self {
        let out = planes * Self::EXPANSION;
        let downsample = (stride != 1 || inplanes != out)
            .then(|| Downsample::new(inplanes, out, stride, device));
        Self {
            conv1: conv(inplanes, planes, 1, 1, device),
            bn1: Some(batch_norm(planes, device)),
            conv2: conv(planes, planes, 3, stride, device),
            bn2: Some(batch_norm(planes, device)),
            conv3: conv(planes, out, 1, 1, device),
            bn3: Some(batch_norm(out, device)),
            downsample,
        }
    }

    /// # Shapes
    /// - `x`: `[B, inplanes, H, W]` → `[B, 4·planes, H/s, W/s]`
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let identity = Downsample::identity(&self.downsample, x.clone());
        let out = conv_bn_relu(&self.conv1, &self.bn1, x, None);
        let out = conv_bn_relu(&self.conv2, &self.bn2, out, None);
        conv_bn_relu(&self.conv3, &self.bn3, out, Some(identity))
    }

    /// The block as a [`EncoderLayer::Residual`]: `conv1`, `conv2`, then `conv3` plus the
    /// identity. Of a folded block ([`Bottleneck::fold_batch_norm`]).
    pub fn layer(&self) -> Result<EncoderLayer, ModelError> {
        Ok(EncoderLayer::Residual {
            body: [&self.conv1, &self.conv2, &self.conv3]
                .into_iter()
                .map(Conv2dLayer::from_burn)
                .collect::<Result<_, _>>()?,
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
            conv3: fold_optional(self.conv3, self.bn3),
            bn3: None,
            downsample: self.downsample.map(Downsample::fold_batch_norm),
        }
    }
}
