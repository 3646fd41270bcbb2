//! Criterion benchmarks: bounding boxes of a 10,000-vertex model; posing + projecting 1,000,000
//! points into the FPHA colour camera.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use hope_geom::nalgebra::{Point3, Vector3};
use hope_geom::obb::{min_volume, pca, trimesh_oriented};
use hope_geom::{Camera, RigidTransform};

/// A bottle-like surface in mm: 100 rings × 100 segments, a neck, small deterministic jitter,
/// tilted so no box axis is aligned with the model axes.
fn bottle(rings: usize, segments: usize) -> Vec<Point3<f64>> {
    let tilt = RigidTransform::from_axis_angle(&[0.3, -0.2, 0.5], &[3], Vector3::zeros()).unwrap();
    let mut pts = Vec::with_capacity(rings * segments);
    for r in 0..rings {
        let h = r as f64 / (rings - 1) as f64;
        let radius = if h < 0.7 {
            35.0
        } else {
            35.0 - 20.0 * ((h - 0.7) / 0.3).sqrt()
        };
        for s in 0..segments {
            let a = s as f64 / segments as f64 * std::f64::consts::TAU;
            let jitter = 0.2 * ((r * 31 + s * 17) as f64).sin();
            pts.push(tilt.apply(&Point3::new(
                (radius + jitter) * a.cos() * 1.2,
                (radius + jitter) * a.sin(),
                h * 200.0,
            )));
        }
    }
    pts
}

fn boxes(c: &mut Criterion) {
    let model = bottle(100, 100);
    assert_eq!(model.len(), 10_000);
    c.bench_function("min_volume 10k vertices", |b| {
        b.iter(|| min_volume(&model).unwrap())
    });
    c.bench_function("trimesh_oriented 10k vertices", |b| {
        b.iter(|| trimesh_oriented(&model).unwrap())
    });
    c.bench_function("pca 10k vertices", |b| b.iter(|| pca(&model).unwrap()));
}

fn pose_and_project(c: &mut Criterion) {
    let points: Vec<Point3<f64>> = (0..1_000_000)
        .map(|i| {
            let t = i as f64;
            Point3::new(
                (t * 0.001).sin() * 80.0,
                (t * 0.0007).cos() * 80.0,
                (t * 0.0003).sin() * 50.0,
            )
        })
        .collect();
    let pose =
        RigidTransform::from_axis_angle(&[0.1, 0.2, 0.3], &[3], Vector3::new(20.0, -10.0, 400.0))
            .unwrap();
    let camera = Camera::fpha_color();
    let mut group = c.benchmark_group("pose + project");
    group.sample_size(20);
    group.bench_function("1M points", |b| {
        b.iter_batched_ref(
            || points.clone(),
            |pts| {
                pose.apply_points_in_place(pts);
                camera.project_world(pts).unwrap()
            },
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(benches, boxes, pose_and_project);
criterion_main!(benches);
