//! The input pipeline alone (1920×1080 JPEG → 224×224 network input, decoded in parallel;
//! frames/s), with a cold and a warm frame cache and from a packed split file (the per-frame
//! cache's same bytes in one file: `hope_train::packed`), and one HOPE-Net-ResNet10 training epoch as
//! `hope_train::train` runs it (32 frames, batch 8, 224², end to end, images from the cache).
//!
//! `cargo bench -p hope-train --bench pipeline`

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use hope_model::resnet::ResNetDepth;
use hope_train::pipeline::{FrameCache, ImageSource};
use hope_train::{train, ModelKind, Overrides, Preset, Stage, StageSelection, TrainOptions};

/// Frames decoded per iteration of the pipeline benchmarks.
const FRAMES: usize = hope_train::speed::PIPELINE_FRAMES;

fn bench(c: &mut Criterion) {
    // Before any thread starts, as `cargo xtask` runs: freed buffers stay in the heap.
    hope_train::memory::reuse_freed_memory();
    let dir = std::env::temp_dir().join(format!("hope-train-bench-{}", std::process::id()));
    let paths = hope_train::speed::textured_jpegs(&dir.join("frames"), FRAMES).unwrap();
    let rows: Vec<usize> = (0..FRAMES).collect();

    let mut g = c.benchmark_group("pipeline");
    g.throughput(Throughput::Elements(FRAMES as u64));
    g.sample_size(10);
    let uncached = ImageSource::new(paths.clone(), 224, None);
    g.bench_function("jpeg1080_to_224_decode", |b| {
        b.iter(|| uncached.batch(&rows).unwrap())
    });
    let cache = FrameCache::new(dir.join("cache")).unwrap();
    let cached = ImageSource::new(paths.clone(), 224, Some(cache));
    cached.batch(&rows).unwrap();
    g.bench_function("jpeg1080_to_224_cached", |b| {
        b.iter(|| cached.batch(&rows).unwrap())
    });
    let packed = hope_train::packed::PackedFrames::open_or_build(
        &dir.join("packed"),
        &paths,
        224,
        hope_data::frame::JpegDecode::Exact,
        |_, _| {},
    )
    .unwrap();
    let from_pack = ImageSource::new(paths.clone(), 224, None)
        .with_packed(std::sync::Arc::new(packed))
        .unwrap();
    assert_eq!(
        from_pack.batch(&rows).unwrap(),
        cached.batch(&rows).unwrap()
    );
    g.bench_function("jpeg1080_to_224_packed", |b| {
        b.iter(|| from_pack.batch(&rows).unwrap())
    });
    g.finish();

    // One training epoch: a HOPE `.npy` folder listing the JPEGs twice (32 frames).
    let data = dir.join("npy");
    let names: Vec<String> = (0..2 * FRAMES)
        .map(|i| paths[i % FRAMES].display().to_string())
        .collect();
    let p2: Vec<f64> = (0..names.len() * 58).map(|i| (i % 1000) as f64).collect();
    let p3: Vec<f64> = (0..names.len() * 87).map(|i| (i % 300) as f64).collect();
    for split in ["train", "val"] {
        let n = if split == "train" { names.len() } else { 0 };
        hope_data::npy::write_split(
            &data,
            split,
            &names[..n],
            &p2[..n * 58],
            &p3[..n * 87],
            [false; 2],
        )
        .unwrap();
    }
    let config = Preset::Paper
        .config(
            ModelKind::HopeNet.config(ResNetDepth::ResNet10),
            StageSelection::One(Stage::EndToEnd),
        )
        .unwrap()
        .with_overrides(&Overrides {
            epochs: Some(1),
            batch: Some(8),
            ..Default::default()
        })
        .unwrap();
    let cache_dir = dir.join("train-cache");
    let mut g = c.benchmark_group("train");
    g.sample_size(10);
    g.throughput(Throughput::Elements(names.len() as u64));
    let mut run = 0;
    g.bench_function("hopenet_resnet10_epoch_32frames_b8", |b| {
        b.iter_batched(
            || {
                run += 1;
                let out = dir.join(format!("run{run}"));
                let _ = std::fs::remove_dir_all(&out);
                TrainOptions {
                    data: data.clone(),
                    out,
                    cache: Some(cache_dir.clone()),
                    ..Default::default()
                }
            },
            |options| train(&config, &options).unwrap(),
            BatchSize::PerIteration,
        )
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
