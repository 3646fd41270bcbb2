//! `hope_rs.ho3d` and `hope_rs.obman`: their annotation pickles, read safely and checked.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::pickle::{decode, to_python, Source};

pub fn register_ho3d(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(ho3d_load_meta, m)?)
}

pub fn register_obman(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(obman_load_meta, m)?)
}

/// load_meta(source) -> dict
///
/// An HO-3D `meta/*.pkl` (v2 or v3; a path or its bytes) as `pickle.load(f, encoding="latin1")`
/// gives it (Python 2 strings as str) — numpy
/// arrays, None for the fields of unannotated frames — after checking it holds what the toolkit
/// reads (`camMat` 3×3, `handJoints3D`, `objRot`, `objTrans`, `objName`, …, in metres, OpenGL
/// camera frame). A bad key raises ValueError naming it; a refused global, UnsafePickleError.
#[pyfunction(name = "load_meta")]
fn ho3d_load_meta(py: Python<'_>, source: Source) -> PyResult<Py<PyAny>> {
    let (value, what) = decode(py, source)?;
    hope_data::ho3d::meta::Meta::from_value(&value)
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
    to_python(py, &value, true)
}

/// load_meta(source) -> dict
///
/// An ObMan `meta/*.pkl` (a path or its bytes) as `pickle.load(f, encoding="latin1")` gives it,
/// after checking the
/// fields the toolkit reads (`coords_3d` 21×3, `coords_2d`, `verts_3d`, `affine_transform`
/// 4×4, `obj_path`, …; metres, OpenGL camera frame). A bad key raises ValueError naming it.
#[pyfunction(name = "load_meta")]
fn obman_load_meta(py: Python<'_>, source: Source) -> PyResult<Py<PyAny>> {
    let (value, what) = decode(py, source)?;
    hope_data::obman::ObmanMeta::from_value(&value)
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
    to_python(py, &value, true)
}
