//! `hope_rs.metrics`: hope-eval's errors, PCK/PCP curves and the `cargo xtask score` summary.

use hope_eval::pcp::{pcp as pcp_curve, PcpConfig};
use hope_eval::{align, Accumulator, Alignment, JointOrder, Keypoints, PckRange};
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{floats, parsed, to_numpy, value_err};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(mpjpe, m)?)?;
    m.add_function(wrap_pyfunction!(pck, m)?)?;
    m.add_function(wrap_pyfunction!(auc, m)?)?;
    m.add_function(wrap_pyfunction!(pcp, m)?)?;
    m.add_function(wrap_pyfunction!(score, m)?)?;
    Ok(())
}

/// `pred` and `gt` (N×K×D, D = 2 or 3) as keypoints, `pred` aligned to `gt` (3D only).
fn pair(
    pred: &Bound<'_, PyAny>,
    gt: &Bound<'_, PyAny>,
    alignment: &str,
    scale: f64,
) -> PyResult<(Keypoints, Keypoints)> {
    let alignment: Alignment = parsed("align", alignment)?;
    let load = |a: &Bound<'_, PyAny>, what: &str| -> PyResult<Keypoints> {
        let (v, d) = floats(a, what, &[None, None, None])?;
        let kp = Keypoints::new(v, [d[0], d[1], d[2]]).map_err(value_err)?;
        Ok(if scale == 1.0 { kp } else { kp.scaled(scale) })
    };
    let (p, g) = (load(pred, "pred")?, load(gt, "gt")?);
    p.check_same_shape(&g).map_err(value_err)?;
    if alignment == Alignment::None {
        return Ok((p, g));
    }
    let aligned = align(&p, &g, alignment, JointOrder::Hope).map_err(value_err)?;
    Ok((aligned, g))
}

/// mpjpe(pred, gt, align="none") -> float
///
/// Mean per-keypoint position error over N×K×D arrays (D = 2 for pixels, 3 for mm): the mean
/// over keypoints of each keypoint's mean Euclidean error, in the inputs' units. `align`:
/// "none", "root" (wrist), "procrustes" (rotation, scale, translation) or "scale-trans".
#[pyfunction]
#[pyo3(signature = (pred, gt, align = "none"))]
fn mpjpe(
    py: Python<'_>,
    pred: &Bound<'_, PyAny>,
    gt: &Bound<'_, PyAny>,
    align: &str,
) -> PyResult<f64> {
    let (p, g) = pair(pred, gt, align, 1.0)?;
    py.detach(|| hope_eval::distance::mpjpe(&p, &g, None))
        .map_err(value_err)
}

/// pck(pred, gt, thresholds, align="none") -> (len(thresholds),)
///
/// The fraction of keypoints whose error is ≤ each threshold (per keypoint, then averaged over
/// keypoints, as the FreiHAND/HO-3D evaluators), in the inputs' units.
#[pyfunction]
#[pyo3(signature = (pred, gt, thresholds, align = "none"))]
fn pck<'py>(
    py: Python<'py>,
    pred: &Bound<'py, PyAny>,
    gt: &Bound<'py, PyAny>,
    thresholds: &Bound<'py, PyAny>,
    align: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let (p, g) = pair(pred, gt, align, 1.0)?;
    let (t, _) = floats(thresholds, "thresholds", &[None])?;
    let curve = py
        .detach(|| Accumulator::from_arrays(&p, &g, None).map(|a| a.pck(&t)))
        .map_err(value_err)?;
    let n = curve.len();
    to_numpy(py, curve, &[n])
}

/// auc(curve, thresholds) -> float
///
/// Area under a PCK curve by the trapezoid rule, divided by the threshold range (in [0, 1]).
#[pyfunction]
fn auc(curve: &Bound<'_, PyAny>, thresholds: &Bound<'_, PyAny>) -> PyResult<f64> {
    let (c, _) = floats(curve, "curve", &[None])?;
    let (t, _) = floats(thresholds, "thresholds", &[None])?;
    if c.len() != t.len() || t.len() < 2 {
        return Err(PyValueError::new_err(format!(
            "curve and thresholds need the same length ≥ 2, got {} and {}",
            c.len(),
            t.len()
        )));
    }
    Ok(hope_eval::pck::auc(&c, &t))
}

/// pcp(pred, gt, max=50.0, steps=100, min=0.0, align="none") -> dict
///
/// Percentage of correct poses: a pose is correct at threshold t when its mean keypoint error
/// is < t. Returns {"thresholds", "fraction", "auc", "pose_errors"} (arrays as numpy).
#[pyfunction]
#[pyo3(signature = (pred, gt, max = 50.0, steps = 100, min = 0.0, align = "none"))]
#[allow(clippy::too_many_arguments)]
fn pcp<'py>(
    py: Python<'py>,
    pred: &Bound<'py, PyAny>,
    gt: &Bound<'py, PyAny>,
    max: f64,
    steps: usize,
    min: f64,
    align: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let (p, g) = pair(pred, gt, align, 1.0)?;
    let config = PcpConfig::new(PckRange { min, max, steps });
    let c = py
        .detach(|| pcp_curve(&p, &g, None, &config))
        .map_err(value_err)?;
    let d = PyDict::new(py);
    let n = c.thresholds.len();
    d.set_item("thresholds", to_numpy(py, c.thresholds, &[n])?)?;
    d.set_item("fraction", to_numpy(py, c.fraction, &[n])?)?;
    d.set_item("auc", c.auc)?;
    let m = c.pose_errors.len();
    d.set_item("pose_errors", to_numpy(py, c.pose_errors, &[m])?)?;
    Ok(d)
}

/// score(pred, gt, align="none", units="mm", wrist_only=False) -> dict
///
/// The summary `cargo xtask score` prints, for N×K×3 arrays (K = 21 or 29, HOPE order):
/// mpjpe_mm, median_mm, auc and the PCK curve over 0–50 mm, per-joint errors, breakdowns and
/// PCP. `units="m"` multiplies both arrays by 1000 first; `wrist_only` scores keypoint 0.
#[pyfunction]
#[pyo3(signature = (pred, gt, align = "none", units = "mm", wrist_only = false))]
fn score(
    py: Python<'_>,
    pred: &Bound<'_, PyAny>,
    gt: &Bound<'_, PyAny>,
    align: &str,
    units: &str,
    wrist_only: bool,
) -> PyResult<Py<PyAny>> {
    let scale = match units {
        "mm" => 1.0,
        "m" => 1000.0,
        other => {
            return Err(PyValueError::new_err(format!(
                "units: expected \"mm\" or \"m\", got {other:?}"
            )))
        }
    };
    let (p, g) = pair(pred, gt, "none", scale)?;
    if p.d() != 3 || ![21, 29].contains(&p.k()) {
        return Err(PyValueError::new_err(format!(
            "score needs N×21×3 or N×29×3 arrays, got {:?}",
            p.shape()
        )));
    }
    let alignment: Alignment = parsed("align", align)?;
    let scored = py
        .detach(|| hope_eval::report::score(&p, &g, alignment, wrist_only, "prediction"))
        .map_err(value_err)?;
    let text = serde_json::to_string(&scored.json).map_err(value_err)?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}
