//! Annotation export on a generated FPHA-like tree of ~20,000 frames (216 sequences of 93
//! frames, like FPHA's object subset): listing, parsing, posing, projection and `.npy` writing;
//! no image decoding. Criterion reports frames per second (elements/s).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hope_data::fpha::synth::{write_tree, SynthConfig};
use hope_data::fpha::{prepare, Index, PrepareOptions};
use hope_data::Export;
use hope_geom::ObbMethod;

fn export(c: &mut Criterion) {
    let root = std::env::temp_dir().join(format!("hope-bench-fpha-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let report = write_tree(&root.join("tree"), &SynthConfig::fpha_like(93)).unwrap();
    let mut group = c.benchmark_group("fpha export");
    group.sample_size(10);
    group.throughput(Throughput::Elements(report.frames as u64));
    for obb in [ObbMethod::Pca, ObbMethod::MinVolume] {
        group.bench_function(format!("{} frames, {obb}", report.frames), |b| {
            b.iter(|| {
                let index = Index::build(&root.join("tree")).unwrap();
                let prepared = prepare(
                    &index,
                    &PrepareOptions {
                        obb,
                        ..Default::default()
                    },
                    |_| {},
                )
                .unwrap();
                prepared.write_npy(&root.join("out")).unwrap();
                prepared.frames()
            })
        });
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group!(benches, export);
criterion_main!(benches);
