//! The renderer at the FPHA colour camera's 1920×1080: one frame's parts on one thread (background,
//! meshes, JPEG encoding), and a whole rendered tree written on every core, in frames per second
//! (elements/s). The target (issue #12) is ≥ 40 frames/s for the tree on this 2-core machine.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hope_data::fpha::index::COLOR_SIZE;
use hope_data::fpha::synth::{object_model, write_tree, SynthConfig, SynthImages};
use hope_data::render::{
    encode_jpeg, frame_scene, hand_joints, object_color, object_in_hand, GraspPose, PosedObject,
    RenderCamera, SequenceLook, SubjectLook,
};
use hope_data::rng::SynthRng;
use hope_geom::camera::FPHA_COLOR_INTRINSICS;

fn render(c: &mut Criterion) {
    let camera = RenderCamera::scaled(&FPHA_COLOR_INTRINSICS, COLOR_SIZE, COLOR_SIZE);
    let mut rng = SynthRng::new(1, &[]);
    let pose = GraspPose::sample(&mut rng);
    let joints = hand_joints(&pose, &hope_data::render::bone_lengths(1, &mut rng));
    let model = object_model("juice_bottle").0;
    let to_camera = pose
        .hand_to_camera()
        .compose(&object_in_hand(&model, &mut rng));
    let subject = SubjectLook::of_subject(1, 1);
    let mut group = c.benchmark_group("render 1920x1080");
    group.throughput(Throughput::Elements(1));
    group.sample_size(20);
    // One look of each background kind, no blur or noise; then the same with both.
    let mut looks = Vec::new();
    let mut seed = 0;
    while looks.len() < 3 {
        let look = SequenceLook::sample(&mut SynthRng::new(seed, &[]), COLOR_SIZE);
        let kind = std::mem::discriminant(&look.background);
        if !looks.iter().any(|(k, _)| *k == kind) {
            looks.push((kind, look));
        }
        seed += 1;
    }
    for (k, (_, look)) in looks.iter().enumerate() {
        let clean = SequenceLook {
            blur: false,
            noise: 0.0,
            ..look.clone()
        };
        let name = ["a", "b", "c"][k];
        let scene = |look: &SequenceLook| {
            frame_scene(
                &subject,
                look,
                &joints,
                Some(PosedObject {
                    model_m: &model,
                    to_camera: &to_camera,
                    color: object_color("juice_bottle"),
                }),
                7,
            )
        };
        let s = scene(&clean);
        group.bench_function(format!("background {name}: draw"), |b| {
            b.iter(|| s.render(&camera))
        });
        group.bench_function(format!("background {name}: draw + jpeg"), |b| {
            b.iter(|| encode_jpeg(&s.render(&camera), 88).unwrap())
        });
        let noisy = scene(&SequenceLook {
            blur: true,
            noise: 4.0,
            ..look.clone()
        });
        group.bench_function(
            format!("background {name}: draw + blur + noise + jpeg"),
            |b| b.iter(|| encode_jpeg(&noisy.render(&camera), 88).unwrap()),
        );
    }
    group.finish();

    let root = std::env::temp_dir().join(format!("hope-bench-render-{}", std::process::id()));
    let config = SynthConfig {
        subjects: vec![1, 2],
        actions: vec!["open_juice_bottle".into(), "put_salt".into()],
        sequences: 2,
        frames: 20,
        images: SynthImages::Render,
        size: COLOR_SIZE,
        quirks: false,
        seed: 3,
    };
    let frames = (config.subjects.len() * config.actions.len()) as u64
        * u64::from(config.sequences * config.frames);
    let mut group = c.benchmark_group("rendered tree 1920x1080");
    group.sample_size(10);
    group.throughput(Throughput::Elements(frames));
    group.bench_function(format!("write_tree {frames} frames, all cores"), |b| {
        b.iter(|| {
            let _ = std::fs::remove_dir_all(&root);
            write_tree(&root, &config).unwrap()
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group!(benches, render);
criterion_main!(benches);
