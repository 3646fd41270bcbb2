//! Decoding 10,000 HO-3D-sized meta pickles (~2.5 KB each, protocol 2, as our writer and numpy
//! write them) from memory, one core. Criterion reports files per second (elements/s).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hope_data::ho3d::meta::Meta;
use hope_data::ho3d::synth::{write_tree, Ho3dSynthConfig};
use hope_data::pickle::from_slice;

const FILES: usize = 10_000;

fn decode(c: &mut Criterion) {
    let root = std::env::temp_dir().join(format!("hope-bench-pickle-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let config = Ho3dSynthConfig {
        frames: 50,
        quirks: false,
        ..Ho3dSynthConfig::tiny()
    };
    write_tree(&root, &config).unwrap();
    let metas: Vec<Vec<u8>> = std::fs::read_dir(root.join("train/ABF10/meta"))
        .unwrap()
        .map(|e| std::fs::read(e.unwrap().path()).unwrap())
        .collect();
    let files: Vec<&Vec<u8>> = (0..FILES).map(|i| &metas[i % metas.len()]).collect();
    let mean = files.iter().map(|f| f.len()).sum::<usize>() / FILES;
    let mut group = c.benchmark_group("pickle");
    group.throughput(Throughput::Elements(FILES as u64));
    group.bench_function(format!("decode {FILES} HO-3D metas (~{mean} B)"), |b| {
        b.iter(|| files.iter().map(|f| from_slice(f).unwrap()).count())
    });
    group.bench_function(format!("decode + read fields, {FILES} metas"), |b| {
        b.iter(|| {
            files
                .iter()
                .map(|f| Meta::from_value(&from_slice(f).unwrap()).unwrap())
                .count()
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group!(benches, decode);
criterion_main!(benches);
