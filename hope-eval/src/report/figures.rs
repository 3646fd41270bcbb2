//! The standard figure set of a report folder: PCK and PCP curves, per-keypoint, per-joint-type
//! and per-finger bars, and one frame in 3D.

use std::path::{Path, PathBuf};

use hope_geom::skeleton::{Finger, JointType};

use super::{short_keypoint_name, MethodResult};
use crate::error::Result;
use crate::plots::{render, BarChart, Curve, CurvePlot, TwoViews3d};
use crate::Keypoints;

/// PCK and PCP curves of every method on one chart each, per-joint / per-joint-type /
/// per-finger bars with one series per method, and frame 0 of `pred` (the first method's
/// aligned prediction) against `gt` from two viewpoints.
///
/// Over 100 lines: one short block per figure.
pub fn figures(
    dir: &Path,
    results: &[MethodResult],
    pred: &Keypoints,
    gt: &Keypoints,
) -> Result<Vec<PathBuf>> {
    let mut files = render(
        &CurvePlot {
            title: "3D PCK".into(),
            x_label: "error threshold (mm)".into(),
            y_label: "keypoints within threshold (%)".into(),
            curves: results
                .iter()
                .map(|r| Curve {
                    label: r.name.clone(),
                    x: r.measures.thresholds.clone(),
                    y: r.measures.pck_curve.clone(),
                    auc: Some(r.measures.auc),
                })
                .collect(),
        },
        &dir.join("pck"),
    )?;
    let pcp_curves: Vec<Curve> = results
        .iter()
        .filter_map(|r| {
            r.pcp.as_ref().map(|p| Curve {
                label: r.name.clone(),
                x: p.thresholds.clone(),
                y: p.fraction.clone(),
                auc: Some(p.auc),
            })
        })
        .collect();
    if !pcp_curves.is_empty() {
        files.extend(render(
            &CurvePlot {
                title: "3D PCP".into(),
                x_label: "mean error threshold (mm)".into(),
                y_label: "correct poses (%)".into(),
                curves: pcp_curves,
            },
            &dir.join("pcp"),
        )?);
    }
    let per_joint = |m: &crate::Measures| -> Vec<Option<f64>> {
        m.per_joint
            .iter()
            .map(|j| j.as_ref().map(|j| j.epe_mean))
            .collect()
    };
    let series =
        |values: &dyn Fn(&MethodResult) -> Vec<Option<f64>>| -> Vec<(String, Vec<Option<f64>>)> {
            results
                .iter()
                .map(|r| (r.name.clone(), values(r)))
                .collect()
        };
    let k = results.first().map_or(0, |r| r.measures.per_joint.len());
    let charts = [
        (
            "per_joint",
            "Mean error per keypoint (W wrist, T/I/M/R/L fingers MCP→TIP, C corners)",
            (0..k).map(short_keypoint_name).collect::<Vec<_>>(),
            series(&|r| per_joint(&r.measures)),
        ),
        (
            "per_joint_type",
            "Mean error per joint type",
            JointType::ALL
                .iter()
                .map(|t| t.name().to_string())
                .collect(),
            series(&|r| {
                crate::breakdown::breakdown(&r.measures)
                    .by_joint_type
                    .iter()
                    .map(|x| x.1)
                    .collect()
            }),
        ),
        (
            "per_finger",
            "Mean error per finger",
            Finger::ALL.iter().map(|f| f.name().to_string()).collect(),
            series(&|r| {
                crate::breakdown::breakdown(&r.measures)
                    .by_finger
                    .iter()
                    .map(|x| x.1)
                    .collect()
            }),
        ),
    ];
    for (stem, title, categories, series) in charts {
        let chart = BarChart {
            title: title.into(),
            y_label: "mean error (mm)".into(),
            categories,
            series,
        };
        files.extend(render(&chart, &dir.join(stem))?);
    }
    let rows = |kp: &Keypoints| {
        (0..kp.k())
            .map(|j| {
                let p = kp.point(0, j);
                [p[0], p[1], p[2]]
            })
            .collect()
    };
    if gt.n() > 0 {
        let views = TwoViews3d {
            title: "frame 0: ground truth (green) vs prediction (red)".into(),
            gt: rows(gt),
            pred: rows(pred),
        };
        files.extend(render(&views, &dir.join("frame0_3d"))?);
    }
    Ok(files)
}
