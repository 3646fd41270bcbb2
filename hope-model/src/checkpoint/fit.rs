//! Whether a checkpoint's tensors fit a model, decided from metadata alone.

use std::collections::BTreeMap;
use std::path::Path;

use burn::store::{ModuleAdapter, ModuleSnapshot};
use burn::tensor::DType;

use super::model::ignorable;
use crate::ModelError;

/// A tensor of a checkpoint as its metadata declares it (after the key renames).
pub(super) struct Found {
    pub key: String,
    pub shape: Vec<usize>,
    /// The element type, for messages.
    pub dtype: String,
    /// Whether the data can fill a parameter of the model's type.
    pub fits_dtype: bool,
}

/// The model's tensors: name → shape and dtype, and their bytes in all.
pub(super) struct Expected {
    pub shapes: BTreeMap<String, Vec<usize>>,
    pub dtypes: BTreeMap<String, DType>,
    pub bytes: u64,
}

impl Expected {
    /// The tensors of `model`, named and shaped as a file of its format stores them
    /// (`adapter`: e.g. Burn → PyTorch). Nothing is read from the model's tensors.
    pub fn of<M: ModuleSnapshot>(
        model: &M,
        adapter: Option<Box<dyn ModuleAdapter>>,
        skip_enum_variants: bool,
    ) -> Self {
        let (mut shapes, mut dtypes) = (BTreeMap::new(), BTreeMap::new());
        let mut bytes = 0u64;
        for t in model.collect(None, adapter, skip_enum_variants) {
            bytes += t.byte_len() as u64;
            shapes.insert(t.name.clone(), t.shape.to_vec());
            dtypes.insert(t.name.clone(), t.dtype);
        }
        Self {
            shapes,
            dtypes,
            bytes,
        }
    }
}

/// Which tensors of the file to load (indices into the found list), and the keys passed over.
pub(super) struct Plan {
    pub used: Vec<usize>,
    pub ignored: Vec<String>,
}

/// Compares `found` with `expected`: every problem (a key the model lacks, a parameter the file
/// lacks, a shape or type that differs, a key twice) is listed in one error.
pub(super) fn plan(
    found: &[Found],
    expected: &Expected,
    path: &Path,
    model: &str,
) -> Result<Plan, ModelError> {
    let mut problems = Vec::new();
    let mut used = Vec::new();
    let mut ignored = Vec::new();
    let mut seen = BTreeMap::new();
    for (i, f) in found.iter().enumerate() {
        if ignorable(&f.key) {
            ignored.push(f.key.clone());
            continue;
        }
        if seen.insert(f.key.as_str(), i).is_some() {
            problems.push(format!("  {}: twice in the checkpoint", f.key));
            continue;
        }
        match expected.shapes.get(&f.key) {
            None => problems.push(format!("  not in the model: {}", f.key)),
            Some(shape) if *shape != f.shape => problems.push(format!(
                "  {}: shape {:?} in the checkpoint, {:?} in the model",
                f.key, f.shape, shape
            )),
            Some(_) if !f.fits_dtype => problems.push(format!(
                "  {}: {} data, which the model's parameter cannot hold",
                f.key, f.dtype
            )),
            Some(_) => used.push(i),
        }
    }
    problems.extend(
        expected
            .shapes
            .keys()
            .filter(|k| !seen.contains_key(k.as_str()))
            .map(|k| format!("  missing from the checkpoint: {k}")),
    );
    if problems.is_empty() {
        Ok(Plan { used, ignored })
    } else {
        Err(ModelError::Mismatch {
            path: path.to_path_buf(),
            model: model.to_string(),
            problems,
        })
    }
}
