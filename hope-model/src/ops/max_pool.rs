//! 2D max pooling on flex with its own backward (hope-kernels' [`max_pool_with_indices`] and
//! [`max_pool_backward`]): the ResNet stem's 3×3/2 pool.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::Autodiff;
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::Flex;
use burn::prelude::*;
use hope_kernels::pool::{max_pool_backward, max_pool_with_indices, PoolWindow};

/// The pooled output and each output's argmax offset in its input plane.
fn run(x: &FlexTensor, window: PoolWindow) -> (FlexTensor, Vec<u32>) {
    let x = x.to_contiguous();
    let dims = x.layout().shape().dims::<4>();
    let [oh, ow] = window.output([dims[2], dims[3]]);
    let xs: &[f32] = x.as_slice().expect("contiguous f32 input");
    let (out, argmax) = max_pool_with_indices(xs, dims, window);
    let out = FlexTensor::from_data(TensorData::new(out, [dims[0], dims[1], oh, ow]));
    (out, argmax)
}

/// The forward without a graph.
pub(super) fn forward(x: FlexTensor, window: PoolWindow) -> FlexTensor {
    run(&x, window).0
}

#[derive(Debug)]
struct MaxPoolBackward;

impl Backward<Flex, 1> for MaxPoolBackward {
    /// Each output's argmax offset in its input plane, and the input's shape.
    type State = (Vec<u32>, [usize; 4]);

    fn backward(
        self,
        ops: Ops<Self::State, 1>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let [node] = ops.parents;
        let dy = grads.consume::<Flex>(&ops.node).to_contiguous();
        let Some(node) = node else { return };
        let (argmax, dims) = ops.state;
        let dys: &[f32] = dy.as_slice().expect("contiguous f32 gradient");
        let dx = max_pool_backward(dys, &argmax, dims);
        grads.register::<Flex>(node.id, FlexTensor::from_data(TensorData::new(dx, dims)));
    }
}

/// The forward with its backward node.
pub(super) fn autodiff<C: CheckpointStrategy>(
    x: FloatTensor<Autodiff<Flex, C>>,
    window: PoolWindow,
) -> FloatTensor<Autodiff<Flex, C>> {
    let prep = MaxPoolBackward
        .prepare::<C>([x.node()])
        .compute_bound()
        .stateful();
    match prep {
        OpsKind::Tracked(prep) => {
            let x = x.into_primitive();
            let dims = x.layout().shape().dims::<4>();
            let (out, argmax) = run(&x, window);
            prep.finish((argmax, dims), out)
        }
        OpsKind::UnTracked(prep) => prep.finish(forward(x.into_primitive(), window)),
    }
}

#[cfg(test)]
mod tests {
    use super::super::{max_pool2d, rel};
    use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
    use burn::nn::PaddingConfig2d;
    use burn::prelude::*;
    use burn::tensor::Distribution;

    fn pool(kernel: usize, stride: usize, pad: usize) -> MaxPool2d {
        MaxPool2dConfig::new([kernel, kernel])
            .with_strides([stride, stride])
            .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
            .init()
    }

    /// Output and input gradient equal Burn's `max_pool2d` (1e-6 relative), for the ResNet
    /// stem's 3×3/2 pool with padding 1 and others, on random values and on small integers
    /// (ties: the gradient goes to the window's first maximum, as Burn's).
    #[test]
    fn equals_burns_max_pool() {
        let ad = Device::flex().autodiff();
        ad.seed(3);
        for (dims, [k, s, p]) in [
            ([2, 3, 9, 8], [3, 2, 1]),
            ([1, 2, 7, 7], [2, 2, 0]),
            ([2, 1, 5, 6], [3, 1, 1]),
            ([1, 1, 3, 3], [3, 3, 0]),
            ([1, 2, 1, 2], [3, 2, 1]),
            ([2, 2, 12, 31], [3, 2, 1]),
        ] {
            for ints in [false, true] {
                let x = Tensor::<4>::random(dims, Distribution::Normal(0.0, 2.0), &ad);
                let x = if ints { x.round() } else { x };
                let theirs_pool = pool(k, s, p);
                let r = Tensor::<4>::random(
                    theirs_pool.forward(x.clone()).dims(),
                    Distribution::Default,
                    &ad,
                );
                let (x1, x2) = (x.clone().require_grad(), x.clone().require_grad());
                let theirs = theirs_pool.forward(x1.clone());
                let grads1 = (theirs.clone() * r.clone()).sum().backward();
                let ours = max_pool2d(&theirs_pool, x2.clone());
                let grads2 = (ours.clone() * r.clone()).sum().backward();
                let case = format!("{dims:?} k{k} s{s} p{p} ints {ints}");
                assert_eq!(ours.dims(), theirs.dims(), "{case}: shape");
                assert!(rel(ours.inner(), theirs.inner()) < 1e-6, "{case}: output");
                assert!(
                    rel(x2.grad(&grads2).unwrap(), x1.grad(&grads1).unwrap()) < 1e-6,
                    "{case}: dx"
                );
            }
        }
    }

    /// A NaN wins its windows forward and takes their gradient, as in Burn.
    #[test]
    fn nan_wins_its_windows() {
        let ad = Device::flex().autodiff();
        let mut v: Vec<f32> = (0..25).map(|i| i as f32).collect();
        v[6] = f32::NAN;
        let x = Tensor::<4>::from_data(TensorData::new(v, [1, 1, 5, 5]), &ad).require_grad();
        let out = max_pool2d(&pool(3, 2, 1), x.clone());
        let values: Vec<f32> = out.clone().into_data().try_to_vec::<f32>().unwrap();
        // The NaN at (1, 1) is in the windows of outputs (0, 0), (0, 1), (1, 0) and (1, 1).
        for (i, v) in values.iter().enumerate() {
            assert_eq!(v.is_nan(), [0, 1, 3, 4].contains(&i), "{i}: {values:?}");
        }
        assert_eq!((values[2], values[8]), (9.0, 24.0), "{values:?}");
        let grads = out.sum().backward();
        let dx: Vec<f32> = x
            .grad(&grads)
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!(dx[6], 4.0, "{dx:?}");
    }

    /// Options the own path does not cover (dilation, ceil mode) are Burn's pool.
    #[test]
    fn other_options_are_burns() {
        let ad = Device::flex().autodiff();
        let x = Tensor::<4>::random([1, 2, 8, 8], Distribution::Default, &ad);
        for p in [
            MaxPool2dConfig::new([2, 2]).with_dilation([2, 2]).init(),
            MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_ceil_mode(true)
                .init(),
        ] {
            let theirs = p.forward(x.clone());
            let ours = max_pool2d(&p, x.clone());
            assert_eq!(ours.dims(), theirs.dims());
            assert!(rel(ours.inner(), theirs.inner()) < 1e-6);
        }
    }
}
