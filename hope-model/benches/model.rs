//! Criterion benchmarks for the shapes on Burn's flex CPU backend: GraphUNet forward at
//! batch 1 and 512, one Adam training step at batch 64, HOPE-Net (ResNet10) forward at batch 1
//! with and without BatchNorm folded into the convolutions, and one HOPE-Net (ResNet10) training
//! step at batch 8, 224², at the demo's batch 64, 56², and at batch 32, 64². Both networks are
//! also timed in the plain-Rust inference engines (`hope_model::inference`), HOPE-Net at batch 1
//! and 16 and with its ResNet50 encoder (the official model). `cargo xtask bench model` times the
//! same rows beside PyTorch in one run.

use std::time::Duration;

#[path = "common/end_to_end_step.rs"]
mod end_to_end_step;
use end_to_end_step::EndToEndStep;

use burn::nn::loss::{MseLoss, Reduction};
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::Distribution;
use criterion::{criterion_group, criterion_main, Criterion};
use hope_model::fused_adam::FusedAdam;
use hope_model::graph_unet::GraphUNetConfig;
use hope_model::hopenet::HopeNetConfig;
use hope_model::inference::{GraphUNetInference, HopeNetInference};
use hope_model::resnet::ResNetDepth;

fn sync<const D: usize>(t: Tensor<D>) {
    // Reading the data forces the computation to finish.
    std::hint::black_box(t.into_data());
}

fn graph_unet(c: &mut Criterion) {
    // The first bench, before any thread starts; as `cargo xtask` runs: freed buffers stay in
    // the heap for the next step.
    hope_model::memory::reuse_freed_memory();
    let dev = Device::flex();
    dev.seed(1);
    let net = GraphUNetConfig::new().init(&dev);
    for batch in [1usize, 512] {
        let x = Tensor::<3>::random([batch, 29, 2], Distribution::Default, &dev);
        c.bench_function(&format!("graphunet_forward_b{batch}"), |b| {
            b.iter(|| sync(net.forward(x.clone())))
        });
        let engine = GraphUNetInference::new(&net).unwrap();
        let xs = x.clone().into_data().try_to_vec::<f32>().unwrap();
        c.bench_function(&format!("graphunet_inference_engine_b{batch}"), |b| {
            b.iter(|| std::hint::black_box(engine.forward(&xs)))
        });
    }

    let ad = Device::flex().autodiff();
    ad.seed(1);
    let net = GraphUNetConfig::new().init(&ad);
    // hope-train's optimizer: Burn's Adam, fused.
    let mut opt = FusedAdam::new(0.9, 0.999, 1e-8, 0.0).init();
    let x = Tensor::<3>::random([64, 29, 2], Distribution::Default, &ad);
    let y = Tensor::<3>::random([64, 29, 3], Distribution::Default, &ad);
    c.bench_function("graphunet_forward_backward_b64", |b| {
        b.iter(|| {
            let loss = MseLoss::new().forward(net.forward(x.clone()), y.clone(), Reduction::Mean);
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            std::hint::black_box(grads);
        })
    });
    // The network is moved into the step, as hope-train does (a clone would share the weights,
    // which the optimizer would then copy).
    let mut net = Some(net);
    c.bench_function("graphunet_train_step_adam_b64", |b| {
        b.iter(|| {
            let n = net.take().expect("held between steps");
            let loss = MseLoss::new().forward(n.forward(x.clone()), y.clone(), Reduction::Mean);
            let grads = GradientsParams::from_grads(loss.backward(), &n);
            let n = opt.step(1e-3, n, grads);
            sync(n.a_0.val());
            net = Some(n);
        })
    });
}

fn hopenet(c: &mut Criterion) {
    let dev = Device::flex();
    dev.seed(2);
    let net = HopeNetConfig::with_depth(ResNetDepth::ResNet10).init(&dev);
    let images = Tensor::<4>::random([1, 3, 224, 224], Distribution::Default, &dev);
    let mut g = c.benchmark_group("hopenet_resnet10");
    g.sample_size(30).measurement_time(Duration::from_secs(8));
    g.bench_function("forward_b1", |b| {
        b.iter(|| sync(net.forward(images.clone()).points3d))
    });
    let engine = HopeNetInference::new(&net).unwrap();
    let pixels = images.clone().into_data().try_to_vec::<f32>().unwrap();
    g.bench_function("inference_engine_b1", |b| {
        b.iter(|| std::hint::black_box(engine.forward(&pixels, 224, 224)))
    });
    let batch16 = Tensor::<4>::random([16, 3, 224, 224], Distribution::Default, &dev);
    let pixels16 = batch16.into_data().try_to_vec::<f32>().unwrap();
    g.bench_function("inference_engine_b16", |b| {
        b.iter(|| std::hint::black_box(engine.forward(&pixels16, 224, 224)))
    });
    let folded = net.fold_batch_norm();
    g.bench_function("forward_b1_folded_bn", |b| {
        b.iter(|| sync(folded.forward(images.clone()).points3d))
    });

    // One training step as hope-train's end-to-end stage runs it: forward, the three-part loss,
    // backward, Adam (convolutions through `hope_model::conv_train`), at the batch 8,
    // 224², at the demo's batch 64, 56² (`cargo xtask demo`'s end-to-end stage), and at batch
    // 32, 64² (its encoder stage before Session 24; the row earlier measurements cite).
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    train_step(&mut g, 8, 224, "train_step_b8");
    train_step(&mut g, 64, 56, "train_step_b64_56px");
    train_step(&mut g, 32, 64, "train_step_b32_64px");
    g.finish();

    // The official model: HOPE-Net with its ResNet50 encoder.
    let net = HopeNetConfig::with_depth(ResNetDepth::ResNet50).init(&dev);
    let engine = HopeNetInference::new(&net).unwrap();
    let mut g = c.benchmark_group("hopenet_resnet50");
    g.sample_size(20).measurement_time(Duration::from_secs(8));
    g.bench_function("inference_engine_b1", |b| {
        b.iter(|| std::hint::black_box(engine.forward(&pixels, 224, 224)))
    });
    g.finish();
}

/// Times one HOPE-Net-ResNet10 training step on `batch` random images of `side`² px as `name`,
/// and the same step on Burn's own conv2d as `{name}_burn_conv` (the baseline, in the same run).
fn train_step(
    g: &mut criterion::BenchmarkGroup<criterion::measurement::WallTime>,
    batch: usize,
    side: usize,
    name: &str,
) {
    for (id, own) in [
        (name.to_string(), true),
        (format!("{name}_burn_conv"), false),
    ] {
        hope_model::conv_train::set_own_path(own);
        // A fresh network, batch and optimizer (seed 3) for each.
        let mut step = EndToEndStep::new(batch, side);
        g.bench_function(&id, |b| b.iter(|| step.run()));
    }
    hope_model::conv_train::set_own_path(true);
}

criterion_group!(benches, graph_unet, hopenet);
criterion_main!(benches);
