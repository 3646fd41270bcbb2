//! `cargo xtask eval`: runs a checkpoint over a HOPE `.npy` split and writes the report folder
//! ([`hope_train::eval::evaluate_checkpoint`]); `--noise` adds the paper's robustness experiment.

use std::path::PathBuf;

use hope_eval::Alignment;
use hope_train::eval::{evaluate_checkpoint, EvalOptions};

use crate::predict::RunnerArgs;
use crate::score::Units;

/// The flags of `eval`.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// The checkpoint and how to run it (see `predict`).
    #[command(flatten)]
    pub runner: RunnerArgs,
    /// Directory with `images-`, `points2d-`, `points3d-{split}.npy` (what `prepare` writes).
    #[arg(long)]
    pub data: PathBuf,
    /// Which split.
    #[arg(long, default_value = "test")]
    pub split: String,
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
    /// Also score the mean pose of this split (e.g. train): the baseline to beat.
    #[arg(long)]
    pub baseline: Option<String>,
    /// Size the 2D labels refer to, WIDTHxHEIGHT (FPHA: 1920x1080), for the overlay when the
    /// frames are stored smaller (default: the frame's own size).
    #[arg(long, value_parser = crate::fpha::parse_size)]
    pub label_size: Option<(u32, u32)>,
}

impl EvalArgs {
    /// The library's options.
    pub fn options(&self) -> EvalOptions {
        let r = &self.runner;
        EvalOptions {
            checkpoint: r.checkpoint.clone(),
            model: r.model.config(r.encoder),
            data: self.data.clone(),
            split: self.split.clone(),
            report: self.report.clone(),
            noise: self.noise.clone(),
            seed: self.seed,
            align: self.align,
            mm_per_unit: if self.units == Units::M { 1000.0 } else { 1.0 },
            image_root: r.image_root.clone(),
            image_size: r.image_size,
            batch: r.batch,
            device: r.device,
            baseline: self.baseline.clone(),
            label_size: self.label_size,
        }
    }
}

/// Runs `eval` and prints the JSON summary.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let report = evaluate_checkpoint(&args.options())?;
    println!("{}", serde_json::to_string_pretty(&report.to_json())?);
    eprintln!("eval: report in {}", args.report.display());
    Ok(())
}
