//! Scoring a prediction against ground truth as `cargo xtask score` (and `hope_rs.metrics.score`)
//! do: align, evaluate over the 3D default range (0–50 mm, 100 steps), PCP, and the JSON summary.

use crate::align::{align, Alignment, JointOrder};
use crate::error::Result;
use crate::keypoints::{Keypoints, Mask};
use crate::pck::{evaluate, PckRange};
use crate::pcp::{pcp, PcpConfig};

use super::{method_json, MethodResult};

/// What [`score`] measured.
#[derive(Debug, Clone)]
pub struct Scored {
    /// The measures and PCP curve.
    pub result: MethodResult,
    /// The prediction after alignment (what was measured; for plots).
    pub aligned: Keypoints,
    /// [`method_json`] plus `frames`, `keypoints`, `alignment` and `wrist_only`.
    pub json: serde_json::Value,
}

/// Scores `pred` against `gt` (same shape, N×K×3 in mm, HOPE order) after `alignment`;
/// `wrist_only` scores keypoint 0 alone (HO-3D's evaluation frames). `name` labels the method.
pub fn score(
    pred: &Keypoints,
    gt: &Keypoints,
    alignment: Alignment,
    wrist_only: bool,
    name: &str,
) -> Result<Scored> {
    pred.check_same_shape(gt)?;
    let aligned = align(pred, gt, alignment, JointOrder::Hope)?;
    let mask = wrist_only.then(|| Mask::only(gt.n(), gt.k(), &[0]));
    let range = PckRange::default_3d_mm();
    let measures = evaluate(&aligned, gt, mask.as_ref(), &range)?;
    let pcp_curve = pcp(&aligned, gt, mask.as_ref(), &PcpConfig::new(range))?;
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
