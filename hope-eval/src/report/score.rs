//! Scoring a prediction against ground truth as `cargo xtask score` (and `hope_rs.metrics.score`)
//! do: align, evaluate over the 3D default range (0–50 mm, 100 steps), PCP, and the JSON summary.

use crate::align::{align, Alignment, JointOrder};
use crate::error::Result;
use crate::keypoints::{Keypoints, KeypointsView, Mask};
use crate::pck::{Accumulator, PckRange};
use crate::pcp::{pcp, pcp_of_pose_errors, PcpConfig};

use super::{method_json, MethodResult};

/// What [`score`] measured.
#[derive(Debug, Clone)]
pub struct Scored {
    /// The measures and PCP curve.
    pub result: MethodResult,
    /// The prediction after alignment (what was measured; for plots); `None` with
    /// [`Alignment::None`], where it is the prediction itself.
    pub aligned: Option<Keypoints>,
    /// [`method_json`] plus `frames`, `keypoints`, `alignment` and `wrist_only`.
    pub json: serde_json::Value,
}

/// Scores `pred` against `gt` (same shape, N×K×3 in mm, HOPE order; `&Keypoints` or views)
/// after `alignment`; `wrist_only` scores keypoint 0 alone (HO-3D's evaluation frames). `name`
/// labels the method. Without alignment nothing is copied, and each keypoint error is computed
/// once for PCK and PCP.
pub fn score<'a>(
    pred: impl Into<KeypointsView<'a>>,
    gt: impl Into<KeypointsView<'a>>,
    alignment: Alignment,
    wrist_only: bool,
    name: &str,
) -> Result<Scored> {
    let (pred, gt) = (pred.into(), gt.into());
    pred.check_same_shape(&gt)?;
    let aligned = match alignment {
        Alignment::None => None,
        _ => Some(align(pred, gt, alignment, JointOrder::Hope)?),
    };
    let measured = aligned.as_ref().map_or(pred, Keypoints::view);
    let mask = wrist_only.then(|| Mask::only(gt.n(), gt.k(), &[0]));
    let range = PckRange::default_3d_mm();
    let acc = Accumulator::from_arrays(measured, gt, mask.as_ref())?;
    let measures = acc.measures(&range)?;
    let pcp_config = PcpConfig::new(range);
    let pcp_curve = match (&mask, acc.pose_mean_errors()) {
        (None, Some(pose_errors)) => pcp_of_pose_errors(pose_errors, &pcp_config)?,
        _ => pcp(measured, gt, mask.as_ref(), &pcp_config)?,
    };
    let result = MethodResult {
        name: name.to_string(),
        measures,
        pcp: Some(pcp_curve),
    };
    let mut json = method_json(&result);
    json["frames"] = gt.n().into();
    json["keypoints"] = gt.k().into();
    json["alignment"] = alignment.name().into();
    json["wrist_only"] = wrist_only.into();
    Ok(Scored {
        result,
        aligned,
        json,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pck::evaluate;

    fn arrays(n: usize) -> (Keypoints, Keypoints) {
        let mut state = 7u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let gt: Vec<f64> = (0..n * 21 * 3).map(|_| next() * 300.0 - 150.0).collect();
        let pred: Vec<f64> = gt.iter().map(|v| v + (next() - 0.5) * 60.0).collect();
        (
            Keypoints::new(pred, [n, 21, 3]).unwrap(),
            Keypoints::new(gt, [n, 21, 3]).unwrap(),
        )
    }

    #[test]
    fn one_pass_score_equals_the_separate_measures_bit_for_bit() {
        let (pred, gt) = arrays(500);
        let range = PckRange::default_3d_mm();
        for alignment in Alignment::ALL {
            for wrist_only in [false, true] {
                let s = score(&pred, &gt, alignment, wrist_only, "p").unwrap();
                let measured = align(&pred, &gt, alignment, JointOrder::Hope).unwrap();
                assert_eq!(s.aligned.is_none(), alignment == Alignment::None);
                let mask = wrist_only.then(|| Mask::only(gt.n(), gt.k(), &[0]));
                let want = evaluate(&measured, &gt, mask.as_ref(), &range).unwrap();
                assert_eq!(s.result.measures, want, "{alignment} {wrist_only}");
                let pcp_want = pcp(&measured, &gt, mask.as_ref(), &PcpConfig::new(range)).unwrap();
                assert_eq!(s.result.pcp.as_ref(), Some(&pcp_want), "{alignment}");
            }
        }
        // A view of the same values scores the same.
        let view = KeypointsView::new(pred.as_slice(), pred.shape()).unwrap();
        let s = score(view, &gt, Alignment::None, false, "p").unwrap();
        assert_eq!(
            s.json,
            score(&pred, &gt, Alignment::None, false, "p").unwrap().json
        );
    }
}
