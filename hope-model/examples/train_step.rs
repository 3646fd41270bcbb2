//! Times HOPE-Net-ResNet10 training steps as hope-train's end-to-end stage runs them (forward,
//! the three-part loss, backward, fused Adam) on random images, and prints the median and the
//! fastest: `cargo run -p hope-model --example train_step -- [BATCH 64] [SIDE 56] [STEPS 20]`
//! (the demo's batch and image side by default). A quick probe in the test profile, for
//! comparing two builds on one host; `cargo bench -p hope-model --bench model` is the
//! benchmark.

use burn::nn::loss::{MseLoss, Reduction};
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::Distribution;
use hope_model::fused_adam::FusedAdam;
use hope_model::hopenet::HopeNetConfig;
use hope_model::resnet::ResNetDepth;
use std::time::Instant;

fn main() {
    hope_model::memory::reuse_freed_memory();
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, default: usize| {
        args.get(i).map_or(default, |s| {
            s.parse()
                .unwrap_or_else(|_| panic!("argument {i}: a count, not {s:?}"))
        })
    };
    let (batch, side, steps) = (arg(1, 64), arg(2, 56), arg(3, 20).max(1));
    let ad = Device::flex().autodiff();
    ad.seed(3);
    let mut net = Some(HopeNetConfig::with_depth(ResNetDepth::ResNet10).init(&ad));
    let images = Tensor::<4>::random([batch, 3, side, side], Distribution::Default, &ad);
    let y2 = Tensor::<3>::random([batch, 29, 2], Distribution::Default, &ad);
    let y3 = Tensor::<3>::random([batch, 29, 3], Distribution::Default, &ad);
    let mut opt = FusedAdam::new(0.9, 0.999, 1e-8, 0.0).init();
    let mut times = Vec::new();
    for _ in 0..steps {
        let t = Instant::now();
        let n = net.take().unwrap();
        let out = n.forward(images.clone());
        let mse = MseLoss::new();
        let loss = mse.forward(out.points2d_init, y2.clone(), Reduction::Mean)
            + mse.forward(out.points2d, y2.clone(), Reduction::Mean)
            + mse.forward(out.points3d, y3.clone(), Reduction::Mean);
        let grads = GradientsParams::from_grads(loss.backward(), &n);
        let n = opt.step(1e-3, n, grads);
        std::hint::black_box(n.graphunet.a_0.val().into_data());
        net = Some(n);
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!(
        "b{batch} {side}² px: median {:.1} ms, fastest {:.1} ms, {steps} steps",
        times[steps / 2],
        times[0]
    );
}
