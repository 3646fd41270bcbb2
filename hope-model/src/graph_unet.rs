//! The Adaptive Graph U-Net (2D → 3D) of the paper, Figure 4, as in the official `GraphUNet`.

use burn::module::Param;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use crate::adjacency::{AdjacencyInit, NUM_NODES};
use crate::gpool::{GPool, GPoolConfig};
use crate::graph_conv::{
    normalize_adjacency, normalize_adjacency_batch, GraphConv, GraphConvConfig,
};
use crate::layers::{DenseLayer, GraphLayer};
use crate::node_pool::{NodeLinear, NodeLinearConfig, Pooling};
use crate::ModelError;

/// Nodes at each level: 29 = 21 hand + 8 object, then 15, 7, 4, 2, 1.
pub const LEVEL_NODES: [usize; 6] = [NUM_NODES, 15, 7, 4, 2, 1];

/// Features per node after each encoder convolution (levels 0–4).
pub const ENCODER_FEATURES: [usize; 5] = [4, 8, 16, 32, 64];

/// Width of the bottleneck between `fc1` and `fc2` (64 → 20 → 64).
pub const BOTTLENECK_FEATURES: usize = 20;

/// Configuration of a [`GraphUNet`].
#[derive(Config, Debug)]
pub struct GraphUNetConfig {
    /// Features per input node (2 for image coordinates).
    #[config(default = 2)]
    pub in_features: usize,
    /// Features per output node (3 for camera coordinates).
    #[config(default = 3)]
    pub out_features: usize,
    /// Pooling/unpooling between levels (Table 2).
    #[config(default = "Pooling::Trainable")]
    pub pooling: Pooling,
    /// Initial value of every level's adjacency (Table 3).
    #[config(default = "AdjacencyInit::Identity")]
    pub adjacency: AdjacencyInit,
}

impl GraphUNetConfig {
    /// Build the network. Field names follow the official module, so official checkpoints load
    /// with only the `A_i` → `a_i` rename.
    pub fn init(&self, device: &Device) -> GraphUNet {
        let conv = |i, o| GraphConvConfig::new(i, o).init(device);
        let f = ENCODER_FEATURES;
        let a = |level: usize| Param::from_tensor(self.adjacency.init(LEVEL_NODES[level], device));
        let gpool = self.pooling == Pooling::GPool;
        // Under gPool the pooled levels' adjacencies are cut out of level 0's, per sample.
        let pooled_a = |level: usize| (!gpool).then(|| a(level));
        let node_linear = |i: usize, o: usize| {
            (!gpool).then(|| {
                NodeLinearConfig::new(i, o)
                    .with_trainable(self.pooling == Pooling::Trainable)
                    .init(device)
            })
        };
        let pool = |level: usize| node_linear(LEVEL_NODES[level], LEVEL_NODES[level + 1]);
        let unpool = |level: usize| node_linear(LEVEL_NODES[level + 1], LEVEL_NODES[level]);
        let gpools = if gpool {
            (0..5)
                .map(|l| GPoolConfig::new(f[l], LEVEL_NODES[l + 1]).init(device))
                .collect()
        } else {
            Vec::new()
        };
        GraphUNet {
            a_0: a(0),
            a_1: pooled_a(1),
            a_2: pooled_a(2),
            a_3: pooled_a(3),
            a_4: pooled_a(4),
            a_5: pooled_a(5),
            gconv1: conv(self.in_features, f[0]),
            pool1: pool(0),
            gconv2: conv(f[0], f[1]),
            pool2: pool(1),
            gconv3: conv(f[1], f[2]),
            pool3: pool(2),
            gconv4: conv(f[2], f[3]),
            pool4: pool(3),
            gconv5: conv(f[3], f[4]),
            pool5: pool(4),
            fc1: LinearConfig::new(f[4], BOTTLENECK_FEATURES).init(device),
            fc2: LinearConfig::new(BOTTLENECK_FEATURES, f[4]).init(device),
            unpool6: unpool(4),
            gconv6: conv(2 * f[4], f[3]),
            unpool7: unpool(3),
            gconv7: conv(2 * f[3], f[2]),
            unpool8: unpool(2),
            gconv8: conv(2 * f[2], f[1]),
            unpool9: unpool(1),
            gconv9: conv(2 * f[1], f[0]),
            unpool10: unpool(0),
            gconv10: GraphConvConfig::new(2 * f[0], self.out_features)
                .with_activation(false)
                .init(device),
            gpools,
        }
    }
}

/// The Adaptive Graph U-Net: five graph convolutions each followed by pooling (29→15→7→4→2→1
/// nodes), a 64→20→64 bottleneck, then five unpooling + convolution steps whose inputs are the
/// unpooled features concatenated after the encoder features of the same level. Each level's
/// adjacency parameter is shared by its encoder and decoder convolution.
#[derive(Module, Debug)]
pub struct GraphUNet {
    /// Adjacency of level 0, `[29, 29]` (PyTorch `A_0`).
    pub a_0: Param<Tensor<2>>,
    /// `[15, 15]` (`A_1`); absent under gPool.
    pub a_1: Option<Param<Tensor<2>>>,
    /// `[7, 7]` (`A_2`).
    pub a_2: Option<Param<Tensor<2>>>,
    /// `[4, 4]` (`A_3`).
    pub a_3: Option<Param<Tensor<2>>>,
    /// `[2, 2]` (`A_4`).
    pub a_4: Option<Param<Tensor<2>>>,
    /// `[1, 1]` (`A_5`): in the official module and its checkpoints, but never used.
    pub a_5: Option<Param<Tensor<2>>>,
    /// in → 4.
    pub gconv1: GraphConv,
    /// 29 → 15 nodes.
    pub pool1: Option<NodeLinear>,
    /// 4 → 8.
    pub gconv2: GraphConv,
    /// 15 → 7.
    pub pool2: Option<NodeLinear>,
    /// 8 → 16.
    pub gconv3: GraphConv,
    /// 7 → 4.
    pub pool3: Option<NodeLinear>,
    /// 16 → 32.
    pub gconv4: GraphConv,
    /// 4 → 2.
    pub pool4: Option<NodeLinear>,
    /// 32 → 64.
    pub gconv5: GraphConv,
    /// 2 → 1.
    pub pool5: Option<NodeLinear>,
    /// 64 → 20, ReLU.
    pub fc1: Linear,
    /// 20 → 64, ReLU.
    pub fc2: Linear,
    /// 1 → 2 nodes.
    pub unpool6: Option<NodeLinear>,
    /// 128 → 32 over level 4.
    pub gconv6: GraphConv,
    /// 2 → 4.
    pub unpool7: Option<NodeLinear>,
    /// 64 → 16 over level 3.
    pub gconv7: GraphConv,
    /// 4 → 7.
    pub unpool8: Option<NodeLinear>,
    /// 32 → 8 over level 2.
    pub gconv8: GraphConv,
    /// 7 → 15.
    pub unpool9: Option<NodeLinear>,
    /// 16 → 4 over level 1.
    pub gconv9: GraphConv,
    /// 15 → 29.
    pub unpool10: Option<NodeLinear>,
    /// 8 → out over level 0, no activation.
    pub gconv10: GraphConv,
    /// gPool layers of levels 0–4 (only under [`Pooling::GPool`]; empty otherwise).
    pub gpools: Vec<GPool>,
}

impl GraphUNet {
    /// Lift 2D keypoints to 3D.
    ///
    /// # Shapes
    /// - `x`: `[B, 29, in_features]` → `[B, 29, out_features]`
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        if !self.gpools.is_empty() {
            return self.forward_gpool(x);
        }
        let adjacency = self.adjacency();
        let laplacians: Vec<Tensor<2>> = adjacency[..5]
            .iter()
            .map(|a| normalize_adjacency(a.clone()))
            .collect();
        let pools = self.pools();
        // Node-major ([N, B, F]) between layers: every graph convolution and (un)pooling is then
        // one GEMM with no transposed copy.
        let mut skips = Vec::with_capacity(5);
        let mut h = x.swap_dims(0, 1);
        for (level, conv) in self.encoder().into_iter().enumerate() {
            h = conv.forward_node_major(h, laplacians[level].clone());
            skips.push(h.clone());
            h = pools[level]
                .as_ref()
                .expect("pooling layer")
                .forward_node_major(h);
        }
        h = self.bottleneck(h);
        let unpools = self.unpools();
        let decoder = self.decoder();
        for level in (0..5).rev() {
            h = unpools[level]
                .as_ref()
                .expect("unpooling layer")
                .forward_node_major(h);
            let input = Tensor::cat(vec![skips[level].clone(), h], 2);
            h = decoder[level].forward_node_major(input, laplacians[level].clone());
        }
        h.swap_dims(0, 1)
    }

    fn forward_gpool(&self, x: Tensor<3>) -> Tensor<3> {
        let b = x.dims()[0];
        let mut a = self.a_0.val().unsqueeze::<3>().repeat_dim(0, b);
        let mut skips = Vec::with_capacity(5);
        let mut h = x;
        for (level, conv) in self.encoder().into_iter().enumerate() {
            let l = normalize_adjacency_batch(a.clone());
            h = conv.forward_batched(h, l.clone());
            let pooled = self.gpools[level].forward(h.clone(), a);
            skips.push((h, l, pooled.indices));
            h = pooled.features;
            a = pooled.adjacency;
        }
        h = self.bottleneck(h);
        let decoder = self.decoder();
        for level in (0..5).rev() {
            let (skip, l, indices) = skips.pop().expect("one skip per level");
            h = GPool::unpool(h, indices, LEVEL_NODES[level]);
            h = decoder[level].forward_batched(Tensor::cat(vec![skip, h], 2), l);
        }
        h
    }

    fn bottleneck(&self, h: Tensor<3>) -> Tensor<3> {
        relu(self.fc2.forward(relu(self.fc1.forward(h))))
    }

    fn encoder(&self) -> [&GraphConv; 5] {
        [
            &self.gconv1,
            &self.gconv2,
            &self.gconv3,
            &self.gconv4,
            &self.gconv5,
        ]
    }

    /// The encoder's pooling layers, level 0 first.
    fn pools(&self) -> [&Option<NodeLinear>; 5] {
        [
            &self.pool1,
            &self.pool2,
            &self.pool3,
            &self.pool4,
            &self.pool5,
        ]
    }

    /// Unpooling layers indexed by the level they lead to (`unpool10` to level 0).
    fn unpools(&self) -> [&Option<NodeLinear>; 5] {
        [
            &self.unpool10,
            &self.unpool9,
            &self.unpool8,
            &self.unpool7,
            &self.unpool6,
        ]
    }

    /// Decoder convolutions indexed by the level they run on (`gconv10` on level 0).
    fn decoder(&self) -> [&GraphConv; 5] {
        [
            &self.gconv10,
            &self.gconv9,
            &self.gconv8,
            &self.gconv7,
            &self.gconv6,
        ]
    }

    /// The network as a layer list ([`crate::layers`]) in [`GraphUNet::forward`]'s order: per
    /// encoder level its graph convolution, [`GraphLayer::Save`] and pooling; the bottleneck's two
    /// dense layers; per decoder level the unpooling, [`GraphLayer::ConcatSaved`] and its graph
    /// convolution. gPool (a learned top-k selection) has no such list and is refused.
    pub fn layers(&self) -> Result<Vec<GraphLayer>, ModelError> {
        if !self.gpools.is_empty() {
            return Err(ModelError::Config(
                "the plain-Rust engine has no gPool; use GraphUNet::forward".into(),
            ));
        }
        let node_map = |p: &Option<NodeLinear>| {
            p.as_ref()
                .map(|p| GraphLayer::NodeMap(DenseLayer::from_linear(&p.fc)))
                .ok_or_else(|| ModelError::Config("a pooling layer is missing".into()))
        };
        let laplacians: Vec<Tensor<2>> = self.adjacency()[..5]
            .iter()
            .map(|a| normalize_adjacency(a.clone()))
            .collect();
        let pools = self.pools();
        let mut layers = Vec::new();
        for (level, conv) in self.encoder().into_iter().enumerate() {
            layers.push(conv.layer(laplacians[level].clone()));
            layers.push(GraphLayer::Save);
            layers.push(node_map(pools[level])?);
        }
        for fc in [&self.fc1, &self.fc2] {
            layers.push(GraphLayer::Dense {
                fc: DenseLayer::from_linear(fc),
                relu: true,
            });
        }
        let unpools = self.unpools();
        let decoder = self.decoder();
        for level in (0..5).rev() {
            layers.push(node_map(unpools[level])?);
            layers.push(GraphLayer::ConcatSaved);
            layers.push(decoder[level].layer(laplacians[level].clone()));
        }
        Ok(layers)
    }

    /// The learned adjacency matrices, level 0 first (one under gPool, six otherwise), e.g. for
    /// the heat maps of the paper's Figure 8.
    pub fn adjacency(&self) -> Vec<Tensor<2>> {
        std::iter::once(Some(&self.a_0))
            .chain([&self.a_1, &self.a_2, &self.a_3, &self.a_4, &self.a_5].map(Option::as_ref))
            .flatten()
            .map(Param::val)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pooling_variant_maps_29x2_to_29x3() {
        let dev = Device::flex();
        for pooling in [Pooling::Trainable, Pooling::Fixed, Pooling::GPool] {
            let net = GraphUNetConfig::new().with_pooling(pooling).init(&dev);
            let x = Tensor::<3>::random([3, 29, 2], burn::tensor::Distribution::Default, &dev);
            let y = net.forward(x);
            assert_eq!(y.dims(), [3, 29, 3], "{pooling:?}");
            let v = y.into_data().try_to_vec::<f32>().unwrap();
            assert!(v.iter().all(|v| v.is_finite()), "{pooling:?}");
        }
    }

    #[test]
    fn adjacency_lists_every_level() {
        let dev = Device::flex();
        let dims: Vec<usize> = GraphUNetConfig::new()
            .init(&dev)
            .adjacency()
            .iter()
            .map(|a| a.dims()[0])
            .collect();
        assert_eq!(dims, LEVEL_NODES);
        let gpool = GraphUNetConfig::new()
            .with_pooling(Pooling::GPool)
            .init(&dev);
        assert_eq!(gpool.adjacency().len(), 1);
    }
}
