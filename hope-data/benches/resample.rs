//! The network input's resize alone: a 1920×1080 RGB frame (FPHA's colour camera) to 224×224,
//! Pillow's bilinear resampling byte for byte ([`hope_data::resample`]); no JPEG decoding.
//! Criterion reports frames per second (elements/s).
//!
//! `cargo bench -p hope-data --bench resample`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hope_data::frame::NETWORK_IMAGE_SIZE;
use hope_data::resample::resize_bilinear;

/// FPHA's colour frames.
const FRAME: (usize, usize) = (1920, 1080);

fn resize(c: &mut Criterion) {
    let (w, h) = FRAME;
    // A texture with detail at every scale, as a camera frame has.
    let rgb: Vec<u8> = (0..w * h)
        .flat_map(|i| {
            let (x, y) = (i % w, i / w);
            let v = (x * 7 + y * 13) ^ (x * y / 97);
            [v as u8, (v >> 3) as u8, (x / 8 + y / 5) as u8]
        })
        .collect();
    let s = NETWORK_IMAGE_SIZE as usize;
    let mut group = c.benchmark_group("resample");
    group.throughput(Throughput::Elements(1));
    group.bench_function("rgb1080_to_224", |b| {
        b.iter(|| resize_bilinear(std::hint::black_box(&rgb), w, h, s, s))
    });
    group.finish();
}

criterion_group!(benches, resize);
criterion_main!(benches);
