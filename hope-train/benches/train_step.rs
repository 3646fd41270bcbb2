//! Criterion benchmarks of training steps as hope-train runs them (`hope_train::step`): the
//! Graph U-Net's Adam step at batch 64, and HOPE-Net-ResNet10's end-to-end step (forward, the
//! three-part loss, backward, fused Adam) at batch 8, 224², at the demo's batch 64, 56², and at
//! batch 32, 64², each beside the same step on Burn's own convolutions, norms and pools
//! (`hope_model::ops::set_own_kernels(false)`) in the same run.

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use hope_model::burn::prelude::*;
use hope_model::burn::tensor::Distribution;
use hope_model::graph_unet::GraphUNetConfig;
use hope_model::resnet::ResNetDepth;
use hope_train::config::AdamSettings;
use hope_train::loss::mse;
use hope_train::step::{descend, EndToEndStep};

fn graph_unet(c: &mut Criterion) {
    // The first bench, before any thread starts; as `cargo xtask` runs: freed buffers stay in
    // the heap for the next step.
    hope_train::memory::reuse_freed_memory();
    let ad = Device::flex().autodiff();
    ad.seed(1);
    // Moved into each step, as hope-train does (a clone would share the weights, which the
    // optimizer would then copy).
    let mut net = Some(GraphUNetConfig::new().init(&ad));
    let mut opt = AdamSettings::new(1e-3).init();
    let x = Tensor::<3>::random([64, 29, 2], Distribution::Default, &ad);
    let y = Tensor::<3>::random([64, 29, 3], Distribution::Default, &ad);
    c.bench_function("graphunet_train_step_adam_b64", |b| {
        b.iter(|| {
            let n = net.take().expect("held between steps");
            let loss = mse(n.forward(x.clone()), y.clone());
            let n = descend(n, loss, &mut opt, 1e-3);
            std::hint::black_box(n.a_0.val().into_data());
            net = Some(n);
        })
    });
}

fn hopenet(c: &mut Criterion) {
    let mut g = c.benchmark_group("hopenet_resnet10");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for (batch, side, name) in [
        (8, 224, "train_step_b8"),
        (64, 56, "train_step_b64_56px"),
        (32, 64, "train_step_b32_64px"),
    ] {
        for (id, own) in [
            (name.to_string(), true),
            (format!("{name}_burn_conv"), false),
        ] {
            hope_model::ops::set_own_kernels(own);
            // A fresh network, batch and optimizer (seed 3) for each.
            let mut step = EndToEndStep::new(ResNetDepth::ResNet10, batch, side);
            g.bench_function(&id, |b| b.iter(|| step.run()));
        }
        hope_model::ops::set_own_kernels(true);
    }
    g.finish();
}

criterion_group!(benches, graph_unet, hopenet);
criterion_main!(benches);
