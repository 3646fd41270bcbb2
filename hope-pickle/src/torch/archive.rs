//! Where a checkpoint's pickle and storages live: a zip archive (torch ≥ 1.6) or the legacy
//! sequence of pickles followed by raw storages.

use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};

use super::state_dict::TORCH_GLOBALS;
use super::{invalid, StorageRecord, TorchError, MAX_PICKLE_BYTES};
use crate::zip_entry::check_entry_sizes;
use crate::{load_prefix, Options, Value};

/// The legacy format's magic number (the first pickle).
const LEGACY_MAGIC: &str = "119547037146038801333356";
/// The legacy format's protocol version (the second pickle).
const LEGACY_PROTOCOL: i64 = 1001;

const TORCH_OPTIONS: Options<'static> = Options {
    recorded_globals: &TORCH_GLOBALS,
    persistent_ids: true,
};

/// Bytes of a legacy file read first for its pickles (more if they need it).
const LEGACY_FIRST_READ: u64 = 1 << 20;

/// The legacy file's five pickles in `buf`: the state dict, the storage keys and where the
/// storage records start. `Err(None)`: `buf` ends inside them and `more` bytes follow it.
fn legacy_pickles(
    buf: &[u8],
    more: bool,
) -> Result<(Value, Vec<String>, usize), Option<TorchError>> {
    let mut at = 0usize;
    let mut next = |what: &str, options: &Options<'_>| match load_prefix(&buf[at..], options) {
        Ok((value, used)) => {
            at += used;
            Ok(value)
        }
        Err(crate::PickleError::Truncated { .. }) if more => Err(None),
        Err(source) => Err(Some(TorchError::Pickle {
            what: format!("not a torch checkpoint ({what} pickle at byte {at})"),
            source,
        })),
    };
    let plain = Options::default();
    let magic = next("magic number", &plain)?;
    if !matches!(&magic, Value::BigInt(b) if crate::bigint_to_string(b) == LEGACY_MAGIC) {
        return Err(Some(invalid(
            "not a torch checkpoint: neither a zip archive nor the legacy magic number",
        )));
    }
    match next("protocol version", &plain)? {
        Value::Int(LEGACY_PROTOCOL) => {}
        other => {
            return Err(Some(invalid(format!(
                "legacy torch file: protocol version {other:?}, expected {LEGACY_PROTOCOL}"
            ))))
        }
    }
    let sys_info = next("system info", &plain)?;
    if sys_info.get("little_endian") != Some(&Value::Bool(true)) {
        return Err(Some(invalid(
            "legacy torch file written on a big-endian machine (not supported)",
        )));
    }
    let value = next("state dict", &TORCH_OPTIONS)?;
    let keys = match next("storage keys", &plain)? {
        Value::List(items) => items
            .iter()
            .map(|k| k.as_text())
            .collect::<Option<Vec<String>>>()
            .ok_or_else(|| Some(invalid("legacy torch file: a storage key is not a string")))?,
        other => {
            return Err(Some(invalid(format!(
                "legacy torch file: the storage keys are a {}",
                other.type_name()
            ))))
        }
    };
    Ok((value, keys, at))
}

/// The decoded state-dict pickle.
pub(super) struct Pickle {
    pub value: Value,
}

/// A checkpoint's bytes: a file, or memory.
pub trait Source: Read + Seek + Send {}
impl<T: Read + Seek + Send> Source for T {}

type File = Box<dyn Source>;

pub(super) enum Archive {
    Zip {
        zip: Box<zip::ZipArchive<File>>,
        /// `archive/` of `archive/data.pkl`.
        prefix: String,
    },
    Legacy {
        file: File,
        len: u64,
        /// Storage keys in file order.
        keys: Vec<String>,
        /// Where the storages' records start.
        records_at: u64,
        /// Data offset of each storage, once indexed.
        data_at: BTreeMap<String, u64>,
    },
}

impl std::fmt::Debug for Archive {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Archive::Zip { .. } => "Archive::Zip",
            Archive::Legacy { .. } => "Archive::Legacy",
        })
    }
}

fn zip_err(e: zip::result::ZipError) -> TorchError {
    invalid(format!("zip: {e}"))
}

impl Archive {
    pub fn open(mut file: File) -> Result<(Self, Pickle), TorchError> {
        let len = file.seek(SeekFrom::End(0))?;
        file.seek(SeekFrom::Start(0))?;
        let mut magic = [0u8; 4];
        let n = (&mut file).take(4).read(&mut magic)?;
        file.seek(SeekFrom::Start(0))?;
        if n == 4 && &magic[..2] == b"PK" {
            Self::open_zip(file)
        } else {
            Self::open_legacy(file, len)
        }
    }

    fn open_zip(file: File) -> Result<(Self, Pickle), TorchError> {
        let mut zip = Box::new(zip::ZipArchive::new(file).map_err(zip_err)?);
        let pickles: Vec<String> = zip
            .file_names()
            .filter_map(Result::ok)
            .filter(|n| n.ends_with("/data.pkl") && n.matches('/').count() == 1)
            .map(|n| n.to_string())
            .collect();
        let [name] = pickles.as_slice() else {
            return Err(invalid(format!(
                "a torch zip archive has one `<name>/data.pkl`; this one has {}",
                pickles.len()
            )));
        };
        let prefix = name.trim_end_matches("data.pkl").to_string();
        let bytes = read_entry(&mut zip, name, MAX_PICKLE_BYTES)?;
        let (value, _) =
            load_prefix(&bytes, &TORCH_OPTIONS).map_err(|source| TorchError::Pickle {
                what: name.clone(),
                source,
            })?;
        Ok((Archive::Zip { zip, prefix }, Pickle { value }))
    }

    fn open_legacy(mut file: File, len: u64) -> Result<(Self, Pickle), TorchError> {
        // The pickles come first; read as much of the file as they turn out to need.
        let mut cap = LEGACY_FIRST_READ;
        loop {
            let head = len.min(cap).min(MAX_PICKLE_BYTES) as usize;
            let mut buf = vec![0u8; head];
            file.seek(SeekFrom::Start(0))?;
            file.read_exact(&mut buf)?;
            match legacy_pickles(&buf, (head as u64) < len) {
                Ok((value, keys, at)) => {
                    return Ok((
                        Archive::Legacy {
                            file,
                            len,
                            keys,
                            records_at: at as u64,
                            data_at: BTreeMap::new(),
                        },
                        Pickle { value },
                    ))
                }
                Err(None) if (head as u64) < MAX_PICKLE_BYTES => cap = head as u64 * 8,
                Err(None) => {
                    return Err(invalid(format!(
                        "not a torch checkpoint, or its pickles are larger than {MAX_PICKLE_BYTES} \
                         bytes"
                    )))
                }
                Err(Some(e)) => return Err(e),
            }
        }
    }

    /// Finds every storage the pickle declared and returns the element count the file holds
    /// for each (checked against the file's size, not read).
    pub fn index(
        &mut self,
        storages: &BTreeMap<String, StorageRecord>,
    ) -> Result<BTreeMap<String, u64>, TorchError> {
        let mut out = BTreeMap::new();
        match self {
            Archive::Zip { zip, prefix } => {
                for (key, s) in storages {
                    let name = format!("{prefix}data/{key}");
                    let entry = zip.by_name(&name).map_err(|e| {
                        invalid(format!(
                            "storage {key}: no entry {name} in the archive ({e})"
                        ))
                    })?;
                    let declared = entry.size();
                    check_entry_sizes(
                        &name,
                        declared,
                        entry.compressed_size(),
                        entry.compression(),
                        TORCH_WRITER,
                    )
                    .map_err(invalid)?;
                    let size = s.dtype.size();
                    if declared % size != 0 {
                        return Err(invalid(format!(
                            "{name}: {declared} bytes is no whole number of {} elements",
                            s.dtype.name()
                        )));
                    }
                    out.insert(key.clone(), declared / size);
                }
            }
            Archive::Legacy {
                file,
                len,
                keys,
                records_at,
                data_at,
            } => {
                let mut at = *records_at;
                for key in keys.iter() {
                    let s = storages.get(key).ok_or_else(|| {
                        invalid(format!(
                            "legacy torch file: storage {key} is listed but no tensor uses it"
                        ))
                    })?;
                    let mut field = [0u8; 8];
                    if *len - at.min(*len) < 8 {
                        return Err(invalid(format!(
                            "legacy torch file: storage {key}'s record at byte {at} is past the end \
                             ({len} bytes)"
                        )));
                    }
                    file.seek(SeekFrom::Start(at))?;
                    file.read_exact(&mut field)?;
                    let numel = u64::from_le_bytes(field);
                    let bytes = numel.checked_mul(s.dtype.size()).ok_or_else(|| {
                        invalid(format!(
                            "legacy torch file: storage {key}: {numel} elements"
                        ))
                    })?;
                    let data = at + 8;
                    if bytes > *len - data {
                        return Err(invalid(format!(
                            "legacy torch file: storage {key} declares {bytes} bytes at byte {data}, \
                             but only {} remain",
                            *len - data
                        )));
                    }
                    data_at.insert(key.clone(), data);
                    out.insert(key.clone(), numel);
                    at = data + bytes;
                }
                if let Some(key) = storages.keys().find(|k| !data_at.contains_key(*k)) {
                    return Err(invalid(format!(
                        "legacy torch file: storage {key} is used but not in the file"
                    )));
                }
            }
        }
        Ok(out)
    }

    /// The `bytes` bytes of storage `key` (indexed and bounded by the caller).
    pub fn read_storage(&mut self, key: &str, bytes: u64) -> Result<Vec<u8>, TorchError> {
        match self {
            Archive::Zip { zip, prefix } => {
                let name = format!("{prefix}data/{key}");
                let data = read_entry(zip, &name, bytes)?;
                if data.len() as u64 != bytes {
                    return Err(invalid(format!(
                        "{name}: {} bytes, expected {bytes}",
                        data.len()
                    )));
                }
                Ok(data)
            }
            Archive::Legacy { file, data_at, .. } => {
                let at = *data_at
                    .get(key)
                    .ok_or_else(|| invalid(format!("storage {key} was not indexed")))?;
                file.seek(SeekFrom::Start(at))?;
                let mut data = vec![0u8; bytes as usize];
                file.read_exact(&mut data)?;
                Ok(data)
            }
        }
    }
}

/// What torch writes, for the refusal of another compression.
const TORCH_WRITER: &str = "torch writes stored entries";

fn read_entry(
    zip: &mut zip::ZipArchive<File>,
    name: &str,
    max: u64,
) -> Result<Vec<u8>, TorchError> {
    crate::zip_entry::read_entry(zip, name, max, TORCH_WRITER).map_err(invalid)
}
