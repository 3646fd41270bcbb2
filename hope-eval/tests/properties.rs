//! Property tests of the metrics.

use hope_eval::distance::keypoint_errors;
use hope_eval::{align, evaluate, Alignment, JointOrder, Keypoints, PckRange};
use nalgebra::{Rotation3, Vector3};
use proptest::prelude::*;

fn hand() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-60.0..60.0f64, 21 * 3)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 64,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x0e_7a1),
        ..ProptestConfig::default()
    })]

    #[test]
    fn errors_nonnegative_pck_monotone_auc_in_unit_interval(gt in hand(), pred in hand()) {
        let gt = Keypoints::new(gt, [1, 21, 3]).unwrap();
        let pred = Keypoints::new(pred, [1, 21, 3]).unwrap();
        prop_assert!(keypoint_errors(&pred, &gt).unwrap().iter().all(|e| *e >= 0.0));
        let m = evaluate(&pred, &gt, None, &PckRange { min: 0.0, max: 150.0, steps: 40 }).unwrap();
        prop_assert!(m.pck_curve.windows(2).all(|w| w[0] <= w[1]));
        prop_assert!((0.0..=1.0).contains(&m.auc));
        prop_assert!(m.epe_mean >= 0.0);
    }

    #[test]
    fn procrustes_le_root_le_absolute_for_similarities(
        gt in hand(),
        axis in (-0.3..0.3f64, -0.3..0.3f64, -0.3..0.3f64),
        scale in 0.8..1.2f64,
        dir in (-1.0..1.0f64, -1.0..1.0f64, 0.2..1.0f64),
        noise in prop::collection::vec(-2.0..2.0f64, 21 * 3),
    ) {
        // pred = a similarity of gt about its wrist, a translation of at least 300 mm, a little noise.
        let rot = Rotation3::new(Vector3::new(axis.0, axis.1, axis.2));
        let t = Vector3::new(dir.0, dir.1, dir.2).normalize() * 300.0;
        let w = Vector3::new(gt[0], gt[1], gt[2]);
        let mut pred = Vec::with_capacity(63);
        for j in 0..21 {
            let p = Vector3::new(gt[3 * j], gt[3 * j + 1], gt[3 * j + 2]);
            let q = rot * (p - w) * scale + w + t;
            pred.extend((0..3).map(|c| q[c] + noise[3 * j + c]));
        }
        let gt = Keypoints::new(gt, [1, 21, 3]).unwrap();
        let pred = Keypoints::new(pred, [1, 21, 3]).unwrap();
        let range = PckRange::default_3d_mm();
        let err = |a: Alignment| {
            let aligned = align(&pred, &gt, a, JointOrder::Hope).unwrap();
            evaluate(&aligned, &gt, None, &range).unwrap().epe_mean
        };
        let (procrustes, root, absolute) = (err(Alignment::Procrustes), err(Alignment::Root), err(Alignment::None));
        prop_assert!(procrustes <= root + 1e-9, "{procrustes} > {root}");
        prop_assert!(root <= absolute + 1e-9, "{root} > {absolute}");
    }
}
