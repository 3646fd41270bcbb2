//! Per-keypoint Euclidean errors and the mean errors built on them.

use crate::error::Result;
use crate::keypoints::{KeypointsView, Mask};
use crate::pck::Accumulator;
pub use crate::stats::median;

/// Euclidean error of every keypoint, `[N, K]` row-major, in the keypoints' units.
pub fn keypoint_errors<'a>(
    pred: impl Into<KeypointsView<'a>>,
    gt: impl Into<KeypointsView<'a>>,
) -> Result<Vec<f64>> {
    let (pred, gt) = (pred.into(), gt.into());
    pred.check_same_shape(&gt)?;
    let d = pred.d();
    Ok(pred
        .as_slice()
        .chunks_exact(d)
        .zip(gt.as_slice().chunks_exact(d))
        .map(|(p, g)| {
            p.iter()
                .zip(g)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
        })
        .collect())
}

/// EPE / MPJPE: the mean error of each keypoint over the poses where it counts, then the mean
/// over keypoints (keypoints that never count are left out) — FreiHAND/HO-3D's `epe_mean`.
/// NaN when nothing counts.
pub fn mpjpe<'a>(
    pred: impl Into<KeypointsView<'a>>,
    gt: impl Into<KeypointsView<'a>>,
    mask: Option<&Mask>,
) -> Result<f64> {
    Ok(Accumulator::from_arrays(pred, gt, mask)?.mean_error())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Keypoints;

    #[test]
    fn tiny_hand_built_case() {
        // 2 poses × 2 keypoints in 2D: errors 3-4-5 triangles and zeros.
        let gt = Keypoints::new(vec![0., 0., 0., 0., 1., 1., 2., 2.], [2, 2, 2]).unwrap();
        let pred = Keypoints::new(vec![3., 4., 0., 0., 1., 1., 2., 12.], [2, 2, 2]).unwrap();
        assert_eq!(
            keypoint_errors(&pred, &gt).unwrap(),
            vec![5.0, 0.0, 0.0, 10.0]
        );
        // per-joint means 2.5 and 5 → 3.75.
        assert_eq!(mpjpe(&pred, &gt, None).unwrap(), 3.75);
        // Masking out joint 1 of pose 1 leaves joint means 2.5 and 0.
        let mask = Mask::new(vec![true, true, true, false], [2, 2]).unwrap();
        assert_eq!(mpjpe(&pred, &gt, Some(&mask)).unwrap(), 1.25);
        assert_eq!(median(&[3.0, 1.0, 2.0, 10.0]), 2.5);
        assert!(median(&[]).is_nan());
    }
}
