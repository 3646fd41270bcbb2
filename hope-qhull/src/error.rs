//! What [`crate::facets`] refuses.

/// A hull qhull could not compute, or input it was not given.
#[derive(Debug, thiserror::Error)]
pub enum QhullError {
    /// The points do not fit what qhull takes (named in the message).
    #[error("qhull input: {0}")]
    Input(String),
    /// qhull stopped with exit `code` (`qh_ERRinput` = 1, `qh_ERRsingular` = 2, `qh_ERRprec` =
    /// 3, `qh_ERRmem` = 4, `qh_ERRqhull` = 5, `qh_ERRother` = 6; -1: the points' copy could not
    /// be allocated). `message` is the first line with a `QH` error number, or else the first
    /// line qhull wrote.
    #[error("qhull {command}: exit {code}: {message}")]
    Qhull {
        /// The command line qhull ran (`qhull i QbB Pp Qt`).
        command: String,
        /// qhull's exit code.
        code: i32,
        /// The line of qhull's messages that names the error.
        message: String,
    },
}
