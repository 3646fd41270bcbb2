//! `cargo xtask demo`: the main job end to end on data generated here (the licensed datasets
//! cannot be downloaded).
//!
//! 1. Renders a synthetic FPHA-format tree (`OUT/fpha`): every colour frame rendered (hands
//!    sampled from the real FPHA statistics holding the tree's models, textured backgrounds) at
//!    a reduced size, skeletons, object poses, object models (binary and ASCII PLY), split and
//!    info files, with the real release's quirks.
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
//! 8. Trains HOPE-Net-ResNet10 from the rendered images with normalised labels at a small image
//!    size (`OUT/train-hopenet`): the Graph U-Net alone on noisy ground-truth 2D (beside step 7:
//!    both keep one core busy), then the whole network end to end, resuming that run. Evaluates
//!    it on the test split against the mean pose of the training split (`OUT/eval-hopenet`: PCK
//!    curves, the overlay of a test frame), then on a held-out tree rendered with another seed,
//!    ten times the test split (`OUT/eval-heldout`).

use std::path::Path;

use anyhow::Context;
use hope_data::fpha::synth::{write_tree, SynthConfig, SynthImages};
use hope_data::fpha::{check, Part, SplitKind};
use hope_data::npy::{f64_npy, write_atomic};
use hope_eval::Alignment;
use hope_geom::ObbMethod;

use hope_model::resnet::ResNetDepth;
use hope_train::eval::{evaluate_checkpoint, EvalOptions};
use hope_train::{ModelKind, Overrides, Preset, Stage, StageSelection, TrainOptions};

use crate::fpha::{run_overlay, run_prepare, PrepareArgs};
use crate::score::{Order, ScoreArgs, Units};

mod recipe;
pub use recipe::hopenet_recipe;
use recipe::{GRAPH_UNET_DEMO_BATCH, GRAPH_UNET_DEMO_LR};

/// Standard deviation of the synthetic prediction's noise, mm.
const NOISE_MM: f64 = 12.0;

/// Size the demo's frames are rendered at (the FPHA colour camera scaled down; labels stay in
/// its 1920×1080 pixels).
const RENDER_SIZE: (u32, u32) = (256, 144);
/// … and in the quick demo.
const QUICK_RENDER_SIZE: (u32, u32) = (128, 72);
/// Rendered sequences per subject and action in the demo (6 frames each; sequences 1 and 3 are
/// the HOPE split's validation and test).
const SEQUENCES: u32 = 200;
/// Sequences per subject and action of the held-out tree HOPE-Net is also measured on (its
/// train split: 10 of each 12, 1,440 frames).
const HELD_OUT_SEQUENCES: u32 = 12;
/// Seed of the held-out tree (the demo's tree has 2020).
const HELD_OUT_SEED: u64 = 2021;

/// The demo: an FPHA tree rendered, checked, prepared, overlaid and scored (steps 1–5, here),
/// HO-3D and ObMan ([`other_datasets`]), a Graph U-Net ([`graph_unet`]) and HOPE-Net from
/// images ([`hopenet_from_images`]).
///
/// Over 100 lines: a script of printed steps, each a call of the library.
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
        // 200 sequences of 6 frames (28,510 training frames). Measured with an earlier recipe
        // that trained the encoder alone first, 2 encoder epochs: against 100 sequences and 3
        // epochs, validation 2D fell from 115.9 to 109.3 px and test 3D from 64.9 to 60.1 mm.
        // More encoder epochs overfit less on more data, but did not help 3D: a third epoch
        // gave validation 2D 102.9 px and test 3D 61.6 mm. With this recipe cut to five
        // end-to-end epochs, 400 sequences of 3 frames (the same 36,000 frames, twice the
        // scenes) read test / held-out 3D 56.6 / 55.9 mm against 51.6 / 54.8 (Session 28): the
        // recipe is short of steps, not of scenes.
        sequences: if quick { 6 } else { SEQUENCES },
        frames: 6,
        images: SynthImages::Render,
        size: if quick {
            QUICK_RENDER_SIZE
        } else {
            RENDER_SIZE
        },
        quirks: true,
        seed: 2020,
    };
    println!(
        "== 1. rendered FPHA tree ({}×{} frames)",
        config.size.0, config.size.1
    );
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
    write_atomic(&pred_path, &f64_npy(&[n, 29, 3], &pred)).context("writing the prediction")?;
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
    other_datasets(quick, out)?;
    // Step 8's first stage (the Graph U-Net alone on noisy ground-truth 2D) and step 7 are
    // small networks whose steps keep one core busy each: they train side by side.
    let recipe = hopenet_recipe(quick, &npy)?;
    let first = std::thread::scope(|s| {
        let first = s.spawn(|| first_stage(&recipe, out, &npy));
        graph_unet(quick, out, &npy)?;
        first
            .join()
            .map_err(|_| anyhow::anyhow!("step 8's first stage panicked"))?
    })?;
    hopenet_from_images(quick, out, &npy, &config, &recipe, &first)?;
    println!(
        "\ndemo outputs in {}: fpha/, hope-npy/, overlay.png, report/, ho3d/, ho3d-npy/, obman/, obman-npy/, train-graphunet/ (config.json, metrics.csv, curves.png, last.bpk, best.bpk), eval/, train-hopenet/, eval-hopenet/ (overlay-test.png), fpha-heldout/, heldout-npy/, eval-heldout/ (overlay-train.png)",
        out.display()
    );
    Ok(())
}

/// Step 6: HO-3D and ObMan trees rendered, checked and prepared.
fn other_datasets(quick: bool, out: &Path) -> anyhow::Result<()> {
    println!("\n== 6. HO-3D and ObMan");
    let ho3d_root = out.join("ho3d");
    let _ = std::fs::remove_dir_all(&ho3d_root);
    let frames = if quick { 4 } else { 40 };
    crate::ho3d::run_synth(&crate::ho3d::SynthArgs {
        out: ho3d_root.clone(),
        frames: frames as u32,
        quirks: true,
        images: true,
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
        images: true,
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

    Ok(())
}

/// Step 7: a Graph U-Net trained on the prepared FPHA split `npy` (2D → 3D) and evaluated on
/// its test split.
fn graph_unet(quick: bool, out: &Path, npy: &Path) -> anyhow::Result<()> {
    println!("\n== 7. train a Graph U-Net (2D → 3D, the official recipe at batch 256 on normalised labels) on the train split with hope-train, evaluate it on test");
    let run = out.join("train-graphunet");
    let _ = std::fs::remove_dir_all(&run);
    let config = Preset::Official
        .config(
            ModelKind::GraphUNet.config(ResNetDepth::ResNet10),
            StageSelection::One(Stage::GraphUNet),
        )?
        .with_overrides(&Overrides {
            epochs: Some(if quick { 50 } else { 40 }),
            batch: Some(if quick { 16 } else { GRAPH_UNET_DEMO_BATCH }),
            lr: (!quick).then_some(GRAPH_UNET_DEMO_LR),
            val_every: Some(if quick { 10 } else { 5 }),
            ..Default::default()
        })?;
    // The official recipe regresses raw millimetres from raw pixels; on the rendered world's
    // spread of poses it needs far more than the demo's steps, so the labels are normalised.
    let mut config = config;
    config.normalization = Some(hope_train::Normalization::fit_dir(npy)?);
    let summary = hope_train::train(
        &config,
        &TrainOptions {
            data: npy.to_path_buf(),
            out: run.clone(),
            verbose: !quick,
            ..Default::default()
        },
    )?;
    // The loss is in the labels' units, here normalised ones: back to mm² per coordinate.
    let mm2 = config
        .normalization
        .as_ref()
        .map_or(1.0, |n| n.scale3d * config.mm_per_unit)
        .powi(2);
    let (first, last) = (summary.metrics.first(), summary.metrics.last());
    if let (Some(first), Some(last)) = (first, last) {
        println!(
            "{} steps: train MSE {:.1} mm² per coordinate (epoch 1) -> {:.1} mm² (epoch {}); best validation MPJPE {}",
            summary.steps,
            first.loss * mm2,
            last.loss * mm2,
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
        data: npy.to_path_buf(),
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
        baseline: None,
        label_size: None,
    })?;
    for m in eval["methods"].as_array().into_iter().flatten() {
        println!(
            "  {:<45} MPJPE {:7.2} mm   AUC(0–50 mm) {:.3}",
            m["method"].as_str().unwrap_or("?"),
            m["mpjpe_mm"].as_f64().unwrap_or(f64::NAN),
            m["auc"].as_f64().unwrap_or(f64::NAN)
        );
    }
    Ok(())
}

/// Step 8: HOPE-Net from the rendered images, against the mean-pose baseline, on the test split
/// and on a held-out tree ([`held_out`]).
fn hopenet_from_images(
    quick: bool,
    out: &Path,
    npy: &Path,
    synth: &SynthConfig,
    config: &hope_train::TrainingConfig,
    first: &FirstStage,
) -> anyhow::Result<()> {
    println!(
        "\n== 8. train HOPE-Net-ResNet10 from the rendered images ({}² px; stages {}), evaluate it on test against the mean pose",
        config.image_size,
        config
            .stages
            .iter()
            .map(|s| format!("{} ×{}", s.stage.name(), s.epochs))
            .collect::<Vec<_>>()
            .join(" → ")
    );
    println!(
        "{} ×{} (trained beside step 7): {} steps in {:.0} s; best validation MPJPE {}",
        config.stages[0].stage.name(),
        config.stages[0].epochs,
        first.summary.steps,
        first.seconds,
        best_mpjpe(&first.summary)
    );
    let run = first.summary.run.clone();
    let started = std::time::Instant::now();
    let summary = hope_train::train(
        config,
        &TrainOptions {
            data: npy.to_path_buf(),
            out: run.clone(),
            resume: true,
            verbose: !quick,
            ..Default::default()
        },
    )?;
    anyhow::ensure!(
        summary.finished,
        "the HOPE-Net run stopped before its last stage"
    );
    println!(
        "{} steps in {:.0} s; best validation MPJPE {}",
        summary.steps - first.summary.steps,
        started.elapsed().as_secs_f64(),
        best_mpjpe(&summary)
    );
    let checkpoint = [hope_train::state::BEST, hope_train::state::LAST]
        .map(|f| run.join(f))
        .into_iter()
        .find(|p| p.is_file())
        .context("the run wrote no checkpoint")?;
    let eval = against_mean_pose(&checkpoint, config, npy, "test", &out.join("eval-hopenet"))?;
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let methods = eval["methods"].as_array().cloned().unwrap_or_default();
    let (net, base) = (&methods[0], &methods[methods.len() - 1]);
    let (p2, b2) = (&eval["points2d_px"], &eval["baseline"]["points2d_px"]);
    println!(
        "test split, {} frames          initial 2D   refined 2D (hand / object)      3D MPJPE (hand / object)",
        eval["frames"]
    );
    println!(
        "  HOPE-Net-ResNet10           {:7.1} px  {:7.1} px ({:6.1} / {:6.1})   {:6.1} mm ({:5.1} / {:5.1})",
        f(&eval["points2d_init_px"]["all"]),
        f(&p2["all"]),
        f(&p2["hand"]),
        f(&p2["object"]),
        f(&net["mpjpe_mm"]),
        f(&net["hand_mm"]),
        f(&net["object_mm"]),
    );
    println!(
        "  mean pose of the train split           {:7.1} px ({:6.1} / {:6.1})   {:6.1} mm ({:5.1} / {:5.1})",
        f(&b2["all"]),
        f(&b2["hand"]),
        f(&b2["object"]),
        f(&base["mpjpe_mm"]),
        f(&base["hand_mm"]),
        f(&base["object_mm"]),
    );
    let (r2, r3) = (
        f(&b2["all"]) / f(&p2["all"]),
        f(&base["mpjpe_mm"]) / f(&net["mpjpe_mm"]),
    );
    let verdict = if quick {
        "quick mode: a few hundred steps; the target is the full demo's".to_string()
    } else {
        let met = |r: f64| if r >= 2.0 { "met" } else { "not met" };
        format!("target ≥ 2× each: 2D {}, 3D {}", met(r2), met(r3))
    };
    println!("  baseline / HOPE-Net: refined 2D {r2:.2}×, 3D {r3:.2}× ({verdict})");
    if let Some(overlay) = eval["overlay"].as_str() {
        println!("  overlay of a test frame (prediction vs ground truth): {overlay}");
    }
    held_out(quick, out, synth, &checkpoint, config)
}

/// Step 8's first stage, trained beside step 7.
struct FirstStage {
    summary: hope_train::TrainSummary,
    /// Wall time, s.
    seconds: f64,
}

/// Trains the first stage of `recipe` (a Graph U-Net stage: no images) into `OUT/train-hopenet`
/// without printing, and stops there: [`hopenet_from_images`] resumes the run for the rest
/// (with the weights a run straight through would reach).
fn first_stage(
    recipe: &hope_train::TrainingConfig,
    out: &Path,
    npy: &Path,
) -> anyhow::Result<FirstStage> {
    anyhow::ensure!(
        recipe.stages.len() > 1 && recipe.stages[0].stage == Stage::GraphUNet,
        "the demo's HOPE-Net recipe should start with a Graph U-Net stage"
    );
    let run = out.join("train-hopenet");
    let _ = std::fs::remove_dir_all(&run);
    let started = std::time::Instant::now();
    let summary = hope_train::train(
        recipe,
        &TrainOptions {
            data: npy.to_path_buf(),
            out: run,
            stop_after_stages: Some(1),
            ..Default::default()
        },
    )?;
    Ok(FirstStage {
        summary,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// A run's best validation MPJPE and its epoch, for printing.
fn best_mpjpe(summary: &hope_train::TrainSummary) -> String {
    summary
        .best
        .map_or("–".into(), |(m, e)| format!("{m:.2} mm (epoch {e})"))
}

/// Step 8's second measure: the same checkpoint on a tree rendered with another seed (new
/// backgrounds, poses, sleeve colours and hand thickness), whose training split is ten times the
/// test split (the test split's 3D moves ±3–4 mm with the data order alone), against that
/// tree's own mean pose (the best constant for it, so a stricter baseline than the demo's
/// training split).
fn held_out(
    quick: bool,
    out: &Path,
    synth: &SynthConfig,
    checkpoint: &Path,
    config: &hope_train::TrainingConfig,
) -> anyhow::Result<()> {
    let tree = out.join("fpha-heldout");
    let _ = std::fs::remove_dir_all(&tree);
    let held = SynthConfig {
        sequences: if quick { 4 } else { HELD_OUT_SEQUENCES },
        quirks: false,
        seed: HELD_OUT_SEED,
        ..synth.clone()
    };
    println!(
        "\n== 8b. the same checkpoint on a held-out tree (seed {HELD_OUT_SEED}, {} sequences; its train split)",
        held.sequences
    );
    write_tree(&tree, &held)?;
    let npy = out.join("heldout-npy");
    run_prepare(&PrepareArgs {
        root: tree,
        out: npy.clone(),
        obb: ObbMethod::MinVolume,
        split: SplitKind::Hope,
        strict: false,
        exact: false,
    })?;
    let eval = against_mean_pose(checkpoint, config, &npy, "train", &out.join("eval-heldout"))?;
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let methods = eval["methods"].as_array().cloned().unwrap_or_default();
    let (net, base) = (&methods[0], &methods[methods.len() - 1]);
    let (p2, b2) = (
        f(&eval["points2d_px"]["all"]),
        f(&eval["baseline"]["points2d_px"]["all"]),
    );
    let (m3, b3) = (f(&net["mpjpe_mm"]), f(&base["mpjpe_mm"]));
    println!(
        "  {} frames: refined 2D {p2:.1} px against its mean pose's {b2:.1} px ({:.2}×), 3D {m3:.1} mm (hand {:.1} / object {:.1}) against {b3:.1} mm ({:.2}×)",
        eval["frames"],
        b2 / p2,
        f(&net["hand_mm"]),
        f(&net["object_mm"]),
        b3 / m3
    );
    Ok(())
}

/// HOPE-Net's `checkpoint` evaluated on `split` of the `.npy` folder `data` beside the mean pose
/// of `data`'s train split (report folder `report`); labels in the FPHA colour camera's pixels.
fn against_mean_pose(
    checkpoint: &Path,
    config: &hope_train::TrainingConfig,
    data: &Path,
    split: &str,
    report: &Path,
) -> anyhow::Result<serde_json::Value> {
    Ok(evaluate_checkpoint(&EvalOptions {
        checkpoint: checkpoint.to_path_buf(),
        model: config.model.clone(),
        data: data.to_path_buf(),
        split: split.into(),
        report: report.to_path_buf(),
        noise: Vec::new(),
        seed: 2020,
        align: Alignment::None,
        mm_per_unit: 1.0,
        image_root: None,
        image_size: None,
        batch: 32,
        device: hope_train::DeviceKind::Cpu,
        baseline: Some("train".into()),
        label_size: Some(hope_data::fpha::index::COLOR_SIZE),
    })?)
}
