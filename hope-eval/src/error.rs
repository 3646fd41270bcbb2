//! The error type of `hope-eval`.

/// Result alias used throughout `hope-eval`.
pub type Result<T, E = EvalError> = std::result::Result<T, E>;

/// Everything that can go wrong in `hope-eval`.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Arrays whose shapes do not fit each other or the operation.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A NaN or infinite coordinate.
    #[error("{what}: value at flat index {index} is not finite ({value})")]
    NonFinite {
        /// Which array.
        what: &'static str,
        /// Flat index of the value.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A parameter outside its domain (e.g. a threshold range with max ≤ min).
    #[error("invalid parameter: {0}")]
    Parameter(String),
    /// A malformed input file (a results file line, quoted).
    #[error("invalid input: {0}")]
    Input(String),
    /// Writing a report or plot failed.
    #[error("{path}: {message}")]
    Output {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

impl From<hope_geom::io::WriteError> for EvalError {
    fn from(e: hope_geom::io::WriteError) -> Self {
        EvalError::Output {
            path: e.path.display().to_string(),
            message: e.source.to_string(),
        }
    }
}
