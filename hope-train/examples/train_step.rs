//! Times HOPE-Net-ResNet10 training steps as hope-train's end-to-end stage runs them
//! ([`hope_train::step::EndToEndStep`]: forward, the three-part loss, backward, fused Adam) on
//! random images, and prints the median and the fastest:
//! `cargo run -p hope-train --example train_step -- [BATCH 64] [SIDE 56] [STEPS 20]` (the demo's
//! batch and image side by default). A quick probe in the test profile, for comparing two builds
//! on one host; `cargo bench -p hope-train --bench train_step` is the benchmark.

use std::time::Instant;

use hope_model::resnet::ResNetDepth;
use hope_train::step::EndToEndStep;

fn main() {
    hope_train::memory::reuse_freed_memory();
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, default: usize| {
        args.get(i).map_or(default, |s| {
            s.parse()
                .unwrap_or_else(|_| panic!("argument {i}: a count, not {s:?}"))
        })
    };
    let (batch, side, steps) = (arg(1, 64), arg(2, 56), arg(3, 20).max(1));
    let mut step = EndToEndStep::new(ResNetDepth::ResNet10, batch, side);
    let mut times: Vec<f64> = (0..steps)
        .map(|_| {
            let t = Instant::now();
            step.run();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    println!(
        "b{batch} {side}² px: median {:.1} ms, fastest {:.1} ms, {steps} steps",
        times[steps / 2],
        times[0]
    );
}
