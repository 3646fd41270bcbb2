//! HO-3D → HOPE `.npy`, as the official `datasets/ho/make_data.py`: joints reordered to HOPE
//! order (evaluation frames: the wrist repeated for all 21 nodes), `objCorners3D` appended, the
//! OpenGL → OpenCV flip `diag(1, −1, −1)`, projection with the frame's `camMat`. Units metres.
//! The arrays keep numpy's dtype promotion: float32 when the joints and corners are float32.
//!
//! Unlike the official script, which crashes on them, frames whose meta is unreadable or lacks
//! a needed field (`None`) are reported and skipped (an error with `strict`). The corners are
//! also checked against `objCorners3DRest · R(objRot)ᵀ + objTrans`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hope_geom::nalgebra::{Rotation3, Vector3};
use hope_geom::skeleton::{HO3D_TO_HOPE, NUM_HAND_JOINTS, NUM_NODES};

use super::meta::{Field, HandJoints, Meta};
use super::{Ho3dIndex, Subset, VAL_SEQUENCE};
use crate::error::{DataError, Result};
use crate::fpha::split::Part;
use crate::fpha::Skipped;
use crate::npy::{bool_array_bytes, write_atomic, write_split};
use crate::pickle;

/// The arrays of one part.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ho3dPart {
    /// RGB paths.
    pub images: Vec<String>,
    /// N×29×2 px.
    pub points2d: Vec<f64>,
    /// N×29×3 metres, OpenCV camera frame.
    pub points3d: Vec<f64>,
    /// Whether each frame's 21 hand nodes are the wrist repeated (evaluation frames).
    pub wrist_only: Vec<bool>,
    /// Every frame's joints and corners were float32 (so numpy would save points3d as float32).
    pub single: bool,
    /// … and its `camMat` too (points2d float32).
    pub single_2d: bool,
}

/// What [`prepare`] computed.
#[derive(Debug, Clone, Default)]
pub struct Ho3dPrepared {
    /// Train (all but MC6), val (MC6), test (evaluation/).
    pub parts: BTreeMap<Part, Ho3dPart>,
    /// Frames left out, with reasons.
    pub skipped: Vec<Skipped>,
    /// Frames with at least one `None` field, and which.
    pub frames_with_none: Vec<(PathBuf, Vec<String>)>,
    /// Largest |objCorners3D − (Rest · R(objRot)ᵀ + objTrans)| over frames with all three, m.
    pub corner_check_max_m: Option<f64>,
}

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

/// The 29 nodes of a frame: `(points3d, points2d, wrist_only, points3d float32, points2d float32)`.
pub fn annotate(
    meta: &Meta,
) -> std::result::Result<
    (
        [[f64; 3]; NUM_NODES],
        [[f64; 2]; NUM_NODES],
        bool,
        bool,
        bool,
    ),
    String,
> {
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
        let h: [f64; 3] =
            std::array::from_fn(|r| k[3 * r] * p[0] + k[3 * r + 1] * p[1] + k[3 * r + 2] * p[2]);
        p2[i] = [h[0] / h[2], h[1] / h[2]];
        if single && cam.single {
            p2[i] = p2[i].map(|v| f64::from(v as f32));
        }
    }
    Ok((p3, p2, wrist_only, single, single && cam.single))
}

/// Annotates every frame of the index.
pub fn prepare(
    index: &Ho3dIndex,
    strict: bool,
    mut progress: impl FnMut(usize),
) -> Result<Ho3dPrepared> {
    let mut out = Ho3dPrepared::default();
    for part in Part::ALL {
        out.parts.insert(
            part,
            Ho3dPart {
                single: true,
                single_2d: true,
                ..Default::default()
            },
        );
    }
    let skip = |out: &mut Ho3dPrepared, image: &Path, reason: String| -> Result<()> {
        if strict {
            return Err(DataError::invalid(image, format!("{reason} (--strict)")));
        }
        out.skipped.push(Skipped {
            image: image.to_path_buf(),
            reason,
        });
        Ok(())
    };
    for f in &index.frames {
        progress(1);
        let value = match std::fs::read(&f.meta) {
            Err(e) => {
                skip(&mut out, &f.rgb, format!("{}: {e}", f.meta.display()))?;
                continue;
            }
            Ok(bytes) => match pickle::from_slice(&bytes) {
                Ok(v) => v,
                Err(e) => {
                    skip(&mut out, &f.rgb, format!("{}: {e}", f.meta.display()))?;
                    continue;
                }
            },
        };
        let meta = match Meta::from_value(&value) {
            Ok(m) => m,
            Err(e) => {
                skip(&mut out, &f.rgb, format!("{}: {e}", f.meta.display()))?;
                continue;
            }
        };
        if !meta.none_keys.is_empty() {
            out.frames_with_none
                .push((f.meta.clone(), meta.none_keys.clone()));
        }
        if let Some(d) = corner_consistency(&meta) {
            out.corner_check_max_m = Some(out.corner_check_max_m.map_or(d, |m: f64| m.max(d)));
        }
        let (p3, p2, wrist_only, single, single_2d) = match annotate(&meta) {
            Ok(a) => a,
            Err(reason) => {
                skip(&mut out, &f.rgb, format!("{}: {reason}", f.meta.display()))?;
                continue;
            }
        };
        if f.subset == Subset::Train && wrist_only {
            skip(
                &mut out,
                &f.rgb,
                format!("{}: a training frame with the wrist only", f.meta.display()),
            )?;
            continue;
        }
        let part = match f.subset {
            Subset::Evaluation => Part::Test,
            Subset::Train if f.sequence == VAL_SEQUENCE => Part::Val,
            Subset::Train => Part::Train,
        };
        let data = out.parts.get_mut(&part).expect("every part is present");
        data.images.push(f.rgb.to_string_lossy().into_owned());
        data.points3d.extend(p3.iter().flatten());
        data.points2d.extend(p2.iter().flatten());
        data.wrist_only.push(wrist_only);
        data.single &= single;
        data.single_2d &= single_2d;
    }
    Ok(out)
}

impl Ho3dPrepared {
    /// Frames kept.
    pub fn frames(&self) -> usize {
        self.parts.values().map(|p| p.images.len()).sum()
    }

    /// Writes `images-`, `points2d-`, `points3d-` and `wrist_only-{part}.npy`.
    pub fn write_npy(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        for (part, d) in &self.parts {
            written.extend(write_split(
                dir,
                part.name(),
                &d.images,
                &d.points2d,
                &d.points3d,
                [d.single_2d, d.single],
            )?);
            let path = dir.join(format!("wrist_only-{}.npy", part.name()));
            write_atomic(&path, &bool_array_bytes(&d.wrist_only))?;
            written.push(path);
        }
        Ok(written)
    }
}
