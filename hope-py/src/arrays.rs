//! Arguments in and out: float arrays of a given rank and trailing shape, named options, and
//! library errors as `ValueError`.

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A float array borrowed from Python as row-major f64 values: numpy converts it only when
/// its dtype or memory order needs it (`ascontiguousarray`), and a C-contiguous float64 array
/// is read in place. Python cannot resize or free it while this is alive.
pub struct FloatArray<'py> {
    array: PyReadonlyArrayDyn<'py, f64>,
}

impl FloatArray<'_> {
    /// The array's dims.
    pub fn shape(&self) -> &[usize] {
        self.array.shape()
    }

    /// Its values, row-major.
    pub fn values(&self) -> &[f64] {
        self.array
            .as_slice()
            .expect("ascontiguousarray returns a C-contiguous array")
    }
}

/// A float array (any float dtype, any memory order) of a given shape, borrowed. `what` names
/// the argument in errors; `shape` gives the expected dims (`None`: any).
pub fn float_array<'py>(
    a: &Bound<'py, PyAny>,
    what: &str,
    shape: &[Option<usize>],
) -> PyResult<FloatArray<'py>> {
    let np = a.py().import("numpy")?;
    let a = np.call_method1("ascontiguousarray", (a, "float64"))?;
    let array: PyReadonlyArrayDyn<'py, f64> = a
        .extract()
        .map_err(|_| PyValueError::new_err(format!("{what}: expected a float array")))?;
    let dims = array.shape();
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
    Ok(FloatArray { array })
}

/// [`float_array`]'s values copied, with the shape.
pub fn floats(
    a: &Bound<'_, PyAny>,
    what: &str,
    shape: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let a = float_array(a, what, shape)?;
    Ok((a.values().to_vec(), a.shape().to_vec()))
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
