//! Gao & Ji's gPool / gUnpool (Graph U-Nets, ICML 2019), for the pooling ablation of Table 2.

use burn::module::Param;
use burn::prelude::*;
use burn::tensor::activation::sigmoid;
use burn::tensor::{Distribution, IndexingUpdateOp};

/// Configuration of a [`GPool`].
#[derive(Config, Debug)]
pub struct GPoolConfig {
    /// Features per node (length of the projection vector).
    pub features: usize,
    /// Nodes kept.
    pub keep: usize,
}

impl GPoolConfig {
    /// The projection starts as `U(-1/√F, 1/√F)`.
    pub fn init(&self, device: &Device) -> GPool {
        let bound = 1.0 / (self.features as f64).sqrt();
        let p = Tensor::random(
            [self.features],
            Distribution::Uniform(-bound, bound),
            device,
        );
        GPool {
            projection: Param::from_tensor(p),
            keep: self.keep,
        }
    }
}

/// Top-k pooling gated by a sigmoid of the projection scores.
#[derive(Module, Debug)]
pub struct GPool {
    /// The learned projection `p`, `[F]`.
    pub projection: Param<Tensor<1>>,
    /// Nodes kept (`k`).
    #[module(skip)]
    pub keep: usize,
}

/// What [`GPool::forward`] returns.
#[derive(Debug, Clone)]
pub struct Pooled {
    /// Gated features of the kept nodes, `[B, k, F]`, in descending score order.
    pub features: Tensor<3>,
    /// The adjacency restricted to the kept nodes, `[B, k, k]`.
    pub adjacency: Tensor<3>,
    /// Indices of the kept nodes in the input graph, `[B, k]`.
    pub indices: Tensor<2, Int>,
}

impl GPool {
    /// `y = X p / ‖p‖`, keep the top `k` nodes, scale them by `sigmoid(y)`, `A' = A[idx, idx]`.
    ///
    /// # Shapes
    /// - `x`: `[B, N, F]`, `a`: `[B, N, N]` → [`Pooled`] with `k` = `keep` nodes
    pub fn forward(&self, x: Tensor<3>, a: Tensor<3>) -> Pooled {
        let [b, n, f] = x.dims();
        let k = self.keep;
        let p = self.projection.val();
        let norm = p.clone().powf_scalar(2.0).sum().sqrt().add_scalar(1e-12);
        let scores = x.clone().matmul(p.reshape([1, f, 1])).reshape([b, n]) / norm.unsqueeze();
        // Selection is not differentiable; the gate on the selected scores is.
        let (_, indices) = scores.clone().detach().topk_with_indices(k, 1);
        let gate = sigmoid(scores.gather(1, indices.clone())).reshape([b, k, 1]);
        let rows = indices.clone().reshape([b, k, 1]);
        let features = x.gather(1, rows.clone().repeat_dim(2, f)) * gate;
        let adjacency = a
            .gather(1, rows.repeat_dim(2, n))
            .gather(2, indices.clone().reshape([b, 1, k]).repeat_dim(1, k));
        Pooled {
            features,
            adjacency,
            indices,
        }
    }

    /// gUnpool: put each pooled node's features back at its index; the other rows are zero.
    ///
    /// # Shapes
    /// - `x`: `[B, k, F]`, `indices`: `[B, k]` → `[B, nodes, F]`
    pub fn unpool(x: Tensor<3>, indices: Tensor<2, Int>, nodes: usize) -> Tensor<3> {
        let [b, k, f] = x.dims();
        let idx = indices.reshape([b, k, 1]).repeat_dim(2, f);
        Tensor::zeros([b, nodes, f], &x.device()).scatter(1, idx, x, IndexingUpdateOp::Add)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_highest_scores_and_unpools_in_place() {
        let dev = Device::flex();
        let pool = GPool {
            projection: Param::from_tensor(Tensor::from_data(
                TensorData::new(vec![1.0f32], [1]),
                &dev,
            )),
            keep: 2,
        };
        // Scores are the features themselves: nodes 3 and 1 win.
        let x = Tensor::<3>::from_data(
            TensorData::new(vec![0.1f32, 0.5, 0.2, 0.9], [1, 4, 1]),
            &dev,
        );
        let a: Vec<f32> = (0..16).map(|v| v as f32).collect();
        let a = Tensor::<3>::from_data(TensorData::new(a, [1, 4, 4]), &dev);
        let out = pool.forward(x, a);
        let idx = out
            .indices
            .clone()
            .into_data()
            .convert::<i64>()
            .try_to_vec::<i64>()
            .unwrap();
        assert_eq!(idx, vec![3, 1]);
        let feats = out
            .features
            .clone()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let sig = |v: f32| 1.0 / (1.0 + (-v).exp());
        assert!((feats[0] - 0.9 * sig(0.9)).abs() < 1e-6);
        assert!((feats[1] - 0.5 * sig(0.5)).abs() < 1e-6);
        let adj = out.adjacency.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(adj, vec![15.0, 13.0, 7.0, 5.0]);
        let back = GPool::unpool(out.features, out.indices, 4);
        let back = back.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(back[0], 0.0);
        assert_eq!(back[2], 0.0);
        assert!((back[3] - feats[0]).abs() < 1e-7 && (back[1] - feats[1]).abs() < 1e-7);
    }
}
