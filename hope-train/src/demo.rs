//! The values of the demo's recipe ([`crate::Preset::Demo`]): what `cargo xtask demo` trains
//! HOPE-Net-ResNet10 with on its rendered FPHA tree, each chosen by a measurement on that tree
//! (the measurements, with their commands, are in `docs/measurements.md`).

/// The recipe's description in a run's `config.json`.
pub const PRESET_DESCRIPTION: &str =
    "demo (Graph U-Net on noisy ground-truth 2D, then end to end; normalised labels)";

/// Side of HOPE-Net's input (the paper's 224 is ~16× the work): 48² px read 53.6 / 55.4 mm
/// (test / held-out 3D) against 56²'s 50.3 / 53.7, whose end-to-end epochs took ~1.2× as long.
pub const IMAGE_SIZE: usize = 56;
/// … in the quick demo.
pub const QUICK_IMAGE_SIZE: usize = 32;

/// Epochs of the Graph U-Net stage (half as many read 51.0 / 53.9 mm against 48.5 / 53.7).
pub const GRAPH_UNET_EPOCHS: usize = 40;
/// … in the quick demo.
pub const QUICK_GRAPH_UNET_EPOCHS: usize = 10;
/// Batch of the demo's Graph U-Nets (its step 7 and this recipe's first stage; the official
/// recipe's is 64): their steps are small enough that their count sets the time.
pub const GRAPH_UNET_BATCH: usize = 256;
/// Learning rate of the demo's Graph U-Nets at [`GRAPH_UNET_BATCH`] (the official 1e-3 is for
/// batch 64).
pub const GRAPH_UNET_LR: f64 = 3e-3;
/// σ (px per coordinate) of the noise on ground-truth 2D in the Graph U-Net stage, about the
/// error the encoder reaches, so that it learns to lift 2D as noisy as what it will get
/// (trained with σ = 20 it lifts GT 2D + N(0, 100²) to 53.9 mm, with σ = 100 to 45.8 mm).
pub const GRAPH_UNET_NOISE_PX: f64 = 100.0;

/// Epochs of the end-to-end stage.
pub const END_TO_END_EPOCHS: usize = 6;
/// … in the quick demo.
pub const QUICK_END_TO_END_EPOCHS: usize = 6;
/// Batch of the end-to-end stage: `run_train.sh`'s 64 (its epochs take ~12 % less time than
/// batch 32's on 2 cores, at the same validation error after 4 epochs).
pub const END_TO_END_BATCH: usize = 64;
/// Initial learning rate of the end-to-end stage, annealed to 0 along a half cosine: twice the
/// official rate, for batch 64 from an untrained encoder.
pub const END_TO_END_LR: f64 = 2e-3;
/// Weight of the 3D term in the end-to-end loss (the 2D terms have 1): weight 3 against 1 read
/// 52.2 against 54.0 mm on validation; weight 6 was worse than 3 (55.5 / 56.6 mm against 51.6 /
/// 54.8 over five epochs).
pub const END_TO_END_3D_WEIGHT: f64 = 3.0;

/// Batch of every stage in the quick demo.
pub const QUICK_BATCH: usize = 8;
