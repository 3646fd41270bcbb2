//! The "Fully Connected" baseline of Table 1: three linear layers from flattened 2D to 3D.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use crate::adjacency::NUM_NODES;

/// Configuration of a [`FullyConnected`] lifter.
#[derive(Config, Debug)]
pub struct FullyConnectedConfig {
    /// Features per input node.
    #[config(default = 2)]
    pub in_features: usize,
    /// Features per output node.
    #[config(default = 3)]
    pub out_features: usize,
    /// Width of the two hidden layers (the paper does not say; 512 is our choice).
    #[config(default = 512)]
    pub hidden: usize,
    /// Nodes.
    #[config(default = "NUM_NODES")]
    pub nodes: usize,
}

impl FullyConnectedConfig {
    /// Build the network.
    pub fn init(&self, device: &Device) -> FullyConnected {
        FullyConnected {
            fc1: LinearConfig::new(self.nodes * self.in_features, self.hidden).init(device),
            fc2: LinearConfig::new(self.hidden, self.hidden).init(device),
            fc3: LinearConfig::new(self.hidden, self.nodes * self.out_features).init(device),
            nodes: self.nodes,
            out_features: self.out_features,
        }
    }
}

/// `N·in → hidden → hidden → N·out` with ReLU between.
#[derive(Module, Debug)]
pub struct FullyConnected {
    /// First layer.
    pub fc1: Linear,
    /// Second layer.
    pub fc2: Linear,
    /// Output layer.
    pub fc3: Linear,
    #[module(skip)]
    nodes: usize,
    #[module(skip)]
    out_features: usize,
}

impl FullyConnected {
    /// # Shapes
    /// - `x`: `[B, N, in_features]` → `[B, N, out_features]`
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let b = x.dims()[0];
        let h = relu(self.fc1.forward(x.flatten::<2>(1, 2)));
        let h = relu(self.fc2.forward(h));
        self.fc3
            .forward(h)
            .reshape([b, self.nodes, self.out_features])
    }
}
