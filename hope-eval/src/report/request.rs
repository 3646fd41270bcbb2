//! Two stored keypoint arrays scored end to end, as `cargo xtask score` and the demo do: the
//! arrays brought to HOPE order in millimetres, checked, scored ([`score`]), and the report
//! folder written (metrics, CSVs, `report.md`, and with the `plots` feature the figures).

use std::path::{Path, PathBuf};

use hope_geom::skeleton::{HO3D_TO_HOPE, NUM_HAND_JOINTS};

use super::{score, write_report, ReportInfo, Scored};
use crate::align::Alignment;
use crate::error::{EvalError, Result};
use crate::keypoints::Keypoints;

/// Units of stored 3D keypoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Units {
    /// Metres (HO-3D, ObMan): multiplied by 1000.
    M,
    /// Millimetres (FPHA).
    Mm,
}

/// Hand-joint order of stored keypoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoredOrder {
    /// HOPE order (wrist, thumb … little; then the 8 corners).
    Hope,
    /// HO-3D's order ([`HO3D_TO_HOPE`] brings it to HOPE order; corners untouched).
    Ho3dNative,
}

/// How [`score_arrays`] reads and scores.
#[derive(Debug, Clone)]
pub struct ScoreRequest {
    /// Units of both arrays.
    pub units: Units,
    /// Joint order of both arrays.
    pub order: StoredOrder,
    /// Alignment before scoring.
    pub alignment: Alignment,
    /// Score the wrist alone (HO-3D's evaluation frames).
    pub wrist_only: bool,
    /// What the prediction and the ground truth are (file names), for messages and the report.
    pub labels: [String; 2],
    /// The method's name in the report.
    pub name: String,
    /// The report folder to write, if any.
    pub report: Option<PathBuf>,
}

/// `kp` (`what`, for messages) as `N×K×3` in mm in HOPE order, `K` 21 or 29.
fn to_hope_mm(kp: Keypoints, r: &ScoreRequest, what: &str) -> Result<Keypoints> {
    if kp.d() != 3 {
        return Err(EvalError::Shape(format!(
            "{what}: score needs N×K×3 arrays, got {:?}",
            kp.shape()
        )));
    }
    if ![NUM_HAND_JOINTS, NUM_HAND_JOINTS + 8].contains(&kp.k()) {
        return Err(EvalError::Shape(format!(
            "{what}: expected K = 21 or 29 keypoints, got {}",
            kp.k()
        )));
    }
    let kp = match r.units {
        Units::M => kp.scaled(1000.0),
        Units::Mm => kp,
    };
    match r.order {
        StoredOrder::Hope => Ok(kp),
        StoredOrder::Ho3dNative => {
            let index: Vec<usize> = HO3D_TO_HOPE
                .iter()
                .copied()
                .chain(NUM_HAND_JOINTS..kp.k())
                .collect();
            kp.reordered(&index)
        }
    }
}

/// What [`score_arrays`] measured and wrote.
#[derive(Debug, Clone)]
pub struct ScoredArrays {
    /// The scores ([`Scored::json`] is `cargo xtask score`'s output).
    pub scored: Scored,
    /// The report folder's files (empty without a report).
    pub files: Vec<PathBuf>,
}

/// Scores `pred` against `gt` as stored (see [`ScoreRequest`]) and writes the report folder.
pub fn score_arrays(pred: Keypoints, gt: Keypoints, r: &ScoreRequest) -> Result<ScoredArrays> {
    let pred = to_hope_mm(pred, r, &r.labels[0])?;
    let gt = to_hope_mm(gt, r, &r.labels[1])?;
    pred.check_same_shape(&gt)
        .map_err(|e| EvalError::Shape(format!("prediction and ground truth: {e}")))?;
    let scored = score(&pred, &gt, r.alignment, r.wrist_only, &r.name)?;
    let files = match &r.report {
        Some(dir) => write(dir, r, &scored, &pred, &gt)?,
        None => Vec::new(),
    };
    Ok(ScoredArrays { scored, files })
}

/// The report folder of one scored method.
fn write(
    dir: &Path,
    r: &ScoreRequest,
    scored: &Scored,
    pred: &Keypoints,
    gt: &Keypoints,
) -> Result<Vec<PathBuf>> {
    let info = ReportInfo {
        fields: vec![
            ("prediction".into(), r.labels[0].clone()),
            ("ground truth".into(), r.labels[1].clone()),
            (
                "frames × keypoints".into(),
                format!("{} × {}", gt.n(), gt.k()),
            ),
            ("alignment".into(), r.alignment.name().into()),
            (
                "units".into(),
                "mm (inputs in metres were multiplied by 1000)".into(),
            ),
            ("wrist only".into(), r.wrist_only.to_string()),
        ],
    };
    #[allow(unused_mut)]
    let mut files = write_report(dir, &info, std::slice::from_ref(&scored.result))?;
    #[cfg(feature = "plots")]
    files.extend(super::figures(
        dir,
        std::slice::from_ref(&scored.result),
        scored.aligned.as_ref().unwrap_or(pred),
        gt,
    )?);
    #[cfg(not(feature = "plots"))]
    let _ = pred;
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(units: Units, order: StoredOrder) -> ScoreRequest {
        ScoreRequest {
            units,
            order,
            alignment: Alignment::None,
            wrist_only: false,
            labels: ["pred.npy".into(), "gt.npy".into()],
            name: "pred".into(),
            report: None,
        }
    }

    /// Metres become millimetres; both arrays are reordered alike; a 2D array is refused naming
    /// the file.
    #[test]
    fn units_orders_and_shapes() {
        let n = 2;
        let gt: Vec<f64> = (0..n * 29 * 3).map(|v| (v % 17) as f64 * 0.01).collect();
        let gt = Keypoints::new(gt, [n, 29, 3]).unwrap();
        let off = Keypoints::new(
            gt.as_slice().iter().map(|v| v + 0.003).collect(),
            [n, 29, 3],
        )
        .unwrap();
        let s = score_arrays(off, gt.clone(), &request(Units::M, StoredOrder::Hope)).unwrap();
        let mpjpe = s.scored.result.measures.epe_mean;
        assert!((mpjpe - 3.0 * 3f64.sqrt()).abs() < 1e-9, "{mpjpe}");
        let same = score_arrays(
            gt.clone(),
            gt.clone(),
            &request(Units::Mm, StoredOrder::Ho3dNative),
        );
        assert_eq!(same.unwrap().scored.result.measures.epe_mean, 0.0);
        let flat = Keypoints::new(vec![0.0; n * 29 * 2], [n, 29, 2]).unwrap();
        let err = score_arrays(flat, gt, &request(Units::M, StoredOrder::Hope))
            .unwrap_err()
            .to_string();
        assert!(err.contains("pred.npy") && err.contains("N×K×3"), "{err}");
    }
}
