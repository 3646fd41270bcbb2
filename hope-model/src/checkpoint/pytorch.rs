//! Official PyTorch checkpoints, read as untrusted data.
//!
//! The pickle inside is decoded by [`hope_pickle`]'s safe reader (bounded in depth, memo and
//! expansion; torch's rebuild calls are recorded, never run; any other global is refused by
//! name), the zip directory or legacy storage records are checked against the file
//! ([`hope_pickle::torch`]), and the tensors are compared with the model — keys after
//! [`PYTORCH_KEY_REMAPS`], shapes, float dtypes — before any tensor data is read. Then only the
//! storages the model uses are read, at most the model's parameter bytes plus
//! [`LOAD_MARGIN_BYTES`], and converted to `f32`.

use std::path::Path;
use std::sync::OnceLock;

use burn::store::burn_pack::{Bytes, Tensor as PackTensor};
use burn::store::{BurnToPyTorchAdapter, ModuleSnapshot, PyTorchToBurnAdapter};
use burn::tensor::DType;
use hope_pickle::torch::{TensorRecord, TorchFile};
use regex::Regex;

use super::fit::{self, Expected, Found};
use super::model::{check_applied, LoadReport, LOAD_MARGIN_BYTES, PYTORCH_KEY_REMAPS};
use crate::ModelError;

fn remaps() -> &'static [(Regex, &'static str)] {
    static REMAPS: OnceLock<Vec<(Regex, &'static str)>> = OnceLock::new();
    REMAPS.get_or_init(|| {
        PYTORCH_KEY_REMAPS
            .iter()
            .map(|&(from, to)| (Regex::new(from).expect("a valid remap pattern"), to))
            .collect()
    })
}

/// A PyTorch key with [`PYTORCH_KEY_REMAPS`] applied in order (e.g. `module.A_0` → `a_0`).
pub fn remap_key(key: &str) -> String {
    remaps().iter().fold(key.to_string(), |k, (from, to)| {
        from.replace_all(&k, *to).into_owned()
    })
}

pub(super) fn load<M: ModuleSnapshot>(
    model: &mut M,
    path: &Path,
    model_name: &str,
) -> Result<LoadReport, ModelError> {
    let read_err = |e: hope_pickle::torch::TorchError| ModelError::Read {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut file = TorchFile::open(path).map_err(read_err)?;
    let found: Vec<Found> = file
        .tensors()
        .iter()
        .map(|t| Found {
            key: remap_key(&t.key),
            shape: t.shape.clone(),
            dtype: t.dtype.name().to_string(),
            fits_dtype: t.dtype.is_float(),
        })
        .collect();
    let expected = Expected::of(model, Some(Box::new(BurnToPyTorchAdapter)), true);
    let plan = fit::plan(&found, &expected, path, model_name)?;
    let records: Vec<TensorRecord> = plan
        .used
        .iter()
        .map(|&i| file.tensors()[i].clone())
        .collect();
    let refs: Vec<&TensorRecord> = records.iter().collect();
    let values = file
        .read(&refs, expected.bytes + LOAD_MARGIN_BYTES)
        .map_err(read_err)?;
    let tensors = plan
        .used
        .iter()
        .zip(values)
        .map(|(&i, v)| {
            let f = &found[i];
            PackTensor::new(
                f.key.clone(),
                DType::F32,
                f.shape.clone(),
                None,
                Bytes::from_elems(v),
            )
        })
        .collect();
    let result = model.apply(tensors, None, Some(Box::new(PyTorchToBurnAdapter)), true);
    let mut report = check_applied(result, path, model_name)?;
    report.ignored.extend(plan.ignored);
    report
        .ignored
        .extend(file.others().iter().map(|(k, ty)| format!("{k} ({ty})")));
    Ok(report)
}
