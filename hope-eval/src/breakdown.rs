//! Error breakdowns of HOPE-order keypoints: per joint type and per finger (paper Figure 7), and
//! hand nodes (0–20) vs object corners (21–28).

use hope_geom::skeleton::{Finger, JointType, NUM_HAND_JOINTS};

use crate::pck::Measures;

/// Mean errors of groups of keypoints (mean of the per-keypoint mean errors; a group with no
/// measured keypoint is `None`).
#[derive(Debug, Clone, PartialEq)]
pub struct Breakdown {
    /// Wrist, MCP, PIP, DIP, TIP.
    pub by_joint_type: Vec<(JointType, Option<f64>)>,
    /// Thumb … little (MCP to TIP of each).
    pub by_finger: Vec<(Finger, Option<f64>)>,
    /// Hand joints 0–20.
    pub hand: Option<f64>,
    /// Object corners 21–28 (`None` for 21-keypoint input).
    pub object: Option<f64>,
}

/// Groups the per-keypoint mean errors of HOPE-order measures.
pub fn breakdown(measures: &Measures) -> Breakdown {
    let epe: Vec<Option<f64>> = measures
        .per_joint
        .iter()
        .map(|j| j.as_ref().map(|j| j.epe_mean))
        .collect();
    let mean_of = |pred: &dyn Fn(usize) -> bool| {
        let v: Vec<f64> = epe
            .iter()
            .enumerate()
            .filter(|(j, _)| pred(*j))
            .filter_map(|(_, e)| *e)
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    Breakdown {
        by_joint_type: JointType::ALL
            .iter()
            .map(|&t| (t, mean_of(&|j| JointType::of_joint(j) == Some(t))))
            .collect(),
        by_finger: Finger::ALL
            .iter()
            .map(|&f| (f, mean_of(&|j| Finger::of_joint(j) == Some(f))))
            .collect(),
        hand: mean_of(&|j| j < NUM_HAND_JOINTS),
        object: mean_of(&|j| j >= NUM_HAND_JOINTS),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::keypoints::Keypoints;
    use crate::pck::{evaluate, PckRange};

    #[test]
    fn groups_by_hand_built_errors() {
        // 29 keypoints in 1D: error j on keypoint j.
        let gt = Keypoints::new(vec![0.0; 29], [1, 29, 1]).unwrap();
        let pred = Keypoints::new((0..29).map(f64::from).collect(), [1, 29, 1]).unwrap();
        let b = breakdown(&evaluate(&pred, &gt, None, &PckRange::default_3d_mm()).unwrap());
        assert_eq!(b.by_joint_type[0], (JointType::Wrist, Some(0.0)));
        // MCPs are 1, 5, 9, 13, 17 → 9; tips 4, 8, 12, 16, 20 → 12.
        assert_eq!(b.by_joint_type[1].1, Some(9.0));
        assert_eq!(b.by_joint_type[4].1, Some(12.0));
        assert_eq!(b.by_finger[0], (Finger::Thumb, Some(2.5)));
        assert_eq!(b.hand, Some(10.0));
        assert_eq!(b.object, Some(24.5));
    }
}
