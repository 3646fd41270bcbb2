//! A run killed at any step and resumed ends with the uninterrupted run's weights, bit for bit;
//! so does one interrupted by Ctrl-C; the same seed gives the same weights.

mod common;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use hope_model::resnet::ResNetDepth;
use hope_train::schedule::{Anneal, StepLr};
use hope_train::state::LAST;
use hope_train::{
    train, ModelKind, Overrides, Preset, Stage, StageSelection, TrainError, TrainOptions,
    TrainingConfig,
};

/// 6 train frames in batches of 2 (3 steps per epoch), 4 epochs, the paper's noise on the input,
/// a learning rate halved every epoch.
fn lifter_config() -> TrainingConfig {
    let mut c = Preset::Paper
        .config(
            ModelKind::GraphUNet.config(ResNetDepth::ResNet10),
            StageSelection::All,
        )
        .unwrap()
        .with_overrides(&Overrides {
            epochs: Some(4),
            batch: Some(2),
            seed: Some(11),
            ..Default::default()
        })
        .unwrap();
    c.stages[0].schedule = StepLr::new(1, 0.5);
    c
}

fn options(data: &Path, out: PathBuf) -> TrainOptions {
    TrainOptions {
        data: data.to_path_buf(),
        out,
        threads: Some(2),
        image_root: Some(data.to_path_buf()),
        ..Default::default()
    }
}

/// Runs `config` halting after each of `halts` steps (as a SIGKILL there would) and resuming.
fn run_with_kills(config: &TrainingConfig, data: &Path, out: PathBuf, halts: &[usize]) {
    let mut resume = false;
    for &h in halts {
        let o = TrainOptions {
            resume,
            halt_after_steps: Some(h),
            ..options(data, out.clone())
        };
        let s = train(config, &o).unwrap();
        assert!(!s.finished && s.steps == h);
        // A kill while a checkpoint was being written leaves a temporary file behind.
        std::fs::write(out.join(".last.bpk.tmp-99999"), b"half a checkpoint").unwrap();
        resume = true;
    }
    let s = train(
        config,
        &TrainOptions {
            resume,
            ..options(data, out)
        },
    )
    .unwrap();
    assert!(s.finished);
}

fn rows_without_seconds(out: &Path) -> Vec<String> {
    std::fs::read_to_string(out.join("metrics.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

#[test]
fn killed_and_resumed_lifter_runs_end_with_the_uninterrupted_weights() {
    let (_tmp, dir, data) = common::splits_dir("resume-lifter", [6, 3], false);
    let config = lifter_config();

    let straight = dir.join("straight");
    let s = train(&config, &options(&data, straight.clone())).unwrap();
    assert!(s.finished && s.steps == 12);
    let expected = common::weights(&straight.join(LAST));
    let expected_rows = rows_without_seconds(&straight);
    assert_eq!(expected_rows.len(), 5, "{expected_rows:?}");

    // Killed mid-epoch, right before an epoch's checkpoint, twice in one epoch, and on the last
    // step. (A run killed before its first checkpoint has nothing to resume: it starts over.)
    for (name, halts) in [
        ("mid", vec![5]),
        ("boundary", vec![4, 6]),
        ("many", vec![4, 5, 7, 8, 11]),
    ] {
        let out = dir.join(name);
        run_with_kills(&config, &data, out.clone(), &halts);
        assert!(
            common::weights(&out.join(LAST)) == expected,
            "{name}: resumed weights differ from the uninterrupted run's"
        );
        assert_eq!(rows_without_seconds(&out), expected_rows, "{name}");
    }
    // The learning rate after a resume is the uninterrupted one (StepLR halves it every epoch;
    // the official resume would restart it).
    let lrs: Vec<&str> = expected_rows[1..]
        .iter()
        .map(|r| r.split(',').nth(4).unwrap())
        .collect();
    assert_eq!(lrs, ["0.001", "0.0005", "0.00025", "0.000125"]);

    // Same seed → same weights; another seed → other weights.
    let again = dir.join("again");
    train(&config, &options(&data, again.clone())).unwrap();
    assert!(common::weights(&again.join(LAST)) == expected);
    let other = dir.join("other-seed");
    let reseeded = config
        .clone()
        .with_overrides(&Overrides {
            seed: Some(12),
            ..Default::default()
        })
        .unwrap();
    train(&reseeded, &options(&data, other.clone())).unwrap();
    assert!(common::weights(&other.join(LAST)) != expected);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_cosine_annealed_run_changes_the_weights_and_resumes_exactly() {
    let (_tmp, dir, data) = common::splits_dir("resume-anneal", [6, 3], false);
    let plain = lifter_config();
    let mut config = plain.clone();
    config.stages[0].anneal = Some(Anneal::Cosine);

    let straight = dir.join("straight");
    train(&config, &options(&data, straight.clone())).unwrap();
    let expected = common::weights(&straight.join(LAST));
    let unannealed = dir.join("unannealed");
    train(&plain, &options(&data, unannealed.clone())).unwrap();
    assert!(common::weights(&unannealed.join(LAST)) != expected);

    // The rate is a function of the step's place in the stage: a kill mid-epoch resumes on it.
    let killed = dir.join("killed");
    run_with_kills(&config, &data, killed.clone(), &[5, 7]);
    assert!(common::weights(&killed.join(LAST)) == expected);
    // metrics.csv keeps the epoch's StepLR rate.
    assert_eq!(
        rows_without_seconds(&killed),
        rows_without_seconds(&straight)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// HOPE-Net at 32² px in two of the paper's stages, 2 epochs each in batches of 2.
fn two_stage_hopenet(stages: [Stage; 2]) -> TrainingConfig {
    let mut config = Preset::Paper
        .config(
            ModelKind::HopeNet.config(ResNetDepth::ResNet10),
            StageSelection::All,
        )
        .unwrap()
        .with_overrides(&Overrides {
            epochs: Some(2),
            batch: Some(2),
            image_size: Some(32),
            ..Default::default()
        })
        .unwrap();
    config.stages.retain(|s| stages.contains(&s.stage));
    config
}

#[test]
fn killed_and_resumed_hopenet_runs_end_with_the_uninterrupted_weights() {
    let (_tmp, dir, data) = common::splits_dir("resume-hopenet", [4, 2], true);
    // Two stages (the encoder alone, then end to end): BatchNorm statistics, the stage
    // boundary and the frame cache all cross the kill.
    let config = two_stage_hopenet([Stage::Encoder, Stage::EndToEnd]);
    let straight = dir.join("straight");
    train(&config, &options(&data, straight.clone())).unwrap();
    let expected = common::weights(&straight.join(LAST));
    let killed = dir.join("killed");
    run_with_kills(&config, &data, killed.clone(), &[3, 5]);
    assert!(common::weights(&killed.join(LAST)) == expected);

    // Ctrl-C: the run finishes its step, writes last.bpk and says so; --resume completes it.
    let flag = Arc::new(AtomicBool::new(true));
    let interrupted = dir.join("interrupted");
    let err = train(
        &config,
        &TrainOptions {
            interrupt: Some(flag),
            ..options(&data, interrupted.clone())
        },
    )
    .unwrap_err();
    assert!(
        matches!(err, TrainError::Interrupted(ref p) if p.is_file()),
        "{err}"
    );
    train(
        &config,
        &TrainOptions {
            resume: true,
            ..options(&data, interrupted.clone())
        },
    )
    .unwrap();
    assert!(common::weights(&interrupted.join(LAST)) == expected);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_stopped_after_its_first_stage_resumes_to_the_uninterrupted_weights() {
    let (_tmp, dir, data) = common::splits_dir("resume-stages", [4, 2], true);
    // The demo's stages: the Graph U-Net on ground-truth 2D (no images), then end to end.
    let config = two_stage_hopenet([Stage::GraphUNet, Stage::EndToEnd]);
    let straight = dir.join("straight");
    let whole = train(&config, &options(&data, straight.clone())).unwrap();
    assert!(whole.finished && whole.steps == 8);
    let expected = common::weights(&straight.join(LAST));

    let split = dir.join("split");
    let stop = |n| TrainOptions {
        stop_after_stages: Some(n),
        ..options(&data, split.clone())
    };
    let first = train(&config, &stop(1)).unwrap();
    assert!(!first.finished && first.steps == 4);
    assert!(first
        .metrics
        .iter()
        .all(|r| r.stage == Stage::GraphUNet.name()));
    assert!(common::weights(&split.join(LAST)) != expected);
    let rest = train(
        &config,
        &TrainOptions {
            resume: true,
            ..options(&data, split.clone())
        },
    )
    .unwrap();
    assert!(rest.finished && rest.steps == 8);
    assert!(common::weights(&split.join(LAST)) == expected);
    assert_eq!(
        rows_without_seconds(&split),
        rows_without_seconds(&straight)
    );
    // A stop at or past the last stage is the whole run.
    std::fs::remove_dir_all(&split).unwrap();
    assert!(train(&config, &stop(2)).unwrap().finished);
    assert!(common::weights(&split.join(LAST)) == expected);
    std::fs::remove_dir_all(&dir).unwrap();
}
