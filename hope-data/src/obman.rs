//! ObMan (Hasson et al., CVPR 2019), the synthetic set HOPE-Net pre-trains on:
//! `obman/{train,val,test}/{rgb,meta}/%08d.{jpg,pkl}` with sparse ids, meta pickles (protocol 3)
//! holding `coords_3d` (21×3, metres, world, HOPE order already), `affine_transform` (model →
//! world, scale included) and `obj_path` (an absolute ShapeNet path on the authors' cluster).
//!
//! Per frame: the 21 joints and the 8 corners of the object model's box (computed once per model
//! in its rest frame, [`ObbMethod`]) mapped through `affine_transform`, then into the camera
//! (`diag(1, −1, −1)`) and projected with the fixed K. The model comes from a local ShapeNet root:
//! the `obj_path` prefix up to `ShapeNetCore.v2/` is replaced. A missing model is reported per
//! frame and skipped (an error with `strict`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hope_geom::camera::OBMAN_INTRINSICS;
use hope_geom::mesh::{load_obj, ObjObjects};
use hope_geom::nalgebra::Point3;
use hope_geom::skeleton::{NUM_HAND_JOINTS, NUM_NODES};
use hope_geom::ObbMethod;

use crate::error::{DataError, Result};
use crate::fpha::split::Part;
use crate::fpha::Skipped;
use crate::npy::write_split;
use crate::pickle::{self, Value};

/// The folder of the ShapeNet release inside `obj_path`.
pub const SHAPENET_MARKER: &str = "ShapeNetCore.v2/";

/// One frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObmanFrame {
    /// train, val or test.
    pub part: Part,
    /// The id (file stem, e.g. `00000012`).
    pub id: String,
    /// RGB image path (`rgb/<id>.jpg`).
    pub rgb: PathBuf,
    /// Meta pickle.
    pub meta: PathBuf,
}

/// Lists `root/{train,val,test}/meta/*.pkl`, ids sorted.
pub fn index(root: &Path) -> Result<Vec<ObmanFrame>> {
    let mut frames = Vec::new();
    let mut found = false;
    for part in Part::ALL {
        let meta_dir = root.join(part.name()).join("meta");
        if !meta_dir.is_dir() {
            continue;
        }
        found = true;
        let mut ids: Vec<String> = std::fs::read_dir(&meta_dir)
            .map_err(DataError::io(&meta_dir))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "pkl"))
            .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
            .collect();
        ids.sort();
        for id in ids {
            frames.push(ObmanFrame {
                part,
                rgb: root.join(part.name()).join("rgb").join(format!("{id}.jpg")),
                meta: meta_dir.join(format!("{id}.pkl")),
                id,
            });
        }
    }
    if !found {
        return Err(DataError::invalid(
            root,
            "no ObMan split found (expected train/meta, val/meta or test/meta)",
        ));
    }
    Ok(frames)
}

/// The fields HOPE needs from a meta dict.
#[derive(Debug, Clone, PartialEq)]
pub struct ObmanMeta {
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

impl ObmanMeta {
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
        Ok(ObmanMeta {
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

/// A ShapeNet model's file inside its `<class_id>/<sample_id>/` folder.
pub const SHAPENET_MODEL_FILE: &str = "models/model_normalized.obj";

/// The local path of a model: `obj_path` with everything up to `ShapeNetCore.v2/` replaced by
/// `shapenet_root/`.
pub fn local_model_path(obj_path: &str, shapenet_root: &Path) -> Option<PathBuf> {
    let at = obj_path.find(SHAPENET_MARKER)? + SHAPENET_MARKER.len();
    Some(shapenet_root.join(&obj_path[at..]))
}

/// World → camera (`diag(1, −1, −1)`), then K.
fn to_camera_and_project(w: [f64; 3]) -> ([f64; 3], [f64; 2]) {
    let c = [w[0], -w[1], -w[2]];
    let k = OBMAN_INTRINSICS;
    (c, [k.fx * c[0] / c[2] + k.cx, k.fy * c[1] / c[2] + k.cy])
}

/// The 29 nodes of a frame from its meta and its model's corners (model frame).
pub fn annotate(
    meta: &ObmanMeta,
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

/// The arrays of one part and what was left out.
#[derive(Debug, Clone, Default)]
pub struct ObmanPrepared {
    /// Per part: images, points2d (N×29×2 px), points3d (N×29×3 m, camera frame).
    pub parts: BTreeMap<Part, (Vec<String>, Vec<f64>, Vec<f64>)>,
    /// Frames skipped, with reasons (missing model, unreadable meta).
    pub skipped: Vec<Skipped>,
    /// Largest |projected joints − coords_2d|, px.
    pub joints_2d_check_px: Option<f64>,
    /// Models used.
    pub models: BTreeMap<PathBuf, [Point3<f64>; 8]>,
}

/// Annotates every frame.
pub fn prepare(
    frames: &[ObmanFrame],
    shapenet: &Path,
    obb: ObbMethod,
    strict: bool,
) -> Result<ObmanPrepared> {
    let mut out = ObmanPrepared::default();
    for part in Part::ALL {
        out.parts.insert(part, Default::default());
    }
    for f in frames {
        let skip = |out: &mut ObmanPrepared, reason: String| -> Result<()> {
            if strict {
                return Err(DataError::invalid(&f.meta, format!("{reason} (--strict)")));
            }
            out.skipped.push(Skipped {
                image: f.rgb.clone(),
                reason,
            });
            Ok(())
        };
        let meta = match pickle::load(&f.meta)
            .and_then(|v| ObmanMeta::from_value(&v).map_err(|m| DataError::invalid(&f.meta, m)))
        {
            Ok(m) => m,
            Err(e) => {
                skip(&mut out, e.to_string())?;
                continue;
            }
        };
        let model = match meta.model_path(shapenet) {
            Ok(p) => p,
            Err(why) => {
                skip(&mut out, format!("{}: {why}", f.meta.display()))?;
                continue;
            }
        };
        if !out.models.contains_key(&model) {
            if !model.is_file() {
                skip(
                    &mut out,
                    format!("ShapeNet model {} not found", model.display()),
                )?;
                continue;
            }
            let mesh =
                load_obj(&model, ObjObjects::Merged, 1.0).map_err(|source| DataError::Geom {
                    path: model.clone(),
                    source,
                })?;
            let obb = obb
                .compute(&mesh.vertices)
                .map_err(|source| DataError::Geom {
                    path: model.clone(),
                    source,
                })?;
            out.models.insert(model.clone(), obb.corners());
        }
        let (p3, p2) = annotate(&meta, &out.models[&model]);
        if let Some(given) = meta.joints_2d {
            let d = (0..NUM_HAND_JOINTS)
                .map(|k| {
                    (p2[k][0] - given[k][0])
                        .abs()
                        .max((p2[k][1] - given[k][1]).abs())
                })
                .fold(0.0, f64::max);
            out.joints_2d_check_px = Some(out.joints_2d_check_px.map_or(d, |m: f64| m.max(d)));
        }
        let (images, points2d, points3d) = out.parts.get_mut(&f.part).expect("every part");
        images.push(f.rgb.to_string_lossy().into_owned());
        points3d.extend(p3.iter().flatten());
        points2d.extend(p2.iter().flatten());
    }
    Ok(out)
}

impl ObmanPrepared {
    /// Writes `images-`, `points2d-`, `points3d-{part}.npy`.
    pub fn write_npy(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        for (part, (images, p2, p3)) in &self.parts {
            written.extend(write_split(
                dir,
                part.name(),
                images,
                p2,
                p3,
                [false, false],
            )?);
        }
        Ok(written)
    }
}

/// ObMan's render size (px).
pub const OBMAN_IMAGE_SIZE: (u32, u32) = (256, 256);

/// Renders one ObMan frame as JPEG: the hand of `joints` (world, metres, HOPE order) holding
/// `model` mapped through `affine` (model → world, scale included), through ObMan's camera.
fn render_frame(
    joints: &[f64],
    affine: &[f64; 16],
    model: &hope_geom::Mesh,
    seed: u64,
) -> Result<Vec<u8>> {
    use crate::render::{
        encode_jpeg, frame_scene, object_color, PosedObject, RenderCamera, SequenceLook,
        SubjectLook,
    };
    // World → camera is diag(1, −1, −1); metres → mm for the hand.
    let hand: [[f64; 3]; NUM_HAND_JOINTS] = std::array::from_fn(|k| {
        let j = &joints[3 * k..3 * k + 3];
        [j[0] * 1000.0, -j[1] * 1000.0, -j[2] * 1000.0]
    });
    // The affine map is not rigid (it scales): the model is posed here, in metres.
    let posed = hope_geom::Mesh::new(
        model
            .vertices
            .iter()
            .map(|v| {
                let w: [f64; 3] = std::array::from_fn(|r| {
                    affine[4 * r] * v.x
                        + affine[4 * r + 1] * v.y
                        + affine[4 * r + 2] * v.z
                        + affine[4 * r + 3]
                });
                Point3::new(w[0], -w[1], -w[2])
            })
            .collect(),
        model.faces.clone(),
    )
    .map_err(|e| DataError::invalid("synthetic ObMan frame", e.to_string()))?;
    let mut rng = crate::synth_rng::SynthRng::new(seed, &[0x004f_424d_414e]);
    let look = SequenceLook::sample(&mut rng, OBMAN_IMAGE_SIZE);
    let camera = RenderCamera::scaled(&OBMAN_INTRINSICS, OBMAN_IMAGE_SIZE, OBMAN_IMAGE_SIZE);
    let identity = hope_geom::RigidTransform::identity();
    let object = PosedObject {
        model_m: &posed,
        to_camera: &identity,
        color: object_color("bottle"),
    };
    let scene = frame_scene(
        &SubjectLook::of_subject(3, seed),
        &look,
        &hand,
        Some(object),
        seed,
    );
    encode_jpeg(
        &scene.render(&camera),
        crate::fpha::synth::RENDER_JPEG_QUALITY,
    )
}

/// Writes a synthetic ObMan tree and ShapeNet root: `frames` metas per part (sparse ids), one
/// model per class; `missing_model` makes one frame point at a model that is not there (and
/// one at a path without `ShapeNetCore.v2/`, found through its ids); with
/// `render`, each frame's `rgb/<id>.jpg` is rendered (the hand holding the model, 256×256).
pub fn write_synthetic(
    root: &Path,
    shapenet: &Path,
    frames: usize,
    missing_model: bool,
    render: bool,
) -> Result<usize> {
    use crate::pickle::{to_pickle, Dtype, NdArray};
    let f4 = |shape: &[usize], v: &[f64]| {
        Value::Array(NdArray {
            dtype: Dtype::parse("f4").expect("f4"),
            shape: shape.to_vec(),
            fortran: false,
            data: v.iter().flat_map(|x| (*x as f32).to_le_bytes()).collect(),
        })
    };
    let model_rel = "02876657/abc123/models/model_normalized.obj";
    let model = shapenet.join(model_rel);
    if let Some(dir) = model.parent() {
        std::fs::create_dir_all(dir).map_err(DataError::io(dir))?;
    }
    // A small bottle-like OBJ (unit-ish size, as ShapeNet's normalised models).
    let mesh = crate::fpha::synth::bottle(0.15, 1.3, 0.6);
    let mut obj = String::from("# synthetic model written by hope-data\no bottle\n");
    for v in &mesh.vertices {
        obj += &format!("v {} {} {}\n", v.x, v.y, v.z);
    }
    for f in &mesh.faces {
        obj += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    std::fs::write(&model, obj).map_err(DataError::io(&model))?;
    let mut written = 0;
    for (p, part) in Part::ALL.iter().enumerate() {
        for i in 0..frames {
            let id = format!("{:08}", 7 * i + 3 * p); // sparse ids
            let t = i as f64 * 0.3 + p as f64;
            // World frame: the camera looks down −z; the hand about 0.5 m in front.
            let joints: Vec<f64> = crate::fpha::synth::synthetic_hand_camera_mm(3, t, 0.5)
                .iter()
                .flat_map(|j| {
                    [
                        j[0] / 1000.0 - 0.06,
                        -(j[1] / 1000.0 + 0.04),
                        -(j[2] / 1000.0 + 0.3),
                    ]
                })
                .collect();
            let s = 0.2;
            let (c, sn) = (t.cos(), t.sin());
            let affine = [
                s * c,
                -s * sn,
                0.0,
                0.02,
                s * sn,
                s * c,
                0.0,
                -0.01,
                0.0,
                0.0,
                s,
                -0.62,
                0.0,
                0.0,
                0.0,
                1.0,
            ];
            let path = if missing_model && p == 0 && i == 1 {
                "/sequoia/ShapeNetCore.v2/02876657/missing/models/model_normalized.obj".to_string()
            } else if missing_model && p == 1 && i == 0 {
                // No ShapeNetCore.v2/ segment: found through class_id and sample_id.
                "/cluster/objects/bottle.obj".to_string()
            } else {
                format!("/sequoia/data2/dataset/shapenet/{SHAPENET_MARKER}{model_rel}")
            };
            let meta = Value::Dict(vec![
                (Value::Str("coords_3d".into()), f4(&[21, 3], &joints)),
                (Value::Str("affine_transform".into()), f4(&[4, 4], &affine)),
                (Value::Str("obj_path".into()), Value::Str(path)),
                (Value::Str("side".into()), Value::Str("right".into())),
                (Value::Str("class_id".into()), Value::Str("02876657".into())),
                (Value::Str("sample_id".into()), Value::Str("abc123".into())),
            ]);
            let file = root
                .join(part.name())
                .join("meta")
                .join(format!("{id}.pkl"));
            if let Some(dir) = file.parent() {
                std::fs::create_dir_all(dir).map_err(DataError::io(dir))?;
            }
            std::fs::write(&file, to_pickle(&meta)).map_err(DataError::io(&file))?;
            if render {
                let jpeg = render_frame(&joints, &affine, &mesh, (7 * i + 3 * p) as u64)?;
                let rgb = root.join(part.name()).join("rgb").join(format!("{id}.jpg"));
                if let Some(dir) = rgb.parent() {
                    std::fs::create_dir_all(dir).map_err(DataError::io(dir))?;
                }
                std::fs::write(&rgb, jpeg).map_err(DataError::io(&rgb))?;
            }
            written += 1;
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let mut meta = ObmanMeta {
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
        let meta = ObmanMeta::from_value(&pickle::load(&path).unwrap()).unwrap();
        assert!(meta.obj_path.contains(SHAPENET_MARKER));
        assert!(meta.joints_2d.is_some());
        assert!(meta.joints.iter().flatten().all(|v| v.is_finite()));
    }

    #[test]
    fn synthetic_tree_end_to_end() {
        let dir = std::env::temp_dir().join(format!("hope-obman-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (root, shapenet) = (dir.join("obman"), dir.join("ShapeNetCore.v2"));
        let n = write_synthetic(&root, &shapenet, 4, true, false).unwrap();
        let frames = index(&root).unwrap();
        assert_eq!(frames.len(), n);
        assert_eq!(frames[1].id, "00000007");
        let p = prepare(&frames, &shapenet, ObbMethod::Pca, false).unwrap();
        assert_eq!(p.skipped.len(), 1);
        assert!(p.skipped[0].reason.contains("not found"), "{:?}", p.skipped);
        assert_eq!(p.parts[&Part::Train].0.len(), 3);
        // The val frame whose obj_path lacks ShapeNetCore.v2/ is found by class_id/sample_id.
        assert_eq!(p.parts[&Part::Val].0.len(), 4);
        assert_eq!(p.models.len(), 1);
        // Everything in front of the camera and inside the 256×256 render.
        for (_, (_, p2, p3)) in &p.parts {
            assert!(p3.chunks(3).all(|c| c[2] > 0.0));
            assert!(
                p2.chunks(2)
                    .all(|c| (0.0..256.0).contains(&c[0]) && (0.0..256.0).contains(&c[1])),
                "{p2:?}"
            );
        }
        assert!(prepare(&frames, &shapenet, ObbMethod::Pca, true).is_err());
        p.write_npy(&dir.join("out")).unwrap();
        assert_eq!(
            crate::HopeSplit::load(&dir.join("out"), "test")
                .unwrap()
                .len(),
            4
        );
    }
}
