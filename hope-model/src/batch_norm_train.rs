//! BatchNorm in training mode on Burn's flex backend as one fused operation: two passes over the
//! activation forward (statistics, then normalise), two backward.
//!
//! flex (Burn 0.22) runs `batch_norm_train` and its backward as Burn's composed defaults
//! (swap-dims copies, reductions, broadcasts: about nine passes forward and twelve backward).
//! [`batch_norm_train`] computes the same: the batch mean and biased variance per channel,
//! `γ·(x − μ)/√(σ² + ε) + β`, and the exact gradients with respect to `x`, `γ` and `β`. On any
//! other device it is Burn's `batch_norm_train`.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::{Autodiff, NodeId};
use burn::backend::flex::FlexTensor;
use burn::backend::Flex;
use burn::nn::BatchNorm;
use burn::prelude::*;
use burn::tensor::DType;
use rayon::prelude::*;

use crate::conv_train::own_path;

/// The batch-norm layer's training forward with Burn's running-statistics update
/// (`running = (1 − momentum)·running + momentum·batch`, biased variance, as Burn's `BatchNorm`),
/// the fused path on flex.
///
/// # Shapes
/// - `x`: `[N, C, H, W]` → `[N, C, H, W]`
pub fn forward_train(bn: &BatchNorm, x: Tensor<4>) -> Tensor<4> {
    let (out, mean, variance) = batch_norm_train(x, bn.gamma.val(), bn.beta.val(), bn.epsilon);
    let device = out.device();
    let m = bn.momentum;
    let running_mean = bn.running_mean.value_sync().to_device(&device);
    let running_var = bn.running_var.value_sync().to_device(&device);
    let running_mean = running_mean.mul_scalar(1.0 - m).add(mean.mul_scalar(m));
    let running_var = running_var.mul_scalar(1.0 - m).add(variance.mul_scalar(m));
    bn.running_mean.update(running_mean.detach());
    bn.running_var.update(running_var.detach());
    out
}

/// `(γ·(x − μ)/√(σ² + ε) + β, μ, σ²)` with the batch statistics over `N, H, W` per channel; the
/// statistics are detached.
///
/// # Shapes
/// - `x`: `[N, C, H, W]`, `gamma`, `beta`: `[C]` → (`[N, C, H, W]`, `[C]`, `[C]`)
pub fn batch_norm_train(
    x: Tensor<4>,
    gamma: Tensor<1>,
    beta: Tensor<1>,
    epsilon: f64,
) -> (Tensor<4>, Tensor<1>, Tensor<1>) {
    // Mismatched shapes are left to Burn, which reports them.
    let channels = x.dims()[1];
    let fused = own_path()
        && gamma.dims() == [channels]
        && beta.dims() == [channels]
        && x.is_autodiff()
        && x.dtype() == DType::F32
        && gamma.dtype() == DType::F32
        && beta.dtype() == DType::F32;
    if fused {
        if let (Ok(xp), Ok(gp), Ok(bp)) = (
            x.clone().try_into_primitive::<Autodiff<Flex>>(),
            gamma.clone().try_into_primitive::<Autodiff<Flex>>(),
            beta.clone().try_into_primitive::<Autodiff<Flex>>(),
        ) {
            let device = x.device();
            let (out, mean, variance) = fused_autodiff(xp, gp, bp, epsilon);
            let stats = |v: Vec<f32>| {
                let c = v.len();
                Tensor::<1>::from_data(TensorData::new(v, [c]), &device)
            };
            return (
                Tensor::from_primitive::<Autodiff<Flex>>(out),
                stats(mean),
                stats(variance),
            );
        }
    }
    let r = burn::tensor::module::batch_norm_train(x, gamma, beta, epsilon);
    (r.output, r.mean, r.variance)
}

type AdTensor = <Autodiff<Flex> as burn::backend::BackendTypes>::FloatTensorPrimitive;

#[derive(Debug)]
struct FusedBatchNorm;

/// What the backward pass needs: the input and γ (checkpointed), the batch mean and 1/√(σ² + ε).
type State = (NodeId, NodeId, Vec<f32>, Vec<f32>);

impl Backward<Flex, 3> for FusedBatchNorm {
    type State = State;

    fn backward(
        self,
        ops: Ops<Self::State, 3>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let [node_x, node_gamma, node_beta] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        let (x_state, gamma_state, mean, inv_std) = ops.state;
        let x = checkpointer.retrieve_node_output::<FlexTensor>(x_state);
        let gamma = checkpointer.retrieve_node_output::<FlexTensor>(gamma_state);
        let x = x.to_contiguous();
        let dy = grad.to_contiguous();
        let gamma = gamma.to_contiguous();
        let xs: &[f32] = x.as_slice().expect("contiguous f32 input");
        let dys: &[f32] = dy.as_slice().expect("contiguous f32 gradient");
        let gs: &[f32] = gamma.as_slice().expect("contiguous f32 gamma");
        let [n, c, h, w] = x.layout().shape().dims::<4>();
        let hw = h * w;
        // Per channel: Σ dy and Σ dy·x̂.
        let sums: Vec<(f64, f64)> = (0..c)
            .into_par_iter()
            .map(|ch| {
                let (mut s, mut sx) = (0f64, 0f64);
                for img in 0..n {
                    let at = (img * c + ch) * hw;
                    let (xr, gr) = (&xs[at..at + hw], &dys[at..at + hw]);
                    let (mut a, mut b) = (0f32, 0f32);
                    for (&xv, &g) in xr.iter().zip(gr) {
                        a += g;
                        b += g * (xv - mean[ch]);
                    }
                    s += a as f64;
                    sx += b as f64 * inv_std[ch] as f64;
                }
                (s, sx)
            })
            .collect();
        if let Some(node) = node_x {
            let count = (n * hw) as f64;
            let mut dx = vec![0f32; n * c * hw];
            dx.par_chunks_mut(hw).enumerate().for_each(|(i, out)| {
                let ch = i % c;
                let (s, sx) = sums[ch];
                let k = gs[ch] * inv_std[ch];
                let mean_dy = (s / count) as f32;
                let mean_dy_xhat = (sx / count) as f32;
                let at = i * hw;
                for ((o, &xv), &g) in out.iter_mut().zip(&xs[at..at + hw]).zip(&dys[at..at + hw]) {
                    let xhat = (xv - mean[ch]) * inv_std[ch];
                    *o = k * (g - mean_dy - xhat * mean_dy_xhat);
                }
            });
            let dx = FlexTensor::from_data(TensorData::new(dx, [n, c, h, w]));
            grads.register::<Flex>(node.id, dx);
        }
        let per_channel = |f: &dyn Fn(&(f64, f64)) -> f64| {
            let v: Vec<f32> = sums.iter().map(|s| f(s) as f32).collect();
            FlexTensor::from_data(TensorData::new(v, [c]))
        };
        if let Some(node) = node_gamma {
            grads.register::<Flex>(node.id, per_channel(&|s| s.1));
        }
        if let Some(node) = node_beta {
            grads.register::<Flex>(node.id, per_channel(&|s| s.0));
        }
    }
}

/// Returns the output and the batch mean and biased variance.
fn fused_autodiff(
    x: AdTensor,
    gamma: AdTensor,
    beta: AdTensor,
    epsilon: f64,
) -> (AdTensor, Vec<f32>, Vec<f32>) {
    let prep = FusedBatchNorm
        .prepare::<NoCheckpointing>([x.node(), gamma.node(), beta.node()])
        .compute_bound()
        .stateful();
    match prep {
        OpsKind::Tracked(mut prep) => {
            let x_state = prep.checkpoint(&x);
            let gamma_state = prep.checkpoint(&gamma);
            let (out, mean, variance, inv_std) = forward(
                x.into_primitive(),
                gamma.into_primitive(),
                beta.into_primitive(),
                epsilon,
            );
            let out = prep.finish((x_state, gamma_state, mean.clone(), inv_std), out);
            (out, mean, variance)
        }
        OpsKind::UnTracked(prep) => {
            let (out, mean, variance, _) = forward(
                x.into_primitive(),
                gamma.into_primitive(),
                beta.into_primitive(),
                epsilon,
            );
            (prep.finish(out), mean, variance)
        }
    }
}

/// Statistics per channel (mean, then the mean squared deviation, accumulated in f64 per image
/// row), then the normalised output.
fn forward(
    x: FlexTensor,
    gamma: FlexTensor,
    beta: FlexTensor,
    epsilon: f64,
) -> (FlexTensor, Vec<f32>, Vec<f32>, Vec<f32>) {
    let x = x.to_contiguous();
    let gamma = gamma.to_contiguous();
    let beta = beta.to_contiguous();
    let xs: &[f32] = x.as_slice().expect("contiguous f32 input");
    let gs: &[f32] = gamma.as_slice().expect("contiguous f32 gamma");
    let bs: &[f32] = beta.as_slice().expect("contiguous f32 beta");
    let [n, c, h, w] = x.layout().shape().dims::<4>();
    let hw = h * w;
    let count = (n * hw) as f64;
    let stats: Vec<(f32, f32)> = (0..c)
        .into_par_iter()
        .map(|ch| {
            let rows = || (0..n).map(|img| &xs[(img * c + ch) * hw..][..hw]);
            let sum: f64 = rows().map(|r| r.iter().sum::<f32>() as f64).sum();
            let mean = (sum / count) as f32;
            let sq: f64 = rows()
                .map(|r| r.iter().map(|&v| (v - mean) * (v - mean)).sum::<f32>() as f64)
                .sum();
            (mean, (sq / count) as f32)
        })
        .collect();
    let mean: Vec<f32> = stats.iter().map(|s| s.0).collect();
    let variance: Vec<f32> = stats.iter().map(|s| s.1).collect();
    let inv_std: Vec<f32> = variance
        .iter()
        .map(|&v| 1.0 / (v + epsilon as f32).sqrt())
        .collect();
    let mut out = vec![0f32; n * c * hw];
    out.par_chunks_mut(hw).enumerate().for_each(|(i, o)| {
        let ch = i % c;
        let scale = gs[ch] * inv_std[ch];
        let shift = bs[ch] - mean[ch] * scale;
        for (o, &v) in o.iter_mut().zip(&xs[i * hw..(i + 1) * hw]) {
            *o = v * scale + shift;
        }
    });
    let out = FlexTensor::from_data(TensorData::new(out, [n, c, h, w]));
    (out, mean, variance, inv_std)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv_train::tests::rel;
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
