//! PyTorch checkpoints (`torch.save` of a `state_dict`) read as data: the zip archive of torch
//! ≥ 1.6 and the legacy format before it.
//!
//! [`TorchFile::open`] reads the metadata only — the archive's directory and the pickle that
//! describes every tensor (decoded by this crate's safe reader, which records torch's rebuild
//! calls instead of running them) — and checks it against the file before anything else: each
//! storage the pickle names exists, has exactly the bytes its element count needs (a zip entry's
//! declared size, a legacy record's size field and the bytes left in the file) and a deflated
//! entry declares no more than deflate can produce; each tensor's view (offset, shape, strides)
//! stays inside its storage. A caller then compares [`TorchFile::tensors`] with what it expects
//! and reads just those with [`TorchFile::read`], under a byte bound it chooses, which is
//! checked before any storage is read. Nothing is allocated from a declared size before it has
//! been checked against the file.

mod archive;
mod state_dict;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use self::state_dict::TORCH_GLOBALS;

use self::archive::{Archive, Source};

/// The pickle that describes the tensors (zip `data.pkl`, or the legacy file's pickles) may
/// have at most this many bytes (a ResNet-50 state dict's has ~60 KB).
pub const MAX_PICKLE_BYTES: u64 = 64 << 20;

pub use crate::zip_entry::MAX_INFLATE_RATIO;

/// A tensor's element type, from its storage class (`torch.FloatStorage`, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TorchDtype {
    /// `torch.float32`.
    F32,
    /// `torch.float64`.
    F64,
    /// `torch.float16`.
    F16,
    /// `torch.bfloat16`.
    BF16,
    /// `torch.int64`.
    I64,
    /// `torch.int32`.
    I32,
    /// `torch.int16`.
    I16,
    /// `torch.int8`.
    I8,
    /// `torch.uint8`.
    U8,
    /// `torch.bool`.
    Bool,
}

impl TorchDtype {
    /// Bytes per element.
    pub fn size(self) -> u64 {
        match self {
            Self::F64 | Self::I64 => 8,
            Self::F32 | Self::I32 => 4,
            Self::F16 | Self::BF16 | Self::I16 => 2,
            Self::I8 | Self::U8 | Self::Bool => 1,
        }
    }

    /// Whether values convert to `f32` (the floating-point types).
    pub fn is_float(self) -> bool {
        matches!(self, Self::F32 | Self::F64 | Self::F16 | Self::BF16)
    }

    /// torch's name, e.g. `float32`.
    pub fn name(self) -> &'static str {
        match self {
            Self::F32 => "float32",
            Self::F64 => "float64",
            Self::F16 => "float16",
            Self::BF16 => "bfloat16",
            Self::I64 => "int64",
            Self::I32 => "int32",
            Self::I16 => "int16",
            Self::I8 => "int8",
            Self::U8 => "uint8",
            Self::Bool => "bool",
        }
    }

    /// Element `i` of little-endian storage bytes as `f32` (floating-point types only).
    fn read_f32(self, bytes: &[u8], i: usize) -> f32 {
        let at = |n: usize| &bytes[i * n..(i + 1) * n];
        match self {
            Self::F32 => f32::from_le_bytes(at(4).try_into().expect("4 bytes")),
            Self::F64 => f64::from_le_bytes(at(8).try_into().expect("8 bytes")) as f32,
            // Every half is exactly a float: through the pickle reader's f64 decoder.
            Self::F16 => {
                crate::value::half_to_f64(u16::from_le_bytes(at(2).try_into().expect("2 bytes")))
                    as f32
            }
            Self::BF16 => {
                f32::from_bits(u32::from(u16::from_le_bytes(at(2).try_into().expect("2"))) << 16)
            }
            _ => f32::NAN,
        }
    }
}

/// One tensor of the state dict, as its pickle declares it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TensorRecord {
    /// The state-dict key (nested dicts joined with `.`).
    pub key: String,
    /// Element type.
    pub dtype: TorchDtype,
    /// Shape.
    pub shape: Vec<usize>,
    /// Strides, in elements.
    pub stride: Vec<usize>,
    /// First element's index in the storage.
    pub offset: usize,
    /// The storage's key.
    pub storage: String,
}

impl TensorRecord {
    /// Elements of the tensor.
    pub fn numel(&self) -> u64 {
        self.shape
            .iter()
            .fold(1u64, |n, &d| n.saturating_mul(d as u64))
    }
}

/// A storage (a tensor's backing buffer) as the pickle and the file declare it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StorageRecord {
    /// Element type.
    pub dtype: TorchDtype,
    /// Elements.
    pub numel: u64,
}

impl StorageRecord {
    /// Bytes.
    pub fn bytes(&self) -> u64 {
        self.numel * self.dtype.size()
    }
}

/// What a checkpoint could not be read for.
#[derive(Debug, thiserror::Error)]
pub enum TorchError {
    /// Reading the file failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The pickle inside could not be decoded (a refused global, truncation, …).
    #[error("{what}: {source}")]
    Pickle {
        /// Which pickle (`archive/data.pkl`, `the legacy file's state dict pickle`).
        what: String,
        /// The reader's error.
        source: crate::PickleError,
    },
    /// Anything else malformed: what was found and what was expected.
    #[error("{0}")]
    Invalid(String),
}

fn invalid(message: impl Into<String>) -> TorchError {
    TorchError::Invalid(message.into())
}

/// A PyTorch checkpoint whose metadata has been read and checked; its tensor data has not.
#[derive(Debug)]
pub struct TorchFile {
    path: PathBuf,
    archive: Archive,
    tensors: Vec<TensorRecord>,
    storages: BTreeMap<String, StorageRecord>,
    others: Vec<(String, &'static str)>,
}

impl TorchFile {
    /// Reads and checks the metadata of the checkpoint at `path` (zip or legacy format).
    pub fn open(path: impl AsRef<Path>) -> Result<Self, TorchError> {
        let path = path.as_ref().to_path_buf();
        let file = std::fs::File::open(&path)?;
        Self::from_source(Box::new(file), path)
    }

    /// The same from memory (`path` is only reported back by [`path`](Self::path)).
    pub fn from_bytes(bytes: Vec<u8>, path: impl Into<PathBuf>) -> Result<Self, TorchError> {
        Self::from_source(Box::new(std::io::Cursor::new(bytes)), path.into())
    }

    fn from_source(source: Box<dyn Source>, path: PathBuf) -> Result<Self, TorchError> {
        let (mut archive, pickle) = Archive::open(source)?;
        let dict = state_dict::StateDict::from_value(&pickle.value)?;
        drop(pickle);
        let held = archive.index(&dict.storages)?;
        for (key, storage) in &dict.storages {
            if held[key] != storage.numel {
                return Err(invalid(format!(
                    "storage {key}: the pickle declares {} elements, the file holds {}",
                    storage.numel, held[key]
                )));
            }
        }
        let storages = dict.storages;
        // Every view that does not fit, in one error.
        let problems: Vec<String> = dict
            .tensors
            .iter()
            .filter_map(|t| check_view(t, storages[&t.storage].numel).err())
            .map(|e| e.to_string())
            .collect();
        if !problems.is_empty() {
            return Err(invalid(problems.join("\n")));
        }
        Ok(Self {
            path,
            archive,
            tensors: dict.tensors,
            storages,
            others: dict.others,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every tensor, in the state dict's order.
    pub fn tensors(&self) -> &[TensorRecord] {
        &self.tensors
    }

    /// The storage a tensor views.
    pub fn storage(&self, tensor: &TensorRecord) -> &StorageRecord {
        &self.storages[&tensor.storage]
    }

    /// Entries of the state dict that are not tensors (an `epoch` int, …): key and type.
    pub fn others(&self) -> &[(String, &'static str)] {
        &self.others
    }

    /// Bytes of the distinct storages behind `tensors` (what [`read`](Self::read) reads).
    pub fn storage_bytes<'a>(&self, tensors: impl IntoIterator<Item = &'a TensorRecord>) -> u64 {
        let mut seen = std::collections::BTreeSet::new();
        tensors
            .into_iter()
            .filter(|t| seen.insert(t.storage.as_str()))
            .filter_map(|t| self.storages.get(&t.storage))
            .map(StorageRecord::bytes)
            .sum()
    }

    /// The values of `tensors` (records of this file; floating-point ones) as `f32` in C order.
    /// Their distinct storages are read once each, one at a time. Both the storage bytes read
    /// and the bytes of the values returned must not exceed `max_bytes` (checked before
    /// anything is read), so the memory this takes stays under twice that.
    pub fn read(
        &mut self,
        tensors: &[&TensorRecord],
        max_bytes: u64,
    ) -> Result<Vec<Vec<f32>>, TorchError> {
        let total = self.storage_bytes(tensors.iter().copied());
        if total > max_bytes {
            return Err(invalid(format!(
                "the tensors to load need {total} bytes of storage; at most {max_bytes} are allowed \
                 (the model's own size plus a margin)"
            )));
        }
        let values = tensors
            .iter()
            .try_fold(0u64, |sum, t| sum.checked_add(t.numel().checked_mul(4)?));
        match values {
            Some(v) if v <= max_bytes => {}
            _ => {
                return Err(invalid(format!(
                    "the tensors to load hold {} values; at most {} bytes of them are allowed",
                    tensors
                        .iter()
                        .map(|t| t.numel())
                        .fold(0u64, u64::saturating_add),
                    max_bytes
                )))
            }
        }
        for t in tensors {
            if !t.dtype.is_float() {
                return Err(invalid(format!(
                    "{}: {} data, expected a floating-point tensor",
                    t.key,
                    t.dtype.name()
                )));
            }
            // Records come from `tensors()`, but they are plain data: check them again.
            match self.storages.get(&t.storage) {
                Some(s) if s.dtype == t.dtype => check_view(t, s.numel)?,
                _ => return Err(invalid(format!("{}: not a tensor of this file", t.key))),
            }
        }
        let mut order: Vec<usize> = (0..tensors.len()).collect();
        order.sort_by(|&a, &b| tensors[a].storage.cmp(&tensors[b].storage));
        let mut out = vec![Vec::new(); tensors.len()];
        let mut loaded: Option<(&str, Vec<u8>)> = None;
        for i in order {
            let t = tensors[i];
            if loaded.as_ref().map(|(k, _)| *k) != Some(t.storage.as_str()) {
                let storage = &self.storages[&t.storage];
                let bytes = self.archive.read_storage(&t.storage, storage.bytes())?;
                loaded = Some((t.storage.as_str(), bytes));
            }
            let (_, bytes) = loaded.as_ref().expect("loaded above");
            out[i] = gather(t, bytes);
        }
        Ok(out)
    }
}

/// The largest storage index a view touches, plus one (0 for an empty view).
fn view_extent(t: &TensorRecord) -> Option<u64> {
    if t.shape.contains(&0) {
        return Some(0);
    }
    let mut last = t.offset as u64;
    for (&d, &s) in t.shape.iter().zip(&t.stride) {
        last = last.checked_add((d as u64 - 1).checked_mul(s as u64)?)?;
    }
    last.checked_add(1)
}

fn check_view(t: &TensorRecord, storage_numel: u64) -> Result<(), TorchError> {
    if t.shape.len() != t.stride.len() {
        return Err(invalid(format!(
            "{}: shape {:?} with strides {:?}",
            t.key, t.shape, t.stride
        )));
    }
    match view_extent(t) {
        Some(end) if end <= storage_numel => Ok(()),
        _ => Err(invalid(format!(
            "{}: a {:?} view (strides {:?}, offset {}) needs more than the {storage_numel} \
             elements of storage {}",
            t.key, t.shape, t.stride, t.offset, t.storage
        ))),
    }
}

/// The view's elements in C order (its extent was checked against `bytes` by `open`).
fn gather(t: &TensorRecord, bytes: &[u8]) -> Vec<f32> {
    let n = t.numel() as usize;
    let mut out = Vec::with_capacity(n);
    let rank = t.shape.len();
    let mut idx = vec![0usize; rank];
    let mut at = t.offset;
    for _ in 0..n {
        out.push(t.dtype.read_f32(bytes, at));
        for d in (0..rank).rev() {
            idx[d] += 1;
            at += t.stride[d];
            if idx[d] < t.shape[d] {
                break;
            }
            at -= t.stride[d] * t.shape[d];
            idx[d] = 0;
        }
    }
    out
}

#[cfg(test)]
mod tests;
