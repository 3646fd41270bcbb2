//! What a training run is given beside its [`TrainingConfig`]: where its data and run folder
//! are, how it runs ([`TrainOptions`]), and its train and val splits loaded as those options and
//! the config say ([`load_splits`]).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use crate::batcher::SplitData;
use crate::config::TrainingConfig;
use crate::device::DeviceKind;
use crate::pipeline::FrameCache;
use crate::stage::{TRAIN_SPLIT, VAL_SPLIT};
use crate::{Result, TrainError};

/// How and where a run runs (what is not part of its [`TrainingConfig`]).
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// The HOPE `.npy` folder (`images-`, `points2d-`, `points3d-{train,val}.npy`).
    pub data: PathBuf,
    /// The run folder.
    pub out: PathBuf,
    /// What relative image paths are relative to (default: the current directory).
    pub image_root: Option<PathBuf>,
    /// The resized-frame cache (default `RUN/cache`).
    pub cache: Option<PathBuf>,
    /// Pack each split's resized frames in one file in the cache folder (`packed/`, written
    /// once, checked by size and content hash: [`crate::packed`]), instead of a file per
    /// frame: an epoch's input is then one read per frame and no decoding.
    pub packed_cache: bool,
    /// Initial weights: a Burnpack model or checkpoint, a run folder, or a PyTorch state_dict.
    pub init: Option<PathBuf>,
    /// Continue the run in `out` from its `last.bpk`.
    pub resume: bool,
    /// Where the networks run.
    pub device: DeviceKind,
    /// Threads (default: rayon's, one per core). Bit-exact resumes need the same number.
    pub threads: Option<usize>,
    /// Draw a progress bar and print the config and per-epoch lines.
    pub verbose: bool,
    /// Polled after every step: when set, the run writes a checkpoint and returns
    /// [`TrainError::Interrupted`] ([`crate::interrupt::on_sigint`] sets it on Ctrl-C).
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Stop after this many steps of the run without writing anything, as if the process had
    /// been killed there (what the resume tests use).
    pub halt_after_steps: Option<usize>,
    /// Return after this many of the config's stages, once the last of them has written its
    /// `last.bpk` (which then starts the next stage): a later call with [`Self::resume`] trains
    /// the rest, with the weights an uninterrupted run would reach. The demo trains HOPE-Net's
    /// Graph U-Net stage beside another job that way.
    pub stop_after_stages: Option<usize>,
}

/// The run's train and val splits: images at the config's size through the frame cache (or
/// packed, with [`TrainOptions::packed_cache`]), JPEGs decoded as the config says, labels
/// normalised when it says so.
pub(crate) fn load_splits(
    config: &TrainingConfig,
    options: &TrainOptions,
) -> Result<(SplitData, SplitData)> {
    let size = config.needs_images().then_some(config.image_size as u32);
    let cache_dir = options
        .cache
        .clone()
        .unwrap_or_else(|| options.out.join("cache"));
    let cache = match size {
        Some(_) => Some(FrameCache::new(cache_dir.clone())?),
        None => None,
    };
    let root = options.image_root.as_deref();
    let decode = config.jpeg_decode();
    let mut train = SplitData::load(&options.data, TRAIN_SPLIT, root, size, cache.clone())?
        .with_jpeg_decode(decode);
    if train.frames == 0 {
        return Err(TrainError::Config(format!(
            "{}: the train split has no frame",
            options.data.display()
        )));
    }
    let mut val =
        SplitData::load(&options.data, VAL_SPLIT, root, size, cache)?.with_jpeg_decode(decode);
    if val.frames == 0 && options.verbose {
        eprintln!("note: the val split is empty: no validation, no best.bpk");
    }
    if options.packed_cache {
        let packed = cache_dir.join("packed");
        let say = |split: &'static str| {
            move |done: usize, total: usize| {
                if options.verbose {
                    eprint!("\rpacking the {split} frames: {done}/{total}");
                    if done == total {
                        eprintln!();
                    }
                }
            }
        };
        train = train.with_packed_frames(&packed, say(TRAIN_SPLIT))?;
        val = val.with_packed_frames(&packed, say(VAL_SPLIT))?;
    }
    if let Some(n) = &config.normalization {
        train.normalize(n);
        val.normalize(n);
    }
    Ok((train, val))
}
