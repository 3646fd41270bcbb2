//! `hope_rs.metrics`: hope-eval's errors, PCK/PCP curves and the `cargo xtask score` summary.

use hope_eval::keypoints::KeypointsView;
use hope_eval::pcp::{pcp as pcp_curve, PcpConfig};
use hope_eval::{align, Accumulator, Alignment, JointOrder, Keypoints, PckRange};
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{float_array, floats, parsed, to_numpy, value_err, FloatArray};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(mpjpe, m)?)?;
    m.add_function(wrap_pyfunction!(pck, m)?)?;
    m.add_function(wrap_pyfunction!(auc, m)?)?;
    m.add_function(wrap_pyfunction!(pcp, m)?)?;
    m.add_function(wrap_pyfunction!(score, m)?)?;
    Ok(())
}

/// `pred` and `gt` (N×K×D, D = 2 or 3) borrowed from Python.
struct Pair<'py> {
    pred: FloatArray<'py>,
    gt: FloatArray<'py>,
}

fn pair<'py>(pred: &Bound<'py, PyAny>, gt: &Bound<'py, PyAny>) -> PyResult<Pair<'py>> {
    Ok(Pair {
        pred: float_array(pred, "pred", &[None, None, None])?,
        gt: float_array(gt, "gt", &[None, None, None])?,
    })
}

impl Pair<'_> {
    /// Both as keypoints (every value checked finite once), same shape.
    fn views(&self) -> PyResult<(KeypointsView<'_>, KeypointsView<'_>)> {
        let (p, g) = (view(&self.pred)?, view(&self.gt)?);
        p.check_same_shape(&g).map_err(value_err)?;
        Ok((p, g))
    }
}

fn view<'a>(a: &'a FloatArray<'_>) -> PyResult<KeypointsView<'a>> {
    let d = a.shape();
    KeypointsView::new(a.values(), [d[0], d[1], d[2]]).map_err(value_err)
}

/// `pred` aligned to `gt` (3D only), or `None` for `align="none"` (measure `pred` itself).
fn aligned(
    py: Python<'_>,
    pred: KeypointsView<'_>,
    gt: KeypointsView<'_>,
    alignment: &str,
) -> PyResult<Option<Keypoints>> {
    let alignment: Alignment = parsed("align", alignment)?;
    if alignment == Alignment::None {
        return Ok(None);
    }
    py.detach(|| align(pred, gt, alignment, JointOrder::Hope))
        .map(Some)
        .map_err(value_err)
}

/// What to measure: the aligned copy if there is one, else the prediction.
fn measured<'a>(aligned: &'a Option<Keypoints>, pred: KeypointsView<'a>) -> KeypointsView<'a> {
    aligned.as_ref().map_or(pred, Keypoints::view)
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
    let arrays = pair(pred, gt)?;
    let (p, g) = arrays.views()?;
    let a = aligned(py, p, g, align)?;
    let p = measured(&a, p);
    py.detach(|| hope_eval::distance::mpjpe(p, g, None))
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
    let arrays = pair(pred, gt)?;
    let (p, g) = arrays.views()?;
    let a = aligned(py, p, g, align)?;
    let p = measured(&a, p);
    let (t, _) = floats(thresholds, "thresholds", &[None])?;
    let curve = py
        .detach(|| Accumulator::from_arrays(p, g, None).map(|a| a.pck(&t)))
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
    let arrays = pair(pred, gt)?;
    let (p, g) = arrays.views()?;
    let a = aligned(py, p, g, align)?;
    let p = measured(&a, p);
    let config = PcpConfig::new(PckRange { min, max, steps });
    let c = py
        .detach(|| pcp_curve(p, g, None, &config))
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
    let arrays = pair(pred, gt)?;
    let (p, g) = arrays.views()?;
    if p.d() != 3 || ![21, 29].contains(&p.k()) {
        return Err(PyValueError::new_err(format!(
            "score needs N×21×3 or N×29×3 arrays, got {:?}",
            p.shape()
        )));
    }
    let alignment: Alignment = parsed("align", align)?;
    let run = |p, g| hope_eval::report::score(p, g, alignment, wrist_only, "prediction");
    let scored = if scale == 1.0 {
        py.detach(|| run(p, g))
    } else {
        // Metres → mm: scaled copies.
        let (p, g) = (
            p.to_keypoints().scaled(scale),
            g.to_keypoints().scaled(scale),
        );
        py.detach(|| run(p.view(), g.view()))
    }
    .map_err(value_err)?;
    let text = serde_json::to_string(&scored.json).map_err(value_err)?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}
