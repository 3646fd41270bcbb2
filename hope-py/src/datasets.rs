//! `hope_rs.ho3d` and `hope_rs.obman`: their annotation pickles, read safely and checked.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::pickle::{decode, to_python, Source};

pub fn register_fpha(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fpha_check, m)?)
}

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

/// check(root) -> dict
///
/// Validates an FPHA tree (hope-data's `fpha::check`, as `cargo xtask check fpha`): what is
/// absent, counts per (subject, action), empty and CRLF files, malformed files (`errors`, each
/// naming file and line; `ok` is False when there are any), frames of posed objects without a
/// pose, colour frames without a skeleton line, files outside the layout, per-subject bone
/// lengths (mm, in HAND_BONES order) and how many frames project outside the 1920×1080 image.
/// `text` is the report `cargo xtask check fpha` prints. A missing root raises ValueError.
#[pyfunction(name = "check")]
fn fpha_check(py: Python<'_>, root: PathBuf) -> PyResult<Py<PyDict>> {
    let r = py
        .detach(|| hope_data::fpha::check(&root))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let paths =
        |v: &[PathBuf]| -> Vec<String> { v.iter().map(|p| p.display().to_string()).collect() };
    let d = PyDict::new(py);
    d.set_item("ok", !r.has_errors())?;
    d.set_item("root", r.root.display().to_string())?;
    d.set_item("absent", r.absent.clone())?;
    let counts = PyList::empty(py);
    for ((subject, action), c) in &r.counts {
        let e = PyDict::new(py);
        e.set_item("subject", *subject)?;
        e.set_item("action", action)?;
        e.set_item("sequences", c.sequences)?;
        e.set_item("skeleton_frames", c.skeleton_frames)?;
        e.set_item("color_frames", c.color_frames)?;
        counts.append(e)?;
    }
    d.set_item("counts", counts)?;
    d.set_item("empty_files", paths(&r.empty_files))?;
    d.set_item("crlf_files", paths(&r.crlf_files))?;
    d.set_item("errors", r.errors.clone())?;
    d.set_item("missing_poses", r.missing_poses.clone())?;
    d.set_item("missing_skeleton", r.missing_skeleton.clone())?;
    d.set_item("sequences_without_video", r.sequences_without_video)?;
    d.set_item("ignored", paths(&r.ignored))?;
    let bones = PyDict::new(py);
    for (subject, stats) in &r.bones {
        let list = PyList::empty(py);
        for b in stats {
            let e = PyDict::new(py);
            e.set_item("count", b.count)?;
            e.set_item("mean", b.mean)?;
            e.set_item("std", b.std)?;
            e.set_item("min", b.min)?;
            e.set_item("max", b.max)?;
            list.append(e)?;
        }
        bones.set_item(*subject, list)?;
    }
    d.set_item("bones", bones)?;
    d.set_item("frames_projected", r.frames_projected)?;
    d.set_item("frames_outside_image", r.frames_outside_image)?;
    d.set_item("text", r.to_text())?;
    Ok(d.unbind())
}
