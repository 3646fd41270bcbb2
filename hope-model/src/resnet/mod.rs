//! ResNet image encoders with the HOPE head (official `models/resnet.py`, torchvision layout).

mod basic_block;
mod bottleneck;
mod conv;
mod downsample;

pub use basic_block::BasicBlock;
pub use bottleneck::Bottleneck;
pub use conv::fold_batch_norm;
pub use downsample::Downsample;

use burn::nn::conv::Conv2d;
use burn::nn::pool::{AdaptiveAvgPool2d, AdaptiveAvgPool2dConfig, MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;

use crate::adjacency::NUM_NODES;
use crate::layers::{symmetric_padding, Conv2dLayer, DenseLayer, EncoderLayer};
use crate::ModelError;
use conv::{batch_norm, conv_bn_relu};

/// Channels of the stem and of the four stages' "planes".
pub const STAGE_PLANES: [usize; 4] = [64, 128, 256, 512];

/// Which ResNet.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum ResNetDepth {
    /// BasicBlock × [1, 1, 1, 1], 512-d features (the paper's encoder).
    ResNet10,
    /// BasicBlock × [2, 2, 2, 2], 512-d.
    ResNet18,
    /// Bottleneck × [3, 4, 6, 3], 2048-d (what the official `HopeNet` builds).
    ResNet50,
}

impl ResNetDepth {
    /// Blocks per stage.
    pub fn blocks(&self) -> [usize; 4] {
        match self {
            Self::ResNet10 => [1, 1, 1, 1],
            Self::ResNet18 => [2, 2, 2, 2],
            Self::ResNet50 => [3, 4, 6, 3],
        }
    }

    /// Width of the pooled feature vector (input of `fc`).
    pub fn feature_dim(&self) -> usize {
        STAGE_PLANES[3] * self.expansion()
    }

    fn expansion(&self) -> usize {
        match self {
            Self::ResNet50 => Bottleneck::EXPANSION,
            _ => BasicBlock::EXPANSION,
        }
    }

    /// Lower-case name used on the command line (`resnet10`, `resnet18`, `resnet50`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::ResNet10 => "resnet10",
            Self::ResNet18 => "resnet18",
            Self::ResNet50 => "resnet50",
        }
    }
}

/// Configuration of a [`ResNet`].
#[derive(Config, Debug)]
pub struct ResNetConfig {
    /// Depth.
    #[config(default = "ResNetDepth::ResNet10")]
    pub depth: ResNetDepth,
    /// Keypoints predicted by the head (`fc` outputs `2 · points`).
    #[config(default = "NUM_NODES")]
    pub points: usize,
}

impl ResNetConfig {
    /// torchvision's initialisation (Kaiming-normal convolutions, BN γ = 1, β = 0), PyTorch's
    /// default for `fc`.
    pub fn init(&self, device: &Device) -> ResNet {
        let mut inplanes = STAGE_PLANES[0];
        let expansion = self.depth.expansion();
        let mut stage = |planes: usize, blocks: usize, stride: usize| -> Vec<Block> {
            (0..blocks)
                .map(|i| {
                    let s = if i == 0 { stride } else { 1 };
                    let block = match self.depth {
                        ResNetDepth::ResNet50 => {
                            Block::Bottleneck(Bottleneck::new(inplanes, planes, s, device))
                        }
                        _ => Block::Basic(BasicBlock::new(inplanes, planes, s, device)),
                    };
                    inplanes = planes * expansion;
                    block
                })
                .collect()
        };
        let b = self.depth.blocks();
        let layer1 = stage(STAGE_PLANES[0], b[0], 1);
        let layer2 = stage(STAGE_PLANES[1], b[1], 2);
        let layer3 = stage(STAGE_PLANES[2], b[2], 2);
        let layer4 = stage(STAGE_PLANES[3], b[3], 2);
        ResNet {
            conv1: conv::conv(3, STAGE_PLANES[0], 7, 2, device),
            bn1: Some(batch_norm(STAGE_PLANES[0], device)),
            maxpool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            layer1,
            layer2,
            layer3,
            layer4,
            avgpool: AdaptiveAvgPool2dConfig::new([1, 1]).init(),
            fc: LinearConfig::new(self.depth.feature_dim(), 2 * self.points).init(device),
            points: self.points,
        }
    }
}

/// A residual block of either kind.
// A network holds a handful; boxing a Burn module would only add an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum Block {
    /// ResNet10/18.
    Basic(BasicBlock),
    /// ResNet50.
    Bottleneck(Bottleneck),
}

impl Block {
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        match self {
            Self::Basic(b) => b.forward(x),
            Self::Bottleneck(b) => b.forward(x),
        }
    }

    fn fold_batch_norm(self) -> Self {
        match self {
            Self::Basic(b) => Self::Basic(b.fold_batch_norm()),
            Self::Bottleneck(b) => Self::Bottleneck(b.fold_batch_norm()),
        }
    }

    fn layer(&self) -> Result<EncoderLayer, ModelError> {
        match self {
            Self::Basic(b) => b.layer(),
            Self::Bottleneck(b) => b.layer(),
        }
    }
}

/// The official ResNet: torchvision's network whose forward returns both the head's keypoints
/// and the pooled features.
#[derive(Module, Debug)]
pub struct ResNet {
    /// 7×7 stem, stride 2.
    pub conv1: Conv2d,
    /// `None` once folded.
    pub bn1: Option<BatchNorm>,
    /// 3×3, stride 2, padding 1.
    pub maxpool: MaxPool2d,
    /// Stage 1 (64 planes).
    pub layer1: Vec<Block>,
    /// Stage 2 (128 planes, stride 2).
    pub layer2: Vec<Block>,
    /// Stage 3 (256 planes, stride 2).
    pub layer3: Vec<Block>,
    /// Stage 4 (512 planes, stride 2).
    pub layer4: Vec<Block>,
    /// Global average pool.
    pub avgpool: AdaptiveAvgPool2d,
    /// Features → `2 · points` (the official `fc` replaced after construction).
    pub fc: Linear,
    #[module(skip)]
    points: usize,
}

impl ResNet {
    /// Encode images.
    ///
    /// Images are RGB in `[0, 1]` without mean/std normalisation (the official transform is
    /// `Resize((224, 224))` + `ToTensor()`).
    ///
    /// # Shapes
    /// - `images`: `[B, 3, H, W]` (224×224 in HOPE) → (`points2d`: `[B, points, 2]` in pixels,
    ///   `features`: `[B, feature_dim]`)
    pub fn forward(&self, images: Tensor<4>) -> (Tensor<3>, Tensor<2>) {
        let x = conv_bn_relu(&self.conv1, &self.bn1, images, None);
        let mut x = crate::ops::max_pool2d(&self.maxpool, x);
        for block in [&self.layer1, &self.layer2, &self.layer3, &self.layer4]
            .into_iter()
            .flatten()
        {
            x = block.forward(x);
        }
        let features = self.avgpool.forward(x).flatten::<2>(1, 3);
        let b = features.dims()[0];
        let points = self
            .fc
            .forward(features.clone())
            .reshape([b, self.points, 2]);
        (points, features)
    }

    /// The encoder as a layer list ([`crate::layers`]), in [`ResNet::forward`]'s order, with every
    /// BatchNorm folded (inference mode: running statistics): the stem convolution and ReLU, the
    /// pool, the residual blocks, the global average pool and the head.
    pub fn layers(&self) -> Result<Vec<EncoderLayer>, ModelError> {
        let net = self.clone().fold_batch_norm();
        let pool = &net.maxpool;
        if pool.dilation != [1, 1] || pool.ceil_mode {
            return Err(ModelError::Config(
                "the plain-Rust engine has no dilated or ceil-mode pooling".into(),
            ));
        }
        let mut layers = vec![
            EncoderLayer::Conv {
                conv: Conv2dLayer::from_burn(&net.conv1)?,
                relu: true,
            },
            EncoderLayer::MaxPool {
                kernel: pool.kernel_size,
                stride: pool.stride,
                pad: symmetric_padding(&pool.padding)?,
            },
        ];
        for block in [&net.layer1, &net.layer2, &net.layer3, &net.layer4]
            .into_iter()
            .flatten()
        {
            layers.push(block.layer()?);
        }
        layers.push(EncoderLayer::GlobalAvgPool);
        layers.push(EncoderLayer::Head(DenseLayer::from_linear(&net.fc)));
        Ok(layers)
    }

    /// Fold every BatchNorm into the convolution before it, for faster inference. The result
    /// computes the same function as the module in inference mode (running statistics); do not
    /// train it.
    pub fn fold_batch_norm(self) -> Self {
        let fold_all = |v: Vec<Block>| v.into_iter().map(Block::fold_batch_norm).collect();
        Self {
            conv1: conv::fold_optional(self.conv1, self.bn1),
            bn1: None,
            layer1: fold_all(self.layer1),
            layer2: fold_all(self.layer2),
            layer3: fold_all(self.layer3),
            layer4: fold_all(self.layer4),
            ..self
        }
    }
}
