//! One HOPE-Net-ResNet10 training step as hope-train's end-to-end stage runs it (forward, the
//! three-part loss, backward, fused Adam; convolutions through `hope_model::conv_train`) on
//! random images and labels: what `benches/model.rs` and `examples/train_step.rs` time.
//! Included by both with `#[path]` (Cargo builds no target from this folder).

use burn::nn::loss::{MseLoss, Reduction};
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::Distribution;
use hope_model::fused_adam::FusedAdam;
use hope_model::hopenet::{HopeNet, HopeNetConfig};
use hope_model::resnet::ResNetDepth;

/// The network, a batch and the optimizer, held between steps.
pub struct EndToEndStep {
    /// Moved into each step and back, as hope-train does.
    net: Option<HopeNet>,
    images: Tensor<4>,
    y2: Tensor<3>,
    y3: Tensor<3>,
    opt: ModuleOptimizer,
}

impl EndToEndStep {
    /// HOPE-Net-ResNet10 (seed 3) and `batch` random images of `side`² px with random labels.
    pub fn new(batch: usize, side: usize) -> Self {
        let ad = Device::flex().autodiff();
        ad.seed(3);
        Self {
            net: Some(HopeNetConfig::with_depth(ResNetDepth::ResNet10).init(&ad)),
            images: Tensor::random([batch, 3, side, side], Distribution::Default, &ad),
            y2: Tensor::random([batch, 29, 2], Distribution::Default, &ad),
            y3: Tensor::random([batch, 29, 3], Distribution::Default, &ad),
            // hope-train's optimizer: Burn's Adam, fused.
            opt: FusedAdam::new(0.9, 0.999, 1e-8, 0.0).init(),
        }
    }

    /// One step at rate 1e-3; returns once the updated weights are computed.
    pub fn run(&mut self) {
        let n = self.net.take().expect("held between steps");
        let out = n.forward(self.images.clone());
        let mse = MseLoss::new();
        let loss = mse.forward(out.points2d_init, self.y2.clone(), Reduction::Mean)
            + mse.forward(out.points2d, self.y2.clone(), Reduction::Mean)
            + mse.forward(out.points3d, self.y3.clone(), Reduction::Mean);
        let grads = GradientsParams::from_grads(loss.backward(), &n);
        let n = self.opt.step(1e-3, n, grads);
        // Reading a weight forces the computation to finish.
        std::hint::black_box(n.graphunet.a_0.val().into_data());
        self.net = Some(n);
    }
}
