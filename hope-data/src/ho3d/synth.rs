//! Writes synthetic HO-3D-format trees (meta pickles by [`crate::pickle::to_pickle`]), for
//! tests and the demo.

use std::path::Path;

use hope_geom::nalgebra::{Rotation3, Vector3};
use hope_geom::skeleton::{HO3D_TO_HOPE, NUM_HAND_JOINTS};

use super::{EVAL_DIR, TRAIN_DIR};
use crate::error::{DataError, Result};
use crate::fpha::synth::synthetic_hand_camera_mm;
use crate::pickle::{to_pickle, Dtype, NdArray, Value};
use crate::render::{
    frame_scene, object_color, PosedObject, RenderCamera, SequenceLook, SubjectLook,
};
use crate::rng::SynthRng;

/// What tree to write.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    /// Training sequences (include `MC6` for a validation split).
    pub train: Vec<String>,
    /// Evaluation sequences.
    pub evaluation: Vec<String>,
    /// Frames per sequence.
    pub frames: u32,
    /// Write `train.txt` / `evaluation.txt`.
    pub lists: bool,
    /// A frame with `None` annotations, an `objRot` of shape (3,), float64 joints in one frame.
    pub quirks: bool,
    /// Render every `rgb/*.png` (the hand and the object's box model through `camMat`, 640×480)
    /// instead of writing empty files.
    pub render: bool,
}

/// HO-3D's image size (px).
pub const HO3D_IMAGE_SIZE: (u32, u32) = (640, 480);

impl SynthConfig {
    /// Two training sequences (one is MC6), one evaluation sequence, 5 frames each, quirks on.
    pub fn tiny() -> Self {
        SynthConfig {
            train: vec!["ABF10".into(), "MC6".into()],
            evaluation: vec!["SM1".into()],
            frames: 5,
            lists: true,
            quirks: true,
            render: false,
        }
    }
}

fn array(code: &str, shape: &[usize], values: &[f64]) -> Value {
    let dtype = Dtype::parse(code).expect("valid dtype");
    let data = match dtype.size {
        4 => values
            .iter()
            .flat_map(|v| (*v as f32).to_le_bytes())
            .collect(),
        _ => values.iter().flat_map(|v| v.to_le_bytes()).collect(),
    };
    Value::Array(NdArray {
        dtype,
        shape: shape.to_vec(),
        fortran: false,
        data,
    })
}

fn key(k: &str, v: Value) -> (Value, Value) {
    (Value::Str(k.into()), v)
}

/// What a frame shows, in the OpenGL camera frame (metres): the hand in HO-3D's native order and
/// the object's pose.
struct FrameGeometry {
    joints: [[f64; 3]; NUM_HAND_JOINTS],
    rotation: Rotation3<f64>,
    translation: Vector3<f64>,
}

/// The camera matrix written into every meta.
const CAM_MAT: [f64; 9] = [617.343, 0.0, 312.42, 0.0, 617.343, 241.42, 0.0, 0.0, 1.0];

/// One frame's meta dict (metres, OpenGL frame) and what it shows.
fn meta(t: f64, phase: f64, evaluation: bool, quirk: Option<u32>) -> (Value, FrameGeometry) {
    // The hand in OpenCV mm → OpenGL metres, native HO-3D order.
    let hope = synthetic_hand_camera_mm(2, t, phase)
        .map(|p| [p[0] / 1000.0 + 0.0, -p[1] / 1000.0, -p[2] / 1000.0 - 0.15]);
    let mut native = [[0.0; 3]; NUM_HAND_JOINTS];
    for (k, &n) in HO3D_TO_HOPE.iter().enumerate() {
        native[n] = hope[k];
    }
    let rot = Vector3::new(0.4 + 0.3 * (t + phase).sin(), -1.1, 0.2 * t);
    let trans = Vector3::new(hope[0][0] + 0.04, hope[0][1] + 0.05, hope[0][2] - 0.03);
    let rest: Vec<[f64; 3]> = (0..8).map(rest_corner).collect();
    let r = Rotation3::new(rot);
    let corners: Vec<f64> = rest
        .iter()
        .flat_map(|p| {
            let q = r * Vector3::from(*p) + trans;
            [q.x, q.y, q.z]
        })
        .collect();
    let hand = if evaluation {
        array("f4", &[3], &native[0])
    } else if quirk == Some(2) {
        array("f8", &[21, 3], native.as_flattened())
    } else {
        array("f4", &[21, 3], native.as_flattened())
    };
    let obj_rot = if quirk == Some(1) {
        array("f4", &[3], rot.as_slice())
    } else {
        array("f8", &[3, 1], rot.as_slice())
    };
    let mut items = vec![
        key("camMat", array("f8", &[3, 3], &CAM_MAT)),
        key("handJoints3D", hand),
        key("handPose", array("f4", &[48], &[0.0; 48])),
        key("handTrans", array("f4", &[3], &native[0])),
        key("handBeta", array("f4", &[10], &[0.0; 10])),
        key("objRot", obj_rot),
        key("objTrans", array("f8", &[3], trans.as_slice())),
        key(
            "objCorners3DRest",
            array("f4", &[8, 3], rest.as_flattened()),
        ),
        key("objCorners3D", array("f4", &[8, 3], &corners)),
        key("objName", Value::Str("011_banana".into())),
        key("objLabel", Value::Int(10)),
        key("camIDList", Value::List(vec![Value::Str("0".into())])),
        key(
            "handBoundingBox",
            if evaluation {
                array("f8", &[4], &[200.0, 120.0, 380.0, 300.0])
            } else {
                Value::None
            },
        ),
    ];
    if quirk == Some(3) {
        // A frame without annotation: every label None.
        for (k, v) in items.iter_mut() {
            if k.as_text().is_some_and(|k| k != "camMat" && k != "objName") {
                *v = Value::None;
            }
        }
    }
    let geometry = FrameGeometry {
        joints: native,
        rotation: r,
        translation: trans,
    };
    (Value::Dict(items), geometry)
}

/// Half extents (m) of the synthetic object's box along its model axes.
const BOX_HALF_EXTENTS_M: [f64; 3] = [0.03, 0.05, 0.09];

/// The box's faces as quads of corner indices (outward winding), corner `i` as [`rest_corner`].
const BOX_QUADS: [[u32; 4]; 6] = [
    [0, 1, 3, 2],
    [4, 6, 7, 5],
    [0, 4, 5, 1],
    [2, 3, 7, 6],
    [0, 2, 6, 4],
    [1, 5, 7, 3],
];

/// Rest corner `i` (model frame, m): bit 2 of `i` picks +x, bit 1 +y, bit 0 +z.
fn rest_corner(i: usize) -> [f64; 3] {
    let [x, y, z] = BOX_HALF_EXTENTS_M;
    let c = |bit: usize, h: f64| if i & bit != 0 { h } else { -h };
    [c(4, x), c(2, y), c(1, z)]
}

/// The object's model: a box whose axis-aligned corners are the rest corners (metres).
fn box_model() -> hope_geom::Mesh {
    let vertices = (0..8)
        .map(|i| hope_geom::nalgebra::Point3::from(rest_corner(i)))
        .collect();
    let faces = BOX_QUADS
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    hope_geom::Mesh::new(vertices, faces).expect("a valid box")
}

/// Renders one frame as PNG: the meta's hand and box through `camMat` (OpenGL → OpenCV).
fn render_png(
    g: &FrameGeometry,
    subject: &SubjectLook,
    look: &SequenceLook,
    model: &hope_geom::Mesh,
    noise_seed: u64,
) -> Result<Vec<u8>> {
    let flip = |p: [f64; 3]| [p[0] * 1000.0, -p[1] * 1000.0, -p[2] * 1000.0];
    let mut hope = [[0.0; 3]; NUM_HAND_JOINTS];
    for (k, &n) in HO3D_TO_HOPE.iter().enumerate() {
        hope[k] = flip(g.joints[n]);
    }
    // Model (mm) → OpenCV camera (mm): F·(R·v/1000 + t)·1000 with F = diag(1, −1, −1).
    let f = hope_geom::nalgebra::Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    let to_camera =
        hope_geom::RigidTransform::from_rt(f * g.rotation.matrix(), f * g.translation * 1000.0)
            .map_err(|e| DataError::invalid("synthetic HO-3D frame", e.to_string()))?;
    let intrinsics = hope_geom::PinholeIntrinsics {
        fx: CAM_MAT[0],
        fy: CAM_MAT[4],
        cx: CAM_MAT[2],
        cy: CAM_MAT[5],
    };
    let camera = RenderCamera::scaled(&intrinsics, HO3D_IMAGE_SIZE, HO3D_IMAGE_SIZE);
    let object = PosedObject {
        model_m: model,
        to_camera: &to_camera,
        color: object_color("011_banana"),
    };
    let canvas = frame_scene(subject, look, &hope, Some(object), noise_seed).render(&camera);
    let img = image::RgbImage::from_raw(canvas.width, canvas.height, canvas.rgb)
        .expect("a canvas holds width × height pixels");
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| DataError::invalid("synthetic HO-3D frame", format!("PNG encoding: {e}")))?;
    Ok(png)
}

/// What was written.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SynthReport {
    /// Training frames.
    pub train_frames: usize,
    /// Evaluation frames.
    pub evaluation_frames: usize,
    /// Frames written with `None` annotations.
    pub frames_without_annotation: usize,
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(DataError::io(parent))?;
    }
    std::fs::write(path, bytes).map_err(DataError::io(path))
}

/// Writes the tree under `root`.
pub fn write_tree(root: &Path, config: &SynthConfig) -> Result<SynthReport> {
    let mut report = SynthReport::default();
    let model = box_model();
    for (dir, seqs, evaluation) in [
        (TRAIN_DIR, &config.train, false),
        (EVAL_DIR, &config.evaluation, true),
    ] {
        let mut list = String::new();
        for (s, seq) in seqs.iter().enumerate() {
            // A sequence keeps its subject, background and light.
            let looks = config.render.then(|| {
                let mut rng = SynthRng::new(7, &[u64::from(evaluation), s as u64]);
                (
                    SubjectLook::of_subject(s as u32 + 1, 7),
                    SequenceLook::sample(&mut rng, HO3D_IMAGE_SIZE),
                )
            });
            for f in 0..config.frames {
                let name = format!("{f:04}");
                let quirk = (config.quirks && s == 0 && !evaluation)
                    .then_some(f)
                    .filter(|&f| (1..=3).contains(&f));
                let (m, geometry) = meta(f as f64 * 0.1, s as f64, evaluation, quirk);
                write(
                    &root
                        .join(dir)
                        .join(seq)
                        .join("meta")
                        .join(format!("{name}.pkl")),
                    &to_pickle(&m),
                )?;
                let png = match &looks {
                    Some((subject, look)) => {
                        render_png(&geometry, subject, look, &model, u64::from(f))?
                    }
                    None => Vec::new(),
                };
                write(
                    &root
                        .join(dir)
                        .join(seq)
                        .join("rgb")
                        .join(format!("{name}.png")),
                    &png,
                )?;
                list += &format!("{seq}/{name}\n");
                if evaluation {
                    report.evaluation_frames += 1
                } else {
                    report.train_frames += 1
                }
                report.frames_without_annotation += usize::from(quirk == Some(3));
            }
        }
        if config.lists {
            write(&root.join(format!("{dir}.txt")), list.as_bytes())?;
        }
    }
    // The object's model (HO-3D ships YCB's): a box whose axis-aligned corners are the rest corners.
    let mut obj = String::from("# synthetic YCB-style model written by hope-data\no banana\n");
    for [x, y, z] in (0..8).map(rest_corner) {
        obj += &format!("v {x} {y} {z}\n");
    }
    for q in BOX_QUADS {
        obj += &format!("f {} {} {} {}\n", q[0] + 1, q[1] + 1, q[2] + 1, q[3] + 1);
    }
    write(
        &root.join("models/011_banana/textured_simple.obj"),
        obj.as_bytes(),
    )?;
    Ok(report)
}
