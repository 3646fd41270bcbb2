//! Training checkpoints: one Burnpack file that `predict`/`eval` load as a model and that
//! `--resume` continues from bit for bit.
//!
//! A checkpoint holds, in one file written to a temporary name and renamed into place:
//! - the model's tensors with their parameter ids, and the model config under hope-model's
//!   [`CONFIG_METADATA_KEY`] (so [`hope_model::checkpoint::load_checkpoint`] reads it as any
//!   Burnpack model);
//! - the optimizer state (Adam's moments and step counts, keyed by parameter id) as one byte
//!   tensor under [`OPTIMIZER_TENSOR`], in Burn's own optimizer-record format;
//! - the [`TrainingConfig`] and the [`Progress`] (stage, epoch, step, best validation error,
//!   metrics so far) as JSON metadata. The learning rate and the data order are pure functions of
//!   these counters ([`crate::schedule`], [`crate::rng`]), so they need no state of their own.

use std::path::{Path, PathBuf};

use hope_model::burn::module::Module;
use hope_model::burn::optim::{ModuleOptimizer, OptimizerRecord};
use hope_model::burn::prelude::*;
use hope_model::burn::store::burn_pack::{self, Reader, Writer};
use hope_model::burn::store::{BurnpackStore, ModuleSnapshot};
use hope_model::burn::tensor::{Bytes, DType};
use hope_model::checkpoint::{load_burnpack, Model, ModelConfig, CONFIG_METADATA_KEY};
use serde::{Deserialize, Serialize};

use crate::config::TrainingConfig;
use crate::metrics::{EpochSums, MetricsRow};
use crate::{Result, TrainError};

/// Prefix of the tensors that belong to the training state, not to the model (hope-model's
/// loaders ignore them).
pub const TRAINING_TENSOR_PREFIX: &str = hope_model::checkpoint::TRAINING_STATE_PREFIX;
/// The optimizer record's tensor.
pub const OPTIMIZER_TENSOR: &str = "__train.optimizer";
/// Metadata key of the [`TrainingConfig`] JSON.
pub const CONFIG_KEY: &str = "hope_train_config";
/// Metadata key of the [`Progress`] JSON.
pub const PROGRESS_KEY: &str = "hope_train_progress";

/// The latest checkpoint of a run.
pub const LAST: &str = "last.bpk";
/// The checkpoint with the lowest validation MPJPE.
pub const BEST: &str = "best.bpk";
/// The run's config.
pub const CONFIG_FILE: &str = "config.json";

/// Where a run is.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Index of the stage in progress (or `stages.len()` when the run is done).
    pub stage: usize,
    /// Epoch of that stage in progress (0-based).
    pub epoch: usize,
    /// Steps of that epoch already taken.
    pub step_in_epoch: usize,
    /// Steps taken since the start of the run.
    pub global_step: usize,
    /// Epochs completed since the start of the run.
    pub global_epoch: usize,
    /// The lowest validation MPJPE so far (mm) and the global epoch it was reached at.
    pub best: Option<(f64, usize)>,
    /// Whether `best` was measured on the model's own input path (images for HOPE-Net).
    pub best_full_path: bool,
    /// Threads the run used (bit-exact results need the same number).
    pub threads: usize,
    /// Every metrics row written so far.
    pub metrics: Vec<MetricsRow>,
    /// The loss sums of the epoch in progress.
    pub epoch_sums: EpochSums,
}

/// A checkpoint read back.
pub struct Checkpoint {
    /// The network, on the device it was loaded to.
    pub model: Model,
    /// The optimizer state of the stage in progress (`None` at a stage boundary).
    pub optimizer: Option<OptimizerRecord>,
    /// The run's config.
    pub config: TrainingConfig,
    /// Where the run was.
    pub progress: Progress,
}

fn pack_err(path: &Path) -> impl Fn(burn_pack::Error) -> TrainError + '_ {
    move |e| TrainError::Checkpoint {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes a checkpoint of `model` (any device) with `optimizer`'s state, atomically.
pub fn save(
    path: &Path,
    model: &Model,
    optimizer: Option<&ModuleOptimizer>,
    config: &TrainingConfig,
    progress: &Progress,
) -> Result<()> {
    let model_json = serde_json::to_string(&config.model).expect("a config serialises");
    // Burn's BatchNorm keeps its latest running statistics per thread until `valid()`/`train()`
    // folds them in, and saving reads the folded value: fold first, or a checkpoint written
    // right after a step would hold the statistics of the step before (and a resume from it
    // would drift). Folding does not change what training computes next.
    drop(model.valid());
    let mut store = BurnpackStore::from_bytes(None);
    model
        .save_into(&mut store)
        .map_err(|e| TrainError::Checkpoint {
            path: path.to_path_buf(),
            message: format!("collecting the model's tensors: {e}"),
        })?;
    let bytes = store.get_bytes().map_err(|e| TrainError::Checkpoint {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut tensors = Reader::from_bytes(bytes)
        .and_then(Reader::into_tensors)
        .map_err(pack_err(path))?;
    if let Some(opt) = optimizer {
        let record = opt.into_bytes().map_err(|e| TrainError::Checkpoint {
            path: path.to_path_buf(),
            message: format!("serialising the optimizer: {e}"),
        })?;
        let len = record.len();
        tensors.push(burn_pack::Tensor::new(
            OPTIMIZER_TENSOR.into(),
            DType::U8,
            [len],
            None,
            record,
        ));
    }
    let bytes = Writer::new(tensors)
        .with_metadata(CONFIG_METADATA_KEY, &model_json)
        .with_metadata(
            CONFIG_KEY,
            &serde_json::to_string(config).expect("serialises"),
        )
        .with_metadata(
            PROGRESS_KEY,
            &serde_json::to_string(progress).expect("serialises"),
        )
        .into_bytes()
        .map_err(pack_err(path))?;
    Ok(hope_geom::io::write_atomic(path, &bytes)?)
}

/// Reads a checkpoint written by [`save`], the model onto `device`.
pub fn load(path: &Path, device: &Device) -> Result<Checkpoint> {
    let bad = |message: String| TrainError::Checkpoint {
        path: path.to_path_buf(),
        message,
    };
    // The header is checked against the file before Burn's reader sees it.
    let reader = hope_model::checkpoint::open_burnpack(path)?
        .ok_or_else(|| bad("not a Burnpack file".into()))?;
    let meta = reader.metadata();
    let json = |key: &str| -> Result<&String> {
        meta.get(key).ok_or_else(|| {
            bad(format!(
                "no `{key}` metadata (a model file, not a training checkpoint?)"
            ))
        })
    };
    let config: TrainingConfig =
        serde_json::from_str(json(CONFIG_KEY)?).map_err(|e| bad(format!("`{CONFIG_KEY}`: {e}")))?;
    let progress: Progress = serde_json::from_str(json(PROGRESS_KEY)?)
        .map_err(|e| bad(format!("`{PROGRESS_KEY}`: {e}")))?;
    let optimizer = if reader.tensor_names().contains(&OPTIMIZER_TENSOR) {
        let bytes = reader
            .tensor_data(OPTIMIZER_TENSOR)
            .map_err(pack_err(path))?;
        Some(
            OptimizerRecord::from_bytes(Bytes::from_bytes_vec(bytes))
                .map_err(|e| bad(format!("the optimizer state: {e}")))?,
        )
    } else {
        None
    };
    drop(reader);
    let (model, model_config) = load_burnpack(path, device)?;
    if !same_json(&model_config, &config.model) {
        return Err(bad(
            "the stored model config differs from the training config's".into(),
        ));
    }
    Ok(Checkpoint {
        model,
        optimizer,
        config,
        progress,
    })
}

/// The training config a hope-train checkpoint carries (`None` for any other file).
pub fn trained_config(path: &Path) -> Option<TrainingConfig> {
    let reader = hope_model::checkpoint::open_burnpack(path).ok()??;
    serde_json::from_str(reader.metadata().get(CONFIG_KEY)?).ok()
}

/// The image side a hope-train checkpoint's run trained at (`None` for any other file).
pub fn trained_image_size(path: &Path) -> Option<u32> {
    u32::try_from(trained_config(path)?.image_size).ok()
}

/// Whether two values serialise to the same JSON.
pub fn same_json<T: Serialize>(a: &T, b: &T) -> bool {
    serde_json::to_value(a).ok() == serde_json::to_value(b).ok()
}

/// The model file of `--init FILE|RUN`: a run folder gives its `best.bpk`, else its `last.bpk`.
pub fn init_file(init: &Path) -> Result<PathBuf> {
    if !init.is_dir() {
        return Ok(init.to_path_buf());
    }
    [BEST, LAST]
        .iter()
        .map(|f| init.join(f))
        .find(|p| p.is_file())
        .ok_or_else(|| TrainError::Checkpoint {
            path: init.to_path_buf(),
            message: format!("a run folder without {BEST} or {LAST}"),
        })
}

/// Loads the weights of `--init` (a Burnpack model or checkpoint, a run folder, or an official
/// PyTorch state_dict) into a network of `model`'s config on `device`.
pub fn load_init(init: &Path, model: &ModelConfig, device: &Device) -> Result<Model> {
    let file = init_file(init)?;
    let (loaded, stored) = hope_model::checkpoint::load_checkpoint(&file, model, device)?;
    if !same_json(&stored, model) {
        return Err(TrainError::Config(format!(
            "{}: holds a {} ({}), the run trains a {} ({})",
            file.display(),
            stored.describe(),
            serde_json::to_string(&stored).unwrap_or_default(),
            model.describe(),
            serde_json::to_string(model).unwrap_or_default()
        )));
    }
    Ok(loaded)
}
