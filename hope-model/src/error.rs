//! Typed errors of `hope-model`.

use std::path::PathBuf;

/// Everything that can go wrong building, loading or saving a model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A configuration value that cannot build a network.
    #[error("invalid model configuration: {0}")]
    Config(String),
    /// A checkpoint could not be read at all (not a PyTorch/Burnpack file, truncated, …).
    #[error("{path}: cannot read checkpoint: {message}")]
    Read {
        /// The checkpoint file.
        path: PathBuf,
        /// What the reader said.
        message: String,
    },
    /// A checkpoint was read but does not fit the chosen model: every offending key is listed.
    #[error(
        "{path}: checkpoint does not fit {model} (keys after the PyTorch → Burn renames):\n{}",
        .problems.join("\n")
    )]
    Mismatch {
        /// The checkpoint file.
        path: PathBuf,
        /// The model it was loaded into (e.g. `hopenet (resnet10)`).
        model: String,
        /// One line per missing key, unexpected key or shape mismatch.
        problems: Vec<String>,
    },
    /// Writing a checkpoint failed.
    #[error("{path}: cannot write checkpoint: {message}")]
    Write {
        /// The destination.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}
