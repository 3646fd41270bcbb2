//! Arguments in and out: float arrays of a given rank and trailing shape, named options, and
//! library errors as `ValueError`.

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A float array (any float dtype, any memory order) as row-major f64 values and its shape.
/// `what` names the argument in errors; `shape` gives the expected dims (`None`: any).
pub fn floats(
    a: &Bound<'_, PyAny>,
    what: &str,
    shape: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let np = a.py().import("numpy")?;
    let a = np.call_method1("ascontiguousarray", (a, "float64"))?;
    let a: PyReadonlyArrayDyn<'_, f64> = a
        .extract()
        .map_err(|_| PyValueError::new_err(format!("{what}: expected a float array")))?;
    let dims = a.shape().to_vec();
    let fits = dims.len() == shape.len()
        && dims
            .iter()
            .zip(shape)
            .all(|(d, s)| s.is_none_or(|s| *d == s));
    if !fits {
        let want: Vec<String> = shape
            .iter()
            .map(|s| s.map_or("N".into(), |v| v.to_string()))
            .collect();
        return Err(PyValueError::new_err(format!(
            "{what}: expected shape ({}), got {:?}",
            want.join(", "),
            dims
        )));
    }
    let values = a.as_slice()?.to_vec();
    Ok((values, dims))
}

/// Row-major f64 values as a numpy array of `shape`.
pub fn to_numpy<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    PyArray1::from_vec(py, values).reshape(shape)
}

/// A library error as a Python `ValueError` (its message names the file, key or argument).
pub fn value_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A named option (`align="procrustes"`, `method="pca"`) parsed by its library type; the error
/// names the argument.
pub fn parsed<T: std::str::FromStr>(what: &str, value: &str) -> PyResult<T>
where
    T::Err: std::fmt::Display,
{
    value
        .parse()
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}
