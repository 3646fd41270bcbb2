//! `cargo xtask predict`: runs a HOPE-Net, Graph U-Net or GraphNet checkpoint over 2D keypoints
//! or images and writes the predictions as float64 `.npy` ([`hope_train::predict`]).

use std::path::PathBuf;

use anyhow::bail;
use hope_model::resnet::ResNetDepth;
use hope_train::config::parse_encoder;
use hope_train::predict::{image_paths, predict, PredictInput, Runner};
use hope_train::{DeviceKind, ModelKind};

use crate::npy::read_keypoints;

/// The flags that load a checkpoint for inference (`predict`, `eval`).
#[derive(clap::Args, Debug, Clone)]
pub struct RunnerArgs {
    /// PyTorch state_dict (zip or legacy, with or without `module.`), a hope-rs Burnpack file or
    /// a training run's last.bpk / best.bpk (which carry their own config: `--model`/`--encoder`
    /// are then ignored).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Which network a PyTorch checkpoint holds: hopenet | graphunet | graphnet | fully-connected.
    #[arg(long, default_value = "hopenet")]
    pub model: ModelKind,
    /// HOPE-Net's encoder in a PyTorch checkpoint (the official HopeNet builds ResNet50).
    #[arg(long, default_value = "resnet50", value_parser = parse_encoder)]
    pub encoder: ResNetDepth,
    /// Directory that relative image paths are relative to (default: the current directory,
    /// as in the official loader).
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

impl RunnerArgs {
    /// The checkpoint, loaded.
    pub fn load(&self) -> anyhow::Result<Runner> {
        let runner = Runner::load(
            &self.checkpoint,
            &self.model.config(self.encoder),
            self.batch,
            self.device,
        )?;
        Ok(match self.image_size {
            Some(size) => runner.with_image_size(size),
            None => runner,
        })
    }
}

/// The flags of `predict`.
#[derive(clap::Args, Debug, Clone)]
pub struct PredictArgs {
    /// The checkpoint and how to run it.
    #[command(flatten)]
    pub runner: RunnerArgs,
    /// N×29×2 float32/float64 2D keypoints (a lifter's input; a HOPE-Net runs its Graph U-Net stage
    /// on them and writes points3d.npy alone).
    #[arg(long, conflicts_with = "images", required_unless_present = "images")]
    pub points2d: Option<PathBuf>,
    /// 1-D numpy string array of image paths (as `images-*.npy`; HOPE-Net input).
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `predict`.
pub fn run(args: &PredictArgs) -> anyhow::Result<()> {
    let runner = args.runner.load()?;
    let input = match (&args.images, &args.points2d) {
        (Some(list), _) => {
            PredictInput::Images(image_paths(list, args.runner.image_root.as_deref())?)
        }
        (None, Some(points)) => {
            let kp = read_keypoints(points)?;
            if kp.k() != 29 || kp.d() != 2 {
                bail!(
                    "{}: expected N×29×2 keypoints, got {:?}",
                    points.display(),
                    kp.shape()
                );
            }
            PredictInput::Points2d(kp.as_slice().to_vec())
        }
        (None, None) => bail!("give --points2d or --images"),
    };
    let frames = match &input {
        PredictInput::Images(p) => p.len(),
        PredictInput::Points2d(p) => p.len() / 58,
    };
    let bar = crate::fsutil::frames_bar(frames)?;
    let p = predict(&runner, &input, &args.out, |n| bar.inc(n as u64))?;
    bar.finish_and_clear();
    for path in &p.removed {
        eprintln!(
            "predict: removed {} (an earlier run's 2D; 2D input gives 3D alone)",
            path.display()
        );
    }
    eprintln!(
        "predict: {} frames with {} → {}",
        p.frames,
        runner.config.describe(),
        args.out.display()
    );
    Ok(())
}
