//! Criterion benchmarks of the forward passes on Burn's flex CPU backend: GraphUNet at batch 1
//! and 512 (and its forward + backward at batch 64), HOPE-Net (ResNet10) at batch 1 with and
//! without BatchNorm folded into the convolutions; both networks also in the plain-Rust
//! inference engine (`hope_model::inference`), HOPE-Net at batch 1 and 16 and with its ResNet50
//! encoder (the official model). The training steps are hope-train's benches (`cargo bench -p
//! hope-train --bench train_step`); `cargo xtask bench model` times the rows beside PyTorch in
//! one run.

use std::time::Duration;

use burn::nn::loss::{MseLoss, Reduction};
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::Distribution;
use criterion::{criterion_group, criterion_main, Criterion};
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
    // the heap for the next call.
    hope_kernels::alloc::reuse_freed_memory();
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
    let x = Tensor::<3>::random([64, 29, 2], Distribution::Default, &ad);
    let y = Tensor::<3>::random([64, 29, 3], Distribution::Default, &ad);
    c.bench_function("graphunet_forward_backward_b64", |b| {
        b.iter(|| {
            let loss = MseLoss::new().forward(net.forward(x.clone()), y.clone(), Reduction::Mean);
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            std::hint::black_box(grads);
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

criterion_group!(benches, graph_unet, hopenet);
criterion_main!(benches);
