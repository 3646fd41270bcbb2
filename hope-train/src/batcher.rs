//! A HOPE `.npy` split in memory, and batches of it as tensors.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use hope_data::image_roots::ImageRoots;
use hope_data::HopeSplit;
use hope_model::adjacency::NUM_NODES;
use hope_model::burn::prelude::*;

use crate::normalization::Normalization;
use crate::packed::PackedFrames;
use crate::pipeline::{FrameCache, ImageSource};
use crate::stage::TRAIN_SPLIT;
use crate::{Result, TrainError};

/// A split's labels (as float32, what the network sees) and, when needed, its images.
#[derive(Debug, Clone)]
pub struct SplitData {
    /// The split's name.
    pub name: String,
    /// Frames.
    pub frames: usize,
    /// `N × 29 × 2` pixels.
    pub points2d: Vec<f32>,
    /// `N × 29 × 3`, units of the labels.
    pub points3d: Vec<f32>,
    /// The image paths, resolved against the image root.
    pub image_paths: Vec<PathBuf>,
    /// The images as network input (when the run needs them).
    pub images: Option<Arc<ImageSource>>,
}

impl SplitData {
    /// Reads split `split` of the HOPE `.npy` folder `dir` (what `cargo xtask prepare` writes).
    /// Relative image paths are resolved against `image_root`, or else the current directory
    /// (as the official loader does) and then the directory `prepare` ran in
    /// ([`ImageRoots`]). With `image_size`, the images are read at that size through
    /// `cache` (if any); without, only the labels are kept.
    pub fn load(
        dir: &Path,
        split: &str,
        image_root: Option<&Path>,
        image_size: Option<u32>,
        cache: Option<FrameCache>,
    ) -> Result<Self> {
        if HopeSplit::paths(dir, split).iter().any(|p| !p.is_file()) {
            return Err(TrainError::MissingSplit {
                dir: dir.to_path_buf(),
                split: split.to_string(),
            });
        }
        let s = HopeSplit::load(dir, split)?;
        if !s.is_empty() && s.keypoints != NUM_NODES {
            return Err(TrainError::Config(format!(
                "{}: split '{split}' has {} keypoints per frame; HOPE-Net trains on {NUM_NODES} (21 hand joints + 8 corners)",
                dir.display(),
                s.keypoints
            )));
        }
        // Relative paths under `image_root`, else the current directory or the one `prepare`
        // ran in; every frame must be found when the run reads images.
        let image_paths =
            ImageRoots::for_folder(dir, image_root).resolve(&s.images, image_size.is_some())?;
        let images =
            image_size.map(|size| Arc::new(ImageSource::new(image_paths.clone(), size, cache)));
        Ok(Self {
            name: split.to_string(),
            frames: s.len(),
            points2d: s.points2d.iter().map(|&v| v as f32).collect(),
            points3d: s.points3d.iter().map(|&v| v as f32).collect(),
            image_paths,
            images,
        })
    }

    /// The same split with its frames read from one packed file in `dir`, built on first use
    /// (`progress(done, total)` while building; [`PackedFrames`]). Without images, as it is.
    pub fn with_packed_frames(
        mut self,
        dir: &Path,
        progress: impl FnMut(usize, usize),
    ) -> Result<Self> {
        if let Some(src) = &self.images {
            let packed =
                PackedFrames::open_or_build(dir, src.paths(), src.size(), src.decode(), progress)?;
            self.images = Some(Arc::new(
                ImageSource::clone(src).with_packed(Arc::new(packed))?,
            ));
        }
        Ok(self)
    }

    /// The same split with its JPEG frames decoded as `decode` says (the run's
    /// [`crate::config::TrainingConfig::jpeg_draft`]).
    pub fn with_jpeg_decode(mut self, decode: hope_data::frame::JpegDecode) -> Self {
        self.images = self
            .images
            .map(|s| Arc::new(ImageSource::clone(&s).with_decode(decode)));
        self
    }

    /// The `dim`-D labels of `rows`, row-major.
    pub fn rows(&self, rows: &[usize], dim: usize) -> Vec<f32> {
        let values = if dim == 2 {
            &self.points2d
        } else {
            &self.points3d
        };
        let per = NUM_NODES * dim;
        rows.iter()
            .flat_map(|&r| values[r * per..(r + 1) * per].iter().copied())
            .collect()
    }

    /// The labels in network units ([`Normalization`]'s forward map), in place.
    pub fn normalize(&mut self, n: &Normalization) {
        assert_eq!(
            self.points2d.len(),
            self.frames * NUM_NODES * 2,
            "labels of every frame"
        );
        n.normalize2d(&mut self.points2d);
        n.normalize3d(&mut self.points3d);
    }

    /// The `dim`-D labels of `rows` as `[B, 29, dim]` on `device`.
    pub fn tensor(&self, rows: &[usize], dim: usize, device: &Device) -> Tensor<3> {
        points_tensor(self.rows(rows, dim), dim, device)
    }
}

impl Normalization {
    /// The statistics of the training split of a HOPE `.npy` folder (its labels as float32, as
    /// the network sees them).
    pub fn fit_dir(dir: &Path) -> Result<Self> {
        let split = SplitData::load(dir, TRAIN_SPLIT, None, None, None)?;
        Ok(Self::fit(&split.points2d, &split.points3d))
    }
}

/// `values` (`B × 29 × dim`, row-major) as `[B, 29, dim]`.
pub fn points_tensor(values: Vec<f32>, dim: usize, device: &Device) -> Tensor<3> {
    let b = values.len() / (NUM_NODES * dim);
    Tensor::from_data(TensorData::new(values, [b, NUM_NODES, dim]), device)
}

/// `[B, 3, S, S]` pixels as a tensor.
pub fn images_tensor(pixels: Vec<f32>, size: usize, device: &Device) -> Tensor<4> {
    let b = pixels.len() / (3 * size * size);
    Tensor::from_data(TensorData::new(pixels, [b, 3, size, size]), device)
}

/// An epoch's rows cut into batches of `batch` (the last one possibly smaller).
pub fn batches(order: &[usize], batch: usize) -> Vec<Vec<usize>> {
    order.chunks(batch.max(1)).map(<[usize]>::to_vec).collect()
}

/// Tensor values as a vector.
pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("float32 data after convert")
}
