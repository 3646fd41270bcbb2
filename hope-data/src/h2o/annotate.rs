//! The nodes of an H2O frame: a hand's 21 joints (or both hands') and the object's 8 corners
//! read from `obj_pose`, in the camera frame (m), projected with the camera's intrinsics (px).
//! No box is fitted: H2O's corners are its annotation.

use hope_geom::skeleton::{NUM_HAND_JOINTS, NUM_OBJECT_CORNERS};

use super::parse::{Intrinsics, ObjectPose};

/// H2O numbers its corners (`obj_point_order.jpg`) 1–4 around one face and 5–8 around the
/// opposite one, 5 under 1 … 8 under 4 — hope-geom's `CornerOrder::BottomTop`. The project's
/// order (`CornerOrder::Binary`, corner `i` = signs of bits 2, 1, 0 of `i` on the box axes)
/// takes `obj_pose` point `H2O_POINT_OF_CORNER[i]` as corner `i`.
pub const H2O_POINT_OF_CORNER: [usize; NUM_OBJECT_CORNERS] = [1, 5, 4, 8, 2, 6, 3, 7];

/// Nodes of one hand and the object: 29.
pub const ONE_HAND_NODES: usize = NUM_HAND_JOINTS + NUM_OBJECT_CORNERS;
/// Nodes of both hands (left, then right) and the object: 50.
pub const TWO_HAND_NODES: usize = 2 * NUM_HAND_JOINTS + NUM_OBJECT_CORNERS;

/// The object's 8 corners in the project's order, m.
pub fn corners(obj: &ObjectPose) -> [[f64; 3]; NUM_OBJECT_CORNERS] {
    H2O_POINT_OF_CORNER.map(|p| obj.points[p])
}

/// The nodes of `hands` (one or two, in order) then the object's corners, m, and their pixels.
pub fn nodes(
    hands: &[&[[f64; 3]; NUM_HAND_JOINTS]],
    obj: &ObjectPose,
    k: &Intrinsics,
) -> (Vec<[f64; 3]>, Vec<[f64; 2]>) {
    let mut p3: Vec<[f64; 3]> = hands.iter().flat_map(|h| h.iter().copied()).collect();
    p3.extend(corners(obj));
    let p2 = p3.iter().map(|&p| k.project(p)).collect();
    (p3, p2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hope_geom::nalgebra::{Matrix3, Point3, Rotation3, Vector3};
    use hope_geom::obb::{CornerOrder, Obb};

    /// A turned box's corners numbered as H2O's figure numbers them, as an `obj_pose`.
    fn h2o_box() -> (Obb, ObjectPose) {
        let obb = Obb {
            center: Point3::new(0.05, -0.02, 0.6),
            rotation: Matrix3::from(Rotation3::from_euler_angles(0.4, -0.3, 1.1)),
            half_extents: Vector3::new(0.03, 0.05, 0.08),
        };
        let mut points = [[0.0; 3]; 21];
        points[0] = [obb.center.x, obb.center.y, obb.center.z];
        for (k, c) in obb.corners_in(CornerOrder::BottomTop).iter().enumerate() {
            points[1 + k] = [c.x, c.y, c.z];
        }
        (obb, ObjectPose { class: 3, points })
    }

    #[test]
    fn mapped_corners_are_a_box_in_the_projects_order() {
        let (obb, obj) = h2o_box();
        let c = corners(&obj);
        for (i, expected) in obb.corners().iter().enumerate() {
            let d = (0..3)
                .map(|k| (c[i][k] - expected[k]).abs())
                .fold(0.0, f64::max);
            assert!(d < 1e-15, "corner {i}: {d}");
        }
        // The box rule of the root README: the four edges along each bit of the corner index
        // are one vector, and the three are orthogonal.
        let edge = |i: usize, bit: usize| Vector3::from(c[i | bit]) - Vector3::from(c[i]);
        let mut axes = Vec::new();
        for bit in [1, 2, 4] {
            let e = edge(0, bit);
            for i in (0..8).filter(|i| i & bit == 0) {
                assert!(
                    (edge(i, bit) - e).norm() < 1e-12,
                    "bit {bit} from corner {i}"
                );
            }
            axes.push(e);
        }
        assert!(axes[0].dot(&axes[1]).abs() < 1e-12 && axes[1].dot(&axes[2]).abs() < 1e-12);
    }

    #[test]
    fn nodes_are_the_hands_then_the_corners_projected() {
        let (_, obj) = h2o_box();
        let k = Intrinsics {
            fx: 636.6,
            fy: 636.0,
            cx: 635.3,
            cy: 366.8,
            width: 1280.0,
            height: 720.0,
        };
        let left = [[0.1, 0.0, 0.5]; NUM_HAND_JOINTS];
        let right = [[-0.1, 0.02, 0.45]; NUM_HAND_JOINTS];
        let (p3, p2) = nodes(&[&left, &right], &obj, &k);
        assert_eq!((p3.len(), p2.len()), (TWO_HAND_NODES, TWO_HAND_NODES));
        assert_eq!(p3[0], left[0]);
        assert_eq!(p3[21], right[0]);
        assert_eq!(p3[42], obj.points[1]);
        assert_eq!(p2[43], k.project(obj.points[5]));
        let (p3, _) = nodes(&[&right], &obj, &k);
        assert_eq!(p3.len(), ONE_HAND_NODES);
    }
}
