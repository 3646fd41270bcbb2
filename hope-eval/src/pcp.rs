//! PCP — percentage of correct poses, as HOPE-Net and H+O (Tekin et al.) report it: a pose is
//! correct at threshold `t` when the mean error of its counted keypoints is below `t`. 2D in
//! pixels, 3D in mm. The papers do not publish the exact range or comparison, so both are
//! parameters, as is an optional per-pose normaliser (e.g. a box diagonal).

use crate::distance::keypoint_errors;
use crate::error::{EvalError, Result};
use crate::keypoints::{KeypointsView, Mask};
use crate::pck::{auc, PckRange};

/// How a pose's mean error is compared with a threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Comparison {
    /// `error < t` (the papers' wording, "less than a threshold").
    #[default]
    Less,
    /// `error ≤ t` (the PCK convention).
    LessOrEqual,
}

/// PCP parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct PcpConfig {
    /// Thresholds.
    pub range: PckRange,
    /// Comparison with each threshold.
    pub comparison: Comparison,
    /// Per-pose divisor of the mean error (`None`: no normalisation).
    pub normaliser: Option<Vec<f64>>,
}

impl PcpConfig {
    /// `range`, `<`, no normalisation.
    pub fn new(range: PckRange) -> Self {
        Self {
            range,
            comparison: Comparison::Less,
            normaliser: None,
        }
    }
}

/// A PCP curve.
#[derive(Debug, Clone, PartialEq)]
pub struct PcpCurve {
    /// The thresholds.
    pub thresholds: Vec<f64>,
    /// Fraction of poses correct at each threshold.
    pub fraction: Vec<f64>,
    /// Area under the curve / (max − min).
    pub auc: f64,
    /// Mean error of each scored pose (normalised if asked).
    pub pose_errors: Vec<f64>,
    /// Poses left out because none of their keypoints counts.
    pub skipped_poses: usize,
}

/// The PCP curve of a prediction.
pub fn pcp<'a>(
    pred: impl Into<KeypointsView<'a>>,
    gt: impl Into<KeypointsView<'a>>,
    mask: Option<&Mask>,
    config: &PcpConfig,
) -> Result<PcpCurve> {
    let (pred, gt) = (pred.into(), gt.into());
    let errors = keypoint_errors(pred, gt)?;
    if let Some(m) = mask {
        m.check_fits(&gt)?;
    }
    check_normaliser(config, gt.n())?;
    let k = gt.k();
    let mut pose_errors = Vec::with_capacity(gt.n());
    let mut skipped_poses = 0;
    for i in 0..gt.n() {
        let counted: Vec<f64> = (0..k)
            .filter(|&j| mask.is_none_or(|m| m.get(i, j)))
            .map(|j| errors[i * k + j])
            .collect();
        if counted.is_empty() {
            skipped_poses += 1;
            continue;
        }
        let mean = counted.iter().sum::<f64>() / counted.len() as f64;
        pose_errors.push(config.normaliser.as_ref().map_or(mean, |n| mean / n[i]));
    }
    curve(pose_errors, skipped_poses, config)
}

/// The PCP curve from every pose's mean keypoint error, when those are known already (e.g. from
/// an [`Accumulator`](crate::pck::Accumulator) fed without a mask): `pose_errors[i]` is pose
/// `i`'s, before the normaliser.
pub fn pcp_of_pose_errors(mut pose_errors: Vec<f64>, config: &PcpConfig) -> Result<PcpCurve> {
    check_normaliser(config, pose_errors.len())?;
    if let Some(norm) = &config.normaliser {
        for (e, n) in pose_errors.iter_mut().zip(norm) {
            *e /= n;
        }
    }
    curve(pose_errors, 0, config)
}

fn check_normaliser(config: &PcpConfig, poses: usize) -> Result<()> {
    match &config.normaliser {
        Some(norm) if norm.len() != poses || norm.iter().any(|v| !(*v > 0.0)) => {
            Err(EvalError::Parameter(format!(
                "normaliser needs {poses} positive values, got {}",
                norm.len()
            )))
        }
        _ => Ok(()),
    }
}

fn curve(pose_errors: Vec<f64>, skipped_poses: usize, config: &PcpConfig) -> Result<PcpCurve> {
    let thresholds = config.range.thresholds()?;
    let fraction = if pose_errors.is_empty() {
        vec![0.0; thresholds.len()]
    } else {
        let inclusive = config.comparison == Comparison::LessOrEqual;
        crate::pck::fractions(&pose_errors, &thresholds, inclusive)
    };
    Ok(PcpCurve {
        auc: auc(&fraction, &thresholds),
        thresholds,
        fraction,
        pose_errors,
        skipped_poses,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Keypoints;

    #[test]
    fn from_pose_errors_equals_from_keypoints_with_a_normaliser() {
        let gt = Keypoints::new(vec![0.0; 6], [3, 2, 1]).unwrap();
        let pred = Keypoints::new(vec![1.0, 3.0, 10.0, 20.0, 0.5, 0.5], [3, 2, 1]).unwrap();
        let mut config = PcpConfig::new(PckRange {
            min: 0.0,
            max: 4.0,
            steps: 5,
        });
        config.normaliser = Some(vec![1.0, 5.0, 2.0]);
        let a = pcp(&pred, &gt, None, &config).unwrap();
        let b = pcp_of_pose_errors(vec![2.0, 15.0, 0.5], &config).unwrap();
        assert_eq!(a, b);
        assert_eq!(b.pose_errors, vec![2.0, 3.0, 0.25]);
        assert!(pcp_of_pose_errors(vec![1.0], &config).is_err());
    }

    #[test]
    fn comparison_and_normalisation() {
        // Two 1-keypoint poses in 1D with errors 10 and 20.
        let gt = Keypoints::new(vec![0.0, 0.0], [2, 1, 1]).unwrap();
        let pred = Keypoints::new(vec![10.0, 20.0], [2, 1, 1]).unwrap();
        let range = PckRange {
            min: 0.0,
            max: 20.0,
            steps: 3,
        };
        let lt = pcp(&pred, &gt, None, &PcpConfig::new(range)).unwrap();
        assert_eq!(lt.fraction, vec![0.0, 0.0, 0.5]);
        let le = pcp(
            &pred,
            &gt,
            None,
            &PcpConfig {
                comparison: Comparison::LessOrEqual,
                ..PcpConfig::new(range)
            },
        )
        .unwrap();
        assert_eq!(le.fraction, vec![0.0, 0.5, 1.0]);
        let norm = PcpConfig {
            normaliser: Some(vec![10.0, 10.0]),
            ..PcpConfig::new(PckRange {
                min: 0.0,
                max: 2.0,
                steps: 3,
            })
        };
        assert_eq!(
            pcp(&pred, &gt, None, &norm).unwrap().pose_errors,
            vec![1.0, 2.0]
        );
        let mask = Mask::new(vec![true, false], [2, 1]).unwrap();
        assert_eq!(
            pcp(&pred, &gt, Some(&mask), &PcpConfig::new(range))
                .unwrap()
                .skipped_poses,
            1
        );
    }
}
