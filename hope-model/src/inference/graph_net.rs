//! GraphNet (three adaptive graph convolutions over one adjacency) as loops.

use hope_kernels::dense::propagate;

use super::graph::{GraphEngine, Step};
use crate::graph_net::GraphNet;
use crate::ModelError;

/// [`GraphNet::forward`] for inference, on one sample at a time.
#[derive(Debug, Clone)]
pub struct GraphNetInference {
    engine: GraphEngine,
}

impl GraphNetInference {
    /// Copies `net`'s weights and its normalised adjacency ([`GraphNet::layers`]).
    pub fn new(net: &GraphNet) -> Result<Self, ModelError> {
        Ok(Self {
            engine: GraphEngine::new(&net.layers())?,
        })
    }

    /// # Shapes
    /// - `x`: `[nodes, in_features]` row-major → `[nodes, out_features]`
    pub fn forward_one(&self, x: &[f32]) -> Vec<f32> {
        self.engine.forward_one(x)
    }

    /// [`forward_one`](Self::forward_one) when every node's input ends with the same `shared`
    /// features (HOPE-Net appends the image feature to each node's (x, y)): with `L` the
    /// normalised adjacency and `s = L·1`, the first layer's `(L X) W` is
    /// `(L P) W_P + s (shared · W_shared)`, so the shared part is multiplied once, not per node.
    ///
    /// # Shapes
    /// - `own`: `[nodes, p]`, `shared`: `[in_features − p]` → `[nodes, out_features]`
    pub fn forward_shared(&self, own: &[f32], shared: &[f32]) -> Vec<f32> {
        let Step::Conv {
            laplacian: l,
            nodes: n,
            layer: first,
        } = &self.engine.steps[0]
        else {
            unreachable!("GraphEngine::new checks the first layer")
        };
        let n = *n;
        let (fc, p) = (&first.fc, own.len() / n);
        assert_eq!(p + shared.len(), fc.input, "input width");
        let out = fc.output;
        let lp = propagate(l, n, own);
        let mut g = vec![0.0f32; out];
        for (j, &v) in shared.iter().enumerate() {
            let w = &fc.w[(p + j) * out..(p + j + 1) * out];
            g.iter_mut().zip(w).for_each(|(g, &w)| *g += v * w);
        }
        let mut h = vec![0.0f32; n * out];
        for (i, row) in h.chunks_mut(out).enumerate() {
            let s: f32 = l[i * n..(i + 1) * n].iter().sum();
            for (o, y) in row.iter_mut().enumerate() {
                let own: f32 = (0..p).map(|q| lp[i * p + q] * fc.w[q * out + o]).sum();
                let v = fc.b[o] + own + s * g[o];
                *y = if first.relu { v.max(0.0) } else { v };
            }
        }
        self.engine.forward_from(1, h, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph_net::GraphNetConfig;
    use crate::layers::values;
    use burn::prelude::*;
    use burn::tensor::Distribution;

    #[test]
    fn shared_features_give_the_same_result() {
        let dev = Device::flex();
        dev.seed(5);
        let mut net = GraphNetConfig::new(2 + 40, 2).init(&dev);
        net.a_hat = net
            .a_hat
            .map(|a| a + Tensor::random([29, 29], Distribution::Default, &dev));
        let engine = GraphNetInference::new(&net).unwrap();
        let own = values(Tensor::<2>::random(
            [29, 2],
            Distribution::Normal(0.0, 50.0),
            &dev,
        ));
        let shared = values(Tensor::<1>::random([40], Distribution::Default, &dev));
        let concat: Vec<f32> = own
            .chunks(2)
            .flat_map(|xy| xy.iter().chain(&shared).copied())
            .collect();
        let want = engine.forward_one(&concat);
        let got = engine.forward_shared(&own, &shared);
        let (err, scale) = crate::inference::max_error(&got, &want);
        assert!(err <= 1e-5 * scale, "{err} vs {scale}");
        let burn = values(net.forward(Tensor::from_data(
            TensorData::new(concat, [1, 29, 42]),
            &dev,
        )));
        let (err, _) = crate::inference::max_error(&got, &burn);
        assert!(err <= 1e-5 * scale, "against Burn: {err} vs {scale}");
    }
}
