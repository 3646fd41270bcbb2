//! The flex training paths of `hope_model` (`ops`' convolution with several images per
//! GEMM, the fused BatchNorm, BatchNorm + residual + ReLU, and the stem's max pool) against
//! Burn's own operations over whole networks: HOPE-Net-ResNet10's every parameter gradient of the
//! three-part loss equal to 1e-4 relative, and HOPE-Net-ResNet50's (bottleneck) training-mode
//! outputs to 1e-3. Its own test binary, because `set_own_kernels` switches the whole process; the
//! tests take [`SWITCH`] so that they do not switch it under each other.

use std::sync::Mutex;

use burn::module::{ModuleVisitor, Param};
use burn::nn::loss::{MseLoss, Reduction};
use burn::prelude::*;
use burn::tensor::{Distribution, Gradients};
use hope_model::hopenet::{HopeNet, HopeNetConfig};
use hope_model::ops::set_own_kernels;
use hope_model::resnet::ResNetDepth;

/// Held by each test for as long as it flips [`set_own_kernels`].
static SWITCH: Mutex<()> = Mutex::new(());

/// Every float parameter's gradient, in visiting order.
struct Collect<'a> {
    grads: &'a Gradients,
    out: Vec<Vec<f32>>,
}

impl ModuleVisitor for Collect<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = param.val().grad(self.grads) {
            self.out.push(g.into_data().try_to_vec::<f32>().unwrap());
        }
    }
}

/// The gradients of the three-part loss of `net` on `images`, with the own flex paths on or off.
fn gradients(
    net: &HopeNet,
    images: &Tensor<4>,
    y2: &Tensor<3>,
    y3: &Tensor<3>,
    own: bool,
) -> Vec<Vec<f32>> {
    set_own_kernels(own);
    let out = net.forward(images.clone());
    let mse = MseLoss::new();
    let loss = mse.forward(out.points2d_init, y2.clone(), Reduction::Mean)
        + mse.forward(out.points2d, y2.clone(), Reduction::Mean)
        + mse.forward(out.points3d, y3.clone(), Reduction::Mean);
    let grads = loss.backward();
    let mut collect = Collect {
        grads: &grads,
        out: Vec::new(),
    };
    net.visit(&mut collect);
    set_own_kernels(true);
    collect.out
}

/// Largest |a − b| over the largest |b|.
fn rel(a: &[f32], b: &[f32]) -> f32 {
    let scale = b.iter().fold(f32::MIN_POSITIVE, |m, v| m.max(v.abs()));
    a.iter().zip(b).fold(0f32, |m, (x, y)| m.max((x - y).abs())) / scale
}

#[test]
fn resnet10_gradients_equal_burns() {
    let _switch = SWITCH.lock().unwrap_or_else(|e| e.into_inner());
    let ad = Device::flex().autodiff();
    ad.seed(11);
    // Batch 5 at 48² px: layer 4 has 2×2 outputs, so several images share each GEMM, and the
    // two threads' groups differ in size.
    let net = HopeNetConfig::with_depth(ResNetDepth::ResNet10).init(&ad);
    let images = Tensor::<4>::random([5, 3, 48, 48], Distribution::Default, &ad);
    let y2 = Tensor::<3>::random([5, 29, 2], Distribution::Default, &ad);
    let y3 = Tensor::<3>::random([5, 29, 3], Distribution::Default, &ad);
    let ours = gradients(&net, &images, &y2, &y3, true);
    let burns = gradients(&net, &images, &y2, &y3, false);
    assert_eq!(ours.len(), burns.len(), "parameters with a gradient");
    assert!(ours.len() > 40, "{} gradients", ours.len());
    for (i, (a, b)) in ours.iter().zip(&burns).enumerate() {
        let r = rel(a, b);
        assert!(
            r < 1e-4,
            "parameter {i} ({} values): {r:e} relative",
            b.len()
        );
    }
}

/// The bottleneck blocks (1×1 convolutions at stride 1, three fused norms per block) give
/// Burn's training-mode outputs, to 1e-3. At random initialisation a training-mode ResNet50 is
/// chaotic in its input: Burn's own path against itself on images scaled by 1 + 10⁻⁶ gives
/// outputs 0.9–1.3e-4 apart and gradients up to 14 % apart in some layer, so 1e-4 would test
/// rounding, not the operations, and the gradients are not compared here (the operations'
/// gradients are, in their unit tests, and ResNet10's whole network above).
#[test]
fn resnet50_training_outputs_equal_burns() {
    let _switch = SWITCH.lock().unwrap_or_else(|e| e.into_inner());
    let ad = Device::flex().autodiff();
    ad.seed(12);
    let net = HopeNetConfig::with_depth(ResNetDepth::ResNet50).init(&ad);
    let images = Tensor::<4>::random([4, 3, 64, 64], Distribution::Default, &ad);
    let outputs = |own: bool| {
        set_own_kernels(own);
        let out = net.forward(images.clone());
        set_own_kernels(true);
        [
            out.points2d_init.flatten::<1>(0, 2),
            out.points2d.flatten(0, 2),
            out.points3d.flatten(0, 2),
        ]
        .map(|t| t.into_data().try_to_vec::<f32>().unwrap())
    };
    let (ours, burns) = (outputs(true), outputs(false));
    for (name, (a, b)) in ["initial 2D", "refined 2D", "3D"]
        .iter()
        .zip(ours.iter().zip(&burns))
    {
        let r = rel(a, b);
        assert!(r < 1e-3, "{name}: {r:e} relative");
    }
}
