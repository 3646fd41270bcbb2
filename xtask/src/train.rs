//! `cargo xtask train`: parses the flags into a [`TrainingConfig`] and [`TrainOptions`] and calls
//! [`hope_train::train`].

use std::path::PathBuf;

use anyhow::Context;
use hope_train::config::parse_encoder;
use hope_train::resolve::ConfigRequest;
use hope_train::{
    DeviceKind, ModelKind, Overrides, StageSelection, TrainError, TrainOptions, TrainingConfig,
};

/// The flags of `train`.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainArgs {
    /// HOPE `.npy` folder (what `prepare` writes): images-, points2d-, points3d-{train,val}.npy.
    #[arg(long)]
    pub data: PathBuf,
    /// The run folder (config.json, metrics.csv, curves.png, last.bpk, best.bpk).
    #[arg(long)]
    pub out: PathBuf,
    /// official | paper | demo | demo-quick | FILE.json (a full TrainingConfig, e.g. a run's
    /// config.json).
    #[arg(long, default_value = "official")]
    pub config: String,
    /// all (the preset's sequence) | encoder | graphunet | graphnet | end-to-end.
    #[arg(long)]
    pub stage: Option<StageSelection>,
    /// hopenet | graphunet | graphnet | fully-connected (other ablation variants: --config FILE).
    #[arg(long)]
    pub model: Option<ModelKind>,
    /// HOPE-Net's encoder: resnet10 | resnet18 | resnet50 (default: the preset's).
    #[arg(long, value_parser = parse_encoder)]
    pub encoder: Option<hope_model::resnet::ResNetDepth>,
    /// Epochs of every stage.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Frames per step.
    #[arg(long)]
    pub batch: Option<usize>,
    /// Initial learning rate of every stage.
    #[arg(long)]
    pub lr: Option<f64>,
    /// Side of the network's square input in pixels.
    #[arg(long)]
    pub image_size: Option<usize>,
    /// Decode JPEG frames downscaled in the DCT domain first (Pillow's `draft`: 1/2, 1/4 or
    /// 1/8, still at least the image size), then resize: faster on large frames, not the
    /// official preprocessing.
    #[arg(long)]
    pub jpeg_draft: bool,
    /// What relative image paths are relative to (default: the current directory).
    #[arg(long)]
    pub image_root: Option<PathBuf>,
    /// The resized-frame cache (default RUN/cache).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Pack each split's resized frames in one file (CACHE/packed/, written once, checked by
    /// size and content hash) instead of a file per frame.
    #[arg(long)]
    pub packed_cache: bool,
    /// Initial weights: a Burnpack file, a run folder (its best.bpk) or a PyTorch state_dict.
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Seed of the initial weights, the data order and the noise.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Validate every N epochs.
    #[arg(long)]
    pub val_every: Option<usize>,
    /// Write last.bpk every N epochs.
    #[arg(long)]
    pub checkpoint_every: Option<usize>,
    /// Keep the last N numbered checkpoints.
    #[arg(long)]
    pub keep: Option<usize>,
    /// Millimetres per unit of the 3D labels (1000 for HO-3D / ObMan).
    #[arg(long)]
    pub mm_per_unit: Option<f64>,
    /// Normalise the labels with the train split's statistics (learns in far fewer steps than
    /// the official raw pixels and millimetres; predictions still come out in px and mm).
    #[arg(long)]
    pub normalize: bool,
    /// Continue the run in --out from its last.bpk (without other flags: with its config).
    #[arg(long)]
    pub resume: bool,
    /// Threads (bit-exact resumes need the same number).
    #[arg(long)]
    pub threads: Option<usize>,
    /// cpu | cuda | wgpu (GPUs need the `cuda` / `wgpu` feature).
    #[arg(long, default_value = "cpu")]
    pub device: DeviceKind,
}

impl TrainArgs {
    fn overrides(&self) -> Overrides {
        Overrides {
            epochs: self.epochs,
            batch: self.batch,
            lr: self.lr,
            image_size: self.image_size,
            jpeg_draft: self.jpeg_draft.then_some(true),
            seed: self.seed,
            val_every: self.val_every,
            checkpoint_every: self.checkpoint_every,
            keep: self.keep,
            mm_per_unit: self.mm_per_unit,
        }
    }

    /// The config the flags describe ([`ConfigRequest::resolve`]); `--resume` with no config
    /// flag takes the run's own.
    pub fn training_config(&self) -> anyhow::Result<TrainingConfig> {
        let request = ConfigRequest {
            config: self.config.clone(),
            stage: self.stage,
            model: self.model,
            encoder: self.encoder,
            overrides: self.overrides(),
            normalize: self.normalize,
            data: self.data.clone(),
            resume: self.resume.then(|| self.out.clone()),
        };
        Ok(request.resolve()?)
    }
}

/// Runs `train`; Ctrl-C writes a checkpoint and exits with 130.
pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
    let config = args.training_config()?;
    let options = TrainOptions {
        data: args.data.clone(),
        out: args.out.clone(),
        image_root: args.image_root.clone(),
        cache: args.cache.clone(),
        packed_cache: args.packed_cache,
        init: args.init.clone(),
        resume: args.resume,
        device: args.device,
        threads: args.threads,
        verbose: true,
        interrupt: Some(hope_train::interrupt::on_sigint()?),
        halt_after_steps: None,
        stop_after_stages: None,
    };
    match hope_train::train(&config, &options) {
        Ok(s) => {
            println!(
                "train: {} steps; best validation MPJPE {}; run in {}",
                s.steps,
                s.best
                    .map_or("–".into(), |(m, e)| format!("{m:.2} mm (epoch {e})")),
                s.run.display()
            );
            Ok(())
        }
        Err(e @ TrainError::Interrupted(_)) => {
            eprintln!("{e}");
            std::process::exit(hope_train::interrupt::SIGINT_EXIT_CODE)
        }
        Err(e) => Err(e).context("train"),
    }
}
