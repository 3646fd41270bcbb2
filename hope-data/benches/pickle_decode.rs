//! Decoding 10,000 HO-3D-sized meta pickles from memory, one core: the HO-3D meta dict written
//! by real Python + numpy 1.x at protocol 2 (as HO-3D's files are; committed fixture, ~2.1 KB),
//! and our writer's synthetic metas (~3 KB). Criterion reports files per second (elements/s).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hope_data::ho3d::meta::Meta;
use hope_data::ho3d::synth::{write_tree, SynthConfig};
use hope_data::pickle::from_slice;

const FILES: usize = 10_000;

fn decode(c: &mut Criterion) {
    let root = std::env::temp_dir().join(format!("hope-bench-pickle-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let config = SynthConfig {
        frames: 50,
        quirks: false,
        ..SynthConfig::tiny()
    };
    write_tree(&root, &config).unwrap();
    let metas: Vec<Vec<u8>> = std::fs::read_dir(root.join("train/ABF10/meta"))
        .unwrap()
        .map(|e| std::fs::read(e.unwrap().path()).unwrap())
        .collect();
    let files: Vec<&Vec<u8>> = (0..FILES).map(|i| &metas[i % metas.len()]).collect();
    let mean = files.iter().map(|f| f.len()).sum::<usize>() / FILES;
    let real = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/pickle/ho3d_meta_np1_p2.pkl"
    ))
    .unwrap();
    let mut group = c.benchmark_group("pickle");
    group.throughput(Throughput::Elements(FILES as u64));
    group.bench_function(
        format!(
            "decode {FILES} numpy-written HO-3D metas ({} B)",
            real.len()
        ),
        |b| {
            b.iter(|| {
                for _ in 0..FILES {
                    std::hint::black_box(from_slice(std::hint::black_box(&real)).unwrap());
                }
            })
        },
    );
    group.bench_function(
        format!("decode {FILES} synthetic HO-3D metas (~{mean} B)"),
        |b| {
            b.iter(|| {
                for f in &files {
                    std::hint::black_box(from_slice(f).unwrap());
                }
            })
        },
    );
    group.bench_function(format!("decode + read fields, {FILES} metas"), |b| {
        b.iter(|| {
            for f in &files {
                std::hint::black_box(Meta::from_value(&from_slice(f).unwrap()).unwrap());
            }
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group!(benches, decode);
criterion_main!(benches);
