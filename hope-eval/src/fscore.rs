//! F-score between point sets at a distance threshold (FreiHAND/HO-3D `calculate_fscore`).

/// Precision, recall and their harmonic mean at one threshold.
///
/// Named the usual way: `precision` is the fraction of **predicted** points within the threshold
/// of the ground truth, `recall` the fraction of ground-truth points within it of the
/// prediction. (The official code's variables carry these two names the other way round; the
/// F-score is the same.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FScore {
    /// Threshold (the points' units; the official ones are 5 mm and 15 mm).
    pub threshold: f64,
    /// Harmonic mean of precision and recall (0 when both are 0).
    pub fscore: f64,
    /// Fraction of predicted points with a ground-truth point closer than the threshold.
    pub precision: f64,
    /// Fraction of ground-truth points with a predicted point closer than the threshold.
    pub recall: f64,
}

/// Official F-score thresholds, mm.
pub const FSCORE_THRESHOLDS_MM: [f64; 2] = [5.0, 15.0];

/// F-score with the strict comparison `distance < threshold` (exact nearest neighbours). Empty
/// sets give all zeros.
pub fn fscore(gt: &[[f64; 3]], pred: &[[f64; 3]], threshold: f64) -> FScore {
    let zero = FScore {
        threshold,
        fscore: 0.0,
        precision: 0.0,
        recall: 0.0,
    };
    if gt.is_empty() || pred.is_empty() {
        return zero;
    }
    let nearest = |p: &[f64; 3], set: &[[f64; 3]]| {
        set.iter()
            .map(|q| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min)
    };
    let within = |from: &[[f64; 3]], to: &[[f64; 3]]| {
        from.iter().filter(|p| nearest(p, to) < threshold).count() as f64 / from.len() as f64
    };
    let precision = within(pred, gt);
    let recall = within(gt, pred);
    let f = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    FScore {
        threshold,
        fscore: f,
        precision,
        recall,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strict_threshold_by_hand() {
        let gt = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]];
        let pred = [[0.0, 0.0, 5.0]];
        // The only prediction is exactly 5 from gt[0]: not counted at 5, counted at 5.1.
        assert_eq!(fscore(&gt, &pred, 5.0).fscore, 0.0);
        let f = fscore(&gt, &pred, 5.1);
        assert_eq!((f.precision, f.recall), (1.0, 0.5));
        assert!((f.fscore - 2.0 / 3.0).abs() < 1e-15);
        assert_eq!(fscore(&[], &pred, 1.0).fscore, 0.0);
    }
}
