//! 2D max pooling on Burn's flex backend with its own backward: the ResNet stem's 3×3/2 pool.
//!
//! flex (Burn 0.22) runs `max_pool2d_with_indices` as its 3D pool, which computes every output's
//! window bounds with integer divisions and keeps `i64` indices; at batch 8, 224², the stem pool's
//! forward and backward were ~8 % of a HOPE-Net-ResNet10 training step (`perf` on
//! `hopenet_resnet10/train_step_b8`, burn-flex built with line tables: `ops/pool.rs:224, 293`).
//! [`max_pool2d`] computes the same output, and the same gradient (each output's gradient goes to
//! the first maximum of its window in row-major order, or to its last NaN, as Burn and PyTorch),
//! keeping `u32` offsets into each input plane. On any other device, or for options it does not
//! cover (dilation, ceil mode, asymmetric padding), it is Burn's `MaxPool2d::forward`.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::Autodiff;
use burn::backend::flex::FlexTensor;
use burn::backend::Flex;
use burn::nn::pool::MaxPool2d;
use burn::prelude::*;
use burn::tensor::DType;
use rayon::prelude::*;

use crate::conv_train::own_path;
use crate::inference::conv2d::PoolWindow as Window;
use crate::inference::kernels::split_plane;
use crate::memory::par_chunks_zeroed;

/// The window of `pool` over `[h, w]` planes, when the own path covers it: the inference
/// engine's (no dilation, no ceil mode, symmetric padding), with padding of at most half the
/// kernel (PyTorch's rule, so no window is all padding), a kernel that fits the padded plane,
/// and planes small enough for `u32` offsets.
fn window_of(pool: &MaxPool2d, [h, w]: [usize; 2]) -> Option<Window> {
    let window = Window::of(pool).ok()?;
    let (kernel, stride, pad) = (window.kernel, window.stride, window.pad);
    let fits = (0..2).all(|i| {
        kernel[i] > 0
            && stride[i] > 0
            && 2 * pad[i] <= kernel[i]
            && [h, w][i] + 2 * pad[i] >= kernel[i]
    });
    (fits && u32::try_from(h * w).is_ok()).then_some(window)
}

/// `pool.forward(x)`, on flex as its own operation (forward and backward).
///
/// # Shapes
/// - `x`: `[N, C, H, W]` → `[N, C, H', W']`
pub fn max_pool2d(pool: &MaxPool2d, x: Tensor<4>) -> Tensor<4> {
    let [_, _, h, w] = x.dims();
    let window = window_of(pool, [h, w]).filter(|_| own_path() && x.dtype() == DType::F32);
    if let Some(window) = window {
        if x.is_autodiff() {
            if let Ok(xp) = x.clone().try_into_primitive::<Autodiff<Flex>>() {
                return Tensor::from_primitive::<Autodiff<Flex>>(pool_autodiff(xp, window));
            }
        } else if let Ok(xp) = x.clone().try_into_primitive::<Flex>() {
            return Tensor::from_primitive::<Flex>(forward(xp, window).0);
        }
    }
    pool.forward(x)
}

type AdTensor = <Autodiff<Flex> as burn::backend::BackendTypes>::FloatTensorPrimitive;

#[derive(Debug)]
struct MaxPoolBackward;

/// What the backward pass needs: each output's offset of its maximum in its input plane, and
/// the input's shape.
type State = (Vec<u32>, [usize; 4]);

impl Backward<Flex, 1> for MaxPoolBackward {
    type State = State;

    fn backward(
        self,
        ops: Ops<Self::State, 1>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let [node] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        let Some(node) = node else { return };
        let (argmax, dims) = ops.state;
        let dy = grad.to_contiguous();
        let dys: &[f32] = dy.as_slice().expect("contiguous f32 gradient");
        let [_, _, h, w] = dims;
        let plane_out = dys.len() / (dims[0] * dims[1]).max(1);
        let dx = par_chunks_zeroed(dims.iter().product(), h * w, |plane, dx: &mut [f32]| {
            let at = plane * plane_out;
            let (dy, at) = (&dys[at..at + plane_out], &argmax[at..at + plane_out]);
            for (&g, &i) in dy.iter().zip(at) {
                dx[i as usize] += g;
            }
        });
        grads.register::<Flex>(node.id, FlexTensor::from_data(TensorData::new(dx, dims)));
    }
}

fn pool_autodiff(x: AdTensor, window: Window) -> AdTensor {
    let prep = MaxPoolBackward
        .prepare::<NoCheckpointing>([x.node()])
        .compute_bound()
        .stateful();
    match prep {
        OpsKind::Tracked(prep) => {
            let x = x.into_primitive();
            let dims = x.layout().shape().dims::<4>();
            let (out, argmax) = forward(x, window);
            prep.finish((argmax, dims), out)
        }
        OpsKind::UnTracked(prep) => prep.finish(forward(x.into_primitive(), window).0),
    }
}

/// The pooled output and, per output, the offset of its window's maximum in its input plane:
/// the first largest value in row-major order, or the last NaN (which always wins, so a
/// diverged batch shows).
fn forward(x: FlexTensor, window: Window) -> (FlexTensor, Vec<u32>) {
    let x = x.to_contiguous();
    let xs: &[f32] = x.as_slice().expect("contiguous f32 input");
    let [n, c, h, w] = x.layout().shape().dims::<4>();
    let [oh, ow] = window.output([h, w]);
    let mut out = vec![0f32; n * c * oh * ow];
    let mut argmax = vec![0u32; n * c * oh * ow];
    if oh * ow > 0 && h * w > 0 {
        out.par_chunks_mut(oh * ow)
            .zip(argmax.par_chunks_mut(oh * ow))
            .zip(xs.par_chunks(h * w))
            // One row split by column phase, per thread (see `pool_row`).
            .for_each_init(
                || vec![0f32; w.next_multiple_of(window.stride[1])],
                |phases, ((out, argmax), plane)| {
                    let rows = out.chunks_mut(ow).zip(argmax.chunks_mut(ow));
                    for (oy, (out, argmax)) in rows.enumerate() {
                        pool_row(plane, [h, w], window, oy, (out, argmax), phases);
                    }
                },
            );
    }
    let out = FlexTensor::from_data(TensorData::new(out, [n, c, oh, ow]));
    (out, argmax)
}

/// Whether `v` replaces `best` as a window's maximum: larger, or NaN (without a branch, so
/// loops over columns vectorise).
#[inline(always)]
fn wins(v: f32, best: f32) -> bool {
    (v > best) | v.is_nan()
}

/// Output row `oy` of one plane (its values and argmax): the columns whose windows lie inside
/// the plane tap by tap over all of them (a loop over columns that the compiler vectorises), the
/// few at the edges window by window. `phases` holds `w` rounded up to the column stride.
fn pool_row(
    plane: &[f32],
    [h, w]: [usize; 2],
    window: Window,
    oy: usize,
    (out, argmax): (&mut [f32], &mut [u32]),
    phases: &mut [f32],
) {
    let ([k, s, p], ow) = (
        [window.kernel[1], window.stride[1], window.pad[1]],
        out.len(),
    );
    let rows = window.span(oy, 0, h);
    // Columns `lo..hi` have all `k` taps inside the plane: `ox·s ≥ p` and `ox·s − p + k ≤ w`.
    let lo = p.div_ceil(s).min(ow);
    let hi = (w + p)
        .checked_sub(k)
        .map_or(lo, |d| d / s + 1)
        .clamp(lo, ow);
    for ox in (0..lo).chain(hi..ow) {
        let (mut best, mut at) = (f32::NEG_INFINITY, None::<usize>);
        for iy in rows.clone() {
            for ix in window.span(ox, 1, w) {
                let i = iy * w + ix;
                if at.is_none() || wins(plane[i], best) {
                    (best, at) = (plane[i], Some(i));
                }
            }
        }
        // `window_of` keeps every window non-empty.
        out[ox] = best;
        argmax[ox] = at.unwrap_or(0) as u32;
    }
    let (out, argmax) = (&mut out[lo..hi], &mut argmax[lo..hi]);
    if out.is_empty() {
        return;
    }
    // Each input row split by column phase (`phases[r·m + q]` is column `q·s + r`, with `m`
    // columns per phase), so a tap of consecutive output columns is a contiguous run.
    let m = w.div_ceil(s);
    let mut first = true;
    for iy in rows {
        let row = &plane[iy * w..(iy + 1) * w];
        // The engine's split (stride 2, the ResNet stem's pool, by vector shuffles): a one-row
        // plane's phases are `[s][m]`.
        split_plane(row, phases, [1, w], s);
        for kx in 0..k {
            // Tap kx of column `lo + j` is column `t + j·s` of the row.
            let t = lo * s + kx - p;
            let taps = &phases[(t % s) * m + t / s..][..out.len()];
            let start = (iy * w + t) as u32;
            let (len, step) = (out.len(), s as u32);
            let (outs, ats) = (&mut out[..len], &mut argmax[..len]);
            let mut at = start;
            if first {
                for j in 0..len {
                    (outs[j], ats[j]) = (taps[j], at);
                    at = at.wrapping_add(step);
                }
                first = false;
            } else {
                for j in 0..len {
                    let (v, o) = (taps[j], outs[j]);
                    // All ones where `v` wins: a blend of bits, not a branch, so it vectorises.
                    let take = (wins(v, o) as u32).wrapping_neg();
                    outs[j] = f32::from_bits((v.to_bits() & take) | (o.to_bits() & !take));
                    ats[j] = (at & take) | (ats[j] & !take);
                    at = at.wrapping_add(step);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv_train::tests::rel;
    use burn::nn::pool::MaxPool2dConfig;
    use burn::nn::PaddingConfig2d;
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
