//! What the frame caches key a file on: its absolute path, length and modification time, so an
//! edited or replaced image is decoded again.

use std::path::{Path, PathBuf};

use crate::{Result, TrainError};

/// A file's identity for the caches.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct FileStamp {
    /// The path made absolute (as given when that fails).
    pub absolute: PathBuf,
    /// Length in bytes.
    pub len: u64,
    /// Modification time, nanoseconds since the Unix epoch (0 where the system has none).
    pub mtime_ns: u128,
}

impl FileStamp {
    /// The stamp of `path`.
    ///
    /// # Errors
    /// [`TrainError::Io`] naming `path` when it cannot be read.
    pub fn of(path: &Path) -> Result<Self> {
        let meta = std::fs::metadata(path).map_err(TrainError::io(path))?;
        let mtime_ns = meta
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_nanos());
        Ok(Self {
            absolute: std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()),
            len: meta.len(),
            mtime_ns,
        })
    }
}
