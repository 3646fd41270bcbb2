//! Synthetic ObMan trees (metas as numpy pickles, a ShapeNet-like model, optional renders),
//! for tests and the demo.

use std::path::{Path, PathBuf};

use hope_geom::camera::OBMAN_INTRINSICS;
use hope_geom::nalgebra::Point3;
use hope_geom::skeleton::NUM_HAND_JOINTS;

use super::{OBMAN_IMAGE_SIZE, SHAPENET_MARKER};
use crate::error::{DataError, Result};
use crate::part::Part;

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
    let mut rng = crate::rng::SynthRng::new(seed, &[0x004f_424d_414e]);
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

/// Options of [`write_tree`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SynthConfig {
    /// Where to write the ShapeNet root the metas' `obj_path`s point into.
    pub shapenet: PathBuf,
    /// Metas per part (sparse ids).
    pub frames: usize,
    /// One frame points at a model that is not there, and one at a path without
    /// `ShapeNetCore.v2/` (found through its `class_id` / `sample_id`).
    pub quirks: bool,
    /// Each frame's `rgb/<id>.jpg` is rendered (the hand holding the model, 256×256); else no
    /// image is written.
    pub render: bool,
}

impl SynthConfig {
    /// A few frames per part, no quirks, no images, the models in `shapenet`.
    pub fn tiny(shapenet: impl Into<PathBuf>) -> Self {
        SynthConfig {
            shapenet: shapenet.into(),
            frames: 5,
            quirks: false,
            render: false,
        }
    }
}

/// What [`write_tree`] wrote.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SynthReport {
    /// Meta files (frames) in all parts.
    pub frames: usize,
}

/// Writes a synthetic ObMan tree into `root` and its ShapeNet root into `config.shapenet`: one
/// bottle-like model, `config.frames` metas per part.
///
/// Over 100 lines: each frame's meta dict is built field by field, beside its render.
pub fn write_tree(root: &Path, config: &SynthConfig) -> Result<SynthReport> {
    let SynthConfig {
        shapenet,
        frames,
        quirks: missing_model,
        render,
    } = config;
    let (frames, missing_model, render) = (*frames, *missing_model, *render);
    use crate::pickle::{to_pickle, Dtype, NdArray, Value};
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
    Ok(SynthReport { frames: written })
}
