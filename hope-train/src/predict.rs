//! Running a checkpoint over images or 2D keypoints: [`Runner`], and [`predict`] writing the
//! predictions as float64 `.npy` (what `cargo xtask predict` does).

use std::path::{Path, PathBuf};

use hope_data::frame::JpegDecode;
use hope_data::image_roots::ImageRoots;
use hope_data::npy::{f64_npy, read_strings, write_atomic};
use hope_model::burn::prelude::*;
use hope_model::checkpoint::{load_checkpoint, Model, ModelConfig};
use hope_model::inference::{GraphUNetInference, HopeNetInference, HopeNetPrediction};
use hope_model::lifter::Lifter;

use rayon::prelude::*;

use hope_model::adjacency::NUM_NODES;

use crate::batcher::{points_tensor, values};
use crate::config::DEFAULT_IMAGE_SIZE;
use crate::device::DeviceKind;
use crate::normalization::Normalization;
use crate::pipeline::ImageSource;
use crate::{Result, TrainError};

/// Predictions for a whole input, row-major float32 as computed.
#[derive(Debug, Default, Clone)]
pub struct Predictions {
    /// Frames.
    pub frames: usize,
    /// HOPE-Net's encoder 2D (`N×29×2`), empty for lifters.
    pub points2d_init: Vec<f32>,
    /// HOPE-Net's refined 2D, empty for lifters.
    pub points2d: Vec<f32>,
    /// `N×29×3`.
    pub points3d: Vec<f32>,
    /// 2D files of an earlier run that [`predict`] removed from its output folder.
    pub removed: Vec<PathBuf>,
}

/// The 3D in [`predict`]'s output folder.
pub const POINTS3D_FILE: &str = "points3d.npy";
/// The encoder's 2D in [`predict`]'s output folder.
pub const POINTS2D_INIT_FILE: &str = "points2d_init.npy";
/// The refined 2D in [`predict`]'s output folder.
pub const POINTS2D_FILE: &str = "points2d.npy";

/// Frames from which lifting runs on Burn, and its batch size there (`cargo bench -p
/// hope-model`: at batch 512 Burn's node-major GEMMs take 3.5 ms, the engine's per-sample loops
/// 6.9 ms; at batch 1, 124 µs against 27 µs).
pub const LIFT_BATCH: usize = 512;

/// A loaded checkpoint ready for inference. On the CPU it uses the plain-Rust engines of
/// `hope_model::inference` (HOPE-Net with its BatchNorms folded and each convolution one matrix
/// product; the Graph U-Net, alone or as HOPE-Net's last stage, as loops); networks the engines
/// do not cover (gPool, the other lifters) and other devices run on Burn.
pub struct Runner {
    model: Model,
    /// What was loaded.
    pub config: ModelConfig,
    lift_engine: Option<GraphUNetInference>,
    image_engine: Option<HopeNetInference>,
    device: Device,
    batch: usize,
    image_size: u32,
    jpeg_decode: JpegDecode,
    normalization: Option<Normalization>,
}

impl Runner {
    /// Loads `checkpoint` (a PyTorch file into `config`, or a Burnpack model or hope-train
    /// checkpoint with its own config) onto `device`; `batch` frames per forward pass. Images are
    /// resized to the size a hope-train checkpoint was trained at, else 224, and JPEGs decoded
    /// as it was trained (its `jpeg_draft`; else in full, the official preprocessing).
    pub fn load(
        checkpoint: &Path,
        config: &ModelConfig,
        batch: usize,
        device: DeviceKind,
    ) -> Result<Self> {
        let dev = device.device()?;
        let (model, config) = load_checkpoint(checkpoint, config, &dev)?;
        let trained = crate::state::trained_config(checkpoint);
        let (lift_engine, image_engine) = if device.is_cpu() {
            let unet = match &model {
                Model::HopeNet(m) => Some(&m.graphunet),
                Model::Lifter(Lifter::GraphUNet(m)) => Some(m),
                Model::Lifter(_) => None,
            };
            let image = match &model {
                Model::HopeNet(m) => HopeNetInference::new(m).ok(),
                Model::Lifter(_) => None,
            };
            (unet.and_then(|m| GraphUNetInference::new(m).ok()), image)
        } else {
            (None, None)
        };
        Ok(Self {
            model,
            config,
            lift_engine,
            image_engine,
            device: dev,
            batch: batch.max(1),
            image_size: trained
                .as_ref()
                .and_then(|c| u32::try_from(c.image_size).ok())
                .unwrap_or(DEFAULT_IMAGE_SIZE as u32),
            jpeg_decode: trained
                .as_ref()
                .map_or(JpegDecode::Exact, |c| c.jpeg_decode()),
            normalization: trained.and_then(|c| c.normalization),
        })
    }

    /// Images are resized to `size × size` (default: the size a hope-train checkpoint was
    /// trained at, else 224).
    pub fn with_image_size(mut self, size: u32) -> Self {
        self.image_size = size;
        self
    }

    /// The image side the network runs at.
    pub fn image_size(&self) -> u32 {
        self.image_size
    }

    /// Whether the model takes images.
    pub fn is_hopenet(&self) -> bool {
        matches!(self.model, Model::HopeNet(_))
    }

    /// HOPE-Net over images, in batches, images decoded in parallel; `progress` is called with
    /// the frames done after each batch.
    pub fn images(
        &self,
        paths: &[PathBuf],
        mut progress: impl FnMut(usize),
    ) -> Result<Predictions> {
        self.forward_images(
            paths.len(),
            |rows| {
                let chunk = paths[rows].to_vec();
                let all: Vec<usize> = (0..chunk.len()).collect();
                ImageSource::new(chunk, self.image_size, None)
                    .with_decode(self.jpeg_decode)
                    .batch(&all)
            },
            &mut progress,
        )
    }

    /// HOPE-Net on `frames` RGB images held in memory (`frames × height × width × 3` bytes,
    /// row-major), resized as image files are ([`hope_data::frame::network_input_from_rgb`]).
    pub fn rgb_images(
        &self,
        rgb: &[u8],
        frames: usize,
        height: usize,
        width: usize,
    ) -> Result<Predictions> {
        let frame = height * width * 3;
        if rgb.len() != frames * frame {
            return Err(TrainError::Config(format!(
                "{} bytes of RGB for {frames} images of {width}×{height}",
                rgb.len()
            )));
        }
        let size = self.image_size;
        self.forward_images(
            frames,
            |rows| {
                let frames: Vec<Vec<f32>> = rows
                    .into_par_iter()
                    .map(|i| {
                        hope_data::frame::network_input_from_rgb(
                            &rgb[i * frame..(i + 1) * frame],
                            width,
                            height,
                            size,
                        )
                    })
                    .collect();
                Ok(frames.concat())
            },
            &mut |_| {},
        )
    }

    /// HOPE-Net on `frames` images whose network input `pixels(rows)` gives (`[B, 3, S, S]`
    /// values in [0, 1]), in batches.
    fn forward_images(
        &self,
        frames: usize,
        pixels: impl Fn(std::ops::Range<usize>) -> Result<Vec<f32>>,
        progress: &mut dyn FnMut(usize),
    ) -> Result<Predictions> {
        let Model::HopeNet(net) = &self.model else {
            return Err(TrainError::Config(format!(
                "images need a HOPE-Net checkpoint; {} takes 2D keypoints",
                self.config.describe()
            )));
        };
        let mut out = Predictions {
            frames,
            ..Default::default()
        };
        let s = self.image_size as usize;
        for start in (0..frames).step_by(self.batch) {
            let rows = start..(start + self.batch).min(frames);
            let n = rows.len();
            let pixels = pixels(rows)?;
            let o = match &self.image_engine {
                Some(engine) => engine.forward(&pixels, s, s),
                None => {
                    let images =
                        Tensor::<4>::from_data(TensorData::new(pixels, [n, 3, s, s]), &self.device);
                    let o = net.forward(images);
                    HopeNetPrediction {
                        points2d_init: values(o.points2d_init),
                        points2d: values(o.points2d),
                        points3d: values(o.points3d),
                    }
                }
            };
            out.points2d_init.extend(o.points2d_init);
            out.points2d.extend(o.points2d);
            out.points3d.extend(o.points3d);
            progress(n);
        }
        if let Some(n) = &self.normalization {
            n.denormalize2d(&mut out.points2d_init);
            n.denormalize2d(&mut out.points2d);
            n.denormalize3d(&mut out.points3d);
        }
        Ok(out)
    }

    /// The 2D → 3D network (a lifter, or HOPE-Net's Graph U-Net stage) over `N×29×2` keypoints:
    /// on the plain-Rust engine below [`LIFT_BATCH`] frames, on Burn in batches of at least that
    /// many above.
    pub fn lift(&self, points2d: &[f64]) -> Result<Vec<f32>> {
        let mut out = self.lift_units(points2d)?;
        if let Some(n) = &self.normalization {
            n.denormalize3d(&mut out);
        }
        Ok(out)
    }

    /// [`Runner::lift`] in the network's own units (normalised if the run normalised).
    fn lift_units(&self, points2d: &[f64]) -> Result<Vec<f32>> {
        let frames = points2d.len() / (NUM_NODES * 2);
        let mut input: Vec<f32> = points2d.iter().map(|&v| v as f32).collect();
        if let Some(n) = &self.normalization {
            n.normalize2d(&mut input);
        }
        if let Some(engine) = self.lift_engine.as_ref().filter(|_| frames < LIFT_BATCH) {
            return Ok(engine.forward(&input));
        }
        let mut out = Vec::with_capacity(frames * NUM_NODES * 3);
        let batch = self.batch.max(LIFT_BATCH);
        for start in (0..frames).step_by(batch) {
            let end = (start + batch).min(frames);
            let x = input[start * NUM_NODES * 2..end * NUM_NODES * 2].to_vec();
            let x = points_tensor(x, 2, &self.device);
            let y = match &self.model {
                Model::HopeNet(m) => m.graphunet.forward(x),
                Model::Lifter(m) => m.forward(x),
            };
            out.extend(values(y));
        }
        Ok(out)
    }
}

/// Image paths of an `images-*.npy` list, relative ones resolved against `root`, or else the
/// current directory and the directory the list's folder was prepared in ([`ImageRoots`]);
/// every frame must exist.
pub fn image_paths(list: &Path, root: Option<&Path>) -> Result<Vec<PathBuf>> {
    let dir = list.parent().unwrap_or(Path::new("."));
    Ok(ImageRoots::for_folder(dir, root).resolve(&read_strings(list)?, true)?)
}

/// Writes `values` (`frames × 29 × dim`) as float64 `.npy`, atomically.
pub fn write_points(path: &Path, frames: usize, dim: usize, values: &[f32]) -> Result<()> {
    let v: Vec<f64> = values.iter().map(|&x| f64::from(x)).collect();
    write_atomic(path, &f64_npy(&[frames, NUM_NODES, dim], &v))?;
    Ok(())
}

/// What to predict from.
#[derive(Debug, Clone)]
pub enum PredictInput {
    /// `N×29×2` keypoints (a lifter's input), row-major.
    Points2d(Vec<f64>),
    /// Image files (HOPE-Net's input).
    Images(Vec<PathBuf>),
}

/// Runs `runner` over `input` and writes `points3d.npy` (and, for HOPE-Net on images,
/// `points2d_init.npy` and `points2d.npy`) into `out` as float64; returns the predictions.
///
/// 2D keypoints given to a HOPE-Net go through its Graph U-Net stage alone (as `eval`'s noisy-2D
/// runs do), so only `points3d.npy` is written, and the 2D files of an earlier run on images in
/// `out` are removed: left there, they would read as this 3D's 2D. Their paths are returned in
/// [`Predictions::removed`].
pub fn predict(
    runner: &Runner,
    input: &PredictInput,
    out: &Path,
    progress: impl FnMut(usize),
) -> Result<Predictions> {
    let mut predictions = match input {
        PredictInput::Images(paths) => runner.images(paths, progress)?,
        PredictInput::Points2d(points) => Predictions {
            frames: points.len() / (NUM_NODES * 2),
            points3d: runner.lift(points)?,
            ..Default::default()
        },
    };
    std::fs::create_dir_all(out).map_err(TrainError::io(out))?;
    let n = predictions.frames;
    write_points(&out.join(POINTS3D_FILE), n, 3, &predictions.points3d)?;
    match input {
        PredictInput::Images(_) => {
            let init = out.join(POINTS2D_INIT_FILE);
            write_points(&init, n, 2, &predictions.points2d_init)?;
            write_points(&out.join(POINTS2D_FILE), n, 2, &predictions.points2d)?;
        }
        PredictInput::Points2d(_) => {
            for path in [POINTS2D_INIT_FILE, POINTS2D_FILE].map(|f| out.join(f)) {
                if path.is_file() {
                    std::fs::remove_file(&path).map_err(TrainError::io(&path))?;
                    predictions.removed.push(path);
                }
            }
        }
    }
    Ok(predictions)
}
