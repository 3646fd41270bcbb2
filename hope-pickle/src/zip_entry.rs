//! Reading one zip entry whose sizes come from an untrusted archive: the declared sizes are
//! checked against the compression before anything is allocated, and the entry must inflate to
//! exactly what it declares. Shared by [`crate::torch`] and [`crate::npz`].

use std::io::{Read, Seek};

/// Deflate's largest expansion (1032:1): a deflated zip entry that declares more bytes per
/// compressed byte is lying.
pub const MAX_INFLATE_RATIO: u64 = 1032;

/// A zip entry's declared sizes are consistent with its compression (stored or deflated; any
/// other method is refused, naming what the caller's writer uses, `writer`).
pub(crate) fn check_entry_sizes(
    name: &str,
    declared: u64,
    compressed: u64,
    method: zip::CompressionMethod,
    writer: &str,
) -> Result<(), String> {
    match method {
        zip::CompressionMethod::Stored if compressed != declared => Err(format!(
            "{name}: a stored entry of {declared} bytes occupies {compressed}"
        )),
        zip::CompressionMethod::Stored => Ok(()),
        zip::CompressionMethod::Deflated
            if declared
                > compressed
                    .saturating_mul(MAX_INFLATE_RATIO)
                    .saturating_add(64) =>
        {
            Err(format!(
                "{name}: declares {declared} bytes from {compressed} deflated ones, more than \
                 deflate can produce ({MAX_INFLATE_RATIO}:1)"
            ))
        }
        zip::CompressionMethod::Deflated => Ok(()),
        other => Err(format!(
            "{name}: compression {other:?} ({writer}; stored and deflated entries are read)"
        )),
    }
}

/// Reads a whole zip entry whose declared size is at most `max` bytes, checking the declared
/// sizes first and that it inflates to exactly its declared size (reading stops one byte past
/// it).
pub(crate) fn read_entry<R: Read + Seek>(
    zip: &mut zip::ZipArchive<R>,
    name: &str,
    max: u64,
    writer: &str,
) -> Result<Vec<u8>, String> {
    let entry = zip.by_name(name).map_err(|e| format!("{name}: {e}"))?;
    let declared = entry.size();
    check_entry_sizes(
        name,
        declared,
        entry.compressed_size(),
        entry.compression(),
        writer,
    )?;
    if declared > max {
        return Err(format!(
            "{name}: declares {declared} bytes; at most {max} are expected"
        ));
    }
    let mut data = Vec::with_capacity(declared as usize);
    entry
        .take(declared + 1)
        .read_to_end(&mut data)
        .map_err(|e| format!("{name}: {e}"))?;
    if data.len() as u64 != declared {
        return Err(format!(
            "{name}: inflates to {}{} bytes, but declares {declared}",
            data.len(),
            if data.len() as u64 > declared {
                "+"
            } else {
                ""
            }
        ));
    }
    Ok(data)
}
