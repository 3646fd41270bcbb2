//! Typed errors of `hope-train`.

use std::path::PathBuf;

/// Everything that can go wrong configuring, running, resuming or evaluating a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A dataset file could not be read or is malformed.
    #[error(transparent)]
    Data(#[from] hope_data::DataError),
    /// A checkpoint could not be loaded or saved, or does not fit the model.
    #[error(transparent)]
    Model(#[from] hope_model::ModelError),
    /// A metric could not be computed or a report/plot not written.
    #[error(transparent)]
    Eval(#[from] hope_eval::EvalError),
    /// A configuration that cannot run (an unknown stage for the model, a zero batch, …).
    #[error("invalid training configuration: {0}")]
    Config(String),
    /// A split the run needs is not in the data folder.
    #[error("{dir}: no '{split}' split (expected images-{split}.npy, points2d-{split}.npy and points3d-{split}.npy, as `cargo xtask prepare` writes)")]
    MissingSplit {
        /// The data folder.
        dir: PathBuf,
        /// The split's name.
        split: String,
    },
    /// `--resume` on a folder that holds no checkpoint.
    #[error("{0}: nothing to resume (no last.bpk; start the run without --resume)")]
    NothingToResume(PathBuf),
    /// `--resume` with a configuration that differs from the one the run was started with.
    #[error("{path}: the run was started with another configuration; differing fields:\n{}", .fields.join("\n"))]
    ConfigChanged {
        /// The run's `config.json`.
        path: PathBuf,
        /// One line per differing field: `path: stored → given`.
        fields: Vec<String>,
    },
    /// A checkpoint file that is not a hope-train checkpoint (or is damaged).
    #[error("{path}: not a hope-train checkpoint: {message}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The loss became NaN or infinite; the last good checkpoint is kept.
    #[error("{stage} stage, epoch {epoch}, step {step} (global step {global_step}): the loss is {value} ({term}); training stopped before applying the step. The last good checkpoint is kept{}", .kept.as_ref().map(|p| format!(" at {}", p.display())).unwrap_or_else(|| " (none was written)".into()))]
    NonFiniteLoss {
        /// The stage's name.
        stage: String,
        /// Epoch within the stage (0-based).
        epoch: usize,
        /// Step within the epoch (1-based).
        step: usize,
        /// Steps since the start of the run (1-based).
        global_step: usize,
        /// The offending loss term.
        term: String,
        /// Its value.
        value: f32,
        /// The checkpoint left in place.
        kept: Option<PathBuf>,
    },
    /// The weights became NaN or infinite (found before writing a checkpoint, which is then not
    /// written).
    #[error("{stage} stage, after epoch {epoch} (global step {global_step}): {tensors} parameter tensor(s) hold NaN or infinite values; training stopped without writing them. The last good checkpoint is kept{}", .kept.as_ref().map(|p| format!(" at {}", p.display())).unwrap_or_else(|| " (none was written)".into()))]
    NonFiniteWeights {
        /// The stage's name.
        stage: String,
        /// Epochs of the stage completed (1-based).
        epoch: usize,
        /// Steps since the start of the run.
        global_step: usize,
        /// Parameter tensors with a non-finite value.
        tensors: usize,
        /// The checkpoint left in place.
        kept: Option<PathBuf>,
    },
    /// SIGINT: the current step was finished and a checkpoint written.
    #[error("interrupted: checkpoint written to {0} (continue with --resume)")]
    Interrupted(PathBuf),
    /// A device that this build does not include.
    #[error("{0}")]
    Device(String),
    /// Writing or reading a run file failed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl From<hope_geom::io::WriteError> for TrainError {
    fn from(e: hope_geom::io::WriteError) -> Self {
        Self::Io {
            path: e.path,
            message: e.source.to_string(),
        }
    }
}

impl TrainError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |e| Self::Io {
            path,
            message: e.to_string(),
        }
    }
}

/// `Result` with [`TrainError`] (a second parameter, as `std`'s, keeps derives that name
/// `Result<T, E>` working where this alias is in scope).
pub type Result<T, E = TrainError> = std::result::Result<T, E>;
