//! What a checkpoint holds and how loading it is checked: the network kinds ([`ModelConfig`],
//! [`Model`]), the metadata keys, the PyTorch key remaps, and the report of a load.

use std::path::Path;

use burn::prelude::*;
use burn::store::ApplyResult;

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
pub(super) fn ignorable(key: &str) -> bool {
    key.ends_with("num_batches_tracked") || key.starts_with(TRAINING_STATE_PREFIX)
}

/// Turn an [`ApplyResult`] into an error listing every missing key, unexpected key and shape
/// mismatch, or a report.
pub(super) fn check_applied(
    result: ApplyResult,
    path: &Path,
    model: &str,
) -> Result<LoadReport, ModelError> {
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
