//! HOPE-Net learns from rendered pixels: a tiny rendered FPHA tree (hope-data's renderer),
//! prepared like any tree, trains the encoder stage and its 2D loss falls.

mod common;

use hope_data::fpha::synth::{write_tree, SynthConfig, SynthImages};
use hope_data::fpha::{prepare, Index, PrepareOptions};
use hope_data::Export;
use hope_model::resnet::ResNetDepth;
use hope_train::{ModelKind, Normalization, Preset, Stage, StageSelection, TrainOptions};

#[test]
fn a_short_hopenet_training_on_rendered_frames_lowers_the_2d_loss() {
    let (_tmp, dir) = common::temp_dir("rendered");
    let tree = dir.join("fpha");
    write_tree(
        &tree,
        &SynthConfig {
            subjects: vec![1, 2],
            actions: vec!["put_salt".into(), "pour_milk".into()],
            sequences: 4,
            frames: 4,
            images: SynthImages::Render,
            size: (96, 54),
            quirks: false,
            seed: 4,
        },
    )
    .unwrap();
    let index = Index::build(&tree).unwrap();
    let prepared = prepare(&index, &PrepareOptions::default(), |_| {}).unwrap();
    let npy = dir.join("npy");
    prepared.write_npy(&npy).unwrap();

    let mut config = Preset::Paper
        .config(
            ModelKind::HopeNet.config(ResNetDepth::ResNet10),
            StageSelection::One(Stage::Encoder),
        )
        .unwrap();
    config.stages[0].epochs = 8;
    config.stages[0].batch = 8;
    config.image_size = 32;
    config.val_every = 0;
    config.normalization = Some(Normalization::fit_dir(&npy).unwrap());
    let summary = hope_train::train(
        &config,
        &TrainOptions {
            data: npy,
            out: dir.join("run"),
            threads: Some(1),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(summary.finished);
    let loss = |row: &hope_train::metrics::MetricsRow| row.loss_init2d.expect("the encoder's term");
    let (first, last) = (
        loss(&summary.metrics[0]),
        loss(summary.metrics.last().unwrap()),
    );
    assert!(
        last < 0.7 * first,
        "2D loss (normalised units) {first} in epoch 1 -> {last} in epoch 8"
    );
    let _ = std::fs::remove_dir_all(dir);
}
