//! `cargo xtask eval`: runs a checkpoint over a HOPE `.npy` split and writes the report folder
//! ([`hope_train::eval::evaluate_checkpoint`]); `--noise` adds the paper's robustness experiment.

use std::path::PathBuf;

use hope_eval::Alignment;
use hope_model::resnet::ResNetDepth;
use hope_train::config::parse_encoder;
use hope_train::eval::{evaluate_checkpoint, EvalOptions};
use hope_train::{DeviceKind, ModelKind};

use crate::score::Units;

/// The flags of `eval`.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// PyTorch state_dict, hope-rs Burnpack file or a run's best.bpk / last.bpk (see `predict`).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Directory with `images-`, `points2d-`, `points3d-{split}.npy` (what `prepare` writes).
    #[arg(long)]
    pub data: PathBuf,
    /// Which split.
    #[arg(long, default_value = "test")]
    pub split: String,
    /// Which network a PyTorch checkpoint holds.
    #[arg(long, default_value = "hopenet")]
    pub model: ModelKind,
    /// HOPE-Net's encoder in a PyTorch checkpoint.
    #[arg(long, default_value = "resnet50", value_parser = parse_encoder)]
    pub encoder: ResNetDepth,
    /// Report folder.
    #[arg(long)]
    pub report: PathBuf,
    /// Comma-separated σ values (px): also evaluate the 2D → 3D network on ground-truth 2D plus
    /// N(0, σ²) noise per coordinate.
    #[arg(long, value_delimiter = ',')]
    pub noise: Vec<f64>,
    /// Seed of the noise.
    #[arg(long, default_value_t = 2020)]
    pub seed: u64,
    /// none | root | procrustes | scale-trans.
    #[arg(long, default_value = "none")]
    pub align: Alignment,
    /// Units of the 3D labels (and so of the predictions).
    #[arg(long, value_enum, default_value = "mm")]
    pub units: Units,
    /// Directory that relative image paths are relative to.
    #[arg(long)]
    pub image_root: Option<PathBuf>,
    /// Side the images are resized to (default: the size a training run's checkpoint was trained
    /// at, else 224).
    #[arg(long)]
    pub image_size: Option<u32>,
    /// Frames per forward pass.
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// cpu | cuda | wgpu.
    #[arg(long, default_value = "cpu")]
    pub device: DeviceKind,
}

impl EvalArgs {
    /// The library's options.
    pub fn options(&self) -> EvalOptions {
        EvalOptions {
            checkpoint: self.checkpoint.clone(),
            model: self.model.config(self.encoder),
            data: self.data.clone(),
            split: self.split.clone(),
            report: self.report.clone(),
            noise: self.noise.clone(),
            seed: self.seed,
            align: self.align,
            mm_per_unit: if self.units == Units::M { 1000.0 } else { 1.0 },
            image_root: self.image_root.clone(),
            image_size: self.image_size,
            batch: self.batch,
            device: self.device,
        }
    }
}

/// Runs `eval` and prints the JSON summary.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let json = evaluate_checkpoint(&args.options())?;
    println!("{}", serde_json::to_string_pretty(&json)?);
    eprintln!("eval: report in {}", args.report.display());
    Ok(())
}
