//! BatchNorm in training mode on flex as one operation (hope-kernels' [`batch_norm_forward`]
//! and [`batch_norm_backward`]), alone or fused with what follows it in a residual network:
//! `relu(bn(x))` and `relu(bn(x) + residual)`.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::{Autodiff, NodeId};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{AutodiffBackend, Flex};
use burn::prelude::*;
use hope_kernels::batch_norm::{
    batch_norm_backward, batch_norm_forward, relu_backward, BatchStats, Epilogue,
};

/// `(output, mean, variance)`: what the norm returns (the statistics detached).
pub(super) type Normalized<T> = (T, T, T);

fn contiguous(t: &FlexTensor) -> FlexTensor {
    t.to_contiguous()
}

fn slice(t: &FlexTensor) -> &[f32] {
    t.as_slice().expect("contiguous f32 data")
}

fn per_channel(v: Vec<f32>) -> FlexTensor {
    let c = v.len();
    FlexTensor::from_data(TensorData::new(v, [c]))
}

/// The normalised output (with `relu` and `residual` applied) and the batch statistics.
fn run(
    x: &FlexTensor,
    gamma: &FlexTensor,
    beta: &FlexTensor,
    residual: Option<&FlexTensor>,
    epsilon: f64,
    relu: bool,
) -> (FlexTensor, BatchStats) {
    let [x, gamma, beta] = [x, gamma, beta].map(contiguous);
    let residual = residual.map(contiguous);
    let dims = x.layout().shape().dims::<4>();
    let epilogue = Epilogue {
        residual: residual.as_ref().map(slice),
        relu,
    };
    let (out, stats) = batch_norm_forward(
        slice(&x),
        dims,
        slice(&gamma),
        slice(&beta),
        epsilon,
        epilogue,
    );
    (FlexTensor::from_data(TensorData::new(out, dims)), stats)
}

/// The forward without a graph.
pub(super) fn forward(
    x: FlexTensor,
    gamma: FlexTensor,
    beta: FlexTensor,
    residual: Option<FlexTensor>,
    epsilon: f64,
    relu: bool,
) -> Normalized<FlexTensor> {
    let (out, stats) = run(&x, &gamma, &beta, residual.as_ref(), epsilon, relu);
    (out, per_channel(stats.mean), per_channel(stats.variance))
}

/// What the backward pass needs: the input and γ (checkpointed), the batch mean and
/// 1/√(σ² + ε), and, after a ReLU, the output (whose sign is the ReLU's mask).
type State = (NodeId, NodeId, Vec<f32>, Vec<f32>, Option<FlexTensor>);

/// `[bn]` with `N` parents: x, γ, β, and the residual when there is one (`N = 4`).
#[derive(Debug)]
struct BatchNormBackward<const N: usize>;

impl<const N: usize> Backward<Flex, N> for BatchNormBackward<N> {
    type State = State;

    fn backward(
        self,
        ops: Ops<Self::State, N>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let ids = ops.parents.map(|n| n.map(|n| n.id));
        let dy = contiguous(&grads.consume::<Flex>(&ops.node));
        let (x_state, gamma_state, mean, inv_std, out) = ops.state;
        let x = contiguous(&checkpointer.retrieve_node_output::<FlexTensor>(x_state));
        let gamma = contiguous(&checkpointer.retrieve_node_output::<FlexTensor>(gamma_state));
        let dims = x.layout().shape().dims::<4>();
        let masked = out.map(|out| relu_backward(slice(&dy), slice(&contiguous(&out))));
        let dy_norm = masked.as_deref().unwrap_or(slice(&dy));
        let g = batch_norm_backward(
            slice(&x),
            dims,
            slice(&gamma),
            (&mean, &inv_std),
            dy_norm,
            ids[0].is_some(),
        );
        if let (Some(node), Some(dx)) = (ids[0], g.dx) {
            grads.register::<Flex>(node, FlexTensor::from_data(TensorData::new(dx, dims)));
        }
        if let Some(node) = ids[1] {
            grads.register::<Flex>(node, per_channel(g.dgamma));
        }
        if let Some(node) = ids[2] {
            grads.register::<Flex>(node, per_channel(g.dbeta));
        }
        if let Some(node) = ids.get(3).copied().flatten() {
            let dr = masked.unwrap_or_else(|| slice(&dy).to_vec());
            grads.register::<Flex>(node, FlexTensor::from_data(TensorData::new(dr, dims)));
        }
    }
}

/// The forward with its backward node, `N` parents as [`BatchNormBackward`].
fn tracked<const N: usize, C: CheckpointStrategy>(
    [x, gamma, beta]: [FloatTensor<Autodiff<Flex, C>>; 3],
    residual: Option<FloatTensor<Autodiff<Flex, C>>>,
    epsilon: f64,
    relu: bool,
) -> Normalized<FloatTensor<Autodiff<Flex, C>>> {
    let mut nodes = vec![x.node(), gamma.node(), beta.node()];
    nodes.extend(residual.as_ref().map(|r| r.node()));
    let nodes: [_; N] = nodes.try_into().expect("N parents");
    let prep = BatchNormBackward::<N>
        .prepare::<C>(nodes)
        .compute_bound()
        .stateful();
    let residual = residual.as_ref().map(|r| r.primitive());
    let (x_p, g_p, b_p) = (x.primitive(), gamma.primitive(), beta.primitive());
    let (out, stats) = run(x_p, g_p, b_p, residual, epsilon, relu);
    let stat = |v: Vec<f32>| Autodiff::<Flex, C>::from_inner(per_channel(v));
    let (mean, variance) = (stat(stats.mean.clone()), stat(stats.variance));
    let out = match prep {
        OpsKind::Tracked(mut prep) => {
            let x_state = prep.checkpoint(&x);
            let gamma_state = prep.checkpoint(&gamma);
            let kept = relu.then(|| out.clone());
            let state = (x_state, gamma_state, stats.mean, stats.inv_std, kept);
            prep.finish(state, out)
        }
        OpsKind::UnTracked(prep) => prep.finish(out),
    };
    (out, mean, variance)
}

/// `bn(x)` (`relu(bn(x))` with `relu`) with its backward node.
pub(super) fn autodiff<C: CheckpointStrategy>(
    x: FloatTensor<Autodiff<Flex, C>>,
    gamma: FloatTensor<Autodiff<Flex, C>>,
    beta: FloatTensor<Autodiff<Flex, C>>,
    epsilon: f64,
    relu: bool,
) -> Normalized<FloatTensor<Autodiff<Flex, C>>> {
    tracked::<3, C>([x, gamma, beta], None, epsilon, relu)
}

/// `relu(bn(x) + residual)` with its backward node.
pub(super) fn autodiff_add_relu<C: CheckpointStrategy>(
    x: FloatTensor<Autodiff<Flex, C>>,
    gamma: FloatTensor<Autodiff<Flex, C>>,
    beta: FloatTensor<Autodiff<Flex, C>>,
    residual: FloatTensor<Autodiff<Flex, C>>,
    epsilon: f64,
) -> Normalized<FloatTensor<Autodiff<Flex, C>>> {
    tracked::<4, C>([x, gamma, beta], Some(residual), epsilon, true)
}

#[cfg(test)]
mod tests {
    use super::super::{batch_norm_train, rel};
    use burn::prelude::*;
    use burn::tensor::Distribution;

    /// Output, statistics and the gradients of x, γ and β equal Burn's `batch_norm_train`
    /// (1e-4 relative).
    #[test]
    fn equals_burns_batch_norm_train() {
        let ad = Device::flex().autodiff();
        ad.seed(5);
        for [n, c, h, w] in [[2, 3, 5, 4], [4, 8, 3, 3], [1, 2, 7, 1]] {
            let x = Tensor::<4>::random([n, c, h, w], Distribution::Normal(0.5, 2.0), &ad);
            let gamma = Tensor::<1>::random([c], Distribution::Normal(1.0, 0.3), &ad);
            let beta = Tensor::<1>::random([c], Distribution::Default, &ad);
            let r = Tensor::<4>::random([n, c, h, w], Distribution::Default, &ad);
            let track = || {
                (
                    x.clone().require_grad(),
                    gamma.clone().require_grad(),
                    beta.clone().require_grad(),
                )
            };
            let (x1, g1, b1) = track();
            let theirs =
                burn::tensor::module::batch_norm_train(x1.clone(), g1.clone(), b1.clone(), 1e-5);
            let grads1 = (theirs.output.clone() * r.clone()).sum().backward();
            let (x2, g2, b2) = track();
            let (out, mean, var) = batch_norm_train(x2.clone(), g2.clone(), b2.clone(), 1e-5);
            let grads2 = (out.clone() * r.clone()).sum().backward();
            let case = format!("{n}x{c}x{h}x{w}");
            assert!(
                rel(out.inner(), theirs.output.inner()) < 1e-4,
                "{case}: output"
            );
            assert!(
                rel(mean.inner(), theirs.mean.inner()) < 1e-4,
                "{case}: mean"
            );
            assert!(
                rel(var.inner(), theirs.variance.inner()) < 1e-4,
                "{case}: variance"
            );
            assert!(
                rel(x2.grad(&grads2).unwrap(), x1.grad(&grads1).unwrap()) < 1e-4,
                "{case}: dx"
            );
            assert!(
                rel(g2.grad(&grads2).unwrap(), g1.grad(&grads1).unwrap()) < 1e-4,
                "{case}: dγ"
            );
            assert!(
                rel(b2.grad(&grads2).unwrap(), b1.grad(&grads1).unwrap()) < 1e-4,
                "{case}: dβ"
            );
        }
    }
}
