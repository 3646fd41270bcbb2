//! `hope_rs.fpha`, `hope_rs.ho3d`, `hope_rs.obman`, `hope_rs.dexycb` and `hope_rs.h2o`: `prepare`
//! and `check` of a dataset tree
//! (as `cargo xtask prepare|check`), and the HO-3D / ObMan annotation pickles, read safely.

use std::path::{Path, PathBuf};

use hope_data::Export;
use hope_geom::ObbMethod;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{parsed, value_err};
use crate::pickle::{decode, to_python, Source};

pub fn register_fpha(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fpha_check, m)?)?;
    m.add_function(wrap_pyfunction!(fpha_prepare, m)?)
}

pub fn register_ho3d(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(ho3d_load_meta, m)?)?;
    m.add_function(wrap_pyfunction!(ho3d_check, m)?)?;
    m.add_function(wrap_pyfunction!(ho3d_prepare, m)?)
}

pub fn register_obman(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(obman_load_meta, m)?)?;
    m.add_function(wrap_pyfunction!(obman_check, m)?)?;
    m.add_function(wrap_pyfunction!(obman_prepare, m)?)
}

pub fn register_h2o(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(h2o_check, m)?)?;
    m.add_function(wrap_pyfunction!(h2o_prepare, m)?)
}

/// `parts=[…]` as hope-data's parts.
fn parts_of(parts: &[String]) -> PyResult<Vec<hope_data::Part>> {
    parts
        .iter()
        .map(|p| {
            hope_data::Part::parse(p).ok_or_else(|| {
                PyValueError::new_err(format!("parts: '{p}' is not train, val or test"))
            })
        })
        .collect()
}

pub fn register_dexycb(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(dexycb_check, m)?)?;
    m.add_function(wrap_pyfunction!(dexycb_prepare, m)?)
}

/// The summary of a written `prepare` as a Python dict (the `summary.json` beside the arrays,
/// parsed by Python's `json`), or ValueError when every frame of a split was refused (the files
/// and the summary, with every reason, are written first).
fn summary(py: Python<'_>, prepared: &impl Export) -> PyResult<Py<PyAny>> {
    prepared.check_refusals().map_err(value_err)?;
    let text = prepared.summary().to_string();
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

/// prepare(root, out, obb="pca", split="hope", strict=False, exact=False) -> dict
///
/// `cargo xtask prepare fpha`: writes `images-`, `points2d-` (px, 1920×1080 colour image) and
/// `points3d-{train,val,test}.npy` (mm, colour camera; N×29, 21 joints in HOPE order then the
/// 8 box corners) and `summary.json` into `out`, and returns the summary. `obb`: "pca" (the
/// paper's), "min-volume" (the official script's, trimesh), "min-volume-exact" or "aabb";
/// `split`: "hope", "action" or "cross-subject"; `strict`: a frame without its skeleton or pose
/// line raises instead of being reported in `summary["skipped"]`; `exact`: f64 throughout
/// instead of the official float32 rounding. Raises ValueError naming the file on bad input,
/// and when every frame of a split was refused.
#[pyfunction(name = "prepare")]
#[pyo3(signature = (root, out, obb = "pca", split = "hope", strict = false, exact = false))]
fn fpha_prepare(
    py: Python<'_>,
    root: PathBuf,
    out: PathBuf,
    obb: &str,
    split: &str,
    strict: bool,
    exact: bool,
) -> PyResult<Py<PyAny>> {
    use hope_data::fpha::{prepare_tree, Arithmetic, PrepareOptions};
    let options = PrepareOptions {
        obb: parsed::<ObbMethod>("obb", obb)?,
        split: parsed("split", split)?,
        strict,
        arithmetic: if exact {
            Arithmetic::Exact
        } else {
            Arithmetic::Official
        },
    };
    let prepared = py
        .detach(|| prepare_tree(&root, &out, &options, |_, _| {}))
        .map_err(value_err)?;
    summary(py, &prepared)
}

/// prepare(root, out, strict=False) -> dict
///
/// `cargo xtask prepare ho3d`, as the official `datasets/ho/make_data.py`: train (all
/// sequences but MC6), val (MC6) and test (evaluation/, the wrist repeated for the 21 hand
/// nodes) as `images-`, `points2d-` (px), `points3d-` (metres, OpenCV camera) and
/// `wrist_only-{part}.npy` plus `summary.json` in `out`; float32 where the metas are. Returns
/// the summary. Frames whose meta is unreadable or unannotated are reported in
/// `summary["skipped"]` (raise with `strict`).
#[pyfunction(name = "prepare")]
#[pyo3(signature = (root, out, strict = false))]
fn ho3d_prepare(py: Python<'_>, root: PathBuf, out: PathBuf, strict: bool) -> PyResult<Py<PyAny>> {
    use hope_data::ho3d::{prepare_tree, PrepareOptions};
    let options = PrepareOptions { strict };
    let prepared = py
        .detach(|| prepare_tree(&root, &out, &options, |_, _| {}))
        .map_err(value_err)?;
    summary(py, &prepared)
}

/// prepare(root, shapenet, out, obb="pca", strict=False) -> dict
///
/// `cargo xtask prepare obman`: each frame's joints and the 8 corners of its ShapeNet model's
/// box (models from the local ShapeNetCore.v2 folder `shapenet`) in the camera (metres) and
/// projected (px), as `images-`, `points2d-`, `points3d-{part}.npy` plus `summary.json` in
/// `out`. Returns the summary; frames whose model is missing are in `summary["skipped"]`
/// (raise with `strict`).
#[pyfunction(name = "prepare")]
#[pyo3(signature = (root, shapenet, out, obb = "pca", strict = false))]
fn obman_prepare(
    py: Python<'_>,
    root: PathBuf,
    shapenet: PathBuf,
    out: PathBuf,
    obb: &str,
    strict: bool,
) -> PyResult<Py<PyAny>> {
    use hope_data::obman::{prepare_tree, PrepareOptions};
    let options = PrepareOptions {
        obb: parsed::<ObbMethod>("obb", obb)?,
        strict,
    };
    let prepared = py
        .detach(|| prepare_tree(&root, &shapenet, &out, &options, |_, _| {}))
        .map_err(value_err)?;
    summary(py, &prepared)
}

/// prepare(root, out, split="s0", parts=("train", "val", "test"), obb="pca", mirror_left=False,
///         strict=False) -> dict
///
/// `cargo xtask prepare dexycb`: the toolkit's setup `split` ("s0"–"s3"), each part in its
/// dataset order, as `images-`, `points2d-` (px, 640×480), `points3d-` (metres, colour camera;
/// 21 joints then the grasped object's 8 box corners), `hands-` ("right"/"left") and
/// `dataset_index-{part}.npy` (int64, the toolkit's index) plus `summary.json` in `out`.
/// Returns the summary; unlabelled frames are left out and counted in
/// `summary["unlabelled_frames"]`, unreadable labels are in `summary["skipped"]` (raise with
/// `strict`); `mirror_left` mirrors left hands to right ones.
#[pyfunction(name = "prepare")]
#[pyo3(signature = (root, out, split = "s0", parts = vec!["train".to_string(), "val".to_string(), "test".to_string()], obb = "pca", mirror_left = false, strict = false))]
#[allow(clippy::too_many_arguments)]
fn dexycb_prepare(
    py: Python<'_>,
    root: PathBuf,
    out: PathBuf,
    split: &str,
    parts: Vec<String>,
    obb: &str,
    mirror_left: bool,
    strict: bool,
) -> PyResult<Py<PyAny>> {
    use hope_data::dexycb::{prepare_tree, PrepareOptions};
    let options = PrepareOptions {
        setup: parsed("split", split)?,
        parts: parts_of(&parts)?,
        obb: parsed::<ObbMethod>("obb", obb)?,
        mirror_left,
        strict,
    };
    let prepared = py
        .detach(|| prepare_tree(&root, &out, &options, |_, _| {}))
        .map_err(value_err)?;
    summary(py, &prepared)
}

/// check(root, split="s0") -> dict
///
/// Validates a DexYCB tree for a setup as `cargo xtask check dexycb`: each part indexed as the
/// toolkit does, every label archive and colour frame read. `ok` is False when anything is
/// unreadable or missing (`errors`, each naming its file; `missing_color`, `missing_models`);
/// per part (`parts`): frames, unlabelled, left-hand frames, sequences, left-hand sequences;
/// the subjects present and missing. `text` is the report the command prints.
#[pyfunction(name = "check")]
#[pyo3(signature = (root, split = "s0"))]
fn dexycb_check(py: Python<'_>, root: PathBuf, split: &str) -> PyResult<Py<PyDict>> {
    let setup = parsed("split", split)?;
    let r = py
        .detach(|| hope_data::dexycb::check(&root, setup))
        .map_err(value_err)?;
    let d = PyDict::new(py);
    d.set_item("ok", r.problems() == 0)?;
    d.set_item("root", r.root.display().to_string())?;
    d.set_item("split", r.setup.name())?;
    d.set_item("subjects_present", r.subjects_present.clone())?;
    d.set_item("subjects_missing", r.subjects_missing.clone())?;
    let parts = PyDict::new(py);
    for (part, c) in &r.parts {
        let e = PyDict::new(py);
        e.set_item("frames", c.frames)?;
        e.set_item("unlabelled", c.unlabelled)?;
        e.set_item("left", c.left)?;
        e.set_item("sequences", c.sequences)?;
        e.set_item("left_sequences", c.left_sequences)?;
        parts.set_item(part.name(), e)?;
    }
    d.set_item("parts", parts)?;
    d.set_item("missing_color", paths(&r.missing_color))?;
    d.set_item("missing_models", paths(&r.missing_models))?;
    d.set_item("errors", r.errors.clone())?;
    d.set_item("text", r.to_string())?;
    Ok(d.unbind())
}

/// prepare(root, out, cam=4, hand="right", parts=("train", "val", "test"), strict=False) -> dict
///
/// `cargo xtask prepare h2o`: camera `cam`'s frames of the release's pose lists, a hand's 21
/// joints and the object's 8 corners read from `obj_pose` (metres, camera frame; pixels of the
/// 1280×720 frame) as `images-`, `points2d-`, `points3d-{part}.npy`; `hand="both"` adds the
/// 50-node `images-both-`, `points2d-both-`, `points3d-both-{part}.npy` (left, right, corners).
/// Returns the summary; frames whose hand is unannotated, whose object is background or whose
/// file is malformed are in `summary["skipped"]` (raise with `strict`).
#[pyfunction(name = "prepare")]
#[pyo3(signature = (root, out, cam = 4, hand = "right", parts = vec!["train".to_string(), "val".to_string(), "test".to_string()], strict = false))]
fn h2o_prepare(
    py: Python<'_>,
    root: PathBuf,
    out: PathBuf,
    cam: u8,
    hand: &str,
    parts: Vec<String>,
    strict: bool,
) -> PyResult<Py<PyAny>> {
    use hope_data::h2o::{prepare_tree, PrepareOptions};
    let options = PrepareOptions {
        camera: cam,
        hands: parsed("hand", hand)?,
        parts: parts_of(&parts)?,
        strict,
    };
    let prepared = py
        .detach(|| prepare_tree(&root, &out, &options, |_, _| {}))
        .map_err(value_err)?;
    summary(py, &prepared)
}

/// check(root, cam=4) -> dict
///
/// Validates an H2O tree as `cargo xtask check h2o`: each pose list read, every listed frame's
/// `hand_pose` and `obj_pose` parsed with exact counts. `ok` is False when anything is
/// malformed or missing (`errors`, each naming file and line; `missing_rgb`); per part
/// (`parts`): listed, left_unannotated, right_unannotated, no_object. `text` is the report.
#[pyfunction(name = "check")]
#[pyo3(signature = (root, cam = 4))]
fn h2o_check(py: Python<'_>, root: PathBuf, cam: u8) -> PyResult<Py<PyDict>> {
    let r = py
        .detach(|| hope_data::h2o::check(&root, cam))
        .map_err(value_err)?;
    let d = PyDict::new(py);
    d.set_item("ok", r.problems() == 0)?;
    d.set_item("root", r.root.display().to_string())?;
    d.set_item("cam", r.camera)?;
    let parts = PyDict::new(py);
    for (part, c) in &r.parts {
        let e = PyDict::new(py);
        e.set_item("listed", c.listed)?;
        e.set_item("left_unannotated", c.left_unannotated)?;
        e.set_item("right_unannotated", c.right_unannotated)?;
        e.set_item("no_object", c.no_object)?;
        parts.set_item(part.name(), e)?;
    }
    d.set_item("parts", parts)?;
    d.set_item("missing_rgb", paths(&r.missing_rgb))?;
    d.set_item("errors", r.errors.clone())?;
    d.set_item("text", r.to_string())?;
    Ok(d.unbind())
}

fn paths(v: impl IntoIterator<Item = impl AsRef<Path>>) -> Vec<String> {
    v.into_iter()
        .map(|p| p.as_ref().display().to_string())
        .collect()
}

/// check(root, models=None) -> dict
///
/// Validates an HO-3D tree as `cargo xtask check ho3d`: every meta parsed (`errors`, each
/// naming its file; `ok` is False when there are any), per-sequence counts (`sequences`: subset,
/// sequence, frames, with_none, wrist_only), frames with None values, listed frames without
/// RGB, the largest |objCorners3D − (Rest·R(objRot)ᵀ + objTrans)| in metres; with `models`
/// (the YCB folder, `<objName>/textured_simple.obj`) also the rest corners against each model's
/// axis-aligned box (metres). `text` is the report the command prints.
#[pyfunction(name = "check")]
#[pyo3(signature = (root, models = None))]
fn ho3d_check(py: Python<'_>, root: PathBuf, models: Option<PathBuf>) -> PyResult<Py<PyDict>> {
    let r = py
        .detach(|| hope_data::ho3d::check(&root, models.as_deref()))
        .map_err(value_err)?;
    let d = PyDict::new(py);
    d.set_item("ok", !r.has_errors())?;
    d.set_item("root", r.root.display().to_string())?;
    d.set_item("absent", r.absent.clone())?;
    let seqs = PyList::empty(py);
    for ((subset, sequence), c) in &r.sequences {
        let e = PyDict::new(py);
        e.set_item("subset", subset)?;
        e.set_item("sequence", sequence)?;
        e.set_item("frames", c.frames)?;
        e.set_item("with_none", c.with_none)?;
        e.set_item("wrist_only", c.wrist_only)?;
        seqs.append(e)?;
    }
    d.set_item("sequences", seqs)?;
    d.set_item("errors", r.errors.clone())?;
    d.set_item("frames_with_none", r.frames_with_none)?;
    d.set_item("missing_rgb", r.missing_rgb)?;
    d.set_item("corner_check_max_m", r.corner_check_max_m)?;
    d.set_item("models_checked", r.models_checked)?;
    d.set_item("missing_models", r.missing_models.clone())?;
    d.set_item("rest_vs_model_max_m", r.rest_vs_model_max_m)?;
    d.set_item("text", r.to_string())?;
    Ok(d.unbind())
}

/// check(root, shapenet=None) -> dict
///
/// Validates an ObMan tree as `cargo xtask check obman`: every meta parsed (`errors`, each
/// naming its file and key; `ok` is False when there are any), `frames` per part; with
/// `shapenet` (the local ShapeNetCore.v2 folder) the frames whose model file is missing and
/// those paths. `text` is the report the command prints.
#[pyfunction(name = "check")]
#[pyo3(signature = (root, shapenet = None))]
fn obman_check(py: Python<'_>, root: PathBuf, shapenet: Option<PathBuf>) -> PyResult<Py<PyDict>> {
    let r = py
        .detach(|| hope_data::obman::check(&root, shapenet.as_deref()))
        .map_err(value_err)?;
    let d = PyDict::new(py);
    d.set_item("ok", !r.has_errors())?;
    d.set_item("root", r.root.display().to_string())?;
    let frames = PyDict::new(py);
    for part in hope_data::Part::ALL {
        frames.set_item(part.name(), r.frames[part as usize])?;
    }
    d.set_item("frames", frames)?;
    d.set_item("errors", r.errors.clone())?;
    d.set_item("shapenet_checked", r.shapenet_checked)?;
    d.set_item("frames_without_model", r.frames_without_model)?;
    d.set_item("missing_models", paths(&r.missing_models))?;
    d.set_item("text", r.to_string())?;
    Ok(d.unbind())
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
    hope_data::obman::Meta::from_value(&value)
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
