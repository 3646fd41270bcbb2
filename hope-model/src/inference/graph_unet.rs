//! The Graph U-Net as plain loops.
//!
//! The network is ~99 kFLOP per sample: a tensor framework spends far more time dispatching its
//! ~200 small operations than computing them. [`GraphUNetInference`] runs the network's layer
//! list ([`GraphUNet::layers`]: the weights and each level's normalised adjacency, copied once)
//! as loops, samples in parallel. It computes the same function as [`GraphUNet::forward`] (to
//! float rounding; see the tests) and cannot be trained.

use burn::prelude::*;
use rayon::prelude::*;

use super::graph::GraphEngine;
use crate::graph_unet::GraphUNet;
use crate::layers::{values, GraphLayer};
use crate::ModelError;

/// Samples per parallel work item.
const SAMPLES_PER_TASK: usize = 16;

/// The Graph U-Net as plain loops (trainable or fixed pooling; gPool is not supported).
#[derive(Debug, Clone)]
pub struct GraphUNetInference {
    engine: GraphEngine,
}

impl GraphUNetInference {
    /// Copies `net`'s weights; fails for a gPool network.
    pub fn new(net: &GraphUNet) -> Result<Self, ModelError> {
        Self::from_layers(&net.layers()?)
    }

    /// The engine of a Graph U-Net's layer list ([`GraphUNet::layers`]).
    pub fn from_layers(layers: &[GraphLayer]) -> Result<Self, ModelError> {
        Ok(Self {
            engine: GraphEngine::new(layers)?,
        })
    }

    /// Features per input node.
    pub fn in_features(&self) -> usize {
        self.engine.in_features
    }

    /// One sample: `x` is `[29, in_features]` row-major, the result `[29, out_features]`.
    pub fn forward_one(&self, x: &[f32]) -> Vec<f32> {
        self.engine.forward_one(x)
    }

    /// A batch: `x` is `[B, 29, in_features]` row-major, the result `[B, 29, out_features]`.
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        let nodes = self.engine.nodes;
        let per_in = nodes * self.engine.in_features;
        let per_out = nodes * self.engine.out_features;
        let mut out = vec![0.0f32; x.len() / per_in * per_out];
        out.par_chunks_mut(per_out * SAMPLES_PER_TASK)
            .zip(x.par_chunks(per_in * SAMPLES_PER_TASK))
            .for_each(|(o, xs)| {
                for (o, x) in o.chunks_mut(per_out).zip(xs.chunks(per_in)) {
                    o.copy_from_slice(&self.forward_one(x));
                }
            });
        out
    }

    /// [`forward`](Self::forward) on tensors.
    ///
    /// # Shapes
    /// - `x`: `[B, 29, in_features]` → `[B, 29, out_features]`
    pub fn forward_tensor(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, n, _] = x.dims();
        let device = x.device();
        let y = self.forward(&values(x));
        Tensor::from_data(
            TensorData::new(y, [b, n, self.engine.out_features]),
            &device,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph_unet::GraphUNetConfig;
    use crate::node_pool::Pooling;
    use burn::tensor::Distribution;

    #[test]
    fn equals_the_burn_forward() {
        let dev = Device::flex();
        dev.seed(11);
        for pooling in [Pooling::Trainable, Pooling::Fixed] {
            let mut net = GraphUNetConfig::new().with_pooling(pooling).init(&dev);
            // A non-symmetric adjacency, as after training.
            net.a_0 = net
                .a_0
                .map(|a| a + Tensor::random([29, 29], Distribution::Default, &dev));
            let x = Tensor::<3>::random([37, 29, 2], Distribution::Normal(0.0, 50.0), &dev);
            let want = values(net.forward(x.clone()));
            let got = values(GraphUNetInference::new(&net).unwrap().forward_tensor(x));
            let (err, scale) = crate::inference::max_error(&got, &want);
            assert!(err <= 1e-5 * scale, "{pooling:?}: {err} vs {scale}");
        }
        let gpool = GraphUNetConfig::new()
            .with_pooling(Pooling::GPool)
            .init(&dev);
        assert!(GraphUNetInference::new(&gpool).is_err());
        // A layer list that does not fit together is an error, not a panic at run time.
        let mut layers = GraphUNetConfig::new().init(&dev).layers().unwrap();
        let save = layers.iter().position(|l| *l == GraphLayer::Save).unwrap();
        let mut unbalanced = layers.clone();
        unbalanced.remove(save);
        let err = GraphUNetInference::from_layers(&unbalanced).unwrap_err();
        assert!(err.to_string().contains("without a saved"), "{err}");
        if let GraphLayer::GraphConv { fc, .. } = &mut layers[0] {
            fc.bias.pop();
        }
        assert!(GraphUNetInference::from_layers(&layers).is_err());
    }
}
