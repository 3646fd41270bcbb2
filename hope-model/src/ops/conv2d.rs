//! The convolution on flex: hope-kernels' [`Conv2dPlan`] on the tensors' data, the plan made once
//! per call from the layer's shape and kept for the backward pass, which runs the same
//! algorithm for `dX` and `dW`.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::{Autodiff, NodeId};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::Flex;
use burn::prelude::*;
use hope_kernels::conv::{Conv2dPlan, Conv2dShape};

/// The shape of `conv2d(x, weight)` at `stride` and `padding`, when the kernels take it: matching
/// channels, a square kernel that fits the padded image. Anything else is left to Burn, which
/// reports it.
pub(super) fn shape(
    [n, c, h, w]: [usize; 4],
    [co, ci, kh, kw]: [usize; 4],
    stride: usize,
    padding: usize,
) -> Option<Conv2dShape> {
    let shape = Conv2dShape {
        n,
        c,
        h,
        w,
        co,
        k: kh,
        stride,
        pad: padding,
    };
    (c == ci && kh == kw && shape.output().is_some()).then_some(shape)
}

/// The plan of `x`'s and `weight`'s shapes (checked by the caller, [`super::conv2d`]).
fn plan(x: &FlexTensor, weight: &FlexTensor, stride: usize, padding: usize) -> Conv2dPlan {
    let dims = |t: &FlexTensor| t.layout().shape().dims::<4>();
    shape(dims(x), dims(weight), stride, padding)
        .and_then(Conv2dPlan::new)
        .expect("a shape checked by ops::conv2d")
}

/// A tensor's values, contiguous.
fn contiguous(t: &FlexTensor) -> FlexTensor {
    t.to_contiguous()
}

fn slice(t: &FlexTensor) -> &[f32] {
    t.as_slice().expect("contiguous f32 data")
}

/// `y = plan(x, weight)` as a tensor.
fn run_forward(plan: &Conv2dPlan, x: &FlexTensor, weight: &FlexTensor) -> FlexTensor {
    let (x, weight) = (contiguous(x), contiguous(weight));
    let s = plan.shape();
    let [ho, wo] = s.output().expect("a planned shape");
    let y = plan.forward(slice(&x), slice(&weight));
    FlexTensor::from_data(TensorData::new(y, [s.n, s.co, ho, wo]))
}

/// The forward without a graph (validation, a frozen encoder).
pub(super) fn forward(
    x: FlexTensor,
    weight: FlexTensor,
    stride: usize,
    padding: usize,
) -> FlexTensor {
    run_forward(&plan(&x, &weight, stride, padding), &x, &weight)
}

#[derive(Debug)]
struct Conv2dBackward;

impl Backward<Flex, 2> for Conv2dBackward {
    /// The input and the weight (checkpointed) and the forward's plan.
    type State = (NodeId, NodeId, Conv2dPlan);

    fn backward(
        self,
        ops: Ops<Self::State, 2>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let [node_x, node_weight] = ops.parents;
        let dy = contiguous(&grads.consume::<Flex>(&ops.node));
        let (x_state, weight_state, plan) = ops.state;
        let x = checkpointer.retrieve_node_output::<FlexTensor>(x_state);
        let weight = checkpointer.retrieve_node_output::<FlexTensor>(weight_state);
        let s = plan.shape();
        if let Some(node) = node_weight {
            let dw = plan.weight_grad(slice(&contiguous(&x)), slice(&dy));
            let dw = FlexTensor::from_data(TensorData::new(dw, [s.co, s.c, s.k, s.k]));
            grads.register::<Flex>(node.id, dw);
        }
        if let Some(node) = node_x {
            let dx = plan.input_grad(slice(&contiguous(&weight)), slice(&dy));
            let dx = FlexTensor::from_data(TensorData::new(dx, [s.n, s.c, s.h, s.w]));
            grads.register::<Flex>(node.id, dx);
        }
    }
}

/// The forward with its backward node.
pub(super) fn autodiff<C: CheckpointStrategy>(
    x: FloatTensor<Autodiff<Flex, C>>,
    weight: FloatTensor<Autodiff<Flex, C>>,
    stride: usize,
    padding: usize,
) -> FloatTensor<Autodiff<Flex, C>> {
    let plan = plan(x.primitive(), weight.primitive(), stride, padding);
    let prep = Conv2dBackward
        .prepare::<C>([x.node(), weight.node()])
        .compute_bound()
        .stateful();
    match prep {
        OpsKind::Tracked(mut prep) => {
            let x_state = prep.checkpoint(&x);
            let weight_state = prep.checkpoint(&weight);
            let out = run_forward(&plan, x.primitive(), weight.primitive());
            prep.finish((x_state, weight_state, plan), out)
        }
        OpsKind::UnTracked(prep) => {
            prep.finish(run_forward(&plan, x.primitive(), weight.primitive()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{conv2d, rel};
    use burn::prelude::*;
    use burn::tensor::ops::ConvOptions;
    use burn::tensor::Distribution;

    /// Output, input gradient and weight gradient equal Burn's own conv2d on the same autodiff
    /// device (1e-4 relative), for ResNet's kernel/stride/padding combinations and odd sizes,
    /// with one and with several images per GEMM.
    #[test]
    fn gradients_equal_burns_autodiff() {
        let ad = Device::flex().autodiff();
        ad.seed(7);
        // Two threads, as on this machine, and one: the images per GEMM depend on the images per
        // thread (`per_group`), so both pools meet other groupings.
        for threads in [2, 1] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| gradients_match(&ad, threads));
        }
    }

    fn gradients_match(ad: &Device, threads: usize) {
        for (n, ci, co, k, s, p, h, w) in [
            (2, 3, 8, 7, 2, 3, 23, 18),
            (3, 5, 4, 3, 1, 1, 9, 11),
            (2, 6, 7, 3, 2, 1, 10, 7),
            (1, 4, 6, 1, 2, 0, 9, 8),
            (2, 3, 5, 1, 1, 0, 5, 6),
            (1, 2, 3, 3, 1, 0, 6, 5),
            // 20×20 outputs on im2col (1,025 channels in and out, past Winograd's gate), three
            // images per GEMM: groups of 4 and 3 (chunks 3 + 1 and 3) on two threads, one group
            // of 7 (chunks 3, 3, 1) on one; five images: 3 + 2.
            (7, 3, 1022, 3, 1, 1, 20, 20),
            (5, 3, 1022, 3, 1, 1, 20, 20),
            // The same sizes on Winograd.
            (7, 3, 4, 3, 1, 1, 20, 20),
            (4, 64, 256, 1, 1, 0, 12, 12),
            (4, 256, 64, 1, 1, 0, 12, 12),
            // Strided layers with several images per GEMM.
            (4, 64, 128, 1, 2, 0, 12, 12),
            (5, 32, 32, 3, 2, 1, 12, 12),
            (4, 512, 512, 3, 1, 1, 3, 3),
            // Same-size 3×3 on 1×1 images (layer 4 at 32² px), by output pixel: one tap inside;
            // on 2×2 (layer 4 at 56² px) as a dense product, 3×3 on Winograd.
            (3, 8, 8, 3, 1, 1, 1, 1),
            (4, 8, 8, 3, 1, 1, 2, 2),
            // Layers with at most 16 output pixels, by output pixel (`pixels`): the demo's
            // stride-2 layers 3 and 4 at 56² px, a 7×7 kernel.
            (3, 16, 40, 3, 2, 1, 4, 4),
            (2, 6, 12, 3, 2, 1, 7, 7),
            (2, 3, 8, 7, 2, 3, 5, 6),
            // Winograd's layers (3×3, stride 1, at least 2² pixels): odd and even sizes, with
            // one image and with several.
            (2, 3, 5, 3, 1, 1, 29, 30),
            (1, 4, 3, 3, 1, 1, 28, 28),
            (3, 2, 2, 3, 1, 1, 33, 27),
            (2, 6, 5, 3, 1, 1, 15, 14),
        ] {
            let x = Tensor::<4>::random([n, ci, h, w], Distribution::Default, ad);
            let wt = Tensor::<4>::random([co, ci, k, k], Distribution::Default, ad);
            let opts = ConvOptions::new([s, s], [p, p], [1, 1], 1);
            let (x1, w1) = (x.clone().require_grad(), wt.clone().require_grad());
            let y1 = burn::tensor::module::conv2d(x1.clone(), w1.clone(), None, opts);
            let r = Tensor::<4>::random(y1.dims(), Distribution::Default, ad);
            let g1 = (y1.clone() * r.clone()).sum().backward();
            let (x2, w2) = (x.clone().require_grad(), wt.clone().require_grad());
            let y2 = conv2d(x2.clone(), w2.clone(), s, p);
            assert_eq!(y2.dims(), y1.dims());
            let g2 = (y2.clone() * r).sum().backward();
            let case = format!("{threads} threads: n{n} {ci}->{co} k{k} s{s} p{p} {h}x{w}");
            assert!(rel(y2.inner(), y1.inner()) < 1e-4, "{case}: output");
            let (dx1, dx2) = (x1.grad(&g1).unwrap(), x2.grad(&g2).unwrap());
            assert!(rel(dx2, dx1) < 1e-4, "{case}: input gradient");
            let (dw1, dw2) = (w1.grad(&g1).unwrap(), w2.grad(&g2).unwrap());
            assert!(rel(dw2, dw1) < 1e-4, "{case}: weight gradient");
        }
    }

    /// A frozen input (no gradient wanted) gets none, and the weight's is still right; without
    /// autodiff the function is Burn's conv2d.
    #[test]
    fn untracked_inputs_and_plain_devices() {
        let ad = Device::flex().autodiff();
        ad.seed(3);
        let x = Tensor::<4>::random([2, 3, 8, 8], Distribution::Default, &ad);
        let wt = Tensor::<4>::random([4, 3, 3, 3], Distribution::Default, &ad).require_grad();
        let g = conv2d(x.clone(), wt.clone(), 1, 1).sum().backward();
        assert!(x.grad(&g).is_none());
        let reference = burn::tensor::module::conv2d(
            x.clone(),
            wt.clone(),
            None,
            ConvOptions::new([1, 1], [1, 1], [1, 1], 1),
        )
        .sum()
        .backward();
        assert!(rel(wt.grad(&g).unwrap(), wt.grad(&reference).unwrap()) < 1e-4);

        let dev = Device::flex();
        let x = Tensor::<4>::random([1, 2, 5, 5], Distribution::Default, &dev);
        let wt = Tensor::<4>::random([3, 2, 3, 3], Distribution::Default, &dev);
        let ours = conv2d(x.clone(), wt.clone(), 2, 1);
        let burns =
            burn::tensor::module::conv2d(x, wt, None, ConvOptions::new([2, 2], [1, 1], [1, 1], 1));
        assert!(rel(ours, burns) < 1e-6);
    }
}
