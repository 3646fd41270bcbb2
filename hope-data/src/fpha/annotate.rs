//! Per-frame HOPE annotations: the 21 joints and the 8 object-box corners in the colour camera
//! (mm) and projected into the colour image (px), computed as the official `make_data.py` does.

use std::path::Path;

use hope_geom::camera::{
    FPHA_COLOR_EXTRINSIC_ROTATION, FPHA_COLOR_EXTRINSIC_TRANSLATION_MM, FPHA_COLOR_INTRINSICS,
};
use hope_geom::mesh::{load_ply, METRES_TO_MM};
use hope_geom::nalgebra::Point3;
use hope_geom::skeleton::{NUM_HAND_JOINTS, NUM_NODES};
use hope_geom::ObbMethod;

use crate::error::{DataError, Result};
use crate::fpha::parse::{PoseFrame, SkeletonFrame};

/// How the numbers are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Arithmetic {
    /// As the official script: the pose matrix read as float32, the joints' camera coordinates
    /// rounded to float32 (`astype(np.float32)`) before they are stored and projected.
    #[default]
    Official,
    /// f64 throughout.
    Exact,
}

impl Arithmetic {
    /// `official` or `exact` (as `summary.json` and the command line name them).
    pub fn name(self) -> &'static str {
        match self {
            Arithmetic::Official => "official",
            Arithmetic::Exact => "exact",
        }
    }
}

/// The 29 nodes of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Annotation {
    /// Colour-camera coordinates, mm: 21 joints (HOPE order) then 8 corners.
    pub points3d: [[f64; 3]; NUM_NODES],
    /// Colour-image pixels.
    pub points2d: [[f64; 2]; NUM_NODES],
}

/// The 8 box corners of an object model in its frame, in mm: the PLY is read in metres (as the
/// official script's trimesh does), boxed, and the corners multiplied by 1000.
pub fn object_corners_mm(model: &Path, method: ObbMethod) -> Result<[Point3<f64>; 8]> {
    let mesh = load_ply(model, 1.0).map_err(|source| DataError::Geom {
        path: model.to_path_buf(),
        source,
    })?;
    let obb = method
        .compute(&mesh.vertices)
        .map_err(|source| DataError::Geom {
            path: model.to_path_buf(),
            source,
        })?;
    Ok(obb.corners().map(|c| Point3::from(c.coords * METRES_TO_MM)))
}

/// World (depth camera, mm) → colour camera: `cam_extr · [x, 1]`.
#[inline]
fn to_color(x: [f64; 3]) -> [f64; 3] {
    let r = FPHA_COLOR_EXTRINSIC_ROTATION;
    let t = FPHA_COLOR_EXTRINSIC_TRANSLATION_MM;
    std::array::from_fn(|i| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2] + t[i])
}

/// `K · x`, then divide by the third coordinate.
#[inline]
fn project(x: [f64; 3]) -> [f64; 2] {
    let k = FPHA_COLOR_INTRINSICS;
    [
        (k.fx * x[0] + k.cx * x[2]) / x[2],
        (k.fy * x[1] + k.cy * x[2]) / x[2],
    ]
}

/// The 21 hand joints of one frame alone (HOPE order): colour camera (mm) and image (px), as
/// [`annotate_frame`] computes them — for frames without an object box (hand-only actions, or a
/// posed object whose pose is missing).
pub fn annotate_hand(
    skeleton: &SkeletonFrame,
    arithmetic: Arithmetic,
) -> ([[f64; 3]; NUM_HAND_JOINTS], [[f64; 2]; NUM_HAND_JOINTS]) {
    let mut points3d = [[0.0; 3]; NUM_HAND_JOINTS];
    let mut points2d = [[0.0; 2]; NUM_HAND_JOINTS];
    for (k, joint) in skeleton.hope_order().into_iter().enumerate() {
        let mut c = to_color(joint);
        if arithmetic == Arithmetic::Official {
            c = c.map(|v| f64::from(v as f32));
        }
        points3d[k] = c;
        points2d[k] = project(c);
    }
    (points3d, points2d)
}

/// Annotates one frame from its skeleton line, its object pose and the model's corners (mm).
pub fn annotate_frame(
    skeleton: &SkeletonFrame,
    pose: &PoseFrame,
    corners_mm: &[Point3<f64>; 8],
    arithmetic: Arithmetic,
) -> Annotation {
    let mut points3d = [[0.0; 3]; NUM_NODES];
    let mut points2d = [[0.0; 2]; NUM_NODES];
    let (hand3d, hand2d) = annotate_hand(skeleton, arithmetic);
    points3d[..NUM_HAND_JOINTS].copy_from_slice(&hand3d);
    points2d[..NUM_HAND_JOINTS].copy_from_slice(&hand2d);
    // m[r][c] = column_major[4c + r].
    let m: [f64; 16] = match arithmetic {
        Arithmetic::Official => pose.column_major_f32.map(f64::from),
        Arithmetic::Exact => pose.column_major,
    };
    for (k, v) in corners_mm.iter().enumerate() {
        let world: [f64; 3] =
            std::array::from_fn(|r| m[r] * v.x + m[4 + r] * v.y + m[8 + r] * v.z + m[12 + r]);
        let c = to_color(world);
        points3d[NUM_HAND_JOINTS + k] = c;
        points2d[NUM_HAND_JOINTS + k] = project(c);
    }
    Annotation { points3d, points2d }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hope_geom::{Camera, RigidTransform};

    #[test]
    fn matches_the_geometry_crate() {
        let mut native = [[0.0; 3]; NUM_HAND_JOINTS];
        for (j, p) in native.iter_mut().enumerate() {
            *p = [10.0 * j as f64, -5.0 * j as f64, 350.0 + j as f64];
        }
        let skeleton = SkeletonFrame { frame: 0, native };
        // 90° about z, then (20, 30, 400) mm, column by column.
        let cm = [
            0., 1., 0., 0., -1., 0., 0., 0., 0., 0., 1., 0., 20., 30., 400., 1.,
        ];
        let pose = PoseFrame {
            frame: 0,
            column_major: cm,
            column_major_f32: cm.map(|v| v as f32),
        };
        let corners: [Point3<f64>; 8] =
            std::array::from_fn(|i| Point3::new(i as f64, 2.0 * i as f64, -(i as f64)));
        let a = annotate_frame(&skeleton, &pose, &corners, Arithmetic::Exact);
        let cam = Camera::fpha_color();
        let pose_t = RigidTransform::from_column_major(&cm).unwrap();
        let expected = cam.to_camera(&[pose_t.apply(&corners[3])])[0];
        assert!((Point3::from(a.points3d[24]) - expected).norm() < 1e-9);
        let px = cam.project_world(&[pose_t.apply(&corners[3])]).unwrap()[0];
        assert!((a.points2d[24][0] - px.x).abs() < 1e-9 && (a.points2d[24][1] - px.y).abs() < 1e-9);
        // Joint 2 (HOPE thumb PIP) is native joint 6.
        let j = cam.to_camera(&[Point3::from(native[6])])[0];
        assert!((Point3::from(a.points3d[2]) - j).norm() < 1e-9);
        let official = annotate_frame(&skeleton, &pose, &corners, Arithmetic::Official);
        assert_eq!(
            official.points3d[2][0],
            f64::from(official.points3d[2][0] as f32)
        );
        assert!((official.points3d[2][0] - a.points3d[2][0]).abs() < 1e-4);
    }
}
