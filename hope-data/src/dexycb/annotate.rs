//! The 29 nodes of a DexYCB frame: the label's 21 joints (HOPE order already, m) and pixels,
//! then the 8 corners of the grasped object's box (its model boxed in the model frame, moved by
//! its `pose_y`, projected with the camera's colour intrinsics). Left hands may be mirrored to
//! right ones: x negated in the camera frame, pixels mirrored about the principal point
//! (`u' = 2·ppx − u`), which is the projection of the mirrored points.

use hope_geom::nalgebra::Point3;
use hope_geom::skeleton::{NUM_HAND_JOINTS, NUM_NODES};

use super::label::Label;
use super::meta::{Intrinsics, SequenceMeta};

/// A rotation's determinant may differ from 1 by this much (the labels are float32).
pub const ROTATION_TOLERANCE: f64 = 1e-3;

/// A frame's nodes: N×29×3 m (camera frame) and N×29×2 px.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameNodes {
    /// Joints then corners, m.
    pub points3d: [[f64; 3]; NUM_NODES],
    /// Their pixels.
    pub points2d: [[f64; 2]; NUM_NODES],
    /// Largest |projection of `joint_3d` − `joint_2d`| over the joints, px.
    pub joints_2d_check_px: f64,
}

/// `R·p + t` of a row-major `[R|t]`.
pub fn apply_pose(pose: &[f64; 12], p: &Point3<f64>) -> [f64; 3] {
    let row = |r: usize| {
        pose[4 * r] * p.x + pose[4 * r + 1] * p.y + pose[4 * r + 2] * p.z + pose[4 * r + 3]
    };
    [row(0), row(1), row(2)]
}

fn determinant(pose: &[f64; 12]) -> f64 {
    let m = |r: usize, c: usize| pose[4 * r + c];
    m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1))
        - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0))
        + m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0))
}

/// The nodes of a labelled frame whose grasped object's model box (model frame, the project's
/// corner order) is `rest`; `mirror` mirrors them to a right hand. The reason when it has none:
/// `pose_y` does not hold one pose per `ycb_ids`, or the grasped one is not a rotation.
pub fn annotate(
    label: &Label,
    meta: &SequenceMeta,
    k: &Intrinsics,
    rest: &[Point3<f64>; 8],
    mirror: bool,
) -> Result<FrameNodes, String> {
    if label.pose_y.len() != meta.ycb_ids.len() {
        return Err(format!(
            "pose_y holds {} poses, the meta lists {} objects",
            label.pose_y.len(),
            meta.ycb_ids.len()
        ));
    }
    let pose = &label.pose_y[meta.ycb_grasp_ind];
    let det = determinant(pose);
    if !((det - 1.0).abs() <= ROTATION_TOLERANCE) {
        return Err(format!(
            "pose_y[{}] (the grasped object's) is no rotation: determinant {det}",
            meta.ycb_grasp_ind
        ));
    }
    let mut p3 = [[0.0; 3]; NUM_NODES];
    let mut p2 = [[0.0; 2]; NUM_NODES];
    let mut check = 0.0f64;
    for j in 0..NUM_HAND_JOINTS {
        p3[j] = label.joint_3d[j];
        p2[j] = label.joint_2d[j];
        let q = k.project(p3[j]);
        check = check.max((q[0] - p2[j][0]).abs().max((q[1] - p2[j][1]).abs()));
    }
    for (i, c) in rest.iter().enumerate() {
        p3[NUM_HAND_JOINTS + i] = apply_pose(pose, c);
        p2[NUM_HAND_JOINTS + i] = k.project(p3[NUM_HAND_JOINTS + i]);
    }
    if mirror {
        for (p, q) in p3.iter_mut().zip(p2.iter_mut()) {
            p[0] = -p[0];
            q[0] = 2.0 * k.ppx - q[0];
        }
    }
    Ok(FrameNodes {
        points3d: p3,
        points2d: p2,
        joints_2d_check_px: check,
    })
}

#[cfg(test)]
mod tests {
    use super::super::meta::Side;
    use super::*;

    fn frame() -> (Label, SequenceMeta, Intrinsics, [Point3<f64>; 8]) {
        let k = Intrinsics {
            fx: 600.0,
            fy: 610.0,
            ppx: 322.0,
            ppy: 238.0,
        };
        let mut label = Label {
            joint_3d: [[0.0; 3]; NUM_HAND_JOINTS],
            joint_2d: [[0.0; 2]; NUM_HAND_JOINTS],
            // A quarter turn about z, then 0.6 m ahead.
            pose_y: vec![
                [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.9],
                [
                    0.0, -1.0, 0.0, 0.05, 1.0, 0.0, 0.0, -0.02, 0.0, 0.0, 1.0, 0.6,
                ],
            ],
            pose_m: None,
        };
        for j in 0..NUM_HAND_JOINTS {
            label.joint_3d[j] = [0.01 * j as f64, 0.02, 0.55];
            label.joint_2d[j] = k.project(label.joint_3d[j]);
        }
        let meta = SequenceMeta {
            num_frames: 1,
            ycb_ids: vec![3, 7],
            ycb_grasp_ind: 1,
            side: Side::Right,
            mano_calib: "c".into(),
        };
        let rest = hope_geom::ObbMethod::Aabb
            .compute(&[
                Point3::new(-0.1, -0.05, -0.02),
                Point3::new(0.1, 0.05, 0.02),
            ])
            .unwrap()
            .corners();
        (label, meta, k, rest)
    }

    #[test]
    fn corners_are_the_grasped_objects_box_moved_and_projected() {
        let (label, meta, k, rest) = frame();
        let n = annotate(&label, &meta, &k, &rest, false).unwrap();
        assert_eq!(n.joints_2d_check_px, 0.0);
        for (i, c) in rest.iter().enumerate() {
            let p = n.points3d[NUM_HAND_JOINTS + i];
            // R = quarter turn about z: (x, y, z) → (−y, x, z), then t.
            assert_eq!(p, [-c.y + 0.05, c.x - 0.02, c.z + 0.6]);
            assert_eq!(n.points2d[NUM_HAND_JOINTS + i], k.project(p));
        }
        assert_eq!(n.points3d[3], label.joint_3d[3]);
    }

    #[test]
    fn mirroring_negates_x_and_mirrors_pixels_about_the_principal_point() {
        let (label, meta, k, rest) = frame();
        let a = annotate(&label, &meta, &k, &rest, false).unwrap();
        let m = annotate(&label, &meta, &k, &rest, true).unwrap();
        for i in 0..NUM_NODES {
            assert_eq!(
                m.points3d[i],
                [-a.points3d[i][0], a.points3d[i][1], a.points3d[i][2]]
            );
            let q = k.project(m.points3d[i]);
            assert!((q[0] - m.points2d[i][0]).abs() < 1e-9 && q[1] == m.points2d[i][1]);
        }
    }

    #[test]
    fn a_pose_count_mismatch_or_a_non_rotation_is_a_reason() {
        let (mut label, meta, k, rest) = frame();
        label.pose_y[1][0] = 0.0;
        label.pose_y[1][1] = 0.0;
        let e = annotate(&label, &meta, &k, &rest, false).unwrap_err();
        assert!(
            e.contains("pose_y[1] (the grasped object's) is no rotation"),
            "{e}"
        );
        label.pose_y.pop();
        let e = annotate(&label, &meta, &k, &rest, false).unwrap_err();
        assert_eq!(e, "pose_y holds 1 poses, the meta lists 2 objects");
    }
}
