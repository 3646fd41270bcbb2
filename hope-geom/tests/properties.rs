//! Property tests: cameras invert, boxes contain their points, rotations are proper, boxes move
//! with the object, and the minimum-volume box is never larger than the others.

use hope_geom::nalgebra::{Point2, Point3, Vector3};
use hope_geom::obb::{aabb, min_volume, pca};
use hope_geom::{Obb, ObbMethod, PinholeIntrinsics, RigidTransform};
use proptest::prelude::*;

/// Anisotropic clouds (sizes about 3 : 1.5 : 0.5, so principal axes are well defined) in a
/// random orientation (so that the input axes are not special).
fn cloud() -> impl Strategy<Value = Vec<Point3<f64>>> {
    (
        prop::collection::vec((-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64), 8..80),
        rigid(),
    )
        .prop_map(|(v, pose)| {
            v.into_iter()
                .map(|(x, y, z)| pose.apply(&Point3::new(3.0 * x, 1.5 * y, 0.5 * z)))
                .collect()
        })
}

fn rigid() -> impl Strategy<Value = RigidTransform> {
    (
        (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64),
        (-100.0..100.0f64, -100.0..100.0f64, -100.0..100.0f64),
    )
        .prop_map(|((a, b, c), (x, y, z))| {
            RigidTransform::from_axis_angle(&[a, b, c], &[3], Vector3::new(x, y, z)).unwrap()
        })
}

/// Every corner of `a` is within `tol` of some corner of `b`, and vice versa.
fn same_corner_sets(a: &Obb, b: &Obb, tol: f64) -> bool {
    let (ca, cb) = (a.corners(), b.corners());
    let covers = |x: &[Point3<f64>; 8], y: &[Point3<f64>; 8]| {
        x.iter().all(|p| y.iter().any(|q| (p - q).norm() < tol))
    };
    covers(&ca, &cb) && covers(&cb, &ca)
}

proptest! {
    // A fixed seed keeps CI deterministic; failures print the minimal input.
    #![proptest_config(ProptestConfig {
        cases: 64,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed_0b0b),
        ..ProptestConfig::default()
    })]

    #[test]
    fn unproject_inverts_project(
        fx in 100.0..2000.0f64, fy in 100.0..2000.0f64, cx in 0.0..1000.0f64, cy in 0.0..1000.0f64,
        x in -500.0..500.0f64, y in -500.0..500.0f64, z in 10.0..2000.0f64,
    ) {
        let k = PinholeIntrinsics { fx, fy, cx, cy };
        let p = Point3::new(x, y, z);
        let px: Point2<f64> = k.project(&p).unwrap();
        let back = k.unproject(&px, z).unwrap();
        prop_assert!((back - p).norm() < 1e-9 * (1.0 + p.coords.norm()));
    }

    #[test]
    fn boxes_contain_points_and_have_proper_rotations(points in cloud()) {
        for method in ObbMethod::ALL {
            let b = method.compute(&points).unwrap();
            let r = b.rotation;
            prop_assert!((r.determinant() - 1.0).abs() < 1e-9, "{method}: det {}", r.determinant());
            prop_assert!((r.transpose() * r - hope_geom::nalgebra::Matrix3::identity()).abs().max() < 1e-9);
            prop_assert!(b.half_extents.iter().all(|h| *h >= 0.0));
            for p in &points {
                prop_assert!(b.contains(p, 1e-9), "{method}: {p:?} outside");
            }
        }
    }

    #[test]
    fn min_volume_is_smallest(points in cloud()) {
        let mv = min_volume(&points).unwrap().volume();
        let tol = 1.0 + 1e-9;
        prop_assert!(mv <= pca(&points).unwrap().volume() * tol);
        prop_assert!(mv <= aabb(&points).unwrap().volume() * tol);
    }

    /// Equivariance. (`min_volume` is equivariant except where its axis-aligned safety net wins,
    /// which needs input axes that happen to fit the object; random orientations avoid that.)
    #[test]
    fn oriented_boxes_move_with_the_points(points in cloud(), pose in rigid()) {
        let moved = pose.apply_points(&points);
        for method in [ObbMethod::Pca, ObbMethod::MinVolumeExact] {
            let of_moved = method.compute(&moved).unwrap();
            let moved_box = method.compute(&points).unwrap().transformed(&pose);
            prop_assert!((of_moved.volume() - moved_box.volume()).abs() < 1e-7 * (1.0 + moved_box.volume()),
                "{method}: volume {} vs {}", of_moved.volume(), moved_box.volume());
            prop_assert!(same_corner_sets(&of_moved, &moved_box, 1e-6), "{method}: corners differ");
        }
    }

    #[test]
    fn aabb_moves_with_translations(points in cloud(), t in (-50.0..50.0f64, -50.0..50.0f64, -50.0..50.0f64)) {
        let shift = RigidTransform::from_translation(Vector3::new(t.0, t.1, t.2));
        let a = aabb(&shift.apply_points(&points)).unwrap();
        let b = aabb(&points).unwrap().transformed(&shift);
        for (p, q) in a.corners().iter().zip(b.corners()) {
            prop_assert!((p - q).norm() < 1e-9);
        }
    }
}

/// For an asymmetric object the PCA corner order itself (not only the corner set) follows the pose.
#[test]
fn pca_corner_order_follows_the_pose() {
    // A skewed cloud: a cone-like density along each axis.
    let points: Vec<Point3<f64>> = (0..200)
        .map(|i| {
            let t = i as f64 / 200.0;
            let r = (i as f64 * 2.399).sin();
            Point3::new(
                4.0 * t * t,
                2.0 * r * t,
                0.5 * (i as f64 * 0.7).cos() * t.sqrt() + 0.2 * t * t,
            )
        })
        .collect();
    let pose =
        RigidTransform::from_axis_angle(&[0.4, -1.1, 2.0], &[3], Vector3::new(5.0, -3.0, 400.0))
            .unwrap();
    let a = pca(&pose.apply_points(&points)).unwrap().corners();
    let b = pca(&points).unwrap().transformed(&pose).corners();
    for (p, q) in a.iter().zip(&b) {
        assert!((p - q).norm() < 1e-8, "{p:?} vs {q:?}");
    }
}
