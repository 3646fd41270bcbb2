//! Loading official PyTorch checkpoints and saving/loading Burnpack files with their config.

use std::path::{Path, PathBuf};

mod burnpack;
mod fit;
pub mod pytorch;

use burn::prelude::*;
use burn::store::{ApplyResult, BurnpackStore, ModuleSnapshot};

pub use self::burnpack::open as open_burnpack;

use crate::graph_net::GraphNetConfig;
use crate::graph_unet::GraphUNetConfig;
use crate::hopenet::{HopeNet, HopeNetConfig};
use crate::lifter::{Lifter, LifterConfig};
use crate::ModelError;

/// Burnpack metadata key holding the [`ModelConfig`] JSON.
pub const CONFIG_METADATA_KEY: &str = "hope_model_config";

/// Prefix of the tensors a training checkpoint (hope-train's `last.bpk`) carries beside the
/// model's own: the optimizer state. The loaders here skip them, so such a file loads as a model.
pub const TRAINING_STATE_PREFIX: &str = "__train.";

/// PyTorch → Burn key renames, applied in order (regex, replacement).
pub const PYTORCH_KEY_REMAPS: [(&str, &str); 5] = [
    // `nn.DataParallel` (the official scripts under `--gpu`) saves `module.`-prefixed keys.
    (r"^module\.", ""),
    // GraphUNet's adjacency parameters are upper case in PyTorch (`A_0` … `A_5`).
    (r"(^|\.)A_(\d)$", "${1}a_$2"),
    // GraphNet's adjacency (`A_hat`).
    (r"(^|\.)A_hat$", "${1}a_hat"),
    // torchvision's `downsample = nn.Sequential(conv1x1, BatchNorm2d)` indexes its children.
    (r"\.downsample\.0\.", ".downsample.conv."),
    (r"\.downsample\.1\.", ".downsample.bn."),
    // Linear weights are transposed and BatchNorm weight/bias become gamma/beta by Burn's
    // PyTorch adapter; `num_batches_tracked` has no Burn counterpart and is ignored.
];

/// Which network a checkpoint holds (with its hyper-parameters).
#[derive(Config, Debug)]
pub enum ModelConfig {
    /// The full cascade (images in).
    HopeNet(HopeNetConfig),
    /// A 2D → 3D network (2D keypoints in).
    Lifter(LifterConfig),
}

impl ModelConfig {
    /// The official `GraphUNet(in_features=2, out_features=3)`.
    pub fn graph_unet() -> Self {
        Self::Lifter(LifterConfig::GraphUNet(GraphUNetConfig::new()))
    }

    /// The official stand-alone `GraphNet(in_features=2, out_features=3)` of `select_model`.
    pub fn graph_net() -> Self {
        Self::Lifter(LifterConfig::GraphConv(GraphNetConfig::new(2, 3)))
    }

    /// Build the network.
    pub fn init(&self, device: &Device) -> Model {
        match self {
            Self::HopeNet(c) => Model::HopeNet(c.init(device)),
            Self::Lifter(c) => Model::Lifter(c.init(device)),
        }
    }

    /// A short human-readable name, e.g. `hopenet (resnet10)` or `graphunet`.
    pub fn describe(&self) -> String {
        match self {
            Self::HopeNet(c) => format!("hopenet ({})", c.encoder.depth.name()),
            Self::Lifter(LifterConfig::GraphUNet(_)) => "graphunet".into(),
            Self::Lifter(LifterConfig::GraphConv(_)) => "graphnet".into(),
            Self::Lifter(LifterConfig::FullyConnected(_)) => "fully-connected".into(),
        }
    }
}

/// Any network this crate can load.
// One per loaded checkpoint: boxing a Burn module would only add an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum Model {
    /// See [`HopeNet`].
    HopeNet(HopeNet),
    /// See [`Lifter`].
    Lifter(Lifter),
}

impl Model {
    /// Fold BatchNorm into convolutions where there are any (inference only).
    pub fn fold_batch_norm(self) -> Self {
        match self {
            Self::HopeNet(m) => Self::HopeNet(m.fold_batch_norm()),
            other => other,
        }
    }
}

/// What loading a PyTorch checkpoint did.
#[derive(Debug, Clone)]
pub struct LoadReport {
    /// Tensors copied into the model.
    pub applied: usize,
    /// Keys of the file the model has no use for and that are expected to be unused
    /// (`num_batches_tracked`).
    pub ignored: Vec<String>,
}

/// Bytes a checkpoint may materialise beyond the parameters of the model it is loaded into.
pub const LOAD_MARGIN_BYTES: u64 = 1 << 20;

/// Keys a checkpoint may carry that have no Burn counterpart.
fn ignorable(key: &str) -> bool {
    key.ends_with("num_batches_tracked") || key.starts_with(TRAINING_STATE_PREFIX)
}

/// Turn an [`ApplyResult`] into an error listing every missing key, unexpected key and shape
/// mismatch, or a report.
fn check_applied(result: ApplyResult, path: &Path, model: &str) -> Result<LoadReport, ModelError> {
    let mut problems: Vec<String> = Vec::new();
    problems.extend(result.errors.iter().map(|e| format!("  {e}")));
    problems.extend(
        result
            .missing
            .iter()
            .map(|(key, _)| format!("  missing from the checkpoint: {key}")),
    );
    let (ignored, unused): (Vec<String>, Vec<String>) =
        result.unused.into_iter().partition(|k| ignorable(k));
    problems.extend(
        unused
            .iter()
            .map(|key| format!("  not in the model: {key}")),
    );
    if problems.is_empty() {
        Ok(LoadReport {
            applied: result.applied.len(),
            ignored,
        })
    } else {
        Err(ModelError::Mismatch {
            path: path.to_path_buf(),
            model: model.to_string(),
            problems,
        })
    }
}

/// Load an official PyTorch `state_dict` (`torch.save` zip or legacy format, with or without the
/// `module.` prefix) into `model`. Every key must be used and every parameter filled, else the
/// error lists what did not fit.
///
/// The file is untrusted: its metadata (the pickle, the zip directory, the legacy storage
/// records) is read and checked against the model first — keys, shapes, dtypes, each view
/// against its storage, each storage against the file — and only then is data read, at most the
/// model's own bytes plus [`LOAD_MARGIN_BYTES`]. See [`pytorch`].
pub fn load_pytorch<M: ModuleSnapshot>(
    model: &mut M,
    path: impl AsRef<Path>,
    model_name: &str,
) -> Result<LoadReport, ModelError> {
    pytorch::load(model, path.as_ref(), model_name)
}

/// Save `model` as Burnpack at `path`, with `config` in the file's metadata. Written to a
/// temporary file and renamed into place.
pub fn save_burnpack<M: ModuleSnapshot>(
    model: &M,
    config: &ModelConfig,
    path: impl AsRef<Path>,
) -> Result<(), ModelError> {
    let path = path.as_ref();
    let write_err = |message: String| ModelError::Write {
        path: path.to_path_buf(),
        message,
    };
    let json = serde_json::to_string(config).map_err(|e| write_err(e.to_string()))?;
    let tmp = tmp_path(path);
    let mut store = BurnpackStore::from_file(&tmp)
        .auto_extension(false)
        .overwrite(true)
        .metadata(CONFIG_METADATA_KEY, json);
    model
        .save_into(&mut store)
        .map_err(|e| write_err(e.to_string()))?;
    std::fs::rename(&tmp, path).map_err(|e| write_err(e.to_string()))
}

fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp{}", std::process::id()));
    path.with_file_name(name)
}

/// The [`ModelConfig`] stored in a Burnpack file by [`save_burnpack`], or `None` when `path` is
/// not a Burnpack file (e.g. a PyTorch checkpoint).
pub fn burnpack_config(path: impl AsRef<Path>) -> Result<Option<ModelConfig>, ModelError> {
    let path = path.as_ref();
    let Some(reader) = burnpack::open(path)? else {
        return Ok(None);
    };
    burnpack::config(&reader, path).map(Some)
}

/// Load a Burnpack file written by [`save_burnpack`]: the network is rebuilt from the stored
/// config and every tensor must fit.
pub fn load_burnpack(
    path: impl AsRef<Path>,
    device: &Device,
) -> Result<(Model, ModelConfig), ModelError> {
    let path = path.as_ref();
    let reader = burnpack::open(path)?.ok_or_else(|| ModelError::Read {
        path: path.to_path_buf(),
        message: "not a Burnpack file".into(),
    })?;
    let config = burnpack::config(&reader, path)?;
    burnpack::load(reader, path, config, device)
}

/// Open any checkpoint: a Burnpack file carries its own config; a PyTorch state_dict is loaded
/// into a network built from `pytorch_config` (which the caller must know: `--model`,
/// `--encoder`).
pub fn load_checkpoint(
    path: impl AsRef<Path>,
    pytorch_config: &ModelConfig,
    device: &Device,
) -> Result<(Model, ModelConfig), ModelError> {
    let path = path.as_ref();
    if !path.is_file() {
        return Err(ModelError::Read {
            path: path.to_path_buf(),
            message: "no such file".into(),
        });
    }
    if let Some(reader) = burnpack::open(path)? {
        let config = burnpack::config(&reader, path)?;
        return burnpack::load(reader, path, config, device);
    }
    let name = pytorch_config.describe();
    // Building the network and reading its parameters' shapes draws them.
    let _generator = crate::generator::lock();
    // PyTorch keys have no enum variant at the top: load into the concrete network.
    fn load<M: ModuleSnapshot>(mut m: M, path: &Path, name: &str) -> Result<M, ModelError> {
        load_pytorch(&mut m, path, name).map(|_| m)
    }
    let model = match pytorch_config {
        ModelConfig::HopeNet(c) => Model::HopeNet(load(c.init(device), path, &name)?),
        ModelConfig::Lifter(l) => Model::Lifter(match l {
            LifterConfig::GraphUNet(c) => Lifter::GraphUNet(load(c.init(device), path, &name)?),
            LifterConfig::GraphConv(c) => Lifter::GraphConv(load(c.init(device), path, &name)?),
            LifterConfig::FullyConnected(c) => {
                Lifter::FullyConnected(load(c.init(device), path, &name)?)
            }
        }),
    };
    Ok((model, pytorch_config.clone()))
}
