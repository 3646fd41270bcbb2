//! The networks as plain layer lists: the one layer-by-layer description of a network's record
//! that the inference engine runs ([`crate::inference`]) and an exporter can write. Each network
//! describes itself next to its Burn `forward` ([`crate::resnet::ResNet::layers`],
//! [`crate::graph_unet::GraphUNet::layers`], [`crate::graph_net::GraphNet::layers`]), in the
//! order its forward computes.
//!
//! Weights are row-major `f32` copies; convolutions carry their BatchNorm folded in
//! (`W' = W · γ/√(σ² + ε)`, `b' = β − μ · γ/√(σ² + ε)`: the network in inference mode, running
//! statistics). Dense weights are `[input, output]` (Burn's `Linear` layout).

use burn::nn::conv::Conv2d;
use burn::nn::{Linear, PaddingConfig2d};
use burn::prelude::*;

use crate::ModelError;

/// A 2D convolution with bias, one group, no dilation.
#[derive(Debug, Clone, PartialEq)]
pub struct Conv2dLayer {
    /// `[out, in, kh, kw]`.
    pub weight: Vec<f32>,
    /// `dims` of `weight`.
    pub dims: [usize; 4],
    /// `[out]` (zero when the convolution had none and no norm was folded in).
    pub bias: Vec<f32>,
    /// Stride `[rows, columns]`.
    pub stride: [usize; 2],
    /// Zero padding on each side, `[rows, columns]`.
    pub pad: [usize; 2],
}

impl Conv2dLayer {
    /// An error unless the weight is `dims` long, the bias has one value per output channel,
    /// and the strides are positive.
    pub fn check(&self) -> Result<(), ModelError> {
        let [o, i, kh, kw] = self.dims;
        if self.weight.len() != o * i * kh * kw || self.bias.len() != o || self.stride.contains(&0)
        {
            return Err(ModelError::Config(format!(
                "a convolution layer of {:?} with {} weights, {} biases and stride {:?}",
                self.dims,
                self.weight.len(),
                self.bias.len(),
                self.stride
            )));
        }
        Ok(())
    }

    /// A Burn convolution's weights (fold its BatchNorm first); grouped, dilated and
    /// asymmetrically padded convolutions are refused.
    pub fn from_burn(conv: &Conv2d) -> Result<Self, ModelError> {
        if conv.groups != 1 || conv.dilation != [1, 1] {
            return Err(ModelError::Config(
                "the plain-Rust engine has no grouped or dilated convolution".into(),
            ));
        }
        let dims = conv.weight.dims();
        Ok(Self {
            weight: values(conv.weight.val()),
            dims,
            bias: conv
                .bias
                .as_ref()
                .map_or_else(|| vec![0.0; dims[0]], |b| values(b.val())),
            stride: conv.stride,
            pad: symmetric_padding(&conv.padding)?,
        })
    }
}

/// `y = x W + b`.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseLayer {
    /// `[input, output]`.
    pub weight: Vec<f32>,
    /// `[output]` (zero when the layer has none).
    pub bias: Vec<f32>,
    /// `[input, output]`.
    pub dims: [usize; 2],
}

impl DenseLayer {
    /// An error unless the weight is `dims` long and the bias has one value per output.
    pub fn check(&self) -> Result<(), ModelError> {
        let [i, o] = self.dims;
        if self.weight.len() != i * o || self.bias.len() != o {
            return Err(ModelError::Config(format!(
                "a dense layer of {:?} with {} weights and {} biases",
                self.dims,
                self.weight.len(),
                self.bias.len()
            )));
        }
        Ok(())
    }

    /// A Burn `Linear`'s weights.
    pub fn from_linear(fc: &Linear) -> Self {
        let dims = fc.weight.dims();
        Self {
            weight: values(fc.weight.val()),
            bias: fc
                .bias
                .as_ref()
                .map_or_else(|| vec![0.0; dims[1]], |b| values(b.val())),
            dims,
        }
    }
}

/// One step of an image encoder, on one image `[c, h, w]`.
#[derive(Debug, Clone, PartialEq)]
pub enum EncoderLayer {
    /// `relu?(conv(x))`.
    Conv {
        /// The convolution (BatchNorm folded).
        conv: Conv2dLayer,
        /// Whether a ReLU follows.
        relu: bool,
    },
    /// Max pooling (padding counts as −∞).
    MaxPool {
        /// Kernel `[rows, columns]`.
        kernel: [usize; 2],
        /// Stride `[rows, columns]`.
        stride: [usize; 2],
        /// Padding on each side, `[rows, columns]`.
        pad: [usize; 2],
    },
    /// A residual block: the `body`'s convolutions in order with a ReLU after each, the last
    /// one's output added to the block's input (through `shortcut` when it has one) before its
    /// ReLU.
    Residual {
        /// Two convolutions (BasicBlock) or three (Bottleneck).
        body: Vec<Conv2dLayer>,
        /// The projection of the identity (a 1×1 convolution, BatchNorm folded), if any.
        shortcut: Option<Conv2dLayer>,
    },
    /// The mean of each channel: `[c, h, w]` → the feature vector `[c]`.
    GlobalAvgPool,
    /// The head on the feature vector: `[features]` → `[2 · points]` pixels.
    Head(DenseLayer),
}

/// One step of a graph network on one sample, `[nodes, features]` row-major.
#[derive(Debug, Clone, PartialEq)]
pub enum GraphLayer {
    /// `relu?((L X) W + b)` with the level's normalised adjacency `L`.
    GraphConv {
        /// `L`, `[nodes, nodes]`.
        laplacian: Vec<f32>,
        /// Nodes of the level.
        nodes: usize,
        /// `W` and `b`.
        fc: DenseLayer,
        /// Whether a ReLU follows.
        relu: bool,
    },
    /// Pooling or unpooling over nodes, `Y[o, :] = Σ_i W[i, o] X[i, :] + b[o]` with `W`
    /// `[nodes in, nodes out]`.
    NodeMap(DenseLayer),
    /// Keeps the current activation for a later [`GraphLayer::ConcatSaved`] (a U-Net skip).
    Save,
    /// Each node's saved features (the last [`GraphLayer::Save`] not yet used) followed by its
    /// current ones.
    ConcatSaved,
    /// `relu?(x W + b)` on the whole activation as one row (the Graph U-Net's one-node
    /// bottleneck).
    Dense {
        /// `W` and `b`.
        fc: DenseLayer,
        /// Whether a ReLU follows.
        relu: bool,
    },
}

/// Symmetric padding `[rows, columns]` of an explicit (or no) Burn padding.
pub fn symmetric_padding(p: &PaddingConfig2d) -> Result<[usize; 2], ModelError> {
    match *p {
        PaddingConfig2d::Valid => Ok([0, 0]),
        PaddingConfig2d::Explicit(top, left, bottom, right) if top == bottom && left == right => {
            Ok([top, left])
        }
        ref other => Err(ModelError::Config(format!(
            "the plain-Rust engine needs symmetric explicit padding, got {other:?}"
        ))),
    }
}

/// A tensor's values as `f32`, row-major.
pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32 after convert")
}
