//! GraphNet: three adaptive graph convolutions over one adjacency (the official `GraphNet`).

use burn::module::Param;
use burn::prelude::*;

use crate::adjacency::{AdjacencyInit, NUM_NODES};
use crate::graph_conv::{normalize_adjacency, GraphConv, GraphConvConfig};
use crate::layers::GraphLayer;

/// Features per node after the first and second convolution.
pub const GRAPHNET_HIDDEN: [usize; 2] = [128, 16];

/// Configuration of a [`GraphNet`].
#[derive(Config, Debug)]
pub struct GraphNetConfig {
    /// Features per input node (HOPE-Net: 2 + the image feature size).
    pub in_features: usize,
    /// Features per output node (2 for HOPE-Net's refined 2D, 3 for the 2D→3D ablation).
    pub out_features: usize,
    /// Initial adjacency (Table 3).
    #[config(default = "AdjacencyInit::Identity")]
    pub adjacency: AdjacencyInit,
    /// Nodes in the graph.
    #[config(default = "NUM_NODES")]
    pub nodes: usize,
}

impl GraphNetConfig {
    /// Build the network (field names as the official module).
    pub fn init(&self, device: &Device) -> GraphNet {
        let [h1, h2] = GRAPHNET_HIDDEN;
        GraphNet {
            a_hat: Param::from_tensor(self.adjacency.init(self.nodes, device)),
            gconv1: GraphConvConfig::new(self.in_features, h1).init(device),
            gconv2: GraphConvConfig::new(h1, h2).init(device),
            gconv3: GraphConvConfig::new(h2, self.out_features)
                .with_activation(false)
                .init(device),
        }
    }
}

/// `in → 128 → 16 → out`, ReLU between, all over the same learned adjacency. In HOPE-Net it
/// refines the 2D keypoints; alone (`out_features = 3`) it is the "Adaptive Graph Convolution"
/// row of Table 1.
#[derive(Module, Debug)]
pub struct GraphNet {
    /// The adjacency `[N, N]` (PyTorch `A_hat`).
    pub a_hat: Param<Tensor<2>>,
    /// in → 128, ReLU.
    pub gconv1: GraphConv,
    /// 128 → 16, ReLU.
    pub gconv2: GraphConv,
    /// 16 → out.
    pub gconv3: GraphConv,
}

impl GraphNet {
    /// # Shapes
    /// - `x`: `[B, N, in_features]` → `[B, N, out_features]`
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let l = normalize_adjacency(self.a_hat.val());
        let h = self.gconv1.forward_normalized(x, l.clone());
        let h = self.gconv2.forward_normalized(h, l.clone());
        self.gconv3.forward_normalized(h, l)
    }

    /// The network as a layer list ([`crate::layers`]): its three graph convolutions over the
    /// one normalised adjacency.
    pub fn layers(&self) -> Vec<GraphLayer> {
        let l = normalize_adjacency(self.a_hat.val());
        [&self.gconv1, &self.gconv2, &self.gconv3]
            .map(|c| c.layer(l.clone()))
            .to_vec()
    }

    /// [`forward`](Self::forward) on inputs whose nodes end with the same `shared` features
    /// (HOPE-Net's image feature after each keypoint's 2D), without repeating them per node
    /// (see [`GraphConv::forward_shared`]).
    ///
    /// # Shapes
    /// - `own`: `[B, N, p]`, `shared`: `[B, in_features − p]` → `[B, N, out_features]`
    pub fn forward_shared(&self, own: Tensor<3>, shared: Tensor<2>) -> Tensor<3> {
        let l = normalize_adjacency(self.a_hat.val());
        let h = self.gconv1.forward_shared(own, shared, l.clone());
        let h = self.gconv2.forward_normalized(h, l.clone());
        self.gconv3.forward_normalized(h, l)
    }
}
