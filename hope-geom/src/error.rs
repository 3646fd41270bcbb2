//! The one error type of `hope-geom`.

use std::path::PathBuf;

/// Result alias used throughout `hope-geom`.
pub type Result<T, E = GeomError> = std::result::Result<T, E>;

/// Everything that can go wrong in `hope-geom`. Every variant says what was expected.
#[derive(Debug, thiserror::Error)]
pub enum GeomError {
    /// Input data had the wrong number of values or the wrong shape.
    #[error("{what}: expected {expected}, got {got}")]
    Shape {
        /// What was being read (e.g. "axis-angle vector").
        what: &'static str,
        /// The accepted shapes or lengths.
        expected: &'static str,
        /// What was given.
        got: String,
    },
    /// A NaN or infinite value where a finite number is required.
    #[error("{what}: value {index} is not finite ({value})")]
    NonFinite {
        /// What was being read.
        what: &'static str,
        /// Index of the offending value (point index for point sets).
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// A 4×4 matrix or (R, t) pair that is not a proper rigid motion.
    #[error("not a rigid transform: {0}")]
    NotRigid(String),
    /// A point set too degenerate for the requested construction.
    #[error("degenerate point set: {0}")]
    Degenerate(String),
    /// Projection of a point on or behind the camera plane.
    #[error("cannot project a point with depth z = {z} (must be > 0)")]
    BehindCamera {
        /// The point's depth in the camera frame.
        z: f64,
    },
    /// Unprojection with a non-positive depth.
    #[error("cannot unproject with depth {depth} (must be > 0)")]
    InvalidDepth {
        /// The depth given.
        depth: f64,
    },
    /// A mesh file that could not be read or is malformed.
    #[error("{}: {message}", path.display())]
    Mesh {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// An I/O error while reading a file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// Checks that every coordinate of every point is finite.
pub(crate) fn check_finite_points(
    what: &'static str,
    points: &[nalgebra::Point3<f64>],
) -> Result<()> {
    for (index, p) in points.iter().enumerate() {
        if let Some(&value) = p.coords.iter().find(|v| !v.is_finite()) {
            return Err(GeomError::NonFinite { what, index, value });
        }
    }
    Ok(())
}
