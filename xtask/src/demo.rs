//! `cargo xtask demo`: the main job end to end on data generated here (the licensed datasets
//! cannot be downloaded), each step a call of the libraries.
//!
//! 1. Renders a synthetic FPHA-format tree (`OUT/fpha`): every colour frame rendered (hands
//!    sampled from the real FPHA statistics holding the tree's models, textured backgrounds) at
//!    a reduced size, skeletons, object poses, object models, split and info files, with the
//!    real release's quirks.
//! 2. Checks it.
//! 3. Prepares the HOPE `.npy` files with the official script's boxes (`OUT/hope-npy`).
//! 4. Draws one frame's annotation on its image (`OUT/overlay.png`).
//! 5. Scores a noisy "prediction" of the test split (`OUT/report`: metrics, tables, plots).
//! 6. Writes, checks and prepares HO-3D, ObMan and DexYCB trees ([`datasets`]).
//! 7. Trains a Graph U-Net (2D → 3D) on the FPHA train split and evaluates it on test, also on
//!    noisy ground-truth 2D ([`training::graph_unet`]).
//! 8. Trains HOPE-Net-ResNet10 from the rendered images by [`hope_train::Preset::Demo`]: its
//!    Graph U-Net stage beside step 7, then the whole network end to end, resuming that run;
//!    evaluates it against the mean pose of the training split on the test split and on a
//!    held-out tree rendered with another seed ([`training::hopenet_from_images`]).

use std::path::Path;

use anyhow::{ensure, Context};
use hope_data::fpha::synth::{write_tree, SynthConfig, SynthImages};
use hope_data::fpha::{check, prepare_tree, Part, PrepareOptions, Prepared};
use hope_data::npy::{f64_npy, write_atomic};
use hope_data::rng::XorShift64;
use hope_data::Export;
use hope_eval::report::{score_arrays, ScoreRequest, StoredOrder, Units};
use hope_eval::{Alignment, Keypoints};
use hope_geom::ObbMethod;

mod datasets;
mod training;

/// Standard deviation of the synthetic prediction's noise, mm.
const NOISE_MM: f64 = 12.0;
/// Seed of that noise.
const NOISE_SEED: u64 = 0x2545_f491_4f6c_dd1d;
/// Size the demo's frames are rendered at (the FPHA colour camera scaled down; labels stay in
/// its 1920×1080 pixels); the quick demo's.
const RENDER_SIZE: [(u32, u32); 2] = [(256, 144), (128, 72)];
/// Rendered sequences per subject and action (6 frames each; sequences 1 and 3 are the HOPE
/// split's validation and test); the quick demo's. With the recipe's five end-to-end epochs,
/// twice the scenes at half the frames read worse (56.6 / 55.9 mm against 51.6 / 54.8): the
/// recipe is short of steps, not of scenes.
const SEQUENCES: [u32; 2] = [200, 6];
/// The frame drawn in step 4.
const OVERLAY_FRAME: &str = "Subject_1/put_salt/2/0";

/// The rendered tree of step 1.
fn tree_config(quick: bool) -> SynthConfig {
    let q = usize::from(quick);
    SynthConfig {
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
        sequences: SEQUENCES[q],
        frames: 6,
        images: SynthImages::Render,
        size: RENDER_SIZE[q],
        quirks: true,
        seed: 2020,
    }
}

/// The demo (see the module docs).
pub fn run(quick: bool, out: &Path) -> anyhow::Result<()> {
    let config = tree_config(quick);
    let npy = out.join("hope-npy");
    let prepared = fpha_steps(&config, out, &npy)?;
    score_noisy_prediction(&prepared, out, &npy)?;
    datasets::run(quick, out)?;
    // Step 8's first stage (the Graph U-Net alone on noisy ground-truth 2D) and step 7 are
    // small networks whose steps keep one core busy each: they train side by side.
    let recipe = training::recipe(quick, &npy)?;
    let first = std::thread::scope(|s| {
        let first = s.spawn(|| training::first_stage(&recipe, out, &npy));
        training::graph_unet(quick, out, &npy)?;
        first
            .join()
            .map_err(|_| anyhow::anyhow!("step 8's first stage panicked"))?
    })?;
    training::hopenet_from_images(quick, (out, &npy), &config, &recipe, &first)?;
    println!(
        "\ndemo outputs in {}: fpha/, hope-npy/, overlay.png, report/, ho3d/, ho3d-npy/, obman/, obman-npy/, dexycb/, dexycb-npy/, train-graphunet/ (config.json, metrics.csv, curves.png, last.bpk, best.bpk), eval/, train-hopenet/, eval-hopenet/ (overlay-test.png), fpha-heldout/, heldout-npy/, eval-heldout/ (overlay-train.png)",
        out.display()
    );
    Ok(())
}

/// Steps 1–4: the FPHA tree rendered, checked, prepared into `npy` and one frame overlaid.
fn fpha_steps(config: &SynthConfig, out: &Path, npy: &Path) -> anyhow::Result<Prepared> {
    let tree = out.join("fpha");
    let _ = std::fs::remove_dir_all(&tree);
    let (w, h) = config.size;
    println!("== 1. rendered FPHA tree ({w}×{h} frames)");
    let synth = write_tree(&tree, config)?;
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
        "{} sequences, {} skeleton frames projected ({} with a joint outside the image); {} empty, {} CRLF file(s); {} missing pose line(s)",
        report.counts.values().map(|c| c.sequences).sum::<usize>(),
        report.frames_projected,
        report.frames_outside_image,
        report.empty_files.len(),
        report.crlf_files.len(),
        report.missing_poses.len(),
    );
    ensure!(
        !report.has_errors(),
        "malformed files in {}:\n{}",
        tree.display(),
        report.to_text()
    );

    println!("\n== 3. prepare fpha --obb min-volume (the official script's boxes)");
    let options = PrepareOptions {
        obb: ObbMethod::MinVolume,
        ..Default::default()
    };
    let prepared = prepare_tree(&tree, npy, &options, |_, _| {})?;
    for part in Part::ALL {
        let d = &prepared.parts[&part];
        let outside = 100.0 * d.outside_image as f64 / d.images.len().max(1) as f64;
        println!(
            "{:<5} {:>7} frames, {outside:>5.1}% with a keypoint outside the image",
            part.name(),
            d.images.len()
        );
    }
    print!("{}", prepared.skip_report());
    prepared.check_refusals()?;

    println!("\n== 4. overlay fpha --frame {OVERLAY_FRAME}");
    crate::fpha::run_overlay(
        &tree,
        OVERLAY_FRAME,
        ObbMethod::MinVolume,
        &out.join("overlay.png"),
    )?;
    Ok(prepared)
}

/// Step 5: the test split's ground truth plus N(0, [`NOISE_MM`]²) per coordinate, scored with a
/// report folder.
fn score_noisy_prediction(prepared: &Prepared, out: &Path, npy: &Path) -> anyhow::Result<()> {
    println!(
        "\n== 5. score a noisy prediction of the test split (σ = {NOISE_MM} mm per coordinate)"
    );
    let test = &prepared.parts[&Part::Test];
    let n = test.images.len();
    let mut noise = XorShift64::new(NOISE_SEED);
    let pred: Vec<f64> = test
        .points3d
        .iter()
        .map(|v| v + NOISE_MM * noise.normal())
        .collect();
    let pred_path = out.join("prediction-test.npy");
    write_atomic(&pred_path, &f64_npy(&[n, 29, 3], &pred)).context("writing the prediction")?;
    let request = ScoreRequest {
        units: Units::Mm,
        order: StoredOrder::Hope,
        alignment: Alignment::None,
        wrist_only: false,
        labels: [&pred_path, &npy.join("points3d-test.npy")].map(|p| p.display().to_string()),
        name: "prediction-test".into(),
        report: Some(out.join("report")),
    };
    // The ground truth as the prepared file holds it.
    let gt = crate::npy::read_keypoints(&npy.join("points3d-test.npy"))?;
    let scored = score_arrays(Keypoints::new(pred, [n, 29, 3])?, gt, &request)?;
    let m = &scored.scored.result.measures;
    let parts = hope_eval::breakdown::breakdown(m);
    println!(
        "report: {} files in {}",
        scored.files.len(),
        out.join("report").display()
    );
    println!(
        "MPJPE {:.2} mm (hand {:.2}, object corners {:.2}), 3D PCK AUC (0–50 mm) {:.3}",
        m.epe_mean,
        parts.hand.unwrap_or(f64::NAN),
        parts.object.unwrap_or(f64::NAN),
        m.auc
    );
    Ok(())
}
