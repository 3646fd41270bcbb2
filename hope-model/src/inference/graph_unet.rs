//! The Graph U-Net as plain loops.
//!
//! The network is ~99 kFLOP per sample: a tensor framework spends far more time dispatching its
//! ~200 small operations than computing them. [`GraphUNetInference`] copies the weights (and each
//! level's normalised adjacency, computed once) into flat `f32` arrays and runs the forward pass
//! as loops, samples in parallel. It computes the same function as [`GraphUNet::forward`] (to
//! float rounding; see the tests) and cannot be trained.

use burn::prelude::*;
use rayon::prelude::*;

use super::dense::{values, Dense, GraphConvOp, NodeMap};
use crate::graph_conv::normalize_adjacency;
use crate::graph_unet::{GraphUNet, LEVEL_NODES};
use crate::ModelError;

/// Samples per parallel work item.
const SAMPLES_PER_TASK: usize = 16;

/// The Graph U-Net as plain loops (trainable or fixed pooling; gPool is not supported).
#[derive(Debug, Clone)]
pub struct GraphUNetInference {
    laplacians: Vec<Vec<f32>>,
    encoder: Vec<GraphConvOp>,
    pools: Vec<NodeMap>,
    fc1: Dense,
    fc2: Dense,
    /// Indexed by level (`gconv10` first).
    decoder: Vec<GraphConvOp>,
    /// Indexed by level (`unpool10` first).
    unpools: Vec<NodeMap>,
    in_features: usize,
    out_features: usize,
}

impl GraphUNetInference {
    /// Copy `net`'s weights; fails for a gPool network.
    pub fn new(net: &GraphUNet) -> Result<Self, ModelError> {
        if !net.gpools.is_empty() {
            return Err(ModelError::Config(
                "the plain-Rust engine has no gPool; use GraphUNet::forward".into(),
            ));
        }
        let adjacency = net.adjacency();
        let laplacians = adjacency[..5]
            .iter()
            .map(|a| values(normalize_adjacency(a.clone())))
            .collect();
        let enc = [
            &net.gconv1,
            &net.gconv2,
            &net.gconv3,
            &net.gconv4,
            &net.gconv5,
        ];
        let dec = [
            &net.gconv10,
            &net.gconv9,
            &net.gconv8,
            &net.gconv7,
            &net.gconv6,
        ];
        let pools = [&net.pool1, &net.pool2, &net.pool3, &net.pool4, &net.pool5];
        let unpools = [
            &net.unpool10,
            &net.unpool9,
            &net.unpool8,
            &net.unpool7,
            &net.unpool6,
        ];
        Ok(Self {
            laplacians,
            encoder: enc.iter().map(|c| GraphConvOp::new(c)).collect(),
            pools: pools
                .iter()
                .map(|p| NodeMap::new(p))
                .collect::<Result<_, _>>()?,
            fc1: Dense::from_linear(&net.fc1),
            fc2: Dense::from_linear(&net.fc2),
            decoder: dec.iter().map(|c| GraphConvOp::new(c)).collect(),
            unpools: unpools
                .iter()
                .map(|p| NodeMap::new(p))
                .collect::<Result<_, _>>()?,
            in_features: net.gconv1.fc.weight.dims()[0],
            out_features: net.gconv10.fc.weight.dims()[1],
        })
    }

    /// Features per input node.
    pub fn in_features(&self) -> usize {
        self.in_features
    }

    /// One sample: `x` is `[29, in_features]` row-major, the result `[29, out_features]`.
    pub fn forward_one(&self, x: &[f32]) -> Vec<f32> {
        let mut skips: Vec<Vec<f32>> = Vec::with_capacity(5);
        let mut h = x.to_vec();
        // The five encoder levels (the sixth entry is the bottom, one node).
        for (level, &n) in LEVEL_NODES[..5].iter().enumerate() {
            h = self.encoder[level].apply(&self.laplacians[level], n, &h);
            let f = self.encoder[level].fc.output;
            let pooled = self.pools[level].apply(&h, f);
            skips.push(h);
            h = pooled;
        }
        h = self.fc2.apply(&self.fc1.apply(&h, 1, true), 1, true);
        for level in (0..5).rev() {
            let n = LEVEL_NODES[level];
            let f = h.len() / LEVEL_NODES[level + 1];
            let up = self.unpools[level].apply(&h, f);
            let skip = &skips[level];
            let fs = skip.len() / n;
            let mut cat = Vec::with_capacity(n * (fs + f));
            for i in 0..n {
                cat.extend_from_slice(&skip[i * fs..(i + 1) * fs]);
                cat.extend_from_slice(&up[i * f..(i + 1) * f]);
            }
            h = self.decoder[level].apply(&self.laplacians[level], n, &cat);
        }
        h
    }

    /// A batch: `x` is `[B, 29, in_features]` row-major, the result `[B, 29, out_features]`.
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        let per_in = LEVEL_NODES[0] * self.in_features;
        let per_out = LEVEL_NODES[0] * self.out_features;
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
        Tensor::from_data(TensorData::new(y, [b, n, self.out_features]), &device)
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
    }
}
