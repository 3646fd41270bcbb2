//! HO-3D's per-frame `meta/NNNN.pkl`: a dict of numpy arrays, any of which may be `None`.
//! Units metres, OpenGL camera frame (y up, objects at z < 0).

use crate::pickle::{NdArray, Value};

/// A numeric field: values in C order and whether the file stored them as float32.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Values, C order.
    pub values: Vec<f64>,
    /// Shape as stored.
    pub shape: Vec<usize>,
    /// Stored as float32 (or another 4-byte-or-smaller type) rather than float64.
    pub single: bool,
}

/// The hand joints of a frame.
#[derive(Debug, Clone, PartialEq)]
pub enum HandJoints {
    /// Training frames: 21 joints, HO-3D native order.
    Full(Field),
    /// Evaluation frames: the wrist only, shape (3,).
    WristOnly(Field),
}

/// The fields HOPE needs, each `None` when absent or `None` in the file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Meta {
    /// `camMat` (3, 3).
    pub cam_mat: Option<Field>,
    /// `handJoints3D` (21, 3) or (3,).
    pub hand_joints: Option<HandJoints>,
    /// `objCorners3D` (8, 3).
    pub obj_corners: Option<Field>,
    /// `objCorners3DRest` (8, 3).
    pub obj_corners_rest: Option<Field>,
    /// `objRot`, axis-angle (3,) or (3, 1).
    pub obj_rot: Option<Field>,
    /// `objTrans` (3,).
    pub obj_trans: Option<Field>,
    /// `objName`, e.g. `011_banana`.
    pub obj_name: Option<String>,
    /// Keys whose value is `None` in the file (frames without annotation).
    pub none_keys: Vec<String>,
}

/// Why a meta dict does not fit.
pub type MetaError = String;

fn field(v: &Value, key: &str, shapes: &[&[usize]]) -> Result<Option<Field>, MetaError> {
    match v.get(key) {
        None | Some(Value::None) => Ok(None),
        Some(Value::Array(a)) => {
            if !shapes.contains(&a.shape.as_slice()) {
                return Err(format!(
                    "'{key}': expected shape {}, got {:?}",
                    shapes
                        .iter()
                        .map(|s| format!("{s:?}"))
                        .collect::<Vec<_>>()
                        .join(" or "),
                    a.shape
                ));
            }
            Ok(Some(to_field(a, key)?))
        }
        Some(other) => Err(format!(
            "'{key}': expected an array, got {}",
            other.type_name()
        )),
    }
}

fn to_field(a: &NdArray, key: &str) -> Result<Field, MetaError> {
    if !matches!(a.dtype.kind, 'f' | 'i' | 'u') {
        return Err(format!("'{key}': expected numbers, got dtype {}", a.dtype));
    }
    let values = a.to_f64_c_order();
    if let Some(i) = values.iter().position(|x| !x.is_finite()) {
        return Err(format!("'{key}': value {i} is not finite"));
    }
    Ok(Field {
        values,
        shape: a.shape.clone(),
        single: a.dtype.size <= 4,
    })
}

impl Meta {
    /// Reads the fields from a decoded meta dict.
    pub fn from_value(v: &Value) -> Result<Meta, MetaError> {
        let Value::Dict(items) = v else {
            return Err(format!("expected a dict, got {}", v.type_name()));
        };
        let none_keys = items
            .iter()
            .filter(|(_, x)| x.is_none())
            .filter_map(|(k, _)| k.as_text())
            .collect();
        let hand_joints = match field(v, "handJoints3D", &[&[21, 3], &[3]])? {
            None => None,
            Some(f) if f.shape == [3] => Some(HandJoints::WristOnly(f)),
            Some(f) => Some(HandJoints::Full(f)),
        };
        let obj_name = match v.get("objName") {
            None | Some(Value::None) => None,
            Some(x) => Some(
                x.as_text()
                    .ok_or_else(|| format!("'objName': expected text, got {}", x.type_name()))?,
            ),
        };
        Ok(Meta {
            cam_mat: field(v, "camMat", &[&[3, 3]])?,
            hand_joints,
            obj_corners: field(v, "objCorners3D", &[&[8, 3]])?,
            obj_corners_rest: field(v, "objCorners3DRest", &[&[8, 3]])?,
            obj_rot: field(v, "objRot", &[&[3], &[3, 1], &[1, 3]])?,
            obj_trans: field(v, "objTrans", &[&[3]])?,
            obj_name,
            none_keys,
        })
    }
}
