//! Times HOPE-Net-ResNet10 training steps as hope-train's end-to-end stage runs them (forward,
//! the three-part loss, backward, fused Adam) on random images, and prints the median and the
//! fastest: `cargo run -p hope-model --example train_step -- [BATCH 64] [SIDE 56] [STEPS 20]`
//! (the demo's batch and image side by default). A quick probe in the test profile, for
//! comparing two builds on one host; `cargo bench -p hope-model --bench model` is the
//! benchmark.

use std::time::Instant;

#[path = "../benches/common/end_to_end_step.rs"]
mod end_to_end_step;
use end_to_end_step::EndToEndStep;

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
    let mut step = EndToEndStep::new(batch, side);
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
