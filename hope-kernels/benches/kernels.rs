//! Each convolution path on HOPE-Net-ResNet10's layer shapes at the demo's training size (56² px,
//! batch 64) and the paper's (224², batch 8): the forward, the input and the weight gradient.

use criterion::{criterion_group, criterion_main, Criterion};
use hope_kernels::conv::{Conv2dPlan, Conv2dShape};

fn values(len: usize) -> Vec<f32> {
    (0..len)
        .map(|i| ((i * 7919) % 2001) as f32 / 1000.0 - 1.0)
        .collect()
}

fn conv_paths(c: &mut Criterion) {
    hope_kernels::alloc::reuse_freed_memory();
    let mut group = c.benchmark_group("conv");
    group.sample_size(10);
    // (label, n, c, h, co, k, stride, pad)
    for (label, n, ci, h, co, k, s, p) in [
        ("stem_b8_224", 8, 3, 224, 64, 7, 2, 3),
        ("layer1_b8_224", 8, 64, 56, 64, 3, 1, 1),
        ("layer3_b64_56", 64, 256, 4, 256, 3, 1, 1),
        ("layer4_b64_56", 64, 512, 2, 512, 3, 1, 1),
        ("layer4_down_b64_56", 64, 256, 4, 512, 3, 2, 1),
    ] {
        let shape = Conv2dShape {
            n,
            c: ci,
            h,
            w: h,
            co,
            k,
            stride: s,
            pad: p,
        };
        let plan = Conv2dPlan::new(shape).expect("a valid layer");
        let [ho, wo] = shape.output().expect("a valid layer");
        let x = values(n * ci * h * h);
        let w = values(co * ci * k * k);
        let dy = values(n * co * ho * wo);
        let path = format!("{:?}", plan.path());
        group.bench_function(format!("{label}/{path}/forward"), |b| {
            b.iter(|| plan.forward(&x, &w))
        });
        group.bench_function(format!("{label}/{path}/input_grad"), |b| {
            b.iter(|| plan.input_grad(&w, &dy))
        });
        group.bench_function(format!("{label}/{path}/weight_grad"), |b| {
            b.iter(|| plan.weight_grad(&x, &dy))
        });
    }
    group.finish();
}

criterion_group!(benches, conv_paths);
criterion_main!(benches);
