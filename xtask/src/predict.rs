//! `cargo xtask predict`: runs a HOPE-Net, Graph U-Net or GraphNet checkpoint over 2D keypoints
//! or images and writes the predictions as float64 `.npy`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use hope_data::frame::{network_input, NETWORK_IMAGE_SIZE as IMAGE_SIZE};
use hope_data::npy::{f64_array_bytes, read_strings, write_atomic};
use hope_model::burn::prelude::*;
use hope_model::checkpoint::{load_checkpoint, Model, ModelConfig};
use hope_model::hopenet::HopeNetConfig;
use hope_model::inference::{GraphUNetInference, HopeNetInference, HopeNetPrediction};
use hope_model::lifter::Lifter;
use hope_model::resnet::ResNetDepth;

use crate::npy::read_keypoints;

/// Nodes per frame.
const NODES: usize = 29;

/// `--model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelArg {
    /// The full cascade (needs `--images`).
    Hopenet,
    /// The Adaptive Graph U-Net, 2D → 3D (needs `--points2d`).
    Graphunet,
    /// The stand-alone GraphNet, 2D → 3D (needs `--points2d`).
    Graphnet,
}

/// `--encoder`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EncoderArg {
    /// BasicBlock [1, 1, 1, 1] (the paper).
    Resnet10,
    /// BasicBlock [2, 2, 2, 2].
    Resnet18,
    /// Bottleneck [3, 4, 6, 3] (the official `HopeNet`).
    Resnet50,
}

/// The flags of `predict`.
#[derive(clap::Args, Debug, Clone)]
pub struct PredictArgs {
    /// PyTorch state_dict (zip or legacy, with or without `module.`) or a hope-rs Burnpack file
    /// (which carries its own config: `--model`/`--encoder` are then ignored).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Which network a PyTorch checkpoint holds.
    #[arg(long, value_enum, default_value = "hopenet")]
    pub model: ModelArg,
    /// HOPE-Net's encoder in a PyTorch checkpoint (the official HopeNet builds ResNet50).
    #[arg(long, value_enum, default_value = "resnet50")]
    pub encoder: EncoderArg,
    /// N×29×2 float32/float64 2D keypoints (Graph U-Net / GraphNet input).
    #[arg(long, conflicts_with = "images", required_unless_present = "images")]
    pub points2d: Option<PathBuf>,
    /// 1-D numpy string array of image paths (as `images-*.npy`; HOPE-Net input).
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Directory that relative image paths are relative to (default: the current directory,
    /// as in the official loader).
    #[arg(long)]
    pub image_root: Option<PathBuf>,
    /// Frames per forward pass.
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
}

/// The config a PyTorch checkpoint is loaded into, from `--model` and `--encoder`.
pub fn model_config(model: ModelArg, encoder: EncoderArg) -> ModelConfig {
    let depth = match encoder {
        EncoderArg::Resnet10 => ResNetDepth::ResNet10,
        EncoderArg::Resnet18 => ResNetDepth::ResNet18,
        EncoderArg::Resnet50 => ResNetDepth::ResNet50,
    };
    match model {
        ModelArg::Hopenet => ModelConfig::HopeNet(HopeNetConfig::with_depth(depth)),
        ModelArg::Graphunet => ModelConfig::graph_unet(),
        ModelArg::Graphnet => ModelConfig::graph_net(),
    }
}

/// Predictions for a whole input, row-major float32 as computed.
#[derive(Debug, Default)]
pub struct Predictions {
    /// Frames.
    pub frames: usize,
    /// HOPE-Net's encoder 2D (`N×29×2`), empty for lifters.
    pub points2d_init: Vec<f32>,
    /// HOPE-Net's refined 2D, empty for lifters.
    pub points2d: Vec<f32>,
    /// `N×29×3`.
    pub points3d: Vec<f32>,
}

/// Frames from which lifting runs on Burn, and its batch size there.
pub const LIFT_BATCH: usize = 512;

/// A loaded checkpoint ready for inference on the plain-Rust engines of
/// `hope_model::inference`: HOPE-Net with its BatchNorms folded and each convolution one matrix
/// product, and the Graph U-Net (alone or HOPE-Net's last stage) as loops. Networks the engines
/// do not cover (gPool, the other lifters) run on Burn.
pub struct Runner {
    model: Model,
    /// What was loaded.
    pub config: ModelConfig,
    lift_engine: Option<GraphUNetInference>,
    image_engine: Option<HopeNetInference>,
    device: Device,
    batch: usize,
}

impl Runner {
    /// Loads `checkpoint` (a PyTorch file into `config`, or a Burnpack file with its own config).
    pub fn load(checkpoint: &Path, config: &ModelConfig, batch: usize) -> anyhow::Result<Self> {
        let device = Device::flex();
        let (model, config) = load_checkpoint(checkpoint, config, &device)?;
        let unet = match &model {
            Model::HopeNet(m) => Some(&m.graphunet),
            Model::Lifter(Lifter::GraphUNet(m)) => Some(m),
            Model::Lifter(_) => None,
        };
        let lift_engine = unet.and_then(|m| GraphUNetInference::new(m).ok());
        let image_engine = match &model {
            Model::HopeNet(m) => HopeNetInference::new(m).ok(),
            Model::Lifter(_) => None,
        };
        Ok(Self {
            model,
            config,
            lift_engine,
            image_engine,
            device,
            batch: batch.max(1),
        })
    }

    /// Whether the model takes images.
    pub fn is_hopenet(&self) -> bool {
        matches!(self.model, Model::HopeNet(_))
    }

    /// HOPE-Net over images, in batches with a progress bar.
    pub fn images(&self, paths: &[PathBuf]) -> anyhow::Result<Predictions> {
        let Model::HopeNet(net) = &self.model else {
            bail!(
                "images need a HOPE-Net checkpoint; {} takes 2D keypoints",
                self.config.describe()
            );
        };
        let bar = crate::fsutil::frames_bar(paths.len())?;
        let mut out = Predictions {
            frames: paths.len(),
            ..Default::default()
        };
        for chunk in paths.chunks(self.batch) {
            let o = match &self.image_engine {
                Some(engine) => {
                    let s = IMAGE_SIZE as usize;
                    engine.forward(&image_pixels(chunk)?, s, s)
                }
                None => {
                    let o = net.forward(image_batch(chunk, &self.device)?);
                    HopeNetPrediction {
                        points2d_init: values(o.points2d_init)?,
                        points2d: values(o.points2d)?,
                        points3d: values(o.points3d)?,
                    }
                }
            };
            out.points2d_init.extend(o.points2d_init);
            out.points2d.extend(o.points2d);
            out.points3d.extend(o.points3d);
            bar.inc(chunk.len() as u64);
        }
        bar.finish_and_clear();
        Ok(out)
    }

    /// The 2D → 3D network (a lifter, or HOPE-Net's Graph U-Net stage) over `N×29×2` keypoints:
    /// on the plain-Rust engine below [`LIFT_BATCH`] frames, on Burn in batches of at least that
    /// many above (`cargo bench -p hope-model`: at batch 512 Burn's node-major GEMMs take
    /// 3.5 ms, the engine's per-sample loops 6.9 ms; at batch 1, 124 µs against 27 µs).
    pub fn lift(&self, points2d: &[f64]) -> anyhow::Result<Vec<f32>> {
        let frames = points2d.len() / (NODES * 2);
        if let Some(engine) = self.lift_engine.as_ref().filter(|_| frames < LIFT_BATCH) {
            let x: Vec<f32> = points2d.iter().map(|&v| v as f32).collect();
            return Ok(engine.forward(&x));
        }
        let bar = crate::fsutil::frames_bar(frames)?;
        let mut out = Vec::with_capacity(frames * NODES * 3);
        let batch = self.batch.max(LIFT_BATCH);
        for start in (0..frames).step_by(batch) {
            let range = start..(start + batch).min(frames);
            let n = range.len();
            let x = points_batch(points2d, range, &self.device);
            let y = match &self.model {
                Model::HopeNet(m) => m.graphunet.forward(x),
                Model::Lifter(m) => m.forward(x),
            };
            out.extend(values(y)?);
            bar.inc(n as u64);
        }
        bar.finish_and_clear();
        Ok(out)
    }
}

fn values(t: Tensor<3>) -> anyhow::Result<Vec<f32>> {
    t.into_data()
        .try_to_vec::<f32>()
        .map_err(|e| anyhow::anyhow!("reading a prediction: {e:?}"))
}

/// Image paths of a `images-*.npy` list, resolved against `root`.
pub fn image_paths(list: &Path, root: Option<&Path>) -> anyhow::Result<Vec<PathBuf>> {
    Ok(image_paths_of(&read_strings(list)?, root))
}

/// `paths` resolved against `root` (relative ones only).
pub fn image_paths_of(paths: &[String], root: Option<&Path>) -> Vec<PathBuf> {
    paths
        .iter()
        .map(PathBuf::from)
        .map(|p| match root {
            Some(r) if p.is_relative() => r.join(p),
            _ => p,
        })
        .collect()
}

/// A batch of images as `[B, 3, 224, 224]` row-major values, decoded in parallel.
pub fn image_pixels(paths: &[PathBuf]) -> anyhow::Result<Vec<f32>> {
    use rayon::prelude::*;
    let images = paths
        .par_iter()
        .map(|p| network_input(p, IMAGE_SIZE))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(images.concat())
}

/// A batch of images as `[B, 3, 224, 224]`.
pub fn image_batch(paths: &[PathBuf], device: &Device) -> anyhow::Result<Tensor<4>> {
    let s = IMAGE_SIZE as usize;
    Ok(Tensor::from_data(
        TensorData::new(image_pixels(paths)?, [paths.len(), 3, s, s]),
        device,
    ))
}

/// Rows `range` of an `N×29×2` array as `[B, 29, 2]`.
pub fn points_batch(values: &[f64], range: std::ops::Range<usize>, device: &Device) -> Tensor<3> {
    let per = NODES * 2;
    let v: Vec<f32> = values[range.start * per..range.end * per]
        .iter()
        .map(|&x| x as f32)
        .collect();
    Tensor::from_data(TensorData::new(v, [range.len(), NODES, 2]), device)
}

/// Writes `values` (`frames × 29 × dim`) as float64 `.npy`.
pub fn write_points(path: &Path, frames: usize, dim: usize, values: &[f32]) -> anyhow::Result<()> {
    let v: Vec<f64> = values.iter().map(|&x| f64::from(x)).collect();
    write_atomic(path, &f64_array_bytes(&[frames, NODES, dim], &v))?;
    Ok(())
}

/// Runs `predict`.
pub fn run(args: &PredictArgs) -> anyhow::Result<()> {
    let runner = Runner::load(
        &args.checkpoint,
        &model_config(args.model, args.encoder),
        args.batch,
    )?;
    let predictions = match (&args.images, &args.points2d) {
        (Some(list), _) => runner.images(&image_paths(list, args.image_root.as_deref())?)?,
        (None, Some(points)) => {
            if runner.is_hopenet() {
                bail!("--points2d needs a 2D→3D checkpoint (--model graphunet|graphnet); HOPE-Net takes --images");
            }
            let kp = read_keypoints(points)?;
            if kp.k() != NODES || kp.d() != 2 {
                bail!(
                    "{}: expected N×29×2 keypoints, got {:?}",
                    points.display(),
                    kp.shape()
                );
            }
            Predictions {
                frames: kp.n(),
                points3d: runner.lift(kp.as_slice())?,
                ..Default::default()
            }
        }
        (None, None) => bail!("give --points2d or --images"),
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let n = predictions.frames;
    write_points(&args.out.join("points3d.npy"), n, 3, &predictions.points3d)?;
    if runner.is_hopenet() {
        write_points(
            &args.out.join("points2d_init.npy"),
            n,
            2,
            &predictions.points2d_init,
        )?;
        write_points(&args.out.join("points2d.npy"), n, 2, &predictions.points2d)?;
    }
    eprintln!(
        "predict: {} frames with {} → {}",
        n,
        runner.config.describe(),
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lifting_gives_the_same_points_on_the_engine_and_on_burn() {
        let checkpoint = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../hope-model/tests/fixtures/parity/graphunet.pt");
        let runner = Runner::load(
            &checkpoint,
            &model_config(ModelArg::Graphunet, EncoderArg::Resnet10),
            16,
        )
        .unwrap();
        // Enough frames for the Burn path; the first few again on the engine.
        let frames = LIFT_BATCH + 37;
        let mut noise = crate::fsutil::gaussian(7);
        let points: Vec<f64> = (0..frames * NODES * 2).map(|_| noise() * 100.0).collect();
        let burn = runner.lift(&points).unwrap();
        let few = 40;
        let engine = runner.lift(&points[..few * NODES * 2]).unwrap();
        assert_eq!(burn.len(), frames * NODES * 3);
        let scale = engine.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let err = engine
            .iter()
            .zip(&burn)
            .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(scale > 0.0 && err <= 1e-5 * scale, "{err} vs {scale}");
    }
}
