//! The error type of `hope-data`: every variant names the file (and line) and what was expected.

use std::path::PathBuf;

/// Result alias used throughout `hope-data`.
pub type Result<T, E = DataError> = std::result::Result<T, E>;

/// Everything that can go wrong reading or writing a dataset.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A malformed line in a text annotation file.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What was wrong and what was expected.
        message: String,
    },
    /// A file or folder that is malformed or missing as a whole.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file or folder.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// An I/O error on a file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Geometry on a model or pose failed.
    #[error("{}: {source}", path.display())]
    Geom {
        /// The file the geometry came from.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: hope_geom::GeomError,
    },
    /// Frames of a split part were met and every one was refused (`prepare` without `strict`).
    #[error(
        "every frame of the {part} split was refused ({skipped} skipped, none kept); the first: {}: {reason}",
        image.display()
    )]
    Refused {
        /// `train`, `val` or `test`.
        part: &'static str,
        /// Frames of the part left out.
        skipped: usize,
        /// The first one's image.
        image: PathBuf,
        /// The first one's reason.
        reason: String,
    },
}

impl From<hope_geom::io::WriteError> for DataError {
    fn from(e: hope_geom::io::WriteError) -> Self {
        DataError::Io {
            path: e.path,
            source: e.source,
        }
    }
}

impl DataError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> DataError {
        let path = path.into();
        move |source| DataError::Io { path, source }
    }

    pub(crate) fn invalid(path: impl Into<PathBuf>, message: impl Into<String>) -> DataError {
        DataError::Invalid {
            path: path.into(),
            message: message.into(),
        }
    }
}
