//! numpy's `.npz` archives (`np.savez`, `np.savez_compressed`): a zip of `.npy` entries named
//! `<array>.npy`. An entry is inflated only when it is asked for ([`Npz::read`]), so reading
//! one small array of an archive never inflates its large ones (DexYCB's labels: `joint_3d`
//! without the 640×480 `seg`). Every entry's declared size is checked against its compressed
//! size and the caller's bound before anything is allocated, and each array through the one
//! `.npy` reader ([`crate::npy`]).

use std::io::{Read, Seek, Write};
use std::path::Path;

use crate::npy::{read_npy, Npy, NpyError};
use crate::zip_entry::read_entry;

/// The suffix numpy gives every entry.
pub const ENTRY_SUFFIX: &str = ".npy";

/// What numpy writes, for the refusal of another compression.
const NUMPY_WRITER: &str = "numpy writes stored or deflated entries";

/// Why an `.npz` archive or one of its arrays could not be read.
#[derive(Debug, thiserror::Error)]
pub enum NpzError {
    /// The file could not be opened or read.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// Not a zip archive, or a damaged one (a truncated file ends here).
    #[error("not a readable .npz archive: {0}")]
    Archive(String),
    /// The archive has no such array.
    #[error("no array '{name}' (the archive holds {present:?})")]
    Missing {
        /// The array asked for.
        name: String,
        /// The arrays present.
        present: Vec<String>,
    },
    /// An entry's sizes are inconsistent, exceed the bound, or it does not inflate.
    #[error("{0}")]
    Entry(String),
    /// An entry is not a valid `.npy` file.
    #[error("array '{name}': {source}")]
    Npy {
        /// The array.
        name: String,
        /// Why.
        source: NpyError,
    },
}

/// An open `.npz` archive.
pub struct Npz<R: Read + Seek> {
    zip: zip::ZipArchive<R>,
    names: Vec<String>,
}

impl<R: Read + Seek> std::fmt::Debug for Npz<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Npz").field("names", &self.names).finish()
    }
}

impl Npz<std::io::BufReader<std::fs::File>> {
    /// Opens the archive at `path` (reads its central directory only: for large archives).
    pub fn open(path: &Path) -> Result<Self, NpzError> {
        Self::new(std::io::BufReader::new(std::fs::File::open(path)?))
    }
}

impl Npz<std::io::Cursor<Vec<u8>>> {
    /// The archive in `bytes` (a small archive read whole costs one system call; its entries
    /// are still inflated only when asked for).
    pub fn from_bytes(bytes: Vec<u8>) -> Result<Self, NpzError> {
        Self::new(std::io::Cursor::new(bytes))
    }
}

impl<R: Read + Seek> Npz<R> {
    /// Reads the archive's directory from `reader`.
    pub fn new(reader: R) -> Result<Self, NpzError> {
        let zip = zip::ZipArchive::new(reader).map_err(|e| NpzError::Archive(e.to_string()))?;
        let names = zip
            .file_names()
            .filter_map(Result::ok)
            .map(|n| {
                let n: &str = n.as_ref();
                n.strip_suffix(ENTRY_SUFFIX).unwrap_or(n).to_string()
            })
            .collect();
        Ok(Self { zip, names })
    }

    /// The arrays' names (entry names less [`ENTRY_SUFFIX`]), in archive order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Whether the archive holds the array `name`.
    pub fn contains(&self, name: &str) -> bool {
        self.names.iter().any(|n| n == name)
    }

    /// Inflates and parses the array `name`, whose `.npy` entry may declare at most
    /// `max_bytes` (header included).
    pub fn read(&mut self, name: &str, max_bytes: u64) -> Result<Npy, NpzError> {
        if !self.contains(name) {
            return Err(NpzError::Missing {
                name: name.to_string(),
                present: self.names.clone(),
            });
        }
        let entry = if self
            .zip
            .index_for_name(&format!("{name}{ENTRY_SUFFIX}"))
            .is_some()
        {
            format!("{name}{ENTRY_SUFFIX}")
        } else {
            name.to_string()
        };
        let bytes =
            read_entry(&mut self.zip, &entry, max_bytes, NUMPY_WRITER).map_err(NpzError::Entry)?;
        read_npy(&bytes).map_err(|source| NpzError::Npy {
            name: name.to_string(),
            source,
        })
    }
}

/// How [`write_npz`] stores its entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NpzCompression {
    /// As `np.savez`.
    Stored,
    /// As `np.savez_compressed` (deflate).
    Deflated,
}

/// Writes an archive of `(array name, .npy bytes)` entries, in that order, as `np.savez`
/// (`Stored`) or `np.savez_compressed` (`Deflated`) lays it out; returns the writer.
pub fn write_npz<W: Write + Seek>(
    writer: W,
    entries: &[(&str, &[u8])],
    compression: NpzCompression,
) -> Result<W, NpzError> {
    let archive = |e: zip::result::ZipError| NpzError::Archive(e.to_string());
    let method = match compression {
        NpzCompression::Stored => zip::CompressionMethod::Stored,
        NpzCompression::Deflated => zip::CompressionMethod::Deflated,
    };
    let options = zip::write::SimpleFileOptions::default().compression_method(method);
    let mut zip = zip::ZipWriter::new(writer);
    for (name, bytes) in entries {
        zip.start_file(format!("{name}{ENTRY_SUFFIX}"), options)
            .map_err(archive)?;
        zip.write_all(bytes)?;
    }
    zip.finish().map_err(archive)
}

/// [`write_npz`] into memory.
pub fn npz_bytes(
    entries: &[(&str, &[u8])],
    compression: NpzCompression,
) -> Result<Vec<u8>, NpzError> {
    Ok(write_npz(std::io::Cursor::new(Vec::new()), entries, compression)?.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::npy::f64_npy;

    fn archive(compression: NpzCompression) -> Vec<u8> {
        let small = f64_npy(&[2, 2], &[1.0, 2.0, 3.0, 4.0]);
        let large = f64_npy(&[64, 64], &[0.5; 64 * 64]);
        npz_bytes(&[("small", &small), ("large", &large)], compression).unwrap()
    }

    #[test]
    fn arrays_read_back_from_either_layout() {
        for compression in [NpzCompression::Stored, NpzCompression::Deflated] {
            let bytes = archive(compression);
            let mut npz = Npz::new(std::io::Cursor::new(bytes)).unwrap();
            assert_eq!(npz.names(), ["small", "large"]);
            match npz.read("small", 1 << 10).unwrap() {
                Npy::Array(a) => {
                    assert_eq!(a.shape, [2, 2]);
                    assert_eq!(a.to_f64_c_order(), [1.0, 2.0, 3.0, 4.0]);
                }
                other => panic!("{other:?}"),
            }
            assert_eq!(npz.read("large", 1 << 20).unwrap().shape(), [64, 64]);
        }
    }

    #[test]
    fn a_bound_a_missing_array_and_a_truncated_file_are_named() {
        let bytes = archive(NpzCompression::Deflated);
        let mut npz = Npz::new(std::io::Cursor::new(bytes.clone())).unwrap();
        let e = npz.read("large", 1024).unwrap_err().to_string();
        assert!(
            e.contains("large.npy: declares 32896 bytes; at most 1024"),
            "{e}"
        );
        let e = npz.read("seg", 1024).unwrap_err().to_string();
        assert!(
            e.contains("no array 'seg'") && e.contains("\"small\""),
            "{e}"
        );
        let cut = &bytes[..bytes.len() - 30];
        let e = Npz::new(std::io::Cursor::new(cut.to_vec())).unwrap_err();
        assert!(matches!(e, NpzError::Archive(_)), "{e}");
    }

    #[test]
    fn an_entry_that_is_no_npy_file_is_named() {
        let bytes = npz_bytes(&[("joint_3d", b"not numpy")], NpzCompression::Stored).unwrap();
        let mut npz = Npz::new(std::io::Cursor::new(bytes)).unwrap();
        let e = npz.read("joint_3d", 1024).unwrap_err().to_string();
        assert!(
            e.starts_with("array 'joint_3d': not a valid .npy file"),
            "{e}"
        );
    }
}
