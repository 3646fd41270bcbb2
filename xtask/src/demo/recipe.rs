//! The demo's HOPE-Net recipe (step 8): its stages, rates, batch and image size, with the
//! variants measured on the way to it.

use std::path::Path;

use hope_model::resnet::ResNetDepth;
use hope_train::schedule::{Anneal, StepLr};
use hope_train::{ModelKind, Preset, Stage, StageSelection};

/// Side of HOPE-Net's input in the demo (the paper's 224 is ~16× the work). At 96² px two encoder
/// epochs on 100 sequences gave the same validation 2D as at 64², 119 px, for 1.6× the time. With
/// this recipe's stages, 48² px read 53.6 / 55.4 mm (test / held-out 3D) against 56² px's
/// 50.3 / 53.7, whose end-to-end epochs took ~1.2× as long (see [`hopenet_recipe`]).
const HOPENET_IMAGE_SIZE: usize = 56;
/// … and in the quick demo.
const QUICK_HOPENET_IMAGE_SIZE: usize = 32;
/// Initial learning rate of the demo's end-to-end stage (annealed to 0 over the stage): twice
/// the official `run_train.sh` rate, for batch 64 from an untrained encoder (at batch 32 after
/// the encoder stage, 1e-3 and 2e-3 read alike).
const END_TO_END_LR: f64 = 2e-3;
/// Epochs of the demo's end-to-end stage.
const END_TO_END_EPOCHS: usize = 6;
/// … and in the quick demo.
const QUICK_END_TO_END_EPOCHS: usize = 6;
/// Batch of the demo's end-to-end stage: `run_train.sh`'s 64 (its epochs take ~12 % less time
/// than batch 32's on 2 cores, at the same validation error after 4 epochs).
const END_TO_END_BATCH: usize = 64;
/// Weight of the 3D term in the end-to-end loss (the 2D terms have 1). Four end-to-end epochs
/// from the same checkpoint, weight 3 against 1: validation 3D 52.2 against 54.0 mm, held-out
/// tree 56.4 against 57.3, test split 56.0 against 54.8 (its 138 frames move ±3 mm with the data
/// order alone); the validation 2D, which meets its target with room to spare, 100.4 against
/// 97.6 px. Five end-to-end epochs at weight 6 (Session 29, `xtask train --config` on the demo's
/// tree, the demo's stages otherwise): test 55.5 mm, held-out 56.6 (validation 54.6), against
/// 51.6 / 54.8 for five at weight 3: a heavier 3D term does not buy back an epoch.
const END_TO_END_3D_WEIGHT: f64 = 3.0;
/// σ (px per coordinate) of the noise on ground-truth 2D in the Graph U-Net stage: chosen when
/// the demo trained its encoder first, about the error that encoder reached (~145 px EPE at
/// 64² px), so that the Graph U-Net learns to lift 2D as noisy as what it will get (the end to
/// end stage's refined 2D now reaches ~100 px on validation). Measured on the demo's tree, 40
/// epochs each: trained with σ = 20 it lifts GT 2D + N(0, 100²) to 53.9 mm, trained with
/// σ = 100 to 45.8 mm (27.5 vs 40.0 mm on clean 2D).
const GRAPH_UNET_NOISE_PX: f64 = 100.0;

/// Epochs of the demo's Graph U-Net stage (step 8, before end to end). In the whole demo at
/// 95216af, half as many (the rate halving every 5) saved 18 s and read 3D 51.0 / 53.9 mm
/// (2.03× / 2.03×, test split / held-out tree) against 48.5 / 53.7 (2.13× / 2.03×) with 40.
const GRAPH_UNET_EPOCHS: usize = 40;

/// Batch of the demo's Graph U-Nets: step 7's and step 8's first stage (the official recipe's
/// is 64). Their steps are small enough that their count sets the time: step 7's 40 epochs at
/// batch 64 and 1e-3 took 34 s to a best validation MPJPE of 20.1 mm (test 19.8 mm); at batch
/// 256 and [`GRAPH_UNET_DEMO_LR`], 22 s to 19.9 mm (`cargo xtask train --config` on the demo's
/// tree). Step 8's stage took ~38 s at batch 64 and ~24 s at 256 (Session 27, in the whole demo:
/// 3D 50.9 / 53.9 mm, 2.04× / 2.03×, against 48.5 / 53.7 at batch 64 with the earlier step); it
/// now trains beside step 7 (Session 28: the demo's steps other than the end-to-end epochs took
/// 68 s against 90 s, back to back).
pub(super) const GRAPH_UNET_DEMO_BATCH: usize = 256;
/// Learning rate of the demo's Graph U-Nets at [`GRAPH_UNET_DEMO_BATCH`] (the official 1e-3 is
/// for batch 64).
pub(super) const GRAPH_UNET_DEMO_LR: f64 = 3e-3;

/// The demo's HOPE-Net recipe: the Graph U-Net alone on noisy ground-truth 2D (the paper's
/// first stage for it), then the whole cascade end to end from an untrained encoder, at batch
/// 64 as the released `run_train.sh` trains it, with labels normalised on the training split and
/// the rate annealed along a half cosine, at a small image size. The 2D terms have weight 1 and
/// the 3D term [`END_TO_END_3D_WEIGHT`] (the labels are normalised, so the terms are comparable;
/// the paper's α = β = 0.1 weigh raw pixels against millimetres).
///
/// # Measured
/// With the whole demo (`time cargo xtask demo`, test split / held-out tree,
/// 3D MPJPE in mm against 103.6 / 109.2 from the mean pose), all with the paper's stage
/// order (encoder ×1 → Graph U-Net ×40 → graph part ×1 → end to end) before Session 24:
/// - 64² px, StepLR, end to end ×1 at a constant 3e-4 (Session 21): 59.3 / 63.8, 9 min 7 s;
/// - 64² px, annealed stages, end to end ×2: 58.9 / 62.7, 8 min 44 s;
/// - 48² px, annealed stages, end to end ×4 from 3e-4: 59.6 / 59.9, 9 min 37 s;
/// - 64² px, the same: 53.7 / 55.7 (1.93× / 1.96×), 14 min 11 s;
/// - 48² px, end to end ×4 from 1e-3 (batch 32): 56.1 / 56.8 (1.85× / 1.92×), 13 min 47 s
///   on a slow host (training 723 s); ×5: 54.6 / 56.1, 18 min 36 s.
///
/// Its end-to-end stage rerun from its graph-part checkpoint (`xtask train --init`,
/// another data order, 4 epochs): from 1e-3 54.8 / 57.3; from 2e-3 55.2 / 57.1; 3D weight
/// 3: 56.0 / 56.4 (validation 52.2 mm against 54.0); 3D weight 3 at batch 64 from 2e-3:
/// 55.0 / 56.5 with ~12 % shorter epochs.
///
/// This recipe (Session 24) drops the encoder and graph-part stages and spends their time
/// on end-to-end epochs at batch 64 (`xtask train --config` on the demo's tree, best.bpk):
/// - 48² px, end to end ×6: 53.6 / 55.4 (1.93× / 1.97×), training 9 min 45 s;
/// - 56² px, end to end ×6 (this recipe): 50.3 / 53.7 (2.06× / 2.03×), 12 min 24 s; in
///   the whole demo 14 min 25 s, training 795 s (end-to-end epochs 117–138 s); after
///   368be74 (Winograd on layers 2–4), on another day's host, 49.6 / 54.0 (2.09× /
///   2.02×), the whole demo 12 min 47 s, training 698 s (end-to-end epochs 108–114 s);
///   after Session 26's step (bd8ef06, 95216af; ~1.12× faster) and step 7 at batch 256,
///   48.5 / 53.7 (2.13× / 2.03×), the whole demo 11 min 37 s, training 641 s
///   (end-to-end epochs 96–105 s, a noisy host); after Session 27 (45c9b01: 2×2 layers as
///   dense products; d20fae5: batched rendering; the Graph U-Net stage at batch 256),
///   50.9 / 53.9 (2.04× / 2.03×), the whole demo 14 min 29 s against 15 min 39 s for the
///   code before it, back to back in a slow spell of the host (training 800 s against 864;
///   end-to-end epochs 115–138 s against 124–144); 11 min 49 s in an earlier spell;
///   after Session 29's convolutions by output pixel (hope-model's conv_train/pixels.rs),
///   50.9 / 53.3 (2.04× / 2.05×), the whole demo 12 min 6 s against 12 min 18 s back to
///   back (end-to-end stage 658 s against 661); on 24 Dec 2026's host (an AMD EPYC with
///   AVX-512, 2 cores), 48.5 / 52.8 (2.14× / 2.07×), the whole demo 5 min 8 s, the
///   end-to-end stage 273 s (epochs 44–49 s);
/// - 56² px, end to end ×6 with progressive resizing (epochs 1–2 at 40² px, 3–4 at 48²,
///   the rest and validation at 56²; Session 30, the same host, back to back):
///   53.0 / 54.0 (1.95× / 2.02×), the end-to-end stage 274 s (epochs 37–57 s: on that
///   host a 40² px epoch costs ~0.85 of a 56² one, and each new side decodes every JPEG
///   again), so no time saved; the stage option was dropped;
/// - 56² px, end to end ×5: 51.6 / 54.8 (2.01× / 1.99×), 8 min 44 s in a faster spell
///   of the host (its epochs 88–110 s).
///
/// Continuing the first 64² px recipe above with three more annealed end-to-end epochs
/// (+~10 min) had reached 50.1 / 53.2 mm.
pub fn hopenet_recipe(quick: bool, npy: &Path) -> anyhow::Result<hope_train::TrainingConfig> {
    let preset = Preset::Paper;
    let stage = |stage: Stage, epochs: usize, batch: usize, noise: f64| {
        let mut s = preset.stage(stage);
        s.epochs = epochs;
        s.batch = batch;
        s.loss = hope_train::config::LossWeights::new(1.0, 1.0, 1.0);
        s.noise_px = noise;
        if stage == Stage::GraphUNet {
            // Many short epochs: the rate halves every quarter of the stage (the quick demo's
            // few epochs keep one rate).
            s.schedule = StepLr::new(if quick { epochs } else { epochs / 4 }, 0.5);
        } else {
            // A few long epochs: the rate falls along a half cosine from the stage's first step
            // to its last (the StepLR factor 1 keeps it out of the way).
            s.schedule = StepLr::new(1, 1.0);
            s.anneal = Some(Anneal::Cosine);
        }
        s
    };
    let end_to_end = |epochs: usize, batch: usize| {
        let mut s = stage(Stage::EndToEnd, epochs, batch, 0.0);
        s.optimizer.lr = END_TO_END_LR;
        s.loss = hope_train::config::LossWeights::new(1.0, 1.0, END_TO_END_3D_WEIGHT);
        s
    };
    let stages = if quick {
        vec![
            stage(Stage::GraphUNet, 10, 8, GRAPH_UNET_NOISE_PX),
            end_to_end(QUICK_END_TO_END_EPOCHS, 8),
        ]
    } else {
        // The recipes measured on the way to this one: the doc comment above.
        vec![
            {
                let mut s = stage(
                    Stage::GraphUNet,
                    GRAPH_UNET_EPOCHS,
                    GRAPH_UNET_DEMO_BATCH,
                    GRAPH_UNET_NOISE_PX,
                );
                s.optimizer.lr = GRAPH_UNET_DEMO_LR;
                s
            },
            end_to_end(END_TO_END_EPOCHS, END_TO_END_BATCH),
        ]
    };
    let mut config = preset.config(
        ModelKind::HopeNet.config(ResNetDepth::ResNet10),
        StageSelection::All,
    )?;
    config.preset =
        "demo (Graph U-Net on noisy ground-truth 2D, then end to end; normalised labels)".into();
    config.stages = stages;
    config.image_size = if quick {
        QUICK_HOPENET_IMAGE_SIZE
    } else {
        HOPENET_IMAGE_SIZE
    };
    config.normalization = Some(hope_train::Normalization::fit_dir(npy)?);
    config.validate()?;
    Ok(config)
}
