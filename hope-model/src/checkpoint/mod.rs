//! Loading official PyTorch checkpoints and saving/loading Burnpack files with their config.

use std::path::{Path, PathBuf};

mod burnpack;
mod fit;
mod model;
pub mod pytorch;

use burn::prelude::*;
use burn::store::{BurnpackStore, ModuleSnapshot};

pub use self::burnpack::open as open_burnpack;
pub use self::model::{
    LoadReport, Model, ModelConfig, CONFIG_METADATA_KEY, LOAD_MARGIN_BYTES, PYTORCH_KEY_REMAPS,
    TRAINING_STATE_PREFIX,
};

use crate::lifter::{Lifter, LifterConfig};
use crate::ModelError;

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
    let saved = model
        .save_into(&mut store)
        .map_err(|e| write_err(e.to_string()))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| write_err(e.to_string())));
    if saved.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    saved
}

/// A temporary name beside `path`, unique to the call (process id and a counter, the rule of
/// hope-geom's `io::write_atomic`, which hope-model does not depend on): two threads saving one
/// path each rename a whole file into place.
fn tmp_path(path: &Path) -> PathBuf {
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp{}-{call}", std::process::id()));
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
