//! Aligning a predicted 3D pose to the ground truth before scoring, as the official evaluators do.

use std::fmt;
use std::str::FromStr;

use hope_geom::skeleton::{HO3D_NATIVE_MIDDLE_MCP, MIDDLE_MCP, WRIST};
use nalgebra::{DMatrix, Matrix3};

use crate::error::{EvalError, Result};
use crate::keypoints::{Keypoints, KeypointsView};

/// Added to the Frobenius norms, as FreiHAND/HO-3D `align_w_scale` does (input units).
pub const PROCRUSTES_NORM_EPS: f64 = 1e-8;

/// The joint order of the keypoints being aligned (where the wrist and middle MCP are).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JointOrder {
    /// HOPE order: wrist 0, middle MCP 9 (hand first, object corners after).
    #[default]
    Hope,
    /// HO-3D's native order: wrist 0, middle MCP 4.
    Ho3dNative,
}

impl JointOrder {
    /// Index of the wrist.
    pub fn wrist(self) -> usize {
        WRIST
    }

    /// Index of the middle finger's MCP.
    pub fn middle_mcp(self) -> usize {
        match self {
            JointOrder::Hope => MIDDLE_MCP,
            JointOrder::Ho3dNative => HO3D_NATIVE_MIDDLE_MCP,
        }
    }
}

/// How to align a prediction before scoring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Alignment {
    /// Score as predicted.
    #[default]
    None,
    /// Translate so the predicted wrist is on the true wrist (root-relative errors).
    Root,
    /// Similarity (rotation, scale, translation) by Procrustes — FreiHAND/HO-3D `align_w_scale`.
    Procrustes,
    /// Scale about the wrist to the true wrist→middle-MCP length, then translate the wrist —
    /// HO-3D `align_sc_tr`.
    ScaleTranslation,
}

impl Alignment {
    /// Every alignment, in CLI order.
    pub const ALL: [Alignment; 4] = [
        Alignment::None,
        Alignment::Root,
        Alignment::Procrustes,
        Alignment::ScaleTranslation,
    ];

    /// CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Alignment::None => "none",
            Alignment::Root => "root",
            Alignment::Procrustes => "procrustes",
            Alignment::ScaleTranslation => "scale-trans",
        }
    }
}

impl fmt::Display for Alignment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Alignment {
    type Err = EvalError;

    fn from_str(s: &str) -> Result<Self> {
        Alignment::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| {
                EvalError::Parameter(format!(
                    "unknown alignment '{s}': expected none, root, procrustes or scale-trans"
                ))
            })
    }
}

/// Aligns every predicted pose to its ground truth (3D keypoints).
pub fn align<'a>(
    pred: impl Into<KeypointsView<'a>>,
    gt: impl Into<KeypointsView<'a>>,
    alignment: Alignment,
    order: JointOrder,
) -> Result<Keypoints> {
    let (pred, gt) = (pred.into(), gt.into());
    pred.check_same_shape(&gt)?;
    if gt.d() != 3 {
        return Err(EvalError::Shape(format!(
            "alignment needs 3D keypoints, got {}D",
            gt.d()
        )));
    }
    let needed = match alignment {
        Alignment::None => return Ok(pred.to_keypoints()),
        Alignment::Root => order.wrist() + 1,
        Alignment::Procrustes => 1,
        Alignment::ScaleTranslation => order.middle_mcp().max(order.wrist()) + 1,
    };
    if gt.k() < needed {
        return Err(EvalError::Shape(format!(
            "{alignment} alignment needs {needed} keypoints, got {}",
            gt.k()
        )));
    }
    let mut out = Vec::with_capacity(pred.as_slice().len());
    for i in 0..gt.n() {
        let (p, g) = (rows(pred.pose(i)), rows(gt.pose(i)));
        let aligned = match alignment {
            Alignment::None => unreachable!("returned above"),
            Alignment::Root => {
                let shift = g.row(order.wrist()) - p.row(order.wrist());
                DMatrix::from_fn(p.nrows(), 3, |r, c| p[(r, c)] + shift[c])
            }
            Alignment::Procrustes => align_w_scale(&g, &p),
            Alignment::ScaleTranslation => align_sc_tr(&g, &p, order.wrist(), order.middle_mcp()),
        };
        for r in 0..aligned.nrows() {
            out.extend(aligned.row(r).iter());
        }
    }
    Keypoints::new(out, gt.shape())
}

/// `K·3` values as a K×3 matrix.
fn rows(pose: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(pose.len() / 3, 3, pose)
}

/// FreiHAND/HO-3D `align_w_scale(gt, pred)`: centre both, divide each by its Frobenius norm
/// (+ [`PROCRUSTES_NORM_EPS`]), `R = U·Vᵀ` and `s = Σσ` from the SVD of `gtᵀ·pred`, no
/// reflection fix; returns `pred_n · Rᵀ · s · |gt| + mean(gt)`.
pub fn align_w_scale(gt: &DMatrix<f64>, pred: &DMatrix<f64>) -> DMatrix<f64> {
    let centred = |m: &DMatrix<f64>| {
        let mean = m.row_mean();
        let c = DMatrix::from_fn(m.nrows(), 3, |r, col| m[(r, col)] - mean[col]);
        (c, mean)
    };
    let (a, t1) = centred(gt);
    let (b, _) = centred(pred);
    let s1 = a.norm() + PROCRUSTES_NORM_EPS;
    let s2 = b.norm() + PROCRUSTES_NORM_EPS;
    let (a, b) = (a / s1, b / s2);
    let m = Matrix3::from_fn(|i, j| a.column(i).dot(&b.column(j)));
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u.expect("requested U"), svd.v_t.expect("requested Vᵀ"));
    let r_t = (u * v_t).transpose();
    let s: f64 = svd.singular_values.sum();
    DMatrix::from_fn(b.nrows(), 3, |row, col| {
        (0..3).map(|k| b[(row, k)] * r_t[(k, col)]).sum::<f64>() * s * s1 + t1[col]
    })
}

/// HO-3D `align_sc_tr(gt, pred)`: `(pred − pred[wrist])·|gt[mcp] − gt[wrist]| / |pred[mcp] −
/// pred[wrist]| + gt[wrist]`, without the division when the predicted bone has length 0.
pub fn align_sc_tr(
    gt: &DMatrix<f64>,
    pred: &DMatrix<f64>,
    wrist: usize,
    middle_mcp: usize,
) -> DMatrix<f64> {
    let s = (pred.row(middle_mcp) - pred.row(wrist)).norm();
    let s_gt = (gt.row(middle_mcp) - gt.row(wrist)).norm();
    let scale = if s > 0.0 { s_gt / s } else { s_gt };
    let p0 = pred.row(wrist).into_owned();
    let g0 = gt.row(wrist).into_owned();
    DMatrix::from_fn(pred.nrows(), 3, |r, c| {
        (pred[(r, c)] - p0[c]) * scale + g0[c]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn procrustes_recovers_a_similarity() {
        let gt = DMatrix::from_row_slice(4, 3, &[0., 0., 0., 1., 0., 0., 0., 2., 0., 0., 0., 3.]);
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -0.5, 1.1).into_inner();
        let pred = DMatrix::from_fn(4, 3, |r, c| {
            (0..3).map(|k| gt[(r, k)] * rot[(c, k)]).sum::<f64>() * 2.5
                + if c == 0 { 7.0 } else { 0.0 }
        });
        let out = align_w_scale(&gt, &pred);
        assert!((out - &gt).abs().max() < 1e-7);
    }

    #[test]
    fn scale_translation_by_hand() {
        // Wrist at 0, MCP at index 1; predicted bone twice as long, shifted.
        let gt = DMatrix::from_row_slice(2, 3, &[1., 1., 1., 1., 2., 1.]);
        let pred = DMatrix::from_row_slice(2, 3, &[5., 5., 5., 5., 7., 5.]);
        let out = align_sc_tr(&gt, &pred, 0, 1);
        assert_eq!(out, gt);
        assert_eq!(
            "scale-trans".parse::<Alignment>().unwrap(),
            Alignment::ScaleTranslation
        );
        assert!("procrustes2".parse::<Alignment>().is_err());
    }
}
