//! A decoded state-dict pickle read as tensor and storage records.

use std::collections::BTreeMap;

use super::{invalid, StorageRecord, TensorRecord, TorchDtype, TorchError};
use crate::Value;

/// `torch._utils._rebuild_tensor_v2(storage, offset, size, stride, requires_grad, hooks[, metadata])`.
const REBUILD_TENSOR_V2: &str = "torch._utils._rebuild_tensor_v2";
/// `torch._utils._rebuild_tensor(storage, offset, size, stride)` (torch < 1.0).
const REBUILD_TENSOR: &str = "torch._utils._rebuild_tensor";
/// `torch._utils._rebuild_parameter(tensor, requires_grad, hooks)`.
const REBUILD_PARAMETER: &str = "torch._utils._rebuild_parameter";

/// The storage classes a persistent id names, and their element types.
const STORAGE_TYPES: [(&str, TorchDtype); 10] = [
    ("torch.FloatStorage", TorchDtype::F32),
    ("torch.DoubleStorage", TorchDtype::F64),
    ("torch.HalfStorage", TorchDtype::F16),
    ("torch.BFloat16Storage", TorchDtype::BF16),
    ("torch.LongStorage", TorchDtype::I64),
    ("torch.IntStorage", TorchDtype::I32),
    ("torch.ShortStorage", TorchDtype::I16),
    ("torch.CharStorage", TorchDtype::I8),
    ("torch.ByteStorage", TorchDtype::U8),
    ("torch.BoolStorage", TorchDtype::Bool),
];

/// The globals a state-dict pickle may name. They are recorded by the reader, never called;
/// any other global (`os.system`, a model class, …) is refused with its name.
pub const TORCH_GLOBALS: [&str; 13] = [
    REBUILD_TENSOR_V2,
    REBUILD_TENSOR,
    REBUILD_PARAMETER,
    STORAGE_TYPES[0].0,
    STORAGE_TYPES[1].0,
    STORAGE_TYPES[2].0,
    STORAGE_TYPES[3].0,
    STORAGE_TYPES[4].0,
    STORAGE_TYPES[5].0,
    STORAGE_TYPES[6].0,
    STORAGE_TYPES[7].0,
    STORAGE_TYPES[8].0,
    STORAGE_TYPES[9].0,
];

/// The tensors, storages and other entries of a state dict.
#[derive(Debug, Default)]
pub(super) struct StateDict {
    pub tensors: Vec<TensorRecord>,
    pub storages: BTreeMap<String, StorageRecord>,
    pub others: Vec<(String, &'static str)>,
}

impl StateDict {
    /// Reads a decoded pickle: a dict (nested dicts give `outer.inner` keys) of tensors.
    pub fn from_value(value: &Value) -> Result<Self, TorchError> {
        let Value::Dict(items) = value else {
            return Err(invalid(format!(
                "expected a state dict (a dict of tensors), found a {}",
                value.type_name()
            )));
        };
        let mut out = Self::default();
        out.walk(items, "")?;
        Ok(out)
    }

    fn walk(&mut self, items: &[(Value, Value)], prefix: &str) -> Result<(), TorchError> {
        for (k, v) in items {
            let key = k.as_text().ok_or_else(|| {
                invalid(format!(
                    "state dict {}: a {} key, expected str",
                    if prefix.is_empty() {
                        "top level"
                    } else {
                        prefix
                    },
                    k.type_name()
                ))
            })?;
            let key = format!("{prefix}{key}");
            match v {
                Value::Dict(inner) => self.walk(inner, &format!("{key}."))?,
                Value::Call { .. } => {
                    let t = self.tensor(&key, v)?;
                    self.tensors.push(t);
                }
                other => self.others.push((key, other.type_name())),
            }
        }
        Ok(())
    }

    fn tensor(&mut self, key: &str, v: &Value) -> Result<TensorRecord, TorchError> {
        let bad = |what: String| invalid(format!("{key}: {what}"));
        let Value::Call { name, args } = v else {
            return Err(bad(format!("expected a tensor, found a {}", v.type_name())));
        };
        match name.as_str() {
            REBUILD_PARAMETER => match args.first() {
                Some(inner @ Value::Call { .. }) => self.tensor(key, inner),
                _ => Err(bad(format!("{REBUILD_PARAMETER} without a tensor"))),
            },
            REBUILD_TENSOR_V2 | REBUILD_TENSOR if args.len() >= 4 => {
                let Value::PersistentId(pid) = &args[0] else {
                    return Err(bad(format!(
                        "the storage is a {}, expected a persistent id",
                        args[0].type_name()
                    )));
                };
                let (storage_key, storage) = storage(pid).map_err(&bad)?;
                let offset = index(&args[1]).ok_or_else(|| bad("a bad storage offset".into()))?;
                let shape = dims(&args[2]).ok_or_else(|| bad("a bad size tuple".into()))?;
                let stride = dims(&args[3]).ok_or_else(|| bad("a bad stride tuple".into()))?;
                match self.storages.get(&storage_key) {
                    Some(known) if *known != storage => {
                        return Err(bad(format!(
                            "storage {storage_key} declared twice, as {} × {} and {} × {}",
                            known.numel,
                            known.dtype.name(),
                            storage.numel,
                            storage.dtype.name()
                        )))
                    }
                    Some(_) => {}
                    None => {
                        self.storages.insert(storage_key.clone(), storage.clone());
                    }
                }
                Ok(TensorRecord {
                    key: key.to_string(),
                    dtype: storage.dtype,
                    shape,
                    stride,
                    offset,
                    storage: storage_key,
                })
            }
            other => Err(bad(format!(
                "{other} with {} arguments is not a tensor this reader knows",
                args.len()
            ))),
        }
    }
}

/// `('storage', torch.FloatStorage, key, location, numel[, view_metadata])`.
fn storage(pid: &Value) -> Result<(String, StorageRecord), String> {
    let Value::Tuple(items) = pid else {
        return Err(format!(
            "persistent id is a {}, expected a tuple",
            pid.type_name()
        ));
    };
    let [tag, class, key, _location, numel, rest @ ..] = items.as_slice() else {
        return Err(format!(
            "persistent id has {} items, expected 5 or 6",
            items.len()
        ));
    };
    if tag.as_text().as_deref() != Some("storage") {
        return Err("persistent id is not a storage".into());
    }
    if rest.len() > 1 || rest.first().is_some_and(|v| !v.is_none()) {
        return Err("storage views (torch < 1.0) are not supported".into());
    }
    let Value::Global(class) = class else {
        return Err(format!("storage class is a {}", class.type_name()));
    };
    let dtype = STORAGE_TYPES
        .iter()
        .find(|(n, _)| n == class)
        .map(|&(_, d)| d)
        .ok_or_else(|| format!("unknown storage class {class}"))?;
    let key = key
        .as_text()
        .ok_or_else(|| format!("storage key is a {}", key.type_name()))?;
    let numel = match numel {
        Value::Int(n) if *n >= 0 => *n as u64,
        _ => return Err(format!("storage {key}: a bad element count")),
    };
    numel
        .checked_mul(dtype.size())
        .ok_or_else(|| format!("storage {key}: {numel} elements overflow"))?;
    Ok((key, StorageRecord { dtype, numel }))
}

fn index(v: &Value) -> Option<usize> {
    match v {
        Value::Int(i) if *i >= 0 => usize::try_from(*i).ok(),
        _ => None,
    }
}

fn dims(v: &Value) -> Option<Vec<usize>> {
    let (Value::Tuple(items) | Value::List(items)) = v else {
        return None;
    };
    if items.len() > 16 {
        return None;
    }
    items.iter().map(index).collect()
}
