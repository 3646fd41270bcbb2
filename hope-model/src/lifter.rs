//! The 2D → 3D networks the paper compares (Tables 1–3), behind one config value.

use burn::prelude::*;

use crate::graph_net::{GraphNet, GraphNetConfig};
use crate::graph_unet::{GraphUNet, GraphUNetConfig};
use crate::mlp::{FullyConnected, FullyConnectedConfig};

/// Which 2D → 3D network: each ablation row is a value of this, not a copy of the network.
#[derive(Config, Debug)]
pub enum LifterConfig {
    /// The Adaptive Graph U-Net (with any pooling and adjacency initialisation).
    GraphUNet(GraphUNetConfig),
    /// Three adaptive graph convolutions without pooling (GraphNet with 3 outputs).
    GraphConv(GraphNetConfig),
    /// Three fully connected layers.
    FullyConnected(FullyConnectedConfig),
}

impl LifterConfig {
    /// Build the chosen network.
    pub fn init(&self, device: &Device) -> Lifter {
        match self {
            Self::GraphUNet(c) => Lifter::GraphUNet(c.init(device)),
            Self::GraphConv(c) => Lifter::GraphConv(c.init(device)),
            Self::FullyConnected(c) => Lifter::FullyConnected(c.init(device)),
        }
    }
}

/// A 2D → 3D network.
// One per network: boxing a Burn module would only add an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum Lifter {
    /// See [`GraphUNet`].
    GraphUNet(GraphUNet),
    /// See [`GraphNet`].
    GraphConv(GraphNet),
    /// See [`FullyConnected`].
    FullyConnected(FullyConnected),
}

impl Lifter {
    /// # Shapes
    /// - `x`: `[B, 29, 2]` → `[B, 29, 3]`
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        match self {
            Self::GraphUNet(m) => m.forward(x),
            Self::GraphConv(m) => m.forward(x),
            Self::FullyConnected(m) => m.forward(x),
        }
    }
}
