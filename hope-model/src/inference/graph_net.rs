//! GraphNet (three adaptive graph convolutions over one adjacency) as loops.

use super::dense::{propagate, values, GraphConvOp};
use crate::graph_conv::normalize_adjacency;
use crate::graph_net::GraphNet;

/// [`GraphNet::forward`] for inference, on one sample at a time.
#[derive(Debug, Clone)]
pub struct GraphNetInference {
    laplacian: Vec<f32>,
    nodes: usize,
    convs: [GraphConvOp; 3],
}

impl GraphNetInference {
    /// Copies `net`'s weights and its normalised adjacency.
    pub fn new(net: &GraphNet) -> Self {
        let a = net.a_hat.val();
        let nodes = a.dims()[0];
        Self {
            laplacian: values(normalize_adjacency(a)),
            nodes,
            convs: [&net.gconv1, &net.gconv2, &net.gconv3].map(GraphConvOp::new),
        }
    }

    /// # Shapes
    /// - `x`: `[nodes, in_features]` row-major → `[nodes, out_features]`
    pub fn forward_one(&self, x: &[f32]) -> Vec<f32> {
        let n = self.nodes;
        let h = self.convs[0].apply(&self.laplacian, n, x);
        let h = self.convs[1].apply(&self.laplacian, n, &h);
        self.convs[2].apply(&self.laplacian, n, &h)
    }

    /// [`forward_one`](Self::forward_one) when every node's input ends with the same `shared`
    /// features (HOPE-Net appends the image feature to each node's (x, y)): with `L` the
    /// normalised adjacency and `s = L·1`, the first layer's `(L X) W` is
    /// `(L P) W_P + s (shared · W_shared)`, so the shared part is multiplied once, not per node.
    ///
    /// # Shapes
    /// - `own`: `[nodes, p]`, `shared`: `[in_features − p]` → `[nodes, out_features]`
    pub fn forward_shared(&self, own: &[f32], shared: &[f32]) -> Vec<f32> {
        let n = self.nodes;
        let first = &self.convs[0];
        let (fc, p) = (&first.fc, own.len() / n);
        assert_eq!(p + shared.len(), fc.input, "input width");
        let (l, out) = (&self.laplacian, fc.output);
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
        let h = self.convs[1].apply(l, n, &h);
        self.convs[2].apply(l, n, &h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph_net::GraphNetConfig;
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
        let engine = GraphNetInference::new(&net);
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
