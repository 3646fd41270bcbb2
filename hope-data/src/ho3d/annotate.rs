//! The 29 nodes of an HO-3D frame, as `datasets/ho/make_data.py` computes them, and the checks
//! of a meta's object corners.

use std::path::{Path, PathBuf};

use hope_geom::nalgebra::{Rotation3, Vector3};
use hope_geom::skeleton::{HO3D_TO_HOPE, NUM_HAND_JOINTS, NUM_NODES};

use super::meta::{Field, HandJoints, Meta};

/// `objCorners3DRest · R(objRot)ᵀ + objTrans` vs `objCorners3D`: the largest difference, m.
pub fn corner_consistency(meta: &Meta) -> Option<f64> {
    let (rest, rot, trans, corners) = (
        meta.obj_corners_rest.as_ref()?,
        meta.obj_rot.as_ref()?,
        meta.obj_trans.as_ref()?,
        meta.obj_corners.as_ref()?,
    );
    let r = Rotation3::new(Vector3::new(rot.values[0], rot.values[1], rot.values[2]));
    let t = Vector3::new(trans.values[0], trans.values[1], trans.values[2]);
    (0..8)
        .map(|i| {
            let p = r * Vector3::new(
                rest.values[3 * i],
                rest.values[3 * i + 1],
                rest.values[3 * i + 2],
            ) + t;
            (0..3)
                .map(|c| (p[c] - corners.values[3 * i + c]).abs())
                .fold(0.0, f64::max)
        })
        .reduce(f64::max)
}

/// The YCB model of an object: `models/<objName>/textured_simple.obj` under `models_dir`.
pub fn ycb_model_path(models_dir: &Path, obj_name: &str) -> PathBuf {
    models_dir.join(obj_name).join("textured_simple.obj")
}

/// The largest distance between `objCorners3DRest` and the nearest corner of the model's
/// axis-aligned box (the corners HO-3D derives from the YCB model), m.
pub fn rest_corners_vs_model(
    meta: &Meta,
    model_corners: &[hope_geom::nalgebra::Point3<f64>; 8],
) -> Option<f64> {
    let rest = meta.obj_corners_rest.as_ref()?;
    (0..8)
        .map(|i| {
            let p = hope_geom::nalgebra::Point3::new(
                rest.values[3 * i],
                rest.values[3 * i + 1],
                rest.values[3 * i + 2],
            );
            model_corners
                .iter()
                .map(|c| (c - p).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .reduce(f64::max)
}

/// A frame's 29 nodes as [`annotate`] computes them: `(points3d, points2d, wrist_only, points3d
/// float32, points2d float32)`.
pub type FrameNodes = (
    [[f64; 3]; NUM_NODES],
    [[f64; 2]; NUM_NODES],
    bool,
    bool,
    bool,
);

/// The 29 nodes of a frame, or why it has none (a needed field is missing or `None`).
pub fn annotate(meta: &Meta) -> std::result::Result<FrameNodes, String> {
    let missing: Vec<&str> = [
        ("camMat", meta.cam_mat.is_none()),
        ("handJoints3D", meta.hand_joints.is_none()),
        ("objCorners3D", meta.obj_corners.is_none()),
    ]
    .iter()
    .filter(|(_, m)| *m)
    .map(|(k, _)| *k)
    .collect();
    if !missing.is_empty() {
        return Err(format!(
            "no annotation: {} missing or None",
            missing.join(", ")
        ));
    }
    let (cam, corners) = (
        meta.cam_mat.as_ref().expect("checked"),
        meta.obj_corners.as_ref().expect("checked"),
    );
    let (hand, wrist_only): (&Field, bool) = match meta.hand_joints.as_ref().expect("checked") {
        HandJoints::Full(f) => (f, false),
        HandJoints::WristOnly(f) => (f, true),
    };
    let single = hand.single && corners.single;
    let round = |v: f64| if single { f64::from(v as f32) } else { v };
    let mut p3 = [[0.0; 3]; NUM_NODES];
    for k in 0..NUM_HAND_JOINTS {
        let j = if wrist_only { 0 } else { HO3D_TO_HOPE[k] };
        p3[k] = [
            hand.values[3 * j],
            hand.values[3 * j + 1],
            hand.values[3 * j + 2],
        ];
    }
    for i in 0..8 {
        p3[NUM_HAND_JOINTS + i] = [
            corners.values[3 * i],
            corners.values[3 * i + 1],
            corners.values[3 * i + 2],
        ];
    }
    // OpenGL → OpenCV: exact sign flips.
    for p in &mut p3 {
        *p = [round(p[0]), round(-p[1]), round(-p[2])];
    }
    let k = &cam.values;
    let mut p2 = [[0.0; 2]; NUM_NODES];
    for (i, p) in p3.iter().enumerate() {
        p2[i] = if single && cam.single {
            project_f32(k, p)
        } else {
            project_f64(k, p)
        };
    }
    Ok((p3, p2, wrist_only, single, single && cam.single))
}

/// `camMat · p` then `(x / z, y / z)` as the official script computes it in float64 (numpy's
/// promotion when either is float64): each row a chain of fused multiply-adds from 0, in
/// column order, as numpy's BLAS product (OpenBLAS's `dgemm` kernel) accumulates it.
fn project_f64(k: &[f64], p: &[f64; 3]) -> [f64; 2] {
    let row = |r: usize| (0..3).fold(0.0f64, |t, c| k[3 * r + c].mul_add(p[c], t));
    let z = row(2);
    [row(0) / z, row(1) / z]
}

/// … and in float32, when the camera and the points are both float32 (`sgemm`, then a float32
/// division): the values the official float32 `points2d` holds, bit for bit.
fn project_f32(k: &[f64], p: &[f64; 3]) -> [f64; 2] {
    let row = |r: usize| (0..3).fold(0.0f32, |t, c| (k[3 * r + c] as f32).mul_add(p[c] as f32, t));
    let z = row(2);
    [f64::from(row(0) / z), f64::from(row(1) / z)]
}
