//! Bad input gets a clear error: a missing split, a checkpoint of another model, `--resume`
//! without a checkpoint or with another config, a NaN loss.

mod common;

use hope_model::adjacency::AdjacencyInit;
use hope_model::checkpoint::ModelConfig;
use hope_model::graph_unet::GraphUNetConfig;
use hope_model::hopenet::HopeNetConfig;
use hope_model::resnet::ResNetDepth;
use hope_train::state::LAST;
use hope_train::{
    train, ModelKind, Overrides, Preset, StageSelection, TrainError, TrainOptions, TrainingConfig,
};

fn lifter(epochs: usize) -> TrainingConfig {
    Preset::Official
        .config(
            ModelKind::GraphUNet.config(ResNetDepth::ResNet10),
            StageSelection::All,
        )
        .unwrap()
        .with_overrides(&Overrides {
            epochs: Some(epochs),
            batch: Some(4),
            ..Default::default()
        })
        .unwrap()
}

#[test]
fn bad_runs_are_refused_with_what_is_wrong() {
    let (_tmp, dir, data) = common::splits_dir("errors", [4, 2], false);
    let opts = |out: &str| TrainOptions {
        data: data.clone(),
        out: dir.join(out),
        ..Default::default()
    };

    // A missing split names the folder and the files.
    std::fs::remove_file(data.join("points3d-val.npy")).unwrap();
    let err = train(&lifter(1), &opts("a")).unwrap_err().to_string();
    assert!(
        err.contains("'val' split") && err.contains("points3d-val.npy"),
        "{err}"
    );
    common::write_splits(&data, [4, 2], false);

    // --resume on a folder without a checkpoint.
    let err = train(
        &lifter(1),
        &TrainOptions {
            resume: true,
            ..opts("nothing")
        },
    )
    .unwrap_err();
    assert!(matches!(err, TrainError::NothingToResume(_)), "{err}");

    // A finished run, then --resume with another config lists the differing fields.
    train(&lifter(1), &opts("done")).unwrap();
    let err = train(
        &lifter(2),
        &TrainOptions {
            resume: true,
            ..opts("done")
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("stages[0].epochs: 1 → 2"), "{err}");
    // Starting over in a run folder is refused.
    let err = train(&lifter(1), &opts("done")).unwrap_err().to_string();
    assert!(err.contains("--resume"), "{err}");

    // --init from a run folder of the same model starts from its weights (the ObMan → FPHA
    // recipe): with another seed and a vanishing learning rate, the result is the source's.
    let tiny_step = lifter(1)
        .with_overrides(&Overrides {
            lr: Some(1e-12),
            seed: Some(99),
            ..Default::default()
        })
        .unwrap();
    train(
        &tiny_step,
        &TrainOptions {
            init: Some(dir.join("done")),
            ..opts("init-ok")
        },
    )
    .unwrap();
    let floats = |path: std::path::PathBuf| -> Vec<f32> {
        common::weights(&path)
            .into_iter()
            .flat_map(|(_, b)| {
                b.chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (a, b) = (
        floats(dir.join("done").join(LAST)),
        floats(dir.join("init-ok").join(LAST)),
    );
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max);
    assert!(
        worst < 1e-6,
        "fine-tuning starts from the source weights: {worst}"
    );

    // --init with a checkpoint of another model: a Burnpack file names both models, a PyTorch
    // file lists the keys that do not fit.
    let hopenet = Preset::Official
        .config(
            ModelKind::HopeNet.config(ResNetDepth::ResNet10),
            StageSelection::One(hope_train::Stage::GraphUNet),
        )
        .unwrap();
    let err = train(
        &hopenet,
        &TrainOptions {
            init: Some(dir.join("done")),
            ..opts("init")
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("graphunet") && err.contains("hopenet"),
        "{err}"
    );
    let pytorch = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../hope-model/tests/fixtures/parity/graphunet.pt");
    let err = train(
        &hopenet,
        &TrainOptions {
            init: Some(pytorch),
            ..opts("init2")
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("missing from the checkpoint: resnet"), "{err}");

    // A NaN loss stops the run at its step and keeps the last good checkpoint. An all-zero
    // adjacency turns NaN after the first Adam step (as in PyTorch; Table 3's failure): a
    // HOPE-Net whose Graph U-Net has one trains its encoder stage, then fails in the next.
    let images = dir.join("img");
    std::fs::create_dir_all(&images).unwrap();
    common::write_splits(&images, [4, 2], true);
    let mut zeros = Preset::Paper
        .config(
            ModelConfig::HopeNet(
                HopeNetConfig::with_depth(ResNetDepth::ResNet10)
                    .with_graphunet(GraphUNetConfig::new().with_adjacency(AdjacencyInit::Zeros)),
            ),
            StageSelection::All,
        )
        .unwrap()
        .with_overrides(&Overrides {
            epochs: Some(1),
            batch: Some(2),
            image_size: Some(32),
            ..Default::default()
        })
        .unwrap();
    zeros.stages.truncate(2); // encoder, graphunet
    let nan_run = dir.join("nan");
    let err = train(
        &zeros,
        &TrainOptions {
            data: images.clone(),
            out: nan_run.clone(),
            image_root: Some(images.clone()),
            ..Default::default()
        },
    )
    .unwrap_err();
    let text = err.to_string();
    match err {
        TrainError::NonFiniteLoss {
            global_step,
            step,
            kept,
            ..
        } => {
            assert_eq!((global_step, step), (4, 2), "{text}");
            assert_eq!(kept, Some(nan_run.join(LAST)), "{text}");
        }
        other => panic!("expected a NaN-loss error, got {other}"),
    }
    assert!(
        text.contains("graphunet stage") && text.contains("NaN"),
        "{text}"
    );
    let ck = hope_train::state::load(
        &nan_run.join(LAST),
        &hope_model::burn::prelude::Device::flex(),
    )
    .unwrap();
    assert_eq!((ck.progress.global_step, ck.progress.stage), (2, 1));
    assert_eq!(hope_train::train::non_finite_parameters(&ck.model), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}
