//! A run started beside checkpoint loads gets the weights of its own seed: Burn's generator is
//! one for the whole process, and a load draws from it too ([`hope_model::generator`]).

mod common;

use std::sync::atomic::{AtomicBool, Ordering};

use hope_model::resnet::ResNetDepth;
use hope_train::state::LAST;
use hope_train::{train, ModelKind, Overrides, Preset, Stage, StageSelection, TrainOptions};

#[test]
fn a_run_beside_checkpoint_loads_gets_its_seeds_weights() {
    let (_tmp, dir, data) = common::splits_dir("side-by-side", [4, 2], true);
    let mut config = Preset::Paper
        .config(
            ModelKind::HopeNet.config(ResNetDepth::ResNet10),
            StageSelection::One(Stage::Encoder),
        )
        .unwrap()
        .with_overrides(&Overrides {
            epochs: Some(1),
            batch: Some(2),
            image_size: Some(32),
            ..Default::default()
        })
        .unwrap();
    config.val_every = 0;
    let run = |name: &str| {
        let out = dir.join(name);
        train(
            &config,
            &TrainOptions {
                data: data.clone(),
                out: out.clone(),
                image_root: Some(data.clone()),
                threads: Some(2),
                ..Default::default()
            },
        )
        .unwrap();
        common::weights(&out.join(LAST))
    };
    let alone = run("alone");
    let checkpoint = dir.join("alone").join(LAST);
    for attempt in 0..2 {
        let done = AtomicBool::new(false);
        let (beside, loads) = std::thread::scope(|s| {
            let loader = s.spawn(|| {
                let device = hope_model::burn::prelude::Device::flex().autodiff();
                let mut loads = 0;
                while loads < 2 || !done.load(Ordering::Relaxed) {
                    hope_train::state::load(&checkpoint, &device).unwrap();
                    loads += 1;
                }
                loads
            });
            let weights = run(&format!("beside-{attempt}"));
            done.store(true, Ordering::Relaxed);
            (weights, loader.join().unwrap())
        });
        assert!(loads >= 2);
        assert!(
            beside == alone,
            "attempt {attempt}: the run beside {loads} loads ended with other weights"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
