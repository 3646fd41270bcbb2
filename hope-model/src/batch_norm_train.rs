//! BatchNorm in training mode on Burn's flex backend as one fused operation: two passes over the
//! activation forward (statistics, then normalise), two backward.
//!
//! flex (Burn 0.22) runs `batch_norm_train` and its backward as Burn's composed defaults
//! (swap-dims copies, reductions, broadcasts: about nine passes forward and twelve backward).
//! [`batch_norm_train`] computes the same: the batch mean and biased variance per channel,
//! `γ·(x − μ)/√(σ² + ε) + β`, and the exact gradients with respect to `x`, `γ` and `β`. On any
//! other device it is Burn's `batch_norm_train`.
//!
//! [`forward_train_relu`] fuses what follows the norm in a residual network as well,
//! `relu(bn(x) + residual)`: Burn's separate sum and ReLU cost two more passes forward and
//! about three backward (a mask, a select, the sum's gradient copies) over each activation.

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
use crate::memory::par_chunks_from;

/// The batch-norm layer's training forward with Burn's running-statistics update
/// (`running = (1 − momentum)·running + momentum·batch`, biased variance, as Burn's `BatchNorm`),
/// the fused path on flex.
///
/// # Shapes
/// - `x`: `[N, C, H, W]` → `[N, C, H, W]`
pub fn forward_train(bn: &BatchNorm, x: Tensor<4>) -> Tensor<4> {
    let (out, mean, variance) = batch_norm_train(x, bn.gamma.val(), bn.beta.val(), bn.epsilon);
    update_running(bn, mean, variance);
    out
}

/// `relu(bn(x) + residual)` (`relu(bn(x))` without a residual) in training mode, with the
/// running-statistics update of [`forward_train`]: one fused operation on flex, Burn's
/// `batch_norm_train`, sum and ReLU elsewhere.
///
/// # Shapes
/// - `x`, `residual`: `[N, C, H, W]` → `[N, C, H, W]`
pub fn forward_train_relu(bn: &BatchNorm, x: Tensor<4>, residual: Option<Tensor<4>>) -> Tensor<4> {
    let channels = x.dims()[1];
    let fits = residual
        .as_ref()
        .is_none_or(|r| r.dims() == x.dims() && r.dtype() == DType::F32 && r.is_autodiff());
    if fits && fusable(&x, &bn.gamma.val(), &bn.beta.val(), channels) {
        let gamma = bn.gamma.val().try_into_primitive::<Autodiff<Flex>>();
        let beta = bn.beta.val().try_into_primitive::<Autodiff<Flex>>();
        let xp = x.clone().try_into_primitive::<Autodiff<Flex>>();
        // `Some(None)`: no residual; `None`: a residual on another backend (Burn's path).
        let rp = match residual.clone() {
            None => Some(None),
            Some(r) => r.try_into_primitive::<Autodiff<Flex>>().ok().map(Some),
        };
        if let (Ok(xp), Ok(gp), Ok(bp), Some(rp)) = (xp, gamma, beta, rp) {
            let device = x.device();
            let (out, mean, variance) = match rp {
                None => fused_relu_autodiff::<3>(xp, gp, bp, None, bn.epsilon),
                Some(rp) => fused_relu_autodiff::<4>(xp, gp, bp, Some(rp), bn.epsilon),
            };
            update_running(bn, stats(mean, &device), stats(variance, &device));
            return Tensor::from_primitive::<Autodiff<Flex>>(out);
        }
    }
    let y = forward_train(bn, x);
    add_relu(y, residual)
}

/// `relu(y + residual)`, or `relu(y)` without a residual, as Burn's operations.
pub(crate) fn add_relu(y: Tensor<4>, residual: Option<Tensor<4>>) -> Tensor<4> {
    burn::tensor::activation::relu(match residual {
        Some(r) => y + r,
        None => y,
    })
}

/// A per-channel statistic as a tensor on `device`.
fn stats(v: Vec<f32>, device: &Device) -> Tensor<1> {
    let c = v.len();
    Tensor::<1>::from_data(TensorData::new(v, [c]), device)
}

/// Whether the fused flex path takes `x`, `γ` and `β` (shapes Burn would refuse are left to it).
fn fusable(x: &Tensor<4>, gamma: &Tensor<1>, beta: &Tensor<1>, channels: usize) -> bool {
    own_path()
        && gamma.dims() == [channels]
        && beta.dims() == [channels]
        && x.is_autodiff()
        && x.dtype() == DType::F32
        && gamma.dtype() == DType::F32
        && beta.dtype() == DType::F32
}

/// Burn's running-statistics update of `bn` from a batch's mean and variance.
fn update_running(bn: &BatchNorm, mean: Tensor<1>, variance: Tensor<1>) {
    let device = mean.device();
    let m = bn.momentum;
    let running_mean = bn.running_mean.value_sync().to_device(&device);
    let running_var = bn.running_var.value_sync().to_device(&device);
    let running_mean = running_mean.mul_scalar(1.0 - m).add(mean.mul_scalar(m));
    let running_var = running_var.mul_scalar(1.0 - m).add(variance.mul_scalar(m));
    bn.running_mean.update(running_mean.detach());
    bn.running_var.update(running_var.detach());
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
    if fusable(&x, &gamma, &beta, channels) {
        if let (Ok(xp), Ok(gp), Ok(bp)) = (
            x.clone().try_into_primitive::<Autodiff<Flex>>(),
            gamma.clone().try_into_primitive::<Autodiff<Flex>>(),
            beta.clone().try_into_primitive::<Autodiff<Flex>>(),
        ) {
            let device = x.device();
            let (out, mean, variance) = fused_autodiff(xp, gp, bp, epsilon);
            return (
                Tensor::from_primitive::<Autodiff<Flex>>(out),
                stats(mean, &device),
                stats(variance, &device),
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
        let [node_x, node_gamma, node_beta] = ops.parents.map(|n| n.map(|n| n.id));
        let grad = grads.consume::<Flex>(&ops.node);
        let (x_state, gamma_state, mean, inv_std) = ops.state;
        let x = checkpointer.retrieve_node_output::<FlexTensor>(x_state);
        let gamma = checkpointer.retrieve_node_output::<FlexTensor>(gamma_state);
        let dy = grad.to_contiguous();
        let dys: &[f32] = dy.as_slice().expect("contiguous f32 gradient");
        let norm = NormBackward::new(&x, &gamma, &mean, &inv_std, dys, node_x.is_some());
        norm.register([node_x, node_gamma, node_beta], grads);
    }
}

/// `relu(bn(x) + residual)` (`N = 4` parents: x, γ, β, the residual) or `relu(bn(x))` (`N = 3`).
#[derive(Debug)]
struct FusedBatchNormRelu<const N: usize>;

/// [`State`] and the output, whose sign is the ReLU's mask.
type ReluState = (State, FlexTensor);

impl<const N: usize> Backward<Flex, N> for FusedBatchNormRelu<N> {
    type State = ReluState;

    fn backward(
        self,
        ops: Ops<Self::State, N>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let ids = ops.parents.map(|n| n.map(|n| n.id));
        let grad = grads.consume::<Flex>(&ops.node);
        let ((x_state, gamma_state, mean, inv_std), out) = ops.state;
        let x = checkpointer.retrieve_node_output::<FlexTensor>(x_state);
        let gamma = checkpointer.retrieve_node_output::<FlexTensor>(gamma_state);
        let (dy, out) = (grad.to_contiguous(), out.to_contiguous());
        let dys: &[f32] = dy.as_slice().expect("contiguous f32 gradient");
        let outs: &[f32] = out.as_slice().expect("contiguous f32 output");
        // The gradient through the ReLU: dy where the output is positive (or NaN, as Burn's
        // `relu_backward` lets it through).
        const PIECE: usize = 1 << 14;
        let masked = par_chunks_from(dys.len(), PIECE, |i| {
            let at = i * PIECE;
            let end = (at + PIECE).min(dys.len());
            let pairs = dys[at..end].iter().zip(&outs[at..end]);
            pairs.map(|(&d, &o)| if o > 0.0 || o.is_nan() { d } else { 0.0 })
        });
        let norm = NormBackward::new(&x, &gamma, &mean, &inv_std, &masked, ids[0].is_some());
        norm.register([ids[0], ids[1], ids[2]], grads);
        if let Some(node) = ids.get(3).copied().flatten() {
            let shape = out.layout().shape().dims::<4>();
            grads.register::<Flex>(node, FlexTensor::from_data(TensorData::new(masked, shape)));
        }
    }
}

/// The norm's gradients from the gradient `dy` of its output.
struct NormBackward {
    dims: [usize; 4],
    /// Per channel: Σ dy and Σ dy·x̂.
    sums: Vec<(f64, f64)>,
    dx: Option<Vec<f32>>,
}

impl NormBackward {
    /// Σ dy and Σ dy·x̂ per channel, and `dx` when `want_dx`.
    fn new(
        x: &FlexTensor,
        gamma: &FlexTensor,
        mean: &[f32],
        inv_std: &[f32],
        dys: &[f32],
        want_dx: bool,
    ) -> Self {
        let x = x.to_contiguous();
        let gamma = gamma.to_contiguous();
        let xs: &[f32] = x.as_slice().expect("contiguous f32 input");
        let gs: &[f32] = gamma.as_slice().expect("contiguous f32 gamma");
        let dims = x.layout().shape().dims::<4>();
        let [n, c, h, w] = dims;
        let hw = h * w;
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
        let dx = want_dx.then(|| {
            let count = (n * hw) as f64;
            par_chunks_from(n * c * hw, hw, |i| {
                let ch = i % c;
                let (s, sx) = sums[ch];
                let k = gs[ch] * inv_std[ch];
                let mean_dy = (s / count) as f32;
                let mean_dy_xhat = (sx / count) as f32;
                let at = i * hw;
                let pairs = xs[at..at + hw].iter().zip(&dys[at..at + hw]);
                pairs.map(move |(&xv, &g)| {
                    let xhat = (xv - mean[ch]) * inv_std[ch];
                    k * (g - mean_dy - xhat * mean_dy_xhat)
                })
            })
        });
        Self { dims, sums, dx }
    }

    /// Registers the gradients of x, γ and β for the nodes that want them.
    fn register(self, [x, gamma, beta]: [Option<NodeId>; 3], grads: &mut Gradients) {
        if let (Some(node), Some(dx)) = (x, self.dx) {
            grads.register::<Flex>(node, FlexTensor::from_data(TensorData::new(dx, self.dims)));
        }
        let c = self.dims[1];
        let per_channel = |f: &dyn Fn(&(f64, f64)) -> f64| {
            let v: Vec<f32> = self.sums.iter().map(|s| f(s) as f32).collect();
            FlexTensor::from_data(TensorData::new(v, [c]))
        };
        if let Some(node) = gamma {
            grads.register::<Flex>(node, per_channel(&|s| s.1));
        }
        if let Some(node) = beta {
            grads.register::<Flex>(node, per_channel(&|s| s.0));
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
    let run = |x: AdTensor, gamma: AdTensor, beta: AdTensor| {
        let [x, g, b] = [x, gamma, beta].map(|t| t.into_primitive());
        forward(x, g, b, epsilon, Epilogue::default())
    };
    match prep {
        OpsKind::Tracked(mut prep) => {
            let x_state = prep.checkpoint(&x);
            let gamma_state = prep.checkpoint(&gamma);
            let (out, mean, variance, inv_std) = run(x, gamma, beta);
            let out = prep.finish((x_state, gamma_state, mean.clone(), inv_std), out);
            (out, mean, variance)
        }
        OpsKind::UnTracked(prep) => {
            let (out, mean, variance, _) = run(x, gamma, beta);
            (prep.finish(out), mean, variance)
        }
    }
}

/// [`fused_autodiff`] for `relu(bn(x) + residual)`, with `N = 4` parents when there is a
/// residual and 3 when not.
fn fused_relu_autodiff<const N: usize>(
    x: AdTensor,
    gamma: AdTensor,
    beta: AdTensor,
    residual: Option<AdTensor>,
    epsilon: f64,
) -> (AdTensor, Vec<f32>, Vec<f32>) {
    let mut nodes = vec![x.node(), gamma.node(), beta.node()];
    nodes.extend(residual.as_ref().map(|r| r.node()));
    let nodes: [_; N] = nodes.try_into().expect("N parents");
    let prep = FusedBatchNormRelu::<N>
        .prepare::<NoCheckpointing>(nodes)
        .compute_bound()
        .stateful();
    let residual = residual.map(|r| r.into_primitive());
    let epilogue = Epilogue {
        residual: residual.as_ref(),
        relu: true,
    };
    let run = |x: AdTensor, gamma: AdTensor, beta: AdTensor| {
        let [x, g, b] = [x, gamma, beta].map(|t| t.into_primitive());
        forward(x, g, b, epsilon, epilogue)
    };
    match prep {
        OpsKind::Tracked(mut prep) => {
            let x_state = prep.checkpoint(&x);
            let gamma_state = prep.checkpoint(&gamma);
            let (out, mean, variance, inv_std) = run(x, gamma, beta);
            let state = ((x_state, gamma_state, mean.clone(), inv_std), out.clone());
            (prep.finish(state, out), mean, variance)
        }
        OpsKind::UnTracked(prep) => {
            let (out, mean, variance, _) = run(x, gamma, beta);
            (prep.finish(out), mean, variance)
        }
    }
}

/// What [`forward`] does after normalising: add a residual, apply a ReLU.
#[derive(Clone, Copy, Default)]
struct Epilogue<'a> {
    residual: Option<&'a FlexTensor>,
    relu: bool,
}

/// Statistics per channel (mean, then the mean squared deviation, accumulated in f64 per image
/// row), then the normalised output, with the `epilogue`.
fn forward(
    x: FlexTensor,
    gamma: FlexTensor,
    beta: FlexTensor,
    epsilon: f64,
    epilogue: Epilogue,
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
    let residual = epilogue.residual.map(|r| r.to_contiguous());
    let rs: Option<&[f32]> = residual
        .as_ref()
        .map(|r| r.as_slice().expect("contiguous f32 residual"));
    // As Burn's ReLU, a NaN stays NaN (a diverged batch must show).
    let relu = epilogue.relu;
    let act = move |z: f32| if relu && z <= 0.0 { 0.0 } else { z };
    // Scale and shift of plane `i` (image · c + channel).
    let coefficients = |i: usize| {
        let ch = i % c;
        let scale = gs[ch] * inv_std[ch];
        (scale, bs[ch] - mean[ch] * scale)
    };
    let out = match rs {
        Some(rs) => par_chunks_from(n * c * hw, hw, |i| {
            let (scale, shift) = coefficients(i);
            let pairs = xs[i * hw..(i + 1) * hw]
                .iter()
                .zip(&rs[i * hw..(i + 1) * hw]);
            pairs.map(move |(&v, &r)| act(v * scale + shift + r))
        }),
        None => par_chunks_from(n * c * hw, hw, |i| {
            let (scale, shift) = coefficients(i);
            xs[i * hw..(i + 1) * hw]
                .iter()
                .map(move |&v| act(v * scale + shift))
        }),
    };
    let out = FlexTensor::from_data(TensorData::new(out, [n, c, h, w]));
    (out, mean, variance, inv_std)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv_train::tests::rel;
    use burn::module::Param;
    use burn::nn::BatchNormConfig;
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

    /// `relu(bn(x) + residual)` and `relu(bn(x))` equal Burn's norm, sum and ReLU: the output,
    /// the running statistics and the gradients of x, γ, β and the residual (1e-4 relative).
    #[test]
    fn fused_relu_equals_burns_composition() {
        let ad = Device::flex().autodiff();
        ad.seed(9);
        for ([n, c, h, w], with_residual) in [
            ([2, 3, 5, 4], true),
            ([4, 8, 3, 3], false),
            ([1, 2, 7, 1], true),
        ] {
            let x = Tensor::<4>::random([n, c, h, w], Distribution::Normal(0.5, 2.0), &ad);
            let res = Tensor::<4>::random([n, c, h, w], Distribution::Normal(0.0, 1.0), &ad);
            let r = Tensor::<4>::random([n, c, h, w], Distribution::Default, &ad);
            // Two norms with their own running statistics (a clone would share them), the same
            // random γ and β.
            let gamma = Tensor::<1>::random([c], Distribution::Normal(1.0, 0.5), &ad);
            let beta = Tensor::<1>::random([c], Distribution::Normal(0.0, 0.5), &ad);
            let norm = || BatchNorm {
                gamma: Param::from_tensor(gamma.clone()),
                beta: Param::from_tensor(beta.clone()),
                ..BatchNormConfig::new(c).init(&ad)
            };
            let (bn_theirs, bn_ours) = (norm(), norm());
            let (x1, res1) = (x.clone().require_grad(), res.clone().require_grad());
            let y = bn_theirs.forward(x1.clone());
            let y = if with_residual { y + res1.clone() } else { y };
            let theirs = burn::tensor::activation::relu(y);
            let grads1 = (theirs.clone() * r.clone()).sum().backward();
            let (x2, res2) = (x.clone().require_grad(), res.clone().require_grad());
            let ours =
                forward_train_relu(&bn_ours, x2.clone(), with_residual.then(|| res2.clone()));
            let grads2 = (ours.clone() * r.clone()).sum().backward();
            let case = format!("{n}x{c}x{h}x{w} residual {with_residual}");
            assert!(rel(ours.inner(), theirs.inner()) < 1e-4, "{case}: output");
            let running =
                |bn: &BatchNorm| (bn.running_mean.value_sync(), bn.running_var.value_sync());
            let ((m1, v1), (m2, v2)) = (running(&bn_theirs), running(&bn_ours));
            assert!(rel(m2.inner(), m1.inner()) < 1e-4, "{case}: running mean");
            assert!(
                rel(v2.inner(), v1.inner()) < 1e-4,
                "{case}: running variance"
            );
            let grad = |t: &Tensor<4>, g| t.grad(g).unwrap();
            assert!(
                rel(grad(&x2, &grads2), grad(&x1, &grads1)) < 1e-4,
                "{case}: dx"
            );
            let (g1, g2) = (
                bn_theirs.gamma.val().grad(&grads1).unwrap(),
                bn_ours.gamma.val().grad(&grads2).unwrap(),
            );
            assert!(rel(g2, g1) < 1e-4, "{case}: dγ");
            let (b1, b2) = (
                bn_theirs.beta.val().grad(&grads1).unwrap(),
                bn_ours.beta.val().grad(&grads2).unwrap(),
            );
            assert!(rel(b2, b1) < 1e-4, "{case}: dβ");
            if with_residual {
                assert!(
                    rel(grad(&res2, &grads2), grad(&res1, &grads1)) < 1e-4,
                    "{case}: dres"
                );
            } else {
                assert!(
                    res2.grad(&grads2).is_none(),
                    "{case}: no residual, no gradient"
                );
            }
        }
    }
}
