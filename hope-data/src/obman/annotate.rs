//! The 29 nodes of an ObMan frame: joints and box corners into the camera, then projected.

use hope_geom::camera::OBMAN_INTRINSICS;
use hope_geom::nalgebra::Point3;
use hope_geom::skeleton::{NUM_HAND_JOINTS, NUM_NODES};

use super::meta::Meta;

/// World → camera (`diag(1, −1, −1)`), then K.
fn to_camera_and_project(w: [f64; 3]) -> ([f64; 3], [f64; 2]) {
    let c = [w[0], -w[1], -w[2]];
    let k = OBMAN_INTRINSICS;
    (c, [k.fx * c[0] / c[2] + k.cx, k.fy * c[1] / c[2] + k.cy])
}

/// The 29 nodes of a frame from its meta and its model's corners (model frame).
pub fn annotate(
    meta: &Meta,
    corners: &[Point3<f64>; 8],
) -> ([[f64; 3]; NUM_NODES], [[f64; 2]; NUM_NODES]) {
    let mut p3 = [[0.0; 3]; NUM_NODES];
    let mut p2 = [[0.0; 2]; NUM_NODES];
    for (k, j) in meta.joints.iter().enumerate() {
        (p3[k], p2[k]) = to_camera_and_project(*j);
    }
    let m = &meta.affine;
    for (i, c) in corners.iter().enumerate() {
        let w: [f64; 3] = std::array::from_fn(|r| {
            m[4 * r] * c.x + m[4 * r + 1] * c.y + m[4 * r + 2] * c.z + m[4 * r + 3]
        });
        (p3[NUM_HAND_JOINTS + i], p2[NUM_HAND_JOINTS + i]) = to_camera_and_project(w);
    }
    (p3, p2)
}
