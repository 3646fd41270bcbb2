//! The safe pickle reader and writer of [`hope_pickle`], re-exported, plus [`load`] with this
//! crate's errors.

pub use hope_pickle::*;

/// Reads and decodes a pickle file; errors name the file.
pub fn load(path: &std::path::Path) -> crate::Result<Value> {
    let bytes = std::fs::read(path).map_err(crate::DataError::io(path))?;
    from_slice(&bytes).map_err(|e| crate::DataError::invalid(path, format!("pickle: {e}")))
}
