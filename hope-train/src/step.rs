//! One optimizer step, the one code path every training step takes: the stage's loss terms,
//! backward, the optimizer's update ([`descend`]); and the end-to-end stage's step on fixed
//! data ([`EndToEndStep`]), which the benchmarks and `cargo xtask bench model` time.

use hope_model::burn::module::Module;
use hope_model::burn::optim::{GradientsParams, ModuleOptimizer};
use hope_model::burn::prelude::*;
use hope_model::burn::tensor::Distribution;
use hope_model::hopenet::{HopeNet, HopeNetConfig};
use hope_model::resnet::ResNetDepth;

use crate::config::{AdamSettings, LossWeights};
use crate::loss::{TermValues, Terms};

/// The gradients of `loss` with respect to `model`'s parameters and one update of `optimizer` at
/// rate `lr`. Parts outside the loss's graph (frozen ones) get no gradient, so the optimizer
/// leaves them as they are.
pub fn descend<M: Module>(
    model: M,
    loss: Tensor<1>,
    optimizer: &mut ModuleOptimizer,
    lr: f64,
) -> M {
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    optimizer.step(lr, model, grads)
}

/// The end-to-end stage's loss terms of `net` on `images` against the labels (all three).
///
/// # Shapes
/// - `images`: `[B, 3, S, S]`, `gt2d`: `[B, 29, 2]`, `gt3d`: `[B, 29, 3]`
pub fn end_to_end_terms(
    net: &HopeNet,
    images: Tensor<4>,
    gt2d: Tensor<3>,
    gt3d: Tensor<3>,
) -> Terms {
    Terms::end_to_end(net.forward(images), gt2d, gt3d)
}

/// The end-to-end stage's step (forward, the three-part loss, backward, Adam) on a fixed batch
/// of random images and labels, repeated: what the speed rows and the benches time.
pub struct EndToEndStep {
    /// Moved into each step and back, as [`crate::train`] does (a clone would share the
    /// weights, which the optimizer would then copy).
    net: Option<HopeNet>,
    optimizer: ModuleOptimizer,
    images: Tensor<4>,
    gt2d: Tensor<3>,
    gt3d: Tensor<3>,
    weights: LossWeights,
}

impl EndToEndStep {
    /// HOPE-Net with the `depth` encoder (seed 3) on flex with autodiff, `batch` random images
    /// of `side`² px and random labels, the official Adam and loss weights 1, 1, 1.
    pub fn new(depth: ResNetDepth, batch: usize, side: usize) -> Self {
        let device = Device::flex().autodiff();
        device.seed(3);
        let points = hope_model::adjacency::NUM_NODES;
        Self {
            net: Some(HopeNetConfig::with_depth(depth).init(&device)),
            optimizer: AdamSettings::new(1e-3).init(),
            images: Tensor::random([batch, 3, side, side], Distribution::Default, &device),
            gt2d: Tensor::random([batch, points, 2], Distribution::Default, &device),
            gt3d: Tensor::random([batch, points, 3], Distribution::Default, &device),
            weights: LossWeights::new(1.0, 1.0, 1.0),
        }
    }

    /// One step at rate 1e-3; returns once the updated weights are computed, with the loss
    /// terms' values.
    pub fn run(&mut self) -> TermValues {
        let net = self.net.take().expect("held between steps");
        let terms = end_to_end_terms(
            &net,
            self.images.clone(),
            self.gt2d.clone(),
            self.gt3d.clone(),
        );
        let (loss, values) = terms.weighted(&self.weights);
        let net = descend(net, loss, &mut self.optimizer, 1e-3);
        // Reading a weight forces the computation to finish.
        std::hint::black_box(net.graphunet.a_0.val().into_data());
        self.net = Some(net);
        values
    }
}
