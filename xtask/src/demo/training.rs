//! The demo's steps 7 and 8: a Graph U-Net and HOPE-Net-ResNet10 trained with hope-train and
//! evaluated with its typed reports (the recipe is [`Preset::Demo`]).

use std::path::{Path, PathBuf};

use anyhow::Context;
use hope_data::fpha::synth::{write_tree, SynthConfig};
use hope_data::fpha::{prepare_tree, PrepareOptions};
use hope_eval::Alignment;
use hope_geom::ObbMethod;
use hope_model::resnet::ResNetDepth;
use hope_train::demo::{GRAPH_UNET_BATCH, GRAPH_UNET_LR};
use hope_train::eval::{evaluate_checkpoint, EpeParts, EvalOptions, EvalReport};
use hope_train::resolve::ConfigRequest;
use hope_train::state::{BEST, LAST};
use hope_train::{ModelKind, Overrides, Preset, Stage, StageSelection, TrainOptions};
use hope_train::{TrainSummary, TrainingConfig};

/// Sequences per subject and action of the held-out tree HOPE-Net is also measured on (its
/// train split: 10 of each 12, 1,440 frames); the quick demo's.
const HELD_OUT_SEQUENCES: [u32; 2] = [12, 4];
/// Seed of the held-out tree (the demo's tree has 2020).
const HELD_OUT_SEED: u64 = 2021;
/// The ratio of the mean pose's error to HOPE-Net's that the full demo aims for, in 2D and 3D.
const TARGET_RATIO: f64 = 2.0;

/// A run's best checkpoint, else its last.
fn checkpoint(run: &Path) -> anyhow::Result<PathBuf> {
    [BEST, LAST]
        .map(|f| run.join(f))
        .into_iter()
        .find(|p| p.is_file())
        .context("the run wrote no checkpoint")
}

/// A run's best validation MPJPE and its epoch, for printing.
fn best_mpjpe(summary: &TrainSummary) -> String {
    summary
        .best
        .map_or("–".into(), |(m, e)| format!("{m:.2} mm (epoch {e})"))
}

/// `all (hand / object)` of a 2D error.
fn parts(p: &EpeParts, unit: &str) -> String {
    let f = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.1}"));
    format!("{:.1} {unit} ({} / {})", p.all, f(p.hand), f(p.object))
}

/// The evaluation every demo run gets: `split` of `data` into `report`, with `noise` and
/// `baseline` as given.
fn evaluate(
    checkpoint: PathBuf,
    config: &TrainingConfig,
    (data, split): (&Path, &str),
    report: PathBuf,
    noise: Vec<f64>,
    baseline: bool,
) -> anyhow::Result<EvalReport> {
    Ok(evaluate_checkpoint(&EvalOptions {
        checkpoint,
        model: config.model.clone(),
        data: data.to_path_buf(),
        split: split.into(),
        report,
        noise,
        seed: 2020,
        align: Alignment::None,
        mm_per_unit: 1.0,
        image_root: None,
        image_size: None,
        batch: if baseline { 32 } else { 64 },
        device: hope_train::DeviceKind::Cpu,
        baseline: baseline.then(|| "train".into()),
        label_size: baseline.then_some(hope_data::fpha::index::COLOR_SIZE),
    })?)
}

/// Step 7: a Graph U-Net trained on the prepared split `npy` (2D → 3D) by the official recipe at
/// the demo's batch and rate on normalised labels, and evaluated on its test split.
pub fn graph_unet(quick: bool, out: &Path, npy: &Path) -> anyhow::Result<()> {
    println!("\n== 7. train a Graph U-Net (2D → 3D, the official recipe at batch 256 on normalised labels) on the train split with hope-train, evaluate it on test");
    let run = out.join("train-graphunet");
    let _ = std::fs::remove_dir_all(&run);
    let config = ConfigRequest {
        config: Preset::Official.name().into(),
        stage: Some(StageSelection::One(Stage::GraphUNet)),
        model: Some(ModelKind::GraphUNet),
        encoder: Some(ResNetDepth::ResNet10),
        overrides: Overrides {
            epochs: Some(if quick { 50 } else { 40 }),
            batch: Some(if quick { 16 } else { GRAPH_UNET_BATCH }),
            lr: (!quick).then_some(GRAPH_UNET_LR),
            val_every: Some(if quick { 10 } else { 5 }),
            ..Default::default()
        },
        // The official recipe regresses raw millimetres from raw pixels; on the rendered world's
        // spread of poses it needs far more than the demo's steps.
        normalize: true,
        data: npy.to_path_buf(),
        resume: None,
    }
    .resolve()?;
    let options = TrainOptions {
        data: npy.to_path_buf(),
        out: run.clone(),
        verbose: !quick,
        ..Default::default()
    };
    let summary = hope_train::train(&config, &options)?;
    // The loss is in the labels' units, here normalised ones: back to mm² per coordinate.
    let mm2 = config
        .normalization
        .as_ref()
        .map_or(1.0, |n| n.scale3d * config.mm_per_unit)
        .powi(2);
    if let (Some(first), Some(last)) = (summary.metrics.first(), summary.metrics.last()) {
        println!(
            "{} steps: train MSE {:.1} mm² per coordinate (epoch 1) -> {:.1} mm² (epoch {}); best validation MPJPE {}",
            summary.steps,
            first.loss * mm2,
            last.loss * mm2,
            last.epoch,
            best_mpjpe(&summary)
        );
    }
    let report = evaluate(
        checkpoint(&run)?,
        &config,
        (npy, "test"),
        out.join("eval"),
        vec![20.0, 50.0],
        false,
    )?;
    for m in &report.methods {
        println!(
            "  {:<45} MPJPE {:7.2} mm   AUC(0–50 mm) {:.3}",
            m.name, m.measures.epe_mean, m.measures.auc
        );
    }
    Ok(())
}

/// Step 8's first stage, trained beside step 7.
pub struct FirstStage {
    summary: TrainSummary,
    /// Wall time, s.
    seconds: f64,
}

/// Step 8's recipe for the split `npy` ([`Preset::Demo`], labels normalised on its train split).
pub fn recipe(quick: bool, npy: &Path) -> anyhow::Result<TrainingConfig> {
    let preset = if quick {
        Preset::DemoQuick
    } else {
        Preset::Demo
    };
    Ok(ConfigRequest {
        config: preset.name().into(),
        model: Some(ModelKind::HopeNet),
        data: npy.to_path_buf(),
        ..Default::default()
    }
    .resolve()?)
}

/// Trains the first stage of `recipe` (a Graph U-Net stage: no images) into `OUT/train-hopenet`
/// without printing, and stops there: [`hopenet_from_images`] resumes the run for the rest (to
/// the weights a run straight through would reach).
pub fn first_stage(recipe: &TrainingConfig, out: &Path, npy: &Path) -> anyhow::Result<FirstStage> {
    anyhow::ensure!(
        recipe.stages.len() > 1 && recipe.stages[0].stage == Stage::GraphUNet,
        "the demo's HOPE-Net recipe should start with a Graph U-Net stage"
    );
    let run = out.join("train-hopenet");
    let _ = std::fs::remove_dir_all(&run);
    let started = std::time::Instant::now();
    let options = TrainOptions {
        data: npy.to_path_buf(),
        out: run,
        stop_after_stages: Some(1),
        ..Default::default()
    };
    let summary = hope_train::train(recipe, &options)?;
    let seconds = started.elapsed().as_secs_f64();
    Ok(FirstStage { summary, seconds })
}

/// HOPE-Net's and the mean pose's errors of `report`, and the ratios of the second to the
/// first (refined 2D, 3D).
fn ratios(report: &EvalReport) -> anyhow::Result<([EpeParts; 2], [f64; 2])> {
    let p2 = report.points2d.context("HOPE-Net's 2D errors")?.refined;
    let b2 = report.baseline.as_ref().context("the mean pose")?.points2d;
    let b3 = report.baseline_mpjpe_mm().context("the mean pose's 3D")?;
    Ok(([p2, b2], [b2.all / p2.all, b3 / report.mpjpe_mm()]))
}

/// Step 8: the rest of the run [`first_stage`] began, then HOPE-Net against the mean pose on
/// the test split and on a held-out tree ([`held_out`]).
pub fn hopenet_from_images(
    quick: bool,
    (out, npy): (&Path, &Path),
    synth: &SynthConfig,
    config: &TrainingConfig,
    first: &FirstStage,
) -> anyhow::Result<()> {
    let stages: Vec<String> = config
        .stages
        .iter()
        .map(|s| format!("{} ×{}", s.stage.name(), s.epochs))
        .collect();
    println!(
        "\n== 8. train HOPE-Net-ResNet10 from the rendered images ({}² px; stages {}), evaluate it on test against the mean pose",
        config.image_size,
        stages.join(" → ")
    );
    println!(
        "{} (trained beside step 7): {} steps in {:.0} s; best validation MPJPE {}",
        stages[0],
        first.summary.steps,
        first.seconds,
        best_mpjpe(&first.summary)
    );
    let run = first.summary.run.clone();
    let started = std::time::Instant::now();
    let options = TrainOptions {
        data: npy.to_path_buf(),
        out: run.clone(),
        resume: true,
        verbose: !quick,
        ..Default::default()
    };
    let summary = hope_train::train(config, &options)?;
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
    let checkpoint = checkpoint(&run)?;
    let report = evaluate(
        checkpoint.clone(),
        config,
        (npy, "test"),
        out.join("eval-hopenet"),
        Vec::new(),
        true,
    )?;
    print_test_split(&report, quick)?;
    held_out(quick, out, synth, &checkpoint, config)
}

/// Step 8's table: HOPE-Net against the mean pose on the test split, and the ratios.
fn print_test_split(report: &EvalReport, quick: bool) -> anyhow::Result<()> {
    let ([p2, b2], [r2, r3]) = ratios(report)?;
    let (net, base) = (
        &report.methods[0],
        &report.methods[report.methods.len() - 1],
    );
    let mm = |m: &hope_eval::report::MethodResult| {
        let b = hope_eval::breakdown::breakdown(&m.measures);
        let f = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.1}"));
        format!(
            "{:.1} mm ({} / {})",
            m.measures.epe_mean,
            f(b.hand),
            f(b.object)
        )
    };
    let init = report.points2d.context("HOPE-Net's 2D errors")?.init.all;
    println!(
        "test split, {} frames: initial 2D, refined 2D (hand / object), 3D MPJPE (hand / object)",
        report.frames
    );
    println!(
        "  HOPE-Net-ResNet10             {init:7.1} px   {}   {}",
        parts(&p2, "px"),
        mm(net)
    );
    println!(
        "  mean pose of the train split              {}   {}",
        parts(&b2, "px"),
        mm(base)
    );
    let verdict = if quick {
        "quick mode: a few hundred steps; the target is the full demo's".to_string()
    } else {
        let met = |r: f64| if r >= TARGET_RATIO { "met" } else { "not met" };
        format!(
            "target ≥ {TARGET_RATIO}× each: 2D {}, 3D {}",
            met(r2),
            met(r3)
        )
    };
    println!("  baseline / HOPE-Net: refined 2D {r2:.2}×, 3D {r3:.2}× ({verdict})");
    if let Some(overlay) = &report.overlay {
        println!(
            "  overlay of a test frame (prediction vs ground truth): {}",
            overlay.display()
        );
    }
    Ok(())
}

/// Step 8's second measure: the same checkpoint on a tree rendered with another seed (new
/// backgrounds, poses, sleeve colours and hand thickness), whose training split is ten times the
/// test split (the test split's 3D moves ±3–4 mm with the data order alone), against that
/// tree's own mean pose (the best constant for it, so a stricter baseline).
fn held_out(
    quick: bool,
    out: &Path,
    synth: &SynthConfig,
    checkpoint: &Path,
    config: &TrainingConfig,
) -> anyhow::Result<()> {
    let tree = out.join("fpha-heldout");
    let _ = std::fs::remove_dir_all(&tree);
    let held = SynthConfig {
        sequences: HELD_OUT_SEQUENCES[usize::from(quick)],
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
    let options = PrepareOptions {
        obb: ObbMethod::MinVolume,
        ..Default::default()
    };
    let prepared = prepare_tree(&tree, &npy, &options, |_, _| {})?;
    print!("{}", hope_data::Export::skip_report(&prepared));
    hope_data::Export::check_refusals(&prepared)?;
    let report = evaluate(
        checkpoint.to_path_buf(),
        config,
        (&npy, "train"),
        out.join("eval-heldout"),
        Vec::new(),
        true,
    )?;
    let ([p2, b2], [r2, r3]) = ratios(&report)?;
    let b3 = report.baseline_mpjpe_mm().unwrap_or(f64::NAN);
    println!(
        "  {} frames: refined 2D {:.1} px against its mean pose's {:.1} px ({r2:.2}×), 3D {:.1} mm against {b3:.1} mm ({r3:.2}×)",
        report.frames,
        p2.all,
        b2.all,
        report.mpjpe_mm()
    );
    Ok(())
}
