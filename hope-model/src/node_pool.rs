//! Trainable graph pooling and unpooling: a linear map over the node dimension.

use burn::module::Param;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

/// How the Graph U-Net changes the number of nodes between levels (Table 2 of the paper).
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum Pooling {
    /// The paper's pooling/unpooling: a trainable linear map over the node dimension (the official
    /// `GraphPool`/`GraphUnpool`).
    Trainable,
    /// The same linear maps frozen at a fixed assignment: pooling averages contiguous groups of
    /// nodes, unpooling copies each pooled node back to its group. No parameter is trained.
    Fixed,
    /// Gao & Ji's gPool/gUnpool: sigmoid-gated top-k node selection by a learned projection, the
    /// adjacency restricted to the kept nodes, and unpooling by index into empty rows.
    GPool,
}

/// Configuration of a [`NodeLinear`] (official `GraphPool` when `in_nodes > out_nodes`,
/// `GraphUnpool` otherwise).
#[derive(Config, Debug)]
pub struct NodeLinearConfig {
    /// Nodes in.
    pub in_nodes: usize,
    /// Nodes out.
    pub out_nodes: usize,
    /// `false` freezes the map at [`fixed_assignment`] (the fixed-pooling ablation).
    #[config(default = true)]
    pub trainable: bool,
}

impl NodeLinearConfig {
    /// Trainable: PyTorch's default `nn.Linear` initialisation. Fixed: the group-average
    /// assignment with zero bias, excluded from gradients.
    pub fn init(&self, device: &Device) -> NodeLinear {
        let mut fc = LinearConfig::new(self.in_nodes, self.out_nodes).init(device);
        if !self.trainable {
            let w = fixed_assignment(self.in_nodes, self.out_nodes);
            let w =
                Tensor::<2>::from_data(TensorData::new(w, [self.in_nodes, self.out_nodes]), device);
            fc.weight = Param::from_tensor(w).set_require_grad(false);
            fc.bias = Some(
                Param::from_tensor(Tensor::zeros([self.out_nodes], device)).set_require_grad(false),
            );
        }
        NodeLinear { fc }
    }
}

/// Weights `[in_nodes, out_nodes]` (Burn's Linear layout) of the fixed pooling/unpooling.
///
/// Node `i` of the larger graph belongs to group `⌊i · small / large⌋`. Pooling (`in > out`)
/// averages each group; unpooling (`in < out`) copies group `g` to each of its members.
pub fn fixed_assignment(in_nodes: usize, out_nodes: usize) -> Vec<f32> {
    let (large, small) = (in_nodes.max(out_nodes), in_nodes.min(out_nodes));
    let group = |i: usize| i * small / large;
    let mut sizes = vec![0usize; small];
    (0..large).for_each(|i| sizes[group(i)] += 1);
    let mut w = vec![0.0f32; in_nodes * out_nodes];
    for i in 0..large {
        let g = group(i);
        if in_nodes > out_nodes {
            w[i * out_nodes + g] = 1.0 / sizes[g] as f32;
        } else {
            w[g * out_nodes + i] = 1.0;
        }
    }
    w
}

/// A linear map over nodes (features untouched).
#[derive(Module, Debug)]
pub struct NodeLinear {
    /// Weight `[in_nodes, out_nodes]` and bias `[out_nodes]` (PyTorch key `fc`).
    pub fc: Linear,
}

impl NodeLinear {
    /// # Shapes
    /// - `x`: `[B, in_nodes, F]` → `[B, out_nodes, F]`
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        // (Xᵀ W + b)ᵀ = Wᵀ X + bᵀ: one broadcast matmul, no transposed copy of `x`.
        let w = self.fc.weight.val().transpose().unsqueeze::<3>(); // [1, out, in]
        let y = w.matmul(x);
        match &self.fc.bias {
            Some(b) => {
                let out = b.dims()[0];
                y + b.val().reshape([1, out, 1])
            }
            None => y,
        }
    }
}

impl NodeLinear {
    /// [`forward`](Self::forward) on node-major activations: one GEMM.
    ///
    /// # Shapes
    /// - `h`: `[in_nodes, B, F]` → `[out_nodes, B, F]`
    pub fn forward_node_major(&self, h: Tensor<3>) -> Tensor<3> {
        let [n, b, f] = h.dims();
        let w = self.fc.weight.val().transpose(); // [out, in]
        let out = w.dims()[0];
        let y = w.matmul(h.reshape([n, b * f]));
        let y = match &self.fc.bias {
            Some(bias) => y + bias.val().reshape([out, 1]),
            None => y,
        };
        y.reshape([out, b, f])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_assignment_averages_groups_and_copies_back() {
        // 29 → 15: groups of two, the last of one (⌊i·15/29⌋).
        let w = fixed_assignment(29, 15);
        for g in 0..15 {
            let col: f32 = (0..29).map(|i| w[i * 15 + g]).sum();
            assert!((col - 1.0).abs() < 1e-6, "group {g} weights sum to {col}");
        }
        let u = fixed_assignment(15, 29);
        for i in 0..29 {
            let row: f32 = (0..15).map(|g| u[g * 29 + i]).sum();
            assert_eq!(row, 1.0, "node {i} receives one group");
        }
    }

    #[test]
    fn fixed_pool_averages() {
        let dev = Device::flex();
        let pool = NodeLinearConfig::new(4, 2).with_trainable(false).init(&dev);
        let x = Tensor::<3>::from_data(
            TensorData::new(vec![1.0f32, 3.0, 5.0, 7.0], [1, 4, 1]),
            &dev,
        );
        let y = pool.forward(x).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(y, vec![2.0, 6.0]);
    }
}
