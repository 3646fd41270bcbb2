//! Burnpack files (this crate's and hope-train's checkpoints), read as untrusted data: the
//! header is checked against the file before Burn's reader sees it, and the tensors are compared
//! with the model from their descriptors before any data is read.

use std::io::Read;
use std::path::Path;

use burn::prelude::*;
use burn::store::burn_pack::{Header, Reader, HEADER_SIZE};
use burn::store::ModuleSnapshot;

use super::fit::{self, Expected, Found};
use super::model::{check_applied, Model, ModelConfig, CONFIG_METADATA_KEY, LOAD_MARGIN_BYTES};
use crate::ModelError;

/// Opens a Burnpack file after checking its header against the file: `None` when `path` is not
/// a Burnpack file (no Burnpack magic number), an error when its header declares more metadata
/// than the file holds or Burn's reader refuses it.
pub fn open(path: &Path) -> Result<Option<Reader>, ModelError> {
    let bad = |message: String| ModelError::Read {
        path: path.to_path_buf(),
        message,
    };
    let mut file = std::fs::File::open(path).map_err(|e| bad(e.to_string()))?;
    let len = file.metadata().map_err(|e| bad(e.to_string()))?.len();
    let mut head = [0u8; HEADER_SIZE];
    if len < HEADER_SIZE as u64 {
        return Ok(None);
    }
    file.read_exact(&mut head).map_err(|e| bad(e.to_string()))?;
    let Ok(header) = Header::from_bytes(&head) else {
        return Ok(None);
    };
    let room = len - HEADER_SIZE as u64;
    if u64::from(header.metadata_size) > room {
        return Err(bad(format!(
            "Burnpack header declares {} bytes of metadata, but only {room} follow it",
            header.metadata_size
        )));
    }
    Reader::from_file_exact(path)
        .map(Some)
        .map_err(|e| bad(format!("Burnpack: {e}")))
}

/// The [`ModelConfig`] stored in the file's metadata.
pub fn config(reader: &Reader, path: &Path) -> Result<ModelConfig, ModelError> {
    let bad = |message: String| ModelError::Read {
        path: path.to_path_buf(),
        message,
    };
    let json = reader.metadata().get(CONFIG_METADATA_KEY).ok_or_else(|| {
        bad(format!(
            "Burnpack file without a `{CONFIG_METADATA_KEY}` metadata entry"
        ))
    })?;
    serde_json::from_str(json).map_err(|e| {
        bad(format!(
            "`{CONFIG_METADATA_KEY}` is not a model config: {e}"
        ))
    })
}

/// Builds the network of `config` and fills it from the file, after checking every tensor's
/// name, shape and dtype against it (training state is skipped unread).
pub fn load(
    reader: Reader,
    path: &Path,
    config: ModelConfig,
    device: &Device,
) -> Result<(Model, ModelConfig), ModelError> {
    let name = config.describe();
    // Building the network and reading its parameters' shapes draws them.
    let _generator = crate::generator::lock();
    let mut model = config.init(device);
    let expected = Expected::of(&model, None, false);
    let tensors = reader.into_tensors().map_err(|e| ModelError::Read {
        path: path.to_path_buf(),
        message: format!("Burnpack: {e}"),
    })?;
    let found: Vec<Found> = tensors
        .iter()
        .map(|t| Found {
            key: t.name.clone(),
            shape: t.shape.to_vec(),
            dtype: format!("{:?}", t.dtype),
            fits_dtype: expected.dtypes.get(&t.name).is_none_or(|d| *d == t.dtype),
        })
        .collect();
    let plan = fit::plan(&found, &expected, path, &name)?;
    let bytes: u64 = plan
        .used
        .iter()
        .map(|&i| tensors[i].byte_len() as u64)
        .sum();
    if bytes > expected.bytes + LOAD_MARGIN_BYTES {
        return Err(ModelError::Read {
            path: path.to_path_buf(),
            message: format!(
                "the tensors to load hold {bytes} bytes, the model {}",
                expected.bytes
            ),
        });
    }
    let mut keep = vec![false; tensors.len()];
    plan.used.iter().for_each(|&i| keep[i] = true);
    let used = tensors
        .into_iter()
        .zip(keep)
        .filter_map(|(t, k)| k.then_some(t))
        .collect();
    let result = model.apply(used, None, None, false);
    check_applied(result, path, &name)?;
    Ok((model, config))
}
