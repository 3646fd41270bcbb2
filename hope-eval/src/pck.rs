//! PCK per keypoint and its AUC, with the FreiHAND / HO-3D / DexYCB conventions
//! (`EvalUtil.get_measures` of the official evaluators):
//! - a keypoint is correct at threshold `t` when its error is `≤ t`;
//! - thresholds are `linspace(min, max, steps)` with both ends;
//! - AUC = trapezoid of the curve over the thresholds / (max − min), per keypoint, then averaged;
//! - every reported number is an unweighted mean over keypoints that have at least one sample.

use crate::error::{EvalError, Result};
use crate::keypoints::{KeypointsView, Mask};
use crate::stats::median;

/// Lower end of the default 3D PCK range, mm.
pub const AUC_MIN_MM: f64 = 0.0;
/// Upper end of the default 3D PCK range, mm.
pub const AUC_MAX_MM: f64 = 50.0;
/// Thresholds in the default range.
pub const AUC_STEPS: usize = 100;

/// A threshold range `linspace(min, max, steps)`, in the errors' units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PckRange {
    /// First threshold.
    pub min: f64,
    /// Last threshold.
    pub max: f64,
    /// Number of thresholds (≥ 2).
    pub steps: usize,
}

impl PckRange {
    /// 0–50 mm in 100 steps, the field's 3D default.
    pub fn default_3d_mm() -> Self {
        Self {
            min: AUC_MIN_MM,
            max: AUC_MAX_MM,
            steps: AUC_STEPS,
        }
    }

    /// Checks the range and returns the thresholds, computed as numpy's `linspace`.
    pub fn thresholds(&self) -> Result<Vec<f64>> {
        if self.steps < 2
            || !(self.max > self.min)
            || !self.min.is_finite()
            || !self.max.is_finite()
        {
            return Err(EvalError::Parameter(format!(
                "threshold range {}..{} in {} steps (need max > min, steps ≥ 2)",
                self.min, self.max, self.steps
            )));
        }
        Ok(linspace(self.min, self.max, self.steps))
    }
}

/// numpy's `linspace(start, stop, n)` with the endpoint: `start + i·step`, last exactly `stop`.
pub fn linspace(start: f64, stop: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![start];
    }
    let step = (stop - start) / (n - 1) as f64;
    let mut v: Vec<f64> = (0..n).map(|i| start + i as f64 * step).collect();
    if let Some(last) = v.last_mut() {
        *last = stop;
    }
    v
}

/// numpy's `trapz(y, x)`.
pub fn trapezoid(y: &[f64], x: &[f64]) -> f64 {
    x.windows(2)
        .zip(y.windows(2))
        .map(|(x, y)| (x[1] - x[0]) * (y[1] + y[0]) / 2.0)
        .sum()
}

/// Area under a curve sampled at `thresholds`, normalised by `trapz(1, thresholds)` = max − min.
pub fn auc(curve: &[f64], thresholds: &[f64]) -> f64 {
    trapezoid(curve, thresholds) / trapezoid(&vec![1.0; thresholds.len()], thresholds)
}

/// Per-keypoint results.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMeasures {
    /// Samples (poses where the keypoint counts).
    pub samples: usize,
    /// Mean error.
    pub epe_mean: f64,
    /// Median error.
    pub epe_median: f64,
    /// Area under the PCK curve, in [0, 1].
    pub auc: f64,
    /// Fraction of samples with error ≤ each threshold.
    pub pck_curve: Vec<f64>,
}

/// Results over all keypoints, each an unweighted mean over keypoints with samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Measures {
    /// Mean over keypoints of the per-keypoint mean error (EPE / MPJPE).
    pub epe_mean: f64,
    /// Mean over keypoints of the per-keypoint median error.
    pub epe_median: f64,
    /// Mean over keypoints of the per-keypoint AUC.
    pub auc: f64,
    /// Mean over keypoints of the per-keypoint PCK curves.
    pub pck_curve: Vec<f64>,
    /// The thresholds.
    pub thresholds: Vec<f64>,
    /// Each keypoint's results; `None` where it never counts.
    pub per_joint: Vec<Option<JointMeasures>>,
}

/// Collects per-keypoint errors pose by pose (FreiHAND's `EvalUtil`): a stateful accumulator
/// for streaming evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Accumulator {
    dim: usize,
    errors: Vec<Vec<f64>>,
}

impl Accumulator {
    /// An empty accumulator for poses of `k` keypoints in `dim` dimensions.
    pub fn new(k: usize, dim: usize) -> Self {
        Self {
            dim,
            errors: vec![Vec::new(); k],
        }
    }

    /// Adds one pose (`K·D` values each); keypoints whose flag is false are not recorded.
    pub fn feed(&mut self, pred: &[f64], gt: &[f64], visible: Option<&[bool]>) -> Result<()> {
        let (k, d) = (self.errors.len(), self.dim);
        if pred.len() != k * d || gt.len() != k * d || visible.is_some_and(|v| v.len() != k) {
            return Err(EvalError::Shape(format!(
                "pose of {} / {} values (and {:?} flags) for {k} keypoints in {d}D",
                pred.len(),
                gt.len(),
                visible.map(<[bool]>::len)
            )));
        }
        for j in 0..k {
            if visible.is_none_or(|v| v[j]) {
                let e = (0..d)
                    .map(|c| (pred[j * d + c] - gt[j * d + c]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                self.errors[j].push(e);
            }
        }
        Ok(())
    }

    /// An accumulator fed with every pose of two arrays (`&Keypoints` or views).
    pub fn from_arrays<'a>(
        pred: impl Into<KeypointsView<'a>>,
        gt: impl Into<KeypointsView<'a>>,
        mask: Option<&Mask>,
    ) -> Result<Self> {
        let (pred, gt) = (pred.into(), gt.into());
        pred.check_same_shape(&gt)?;
        if let Some(m) = mask {
            m.check_fits(&gt)?;
        }
        let mut acc = Self::new(gt.k(), gt.d());
        if mask.is_none() {
            // Every pose records every keypoint: no reallocation while feeding.
            for e in &mut acc.errors {
                e.reserve_exact(gt.n());
            }
        }
        for i in 0..gt.n() {
            acc.feed(pred.pose(i), gt.pose(i), mask.map(|m| m.pose(i)))?;
        }
        Ok(acc)
    }

    /// Each pose's mean keypoint error, for an accumulator in which every pose recorded every
    /// keypoint (fed without a mask): `out[i]` is the mean over `j` of `errors(j)[i]`, summed in
    /// keypoint order as [`pcp`](crate::pcp::pcp) sums them. `None` when the keypoints
    /// recorded different numbers of poses (a mask was used), so poses cannot be told apart.
    pub fn pose_mean_errors(&self) -> Option<Vec<f64>> {
        let n = self.errors.first().map_or(0, Vec::len);
        if self.errors.iter().any(|e| e.len() != n) {
            return None;
        }
        let mut sums = vec![0.0; n];
        for e in &self.errors {
            for (s, v) in sums.iter_mut().zip(e) {
                *s += v;
            }
        }
        let k = self.errors.len() as f64;
        sums.iter_mut().for_each(|s| *s /= k);
        Some(sums)
    }

    /// The recorded errors of keypoint `j`.
    pub fn errors(&self, j: usize) -> &[f64] {
        &self.errors[j]
    }

    /// The mean over keypoints (with samples) of each keypoint's mean error: EPE / MPJPE.
    pub fn mean_error(&self) -> f64 {
        let kept: Vec<&Vec<f64>> = self.errors.iter().filter(|e| !e.is_empty()).collect();
        kept.iter()
            .map(|e| e.iter().sum::<f64>() / e.len() as f64)
            .sum::<f64>()
            / kept.len() as f64
    }

    /// The PCK at each of `thresholds` (any values, in the errors' units): the fraction of a
    /// keypoint's errors `≤ t`, averaged over the keypoints that have samples.
    pub fn pck(&self, thresholds: &[f64]) -> Vec<f64> {
        let kept: Vec<&Vec<f64>> = self.errors.iter().filter(|e| !e.is_empty()).collect();
        let mut out = vec![0.0; thresholds.len()];
        for e in &kept {
            for (o, f) in out.iter_mut().zip(fractions(e, thresholds, true)) {
                *o += f;
            }
        }
        out.iter().map(|o| o / kept.len() as f64).collect()
    }

    /// EPE, median, PCK curves and AUC over `range`.
    pub fn measures(&self, range: &PckRange) -> Result<Measures> {
        let thresholds = range.thresholds()?;
        let per_joint: Vec<Option<JointMeasures>> = self
            .errors
            .iter()
            .map(|e| {
                (!e.is_empty()).then(|| {
                    let pck_curve: Vec<f64> = fractions(e, &thresholds, true);
                    JointMeasures {
                        samples: e.len(),
                        epe_mean: e.iter().sum::<f64>() / e.len() as f64,
                        epe_median: median(e),
                        auc: auc(&pck_curve, &thresholds),
                        pck_curve,
                    }
                })
            })
            .collect();
        let kept: Vec<&JointMeasures> = per_joint.iter().flatten().collect();
        let mean = |f: &dyn Fn(&JointMeasures) -> f64| {
            kept.iter().map(|j| f(j)).sum::<f64>() / kept.len() as f64
        };
        let pck_curve = (0..thresholds.len())
            .map(|t| mean(&|j: &JointMeasures| j.pck_curve[t]))
            .collect();
        Ok(Measures {
            epe_mean: mean(&|j| j.epe_mean),
            epe_median: mean(&|j| j.epe_median),
            auc: mean(&|j| j.auc),
            pck_curve,
            thresholds,
            per_joint,
        })
    }
}

/// For each of `thresholds` (any order), the fraction of `errors` (non-empty) that are `≤ t`
/// (`inclusive`) or `< t`; a NaN error never counts. Each error is placed once, by binary search
/// among the sorted thresholds, and the counts are accumulated: O(N log T + T log T), where a
/// threshold-by-threshold filter is O(N·T) (`hope-py/bench/speed.py`).
pub(crate) fn fractions(errors: &[f64], thresholds: &[f64], inclusive: bool) -> Vec<f64> {
    let mut order: Vec<usize> = (0..thresholds.len()).collect();
    order.sort_by(|&a, &b| thresholds[a].total_cmp(&thresholds[b]));
    let sorted: Vec<f64> = order.iter().map(|&i| thresholds[i]).collect();
    let counts = |e: f64, t: f64| if inclusive { e <= t } else { e < t };
    // first[b]: the errors that count from sorted threshold b on (b = T: never).
    let mut first = vec![0usize; sorted.len() + 1];
    let n = sorted.len();
    // Evenly spaced thresholds (a PckRange): guess b by arithmetic, then step to the exact
    // place with real comparisons (a step or two at most); else a binary search.
    let (lo, hi) = (sorted[0], sorted[n - 1]);
    let step = if n > 1 {
        (hi - lo) / (n - 1) as f64
    } else {
        0.0
    };
    let even = n > 2
        && step > 0.0
        && sorted
            .iter()
            .enumerate()
            .all(|(i, &t)| (t - (lo + step * i as f64)).abs() <= 1e-9 * (hi - lo));
    let inv_step = if step > 0.0 { 1.0 / step } else { 0.0 };
    // Four interleaved histograms: consecutive errors often fall in the same bin, and one
    // counter would make each increment wait for the one before.
    let mut lanes = vec![[0usize; 4]; n + 1];
    for (i, &e) in errors.iter().enumerate() {
        let b = if even && e.is_finite() {
            let mut b = ((e - lo) * inv_step).ceil().clamp(0.0, n as f64) as usize;
            while b > 0 && counts(e, sorted[b - 1]) {
                b -= 1;
            }
            while b < n && !counts(e, sorted[b]) {
                b += 1;
            }
            b
        } else {
            sorted.partition_point(|&t| !counts(e, t))
        };
        lanes[b][i % 4] += 1;
    }
    for (f, l) in first.iter_mut().zip(&lanes) {
        *f = l.iter().sum();
    }
    let mut out = vec![0.0; thresholds.len()];
    let mut counted = 0usize;
    for (b, &i) in order.iter().enumerate() {
        counted += first[b];
        out[i] = counted as f64 / errors.len() as f64;
    }
    out
}

/// Measures of a prediction against ground truth (optionally masked) over `range`.
pub fn evaluate<'a>(
    pred: impl Into<KeypointsView<'a>>,
    gt: impl Into<KeypointsView<'a>>,
    mask: Option<&Mask>,
    range: &PckRange,
) -> Result<Measures> {
    Accumulator::from_arrays(pred, gt, mask)?.measures(range)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fractions_equal_the_threshold_by_threshold_count() {
        // Errors with ties on thresholds, a NaN and unsorted thresholds with a repeat.
        let errors = [0.0, 1.0, 2.5, 2.5, 7.0, f64::NAN, 10.0, 3.0];
        let thresholds = [2.5, 0.0, 10.0, 1.0, 2.5, -1.0, 100.0];
        for inclusive in [true, false] {
            let want: Vec<f64> = thresholds
                .iter()
                .map(|&t| {
                    let n = errors
                        .iter()
                        .filter(|&&e| if inclusive { e <= t } else { e < t })
                        .count();
                    n as f64 / errors.len() as f64
                })
                .collect();
            assert_eq!(fractions(&errors, &thresholds, inclusive), want);
        }
    }

    #[test]
    fn linspace_and_auc_by_hand() {
        assert_eq!(linspace(0.0, 1.0, 5), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        // A step from 0 to 1 at the middle of [0, 1] with 3 thresholds: trapz = 0.25.
        assert_eq!(auc(&[0.0, 0.0, 1.0], &[0.0, 0.5, 1.0]), 0.25);
        assert!(PckRange {
            min: 1.0,
            max: 1.0,
            steps: 10
        }
        .thresholds()
        .is_err());
    }

    #[test]
    fn pck_is_inclusive() {
        // One keypoint, errors exactly 0 and 50: at t = 50 both count.
        let mut acc = Accumulator::new(1, 1);
        acc.feed(&[0.0], &[0.0], None).unwrap();
        acc.feed(&[50.0], &[0.0], None).unwrap();
        let m = acc
            .measures(&PckRange {
                min: 0.0,
                max: 50.0,
                steps: 3,
            })
            .unwrap();
        assert_eq!(m.pck_curve, vec![0.5, 0.5, 1.0]);
        assert_eq!(m.epe_mean, 25.0);
        assert_eq!(m.epe_median, 25.0);
        // trapz([.5, .5, 1], [0, 25, 50]) / 50 = (12.5 + 18.75) / 50.
        assert_eq!(m.auc, 0.625);
    }

    #[test]
    fn joints_without_samples_are_left_out() {
        let mut acc = Accumulator::new(2, 1);
        acc.feed(&[1.0, 100.0], &[0.0, 0.0], Some(&[true, false]))
            .unwrap();
        let m = acc.measures(&PckRange::default_3d_mm()).unwrap();
        assert!(m.per_joint[1].is_none());
        assert_eq!(m.epe_mean, 1.0);
        assert!(acc.feed(&[1.0], &[0.0, 0.0], None).is_err());
    }
}
