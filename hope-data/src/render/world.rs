//! The look of the rendered world: per-subject skin and sleeve, per-sequence background, light
//! and camera artefacts, per-object colours; and the [`Scene`] of one frame from a grasp.

use hope_geom::{Mesh, RigidTransform};

use crate::render::background::Background;
use crate::render::grasp::HandJoints;
use crate::render::hand::hand_meshes;
use crate::render::label::{label_color, split_label_faces};
use crate::render::mesh::TriMesh;
use crate::render::raster::Shading;
use crate::render::scene::Scene;
use crate::rng::SynthRng;

/// Skin tones (RGB in [0, 1]), light to dark; a subject gets one, varied a little.
pub const SKIN_TONES: [[f32; 3]; 6] = [
    [0.96, 0.80, 0.69],
    [0.90, 0.72, 0.60],
    [0.80, 0.60, 0.47],
    [0.68, 0.49, 0.36],
    [0.55, 0.38, 0.27],
    [0.40, 0.27, 0.19],
];

/// How a subject looks: skin, sleeve, hand thickness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectLook {
    /// Skin albedo.
    pub skin: [f32; 3],
    /// Sleeve albedo (the forearm).
    pub sleeve: [f32; 3],
    /// Thickness of fingers and palm relative to the default.
    pub thickness: f32,
}

impl SubjectLook {
    /// The look of subject `subject` (1-based) in the world of `seed`.
    pub fn of_subject(subject: u32, seed: u64) -> Self {
        let mut rng = SynthRng::new(seed, &[0x5355_424a, u64::from(subject)]);
        let tone = SKIN_TONES[(subject.max(1) as usize - 1) % SKIN_TONES.len()];
        let jitter = rng.range(-0.04, 0.04) as f32;
        SubjectLook {
            skin: tone.map(|c| (c + jitter).clamp(0.0, 1.0)),
            sleeve: [0; 3].map(|_| rng.range(0.05, 0.9) as f32),
            thickness: rng.range(0.9, 1.1) as f32,
        }
    }
}

/// What stays the same through a sequence: background, light, camera artefacts.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceLook {
    /// The background texture.
    pub background: Background,
    /// Unit direction towards the light (camera frame).
    pub light: [f32; 3],
    /// Ambient share.
    pub ambient: f32,
    /// Blur the frames.
    pub blur: bool,
    /// Sensor noise (8-bit levels).
    pub noise: f32,
}

impl SequenceLook {
    /// A random look for frames of `size`; the light comes from the camera's side of the scene.
    pub fn sample(rng: &mut SynthRng, size: (u32, u32)) -> Self {
        let light = [
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 0.6),
            -rng.range(0.3, 1.0),
        ];
        let n = light.iter().map(|v| v * v).sum::<f64>().sqrt();
        SequenceLook {
            background: Background::random(rng, size.0, size.1),
            light: light.map(|v| (v / n) as f32),
            ambient: rng.range(0.25, 0.5) as f32,
            blur: rng.uniform() < 0.3,
            noise: if rng.uniform() < 0.5 {
                rng.range(1.0, 6.0) as f32
            } else {
                0.0
            },
        }
    }
}

/// The albedo of a dataset object, from its name (the same on every frame).
pub fn object_color(name: &str) -> [f32; 3] {
    match name {
        "juice_bottle" => [0.95, 0.55, 0.1],
        "milk" => [0.92, 0.92, 0.95],
        "liquid_soap" => [0.85, 0.3, 0.6],
        "salt" => [0.25, 0.45, 0.85],
        _ => {
            let h = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x1b3)
            });
            let mut rng = SynthRng::new(h, &[]);
            [0; 3].map(|_| rng.range(0.1, 0.95) as f32)
        }
    }
}

/// An object to draw: its model (metres, as stored), model (mm) → camera pose, albedo (its
/// label, on one side, gets [`label_color`]; see [`crate::render::label`]).
#[derive(Debug, Clone, Copy)]
pub struct PosedObject<'a> {
    /// The model as stored (metres).
    pub model_m: &'a Mesh,
    /// Model (mm) → camera (mm).
    pub to_camera: &'a RigidTransform,
    /// Albedo.
    pub color: [f32; 3],
}

/// The scene of one frame: the hand of `joints` (camera frame, mm) holding `object`.
pub fn frame_scene(
    subject: &SubjectLook,
    sequence: &SequenceLook,
    joints: &HandJoints,
    object: Option<PosedObject<'_>>,
    noise_seed: u64,
) -> Scene {
    let shading = |color: [f32; 3]| Shading {
        color,
        light: sequence.light,
        ambient: sequence.ambient,
    };
    let (hand, forearm) = hand_meshes(joints, subject.thickness);
    let mut meshes = vec![
        (hand, shading(subject.skin)),
        (forearm, shading(subject.sleeve)),
    ];
    if let Some(o) = object {
        let vertices = o
            .model_m
            .vertices
            .iter()
            .map(|v| {
                let p = o.to_camera.apply(&(v * 1000.0));
                [p.x as f32, p.y as f32, p.z as f32]
            })
            .collect();
        let (body, label) = split_label_faces(o.model_m);
        let label = TriMesh {
            vertices: Vec::clone(&vertices),
            faces: label,
        };
        meshes.push((
            TriMesh {
                vertices,
                faces: body,
            },
            shading(o.color),
        ));
        meshes.push((label, shading(label_color(o.color))));
    }
    Scene {
        background: sequence.background.clone(),
        meshes,
        blur: sequence.blur,
        noise: sequence.noise,
        noise_seed,
    }
}
