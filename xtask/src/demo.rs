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
//! 7. Trains a Graph U-Net (2D → 3D) for a few hundred Adam steps on the FPHA train split, saves
//!    it as Burnpack (`OUT/graphunet.bpk`) and evaluates it on the test split, also on noisy
//!    ground-truth 2D (`OUT/eval`: `cargo xtask eval … --noise 20,50`).

use std::path::Path;

use anyhow::Context;
use hope_data::fpha::synth::{write_tree, SynthConfig, SynthImages};
use hope_data::fpha::{check, Part, SplitKind};
use hope_data::npy::{f64_array_bytes, write_atomic};
use hope_eval::Alignment;
use hope_geom::ObbMethod;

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

    println!("\n== 7. train a Graph U-Net (2D → 3D) on the train split, evaluate it on test");
    let steps = if quick { 100 } else { 1500 };
    let checkpoint = out.join("graphunet.bpk");
    train_graph_unet(&npy, steps, &checkpoint)?;
    let eval = crate::eval::evaluate_checkpoint(&crate::eval::EvalArgs {
        checkpoint: checkpoint.clone(),
        data: npy.clone(),
        split: "test".into(),
        model: crate::predict::ModelArg::Graphunet,
        encoder: crate::predict::EncoderArg::Resnet10,
        report: out.join("eval"),
        noise: vec![20.0, 50.0],
        seed: 2020,
        align: Alignment::None,
        units: Units::Mm,
        image_root: None,
        batch: 64,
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
        "\ndemo outputs in {}: fpha/, hope-npy/, overlay.png, report/, ho3d/, ho3d-npy/, obman/, obman-npy/, graphunet.bpk, eval/",
        out.display()
    );
    Ok(())
}

/// Adam steps on random batches of the train split's (2D, 3D) pairs, as the official script
/// trains GraphUNet alone (MSE, lr 1e-3, PyTorch's Adam ε), then saves Burnpack with the config.
fn train_graph_unet(npy: &Path, steps: usize, checkpoint: &Path) -> anyhow::Result<()> {
    use hope_model::burn::module::Module;
    use hope_model::burn::nn::loss::{MseLoss, Reduction};
    use hope_model::burn::optim::{AdamConfig, GradientsParams};
    use hope_model::burn::prelude::*;
    use hope_model::checkpoint::{save_burnpack, Model, ModelConfig};
    use hope_model::graph_unet::GraphUNetConfig;
    use hope_model::lifter::Lifter;

    const BATCH: usize = 64;
    let train = hope_data::HopeSplit::load(npy, "train")?;
    let n = train.len();
    anyhow::ensure!(n > 0, "{}: empty train split", npy.display());
    let device = Device::flex().autodiff();
    device.seed(2020);
    let mut net = GraphUNetConfig::new().init(&device);
    let mut opt = AdamConfig::new().with_epsilon(1e-8).init();
    let mut pick = crate::fsutil::xorshift(0x9e37_79b9_7f4a_7c15);
    let bar = indicatif::ProgressBar::new(steps as u64);
    let mut losses = Vec::with_capacity(steps);
    for _ in 0..steps {
        let rows: Vec<usize> = (0..BATCH.min(n))
            .map(|_| (pick() % n as u64) as usize)
            .collect();
        let gather = |values: &[f64], d: usize| -> Vec<f32> {
            rows.iter()
                .flat_map(|&r| {
                    values[r * 29 * d..(r + 1) * 29 * d]
                        .iter()
                        .map(|&v| v as f32)
                })
                .collect()
        };
        let b = rows.len();
        let x = Tensor::<3>::from_data(
            TensorData::new(gather(&train.points2d, 2), [b, 29, 2]),
            &device,
        );
        let y = Tensor::<3>::from_data(
            TensorData::new(gather(&train.points3d, 3), [b, 29, 3]),
            &device,
        );
        let loss = MseLoss::new().forward(net.forward(x), y, Reduction::Mean);
        losses.push(loss.clone().into_scalar::<f32>());
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = opt.step(1e-3, net, grads);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len().max(1) as f32;
    let tenth = (steps / 10).max(1);
    println!(
        "{steps} steps on {n} frames: MSE {:.1} mm² (first {tenth} steps) -> {:.1} mm² (last {tenth})",
        mean(&losses[..tenth.min(losses.len())]),
        mean(&losses[losses.len().saturating_sub(tenth)..])
    );
    let model = Model::Lifter(Lifter::GraphUNet(net.valid()));
    save_burnpack(&model, &ModelConfig::graph_unet(), checkpoint)?;
    println!("saved {}", checkpoint.display());
    Ok(())
}
