//! The fields HOPE reads from an ObMan meta pickle, and where its ShapeNet model is.

use std::path::{Path, PathBuf};

use hope_geom::skeleton::NUM_HAND_JOINTS;

use super::{SHAPENET_MARKER, SHAPENET_MODEL_FILE};
use crate::pickle::Value;

/// The fields HOPE needs from a meta dict.
#[derive(Debug, Clone, PartialEq)]
pub struct Meta {
    /// `coords_3d`, metres, world frame, HOPE order.
    pub joints: [[f64; 3]; NUM_HAND_JOINTS],
    /// `coords_2d`, px (used as a check of the projection).
    pub joints_2d: Option<[[f64; 2]; NUM_HAND_JOINTS]>,
    /// `affine_transform`, row-major 4×4.
    pub affine: [f64; 16],
    /// `obj_path` as stored.
    pub obj_path: String,
    /// `class_id` (ShapeNet synset), if present.
    pub class_id: Option<String>,
    /// `sample_id` (ShapeNet model id), if present.
    pub sample_id: Option<String>,
}

fn array(v: &Value, key: &str, shape: &[usize]) -> std::result::Result<Vec<f64>, String> {
    let a = v.get(key).ok_or_else(|| format!("no '{key}'"))?;
    let a = a
        .as_array()
        .ok_or_else(|| format!("'{key}': expected an array, got {}", a.type_name()))?;
    if a.shape != shape {
        return Err(format!(
            "'{key}': expected shape {shape:?}, got {:?}",
            a.shape
        ));
    }
    let values = a.to_f64_c_order();
    if values.iter().any(|x| !x.is_finite()) {
        return Err(format!("'{key}': non-finite values"));
    }
    Ok(values)
}

impl Meta {
    /// Reads the fields from a decoded meta dict.
    pub fn from_value(v: &Value) -> std::result::Result<Self, String> {
        let j = array(v, "coords_3d", &[21, 3])?;
        let joints_2d = array(v, "coords_2d", &[21, 2])
            .ok()
            .map(|c| std::array::from_fn(|k| [c[2 * k], c[2 * k + 1]]));
        let m = array(v, "affine_transform", &[4, 4])?;
        let obj_path = v
            .get("obj_path")
            .and_then(Value::as_text)
            .ok_or("no 'obj_path' text")?;
        let text = |k: &str| v.get(k).and_then(Value::as_text);
        Ok(Meta {
            joints: std::array::from_fn(|k| [j[3 * k], j[3 * k + 1], j[3 * k + 2]]),
            joints_2d,
            affine: m.try_into().expect("16 values"),
            obj_path,
            class_id: text("class_id"),
            sample_id: text("sample_id"),
        })
    }

    /// The local file of the frame's model: `obj_path` rewritten after `ShapeNetCore.v2/`
    /// ([`local_model_path`]), else `<shapenet>/<class_id>/<sample_id>/models/model_normalized.obj`
    /// (what ObMan's own loader builds); an error says what the meta lacks.
    pub fn model_path(&self, shapenet_root: &Path) -> std::result::Result<PathBuf, String> {
        if let Some(p) = local_model_path(&self.obj_path, shapenet_root) {
            return Ok(p);
        }
        match (&self.class_id, &self.sample_id) {
            (Some(class), Some(sample)) => Ok(shapenet_root
                .join(class)
                .join(sample)
                .join(SHAPENET_MODEL_FILE)),
            _ => Err(format!(
                "obj_path '{}' has no {SHAPENET_MARKER} and the meta has no class_id and sample_id to build the path from",
                self.obj_path
            )),
        }
    }
}

/// The local path of a model: `obj_path` with everything up to `ShapeNetCore.v2/` replaced by
/// `shapenet_root/`.
pub fn local_model_path(obj_path: &str, shapenet_root: &Path) -> Option<PathBuf> {
    let at = obj_path.find(SHAPENET_MARKER)? + SHAPENET_MARKER.len();
    Some(shapenet_root.join(&obj_path[at..]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pickle;

    #[test]
    fn prefix_rewrite() {
        let p = local_model_path(
            "/sequoia/data2/ShapeNetCore.v2/02876657/abc/models/model_normalized.obj",
            Path::new("/data/sn"),
        );
        assert_eq!(
            p.unwrap(),
            Path::new("/data/sn/02876657/abc/models/model_normalized.obj")
        );
        assert!(local_model_path("/elsewhere/model.obj", Path::new("/x")).is_none());
    }

    #[test]
    fn a_model_path_without_the_shapenet_segment_falls_back_to_the_ids() {
        let mut meta = Meta {
            joints: [[0.0; 3]; NUM_HAND_JOINTS],
            joints_2d: None,
            affine: [0.0; 16],
            obj_path: "/cluster/models/02876657/abc/model.obj".into(),
            class_id: Some("02876657".into()),
            sample_id: Some("abc".into()),
        };
        assert_eq!(
            meta.model_path(Path::new("/sn")).unwrap(),
            Path::new("/sn/02876657/abc/models/model_normalized.obj")
        );
        meta.obj_path = format!("/x/{SHAPENET_MARKER}02876657/def/models/model_normalized.obj");
        assert!(meta
            .model_path(Path::new("/sn"))
            .unwrap()
            .ends_with("def/models/model_normalized.obj"));
        meta.obj_path = "/elsewhere.obj".into();
        meta.sample_id = None;
        let why = meta.model_path(Path::new("/sn")).unwrap_err();
        assert!(
            why.contains("class_id") && why.contains("/elsewhere.obj"),
            "{why}"
        );
    }

    #[test]
    fn reads_a_numpy_written_meta() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/pickle/obman_meta_np1_p3.pkl");
        let meta = Meta::from_value(&pickle::load(&path).unwrap()).unwrap();
        assert!(meta.obj_path.contains(SHAPENET_MARKER));
        assert!(meta.joints_2d.is_some());
        assert!(meta.joints.iter().flatten().all(|v| v.is_finite()));
    }
}
