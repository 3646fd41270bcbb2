//! `cargo xtask demo`: the main job end to end on data generated here (the licensed datasets
//! cannot be downloaded).
//!
//! 1. Writes a synthetic FPHA-format tree (`OUT/fpha`): colour JPEGs, skeletons, object poses,
//!    object models (binary and ASCII PLY), split and info files, with the real release's quirks.
//! 2. Checks it (`check fpha`).
//! 3. Prepares the HOPE `.npy` files with the official script's boxes (`OUT/hope-npy`) and prints
//!    the summary.
//! 4. Draws one frame's annotation on its image (`OUT/overlay.png`).
//! 5. Scores a noisy "prediction" of the test split (`OUT/report`: metrics, tables, plots).
//! 6. Writes a synthetic HO-3D tree (meta pickles by our pickle writer, with unannotated frames)
//!    and a synthetic ObMan tree with its ShapeNet models; checks and prepares both.
//! 7. Trains a Graph U-Net (2D → 3D) with hope-train's official recipe on the FPHA train split
//!    (`OUT/train-graphunet`: `cargo xtask train --stage graphunet --model graphunet …`) and
//!    evaluates its best checkpoint on the test split, also on noisy ground-truth 2D
//!    (`OUT/eval`: `cargo xtask eval … --noise 20,50`).

use std::path::Path;

use anyhow::Context;
use hope_data::fpha::synth::{write_tree, SynthConfig, SynthImages};
use hope_data::fpha::{check, Part, SplitKind};
use hope_data::npy::{f64_array_bytes, write_atomic};
use hope_eval::Alignment;
use hope_geom::ObbMethod;

use hope_model::resnet::ResNetDepth;
use hope_train::eval::{evaluate_checkpoint, EvalOptions};
use hope_train::{ModelKind, Overrides, Preset, Stage, StageSelection, TrainOptions};

use crate::fpha::{run_overlay, run_prepare, PrepareArgs};
use crate::score::{Order, ScoreArgs, Units};

/// Standard deviation of the synthetic prediction's noise, mm.
const NOISE_MM: f64 = 12.0;

pub fn run(quick: bool, out: &Path) -> anyhow::Result<()> {
    let tree = out.join("fpha");
    let _ = std::fs::remove_dir_all(&tree);
    let config = SynthConfig {
        subjects: if quick { vec![1, 2] } else { (1..=6).collect() },
        actions: [
            "open_juice_bottle",
            "pour_liquid_soap",
            "pour_milk",
            "put_salt",
            "charge_cell_phone",
        ]
        .map(String::from)
        .to_vec(),
        sequences: if quick { 3 } else { 5 },
        frames: if quick { 4 } else { 40 },
        images: SynthImages::Jpeg,
        size: hope_data::fpha::index::COLOR_SIZE,
        quirks: true,
        seed: 2020,
    };
    println!("== 1. synthetic FPHA tree");
    let synth = write_tree(&tree, &config)?;
    println!(
        "wrote {} frames ({} with object poses) to {}",
        synth.frames,
        synth.object_frames,
        tree.display()
    );
    for (path, what) in &synth.quirks {
        println!("  quirk: {what}: {}", path.display());
    }

    println!("\n== 2. check fpha");
    let report = check(&tree)?;
    println!(
        "{} sequences, {} skeleton frames projected ({} with a joint outside the image); {} empty, {} CRLF file(s); {} missing pose line(s); {}",
        report.counts.values().map(|c| c.sequences).sum::<usize>(),
        report.frames_projected,
        report.frames_outside_image,
        report.empty_files.len(),
        report.crlf_files.len(),
        report.missing_poses.len(),
        if report.has_errors() { "ERRORS" } else { "no malformed file" }
    );

    println!("\n== 3. prepare fpha --obb min-volume (the official script's boxes)");
    let npy = out.join("hope-npy");
    let args = PrepareArgs {
        root: tree.clone(),
        out: npy.clone(),
        obb: ObbMethod::MinVolume,
        split: SplitKind::Hope,
        strict: false,
        exact: false,
    };
    let prepared = run_prepare(&args)?;

    println!("\n== 4. overlay fpha");
    run_overlay(
        &tree,
        "Subject_1/put_salt/2/0",
        ObbMethod::MinVolume,
        &out.join("overlay.png"),
    )?;

    println!(
        "\n== 5. score a noisy prediction of the test split (σ = {NOISE_MM} mm per coordinate)"
    );
    let test = &prepared.parts[&Part::Test];
    let n = test.images.len();
    let mut gauss = crate::fsutil::gaussian(0x2545_f491_4f6c_dd1d);
    let pred: Vec<f64> = test
        .points3d
        .iter()
        .map(|v| v + NOISE_MM * gauss())
        .collect();
    let pred_path = out.join("prediction-test.npy");
    write_atomic(&pred_path, &f64_array_bytes(&[n, 29, 3], &pred))
        .context("writing the prediction")?;
    let scored = crate::score::score(&ScoreArgs {
        pred: pred_path,
        gt: npy.join("points3d-test.npy"),
        align: Alignment::None,
        units: Units::Mm,
        order: Order::Hope,
        wrist_only: false,
        report: Some(out.join("report")),
    })?;
    println!(
        "MPJPE {:.2} mm (hand {:.2}, object corners {:.2}), 3D PCK AUC (0–50 mm) {:.3}",
        scored["mpjpe_mm"].as_f64().unwrap_or(f64::NAN),
        scored["hand_mm"].as_f64().unwrap_or(f64::NAN),
        scored["object_mm"].as_f64().unwrap_or(f64::NAN),
        scored["auc"].as_f64().unwrap_or(f64::NAN)
    );
    println!("\n== 6. HO-3D and ObMan");
    let ho3d_root = out.join("ho3d");
    let _ = std::fs::remove_dir_all(&ho3d_root);
    let frames = if quick { 4 } else { 40 };
    crate::ho3d::run_synth(&crate::ho3d::SynthArgs {
        out: ho3d_root.clone(),
        frames: frames as u32,
        quirks: true,
    })?;
    crate::ho3d::run_check(&crate::ho3d::CheckArgs {
        root: ho3d_root.clone(),
        models: Some(ho3d_root.join("models")),
    })?;
    crate::ho3d::run_prepare(&crate::ho3d::PrepareArgs {
        root: ho3d_root,
        out: out.join("ho3d-npy"),
        strict: false,
    })?;
    let obman_root = out.join("obman");
    let shapenet = out.join("ShapeNetCore.v2");
    let _ = std::fs::remove_dir_all(&obman_root);
    crate::obman::run_synth(&crate::obman::SynthArgs {
        out: obman_root.clone(),
        shapenet: shapenet.clone(),
        frames,
        quirks: true,
    })?;
    crate::obman::run_check(&crate::obman::CheckArgs {
        root: obman_root.clone(),
        shapenet: Some(shapenet.clone()),
    })?;
    let obman = crate::obman::PrepareArgs {
        root: obman_root,
        shapenet,
        out: out.join("obman-npy"),
        obb: ObbMethod::Pca,
        strict: false,
    };
    crate::obman::run_prepare(&obman)?;

    println!("\n== 7. train a Graph U-Net (2D → 3D) on the train split with hope-train, evaluate it on test");
    let run = out.join("train-graphunet");
    let _ = std::fs::remove_dir_all(&run);
    let config = Preset::Official
        .config(
            ModelKind::GraphUNet.config(ResNetDepth::ResNet10),
            StageSelection::One(Stage::GraphUNet),
        )?
        .with_overrides(&Overrides {
            epochs: Some(if quick { 50 } else { 40 }),
            batch: quick.then_some(16),
            val_every: Some(if quick { 10 } else { 5 }),
            ..Default::default()
        })?;
    let summary = hope_train::train(
        &config,
        &TrainOptions {
            data: npy.clone(),
            out: run.clone(),
            verbose: !quick,
            ..Default::default()
        },
    )?;
    let (first, last) = (summary.metrics.first(), summary.metrics.last());
    if let (Some(first), Some(last)) = (first, last) {
        println!(
            "{} steps: train MSE {:.1} mm² (epoch 1) -> {:.1} mm² (epoch {}); best validation MPJPE {}",
            summary.steps,
            first.loss,
            last.loss,
            last.epoch,
            summary
                .best
                .map_or("–".into(), |(m, e)| format!("{m:.2} mm (epoch {e})"))
        );
    }
    let checkpoint = run.join(hope_train::state::BEST);
    let checkpoint = if checkpoint.is_file() {
        checkpoint
    } else {
        run.join(hope_train::state::LAST)
    };
    let eval = evaluate_checkpoint(&EvalOptions {
        checkpoint,
        model: config.model.clone(),
        data: npy.clone(),
        split: "test".into(),
        report: out.join("eval"),
        noise: vec![20.0, 50.0],
        seed: 2020,
        align: Alignment::None,
        mm_per_unit: 1.0,
        image_root: None,
        image_size: None,
        batch: 64,
        device: hope_train::DeviceKind::Cpu,
    })?;
    for m in eval["methods"].as_array().into_iter().flatten() {
        println!(
            "  {:<45} MPJPE {:7.2} mm   AUC(0–50 mm) {:.3}",
            m["method"].as_str().unwrap_or("?"),
            m["mpjpe_mm"].as_f64().unwrap_or(f64::NAN),
            m["auc"].as_f64().unwrap_or(f64::NAN)
        );
    }
    println!(
        "\ndemo outputs in {}: fpha/, hope-npy/, overlay.png, report/, ho3d/, ho3d-npy/, obman/, obman-npy/, train-graphunet/ (config.json, metrics.csv, curves.png, last.bpk, best.bpk), eval/",
        out.display()
    );
    Ok(())
}
