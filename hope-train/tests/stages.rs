//! Each stage lowers its loss on a tiny generated split, and writes the run's files.

mod common;

use hope_model::resnet::ResNetDepth;
use hope_train::{train, ModelKind, Overrides, Preset, Stage, StageSelection, TrainOptions};

fn first_and_last_loss(metrics: &[hope_train::metrics::MetricsRow], stage: Stage) -> (f64, f64) {
    let rows: Vec<f64> = metrics
        .iter()
        .filter(|r| r.stage == stage.name())
        .map(|r| r.loss)
        .collect();
    (rows[0], *rows.last().unwrap())
}

#[test]
fn every_hopenet_stage_lowers_its_loss_and_the_run_writes_its_files() {
    let (_tmp, dir, data) = common::splits_dir("stages", [8, 2], true);
    let config = Preset::Paper
        .config(
            ModelKind::HopeNet.config(ResNetDepth::ResNet10),
            StageSelection::All,
        )
        .unwrap()
        .with_overrides(&Overrides {
            epochs: Some(6),
            batch: Some(4),
            image_size: Some(32),
            ..Default::default()
        })
        .unwrap();
    let run = dir.join("run");
    let summary = train(
        &config,
        &TrainOptions {
            data: data.clone(),
            out: run.clone(),
            image_root: Some(data.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(summary.finished);
    assert_eq!(summary.steps, 4 * 6 * 2);
    for stage in Stage::ALL {
        let (first, last) = first_and_last_loss(&summary.metrics, stage);
        assert!(
            last.is_finite() && last < first,
            "{stage}: loss {first} -> {last}"
        );
    }
    // Validation: the encoder stage measures the initial 2D, the graph stages the 3D.
    let enc = &summary.metrics[0];
    assert!(enc.val_init2d_px.is_some() && enc.val_mpjpe_mm.is_none());
    let last = summary.metrics.last().unwrap();
    assert!(last.val_2d_px.is_some() && last.val_mpjpe_mm.is_some());
    assert!(summary.best.is_some());
    for f in [
        "config.json",
        "metrics.csv",
        "curves.png",
        "curves.svg",
        "last.bpk",
        "best.bpk",
    ] {
        assert!(run.join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4 * 6);
    // The frame cache holds each frame once (train and val).
    assert_eq!(std::fs::read_dir(run.join("cache")).unwrap().count(), 10);
    // The run's checkpoints load as models for predict/eval.
    let dev = hope_model::burn::prelude::Device::flex();
    let (_, stored) =
        hope_model::checkpoint::load_checkpoint(run.join("best.bpk"), &config.model, &dev).unwrap();
    assert_eq!(stored.describe(), "hopenet (resnet10)");
    // … and run at the size they were trained at.
    let runner = hope_train::predict::Runner::load(
        &run.join("best.bpk"),
        &config.model,
        4,
        hope_train::DeviceKind::Cpu,
    )
    .unwrap();
    assert_eq!(runner.image_size(), 32);
    let paths: Vec<_> = (0..2).map(|i| data.join(format!("val-{i}.png"))).collect();
    let out = runner.images(&paths, |_| {}).unwrap();
    assert_eq!(out.points3d.len(), 2 * 29 * 3);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_graph_unet_stage_lowers_its_loss_for_every_lifter() {
    let (_tmp, dir, data) = common::splits_dir("lifters", [16, 4], false);
    for model in [
        ModelKind::GraphUNet,
        ModelKind::GraphNet,
        ModelKind::FullyConnected,
    ] {
        let config = Preset::Official
            .config(model.config(ResNetDepth::ResNet10), StageSelection::All)
            .unwrap()
            .with_overrides(&Overrides {
                epochs: Some(10),
                batch: Some(4),
                ..Default::default()
            })
            .unwrap();
        let run = dir.join(format!("{model:?}"));
        let s = train(
            &config,
            &TrainOptions {
                data: data.clone(),
                out: run,
                ..Default::default()
            },
        )
        .unwrap();
        let (first, last) = first_and_last_loss(&s.metrics, Stage::GraphUNet);
        assert!(last < first, "{model:?}: {first} -> {last}");
        assert!(s.best.is_some(), "{model:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_graph_part_stage_lifts_the_encoders_2d_with_the_stages_noise() {
    let (_tmp, dir, data) = common::splits_dir("graphnet-noise", [8, 2], true);
    let run = |noise_px: f64, name: &str| {
        let mut config = Preset::Paper
            .config(
                ModelKind::HopeNet.config(ResNetDepth::ResNet10),
                StageSelection::One(Stage::GraphNet),
            )
            .unwrap()
            .with_overrides(&Overrides {
                epochs: Some(2),
                batch: Some(4),
                image_size: Some(32),
                ..Default::default()
            })
            .unwrap();
        config.stages[0].noise_px = noise_px;
        let summary = train(
            &config,
            &TrainOptions {
                data: data.clone(),
                out: dir.join(name),
                image_root: Some(data.clone()),
                ..Default::default()
            },
        )
        .unwrap();
        summary
            .metrics
            .iter()
            .map(|r| (r.loss, r.val_mpjpe_mm))
            .collect::<Vec<_>>()
    };
    let clean = run(0.0, "clean");
    let noisy = run(300.0, "noisy");
    // Same seed, same initial weights and order: only the noise on the encoder's 2D differs …
    assert_ne!(clean, noisy);
    assert!(noisy.iter().all(|(loss, _)| loss.is_finite()));
    // … and it is drawn from the run's seed, so a second run draws the same.
    assert_eq!(noisy, run(300.0, "noisy-again"));
    std::fs::remove_dir_all(&dir).unwrap();
}
