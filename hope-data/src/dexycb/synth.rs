//! Synthetic DexYCB trees in the release's format, for tests, the demo and benchmarks: whole
//! subjects (100 sequence folders each, as the toolkit asserts), the eight cameras' intrinsics,
//! each subject's MANO calibration, the 21 YCB models (boxes in a turned model frame, so the
//! box methods differ), and per camera and frame a label archive (float32 arrays, a constant
//! `seg`, deflated as `np.savez_compressed`) and a colour JPEG (grey, or with `render` the hand
//! and the grasped object rendered by [`crate::render`] through that camera). Sequences `5g … 5g+4`
//! grasp object `g + 1`, as the release groups them. With `quirks`: frame 0 of every
//! subject's second sequence is unlabelled (`joint_3d` −1), sequences 7, 17, 27, … and 19, 39,
//! … (in s0's train and held-out parts) show a left hand, and one label archive is truncated.

use std::path::{Path, PathBuf};

use hope_geom::nalgebra::{Rotation3, Vector3};
use hope_geom::skeleton::NUM_HAND_JOINTS;
use rayon::prelude::*;

use super::label::{label_npz, Label};
use super::meta::{intrinsics_yaml, mano_yaml, meta_yaml, Intrinsics, SequenceMeta, Side};
use super::split::SEQUENCES_PER_GROUP;
use super::{
    color_file, intrinsics_file, label_file, mano_file, model_file, IMAGE_HEIGHT, IMAGE_WIDTH,
    META_FILE, SEQUENCES_PER_SUBJECT, SERIALS, SUBJECTS, YCB_CLASSES,
};
use crate::error::{DataError, Result};
use crate::npy::write_atomic;
use crate::rng::SynthRng;

/// The grey of the placeholder colour frames.
const GREY: u8 = 128;

/// What to write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SynthConfig {
    /// Subjects to write (indices into [`SUBJECTS`]); each gets all 100 sequences.
    pub subjects: Vec<usize>,
    /// Frames per sequence and camera.
    pub frames: u32,
    /// Add the quirks (an unlabelled frame per subject, left hands, a truncated archive).
    pub quirks: bool,
    /// Render each colour frame (640×480: the hand and the grasped object) instead of grey.
    pub render: bool,
    /// Seed of the poses.
    pub seed: u64,
}

impl SynthConfig {
    /// All ten subjects, one frame per camera and sequence (8000 frames).
    pub fn tiny() -> Self {
        Self {
            subjects: (0..SUBJECTS.len()).collect(),
            frames: 1,
            quirks: false,
            render: false,
            seed: 0,
        }
    }
}

/// What [`write_tree`] wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SynthReport {
    /// Sequence folders.
    pub sequences: usize,
    /// Label archives (frames × cameras).
    pub frames: usize,
    /// Unlabelled frames among them.
    pub unlabelled: usize,
    /// Sequences with a left hand.
    pub left_sequences: usize,
    /// The truncated archive (with `quirks`).
    pub truncated: Option<PathBuf>,
}

/// Camera `c`'s colour intrinsics.
pub fn camera(c: usize) -> Intrinsics {
    let c = c as f64;
    Intrinsics {
        fx: 610.0 + 3.0 * c,
        fy: 612.0 + 2.0 * c,
        ppx: 320.25 + 0.5 * c,
        ppy: 240.0 - 0.75 * c,
    }
}

/// The half extents (m) and model-frame turn of object `id`'s box.
fn object_shape(id: i64) -> ([f64; 3], Rotation3<f64>) {
    let k = id as f64;
    let half = [
        0.03 + 0.004 * k,
        0.02 + 0.003 * (k % 5.0),
        0.01 + 0.002 * (k % 7.0),
    ];
    let turn = Rotation3::from_euler_angles(0.3 + 0.05 * k, -0.2, 0.1 * k);
    (half, turn)
}

/// `textured_simple.obj` of object `id`: a box with its corners pulled about (up to 15 % of
/// each half extent, so that no two boxes of a method tie, as with real models), turned in its
/// model frame, with texture coordinates as the release's models have.
pub fn model_obj(id: i64) -> String {
    let (half, turn) = object_shape(id);
    let mut s = format!(
        "# synthetic {}\nmtllib textured_simple.obj.mtl\n",
        YCB_CLASSES[id as usize - 1]
    );
    let mut rng = SynthRng::new(id as u64, &[0x0b1]);
    for i in 0..8 {
        let sign = |b: usize| if i >> b & 1 == 1 { 1.0 } else { -1.0 };
        let mut jitter = || 1.0 + rng.range(-0.15, 0.15);
        let p = turn
            * Vector3::new(
                sign(0) * half[0] * jitter(),
                sign(1) * half[1] * jitter(),
                sign(2) * half[2] * jitter(),
            );
        s += &format!("v {:.6} {:.6} {:.6}\n", p.x, p.y, p.z);
    }
    for i in 0..8 {
        s += &format!("vt {} {}\n", (i % 4) as f64 / 4.0, (i / 4) as f64);
    }
    s += "usemtl material_0\n";
    // The six faces as corner bits (x = 1, y = 2, z = 4), two triangles each.
    const QUADS: [[usize; 4]; 6] = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    for q in QUADS {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            s += &format!("f {0}/{0} {1}/{1} {2}/{2}\n", t[0] + 1, t[1] + 1, t[2] + 1);
        }
    }
    s
}

/// The sequence folder name of position `i` of subject `subject`.
fn sequence_name(subject: usize, i: usize) -> String {
    let date = &SUBJECTS[subject][..8];
    format!("{date}_{:02}{:02}00", 10 + i / 60, i % 60)
}

/// The meta of position `i`.
fn sequence_meta(subject: usize, i: usize, frames: u32, quirks: bool) -> SequenceMeta {
    let grasped = (i / SEQUENCES_PER_GROUP) as i64 + 1;
    let others = [(grasped % 21) + 1, ((grasped + 6) % 21) + 1];
    let grasp = i % 3;
    let mut ids = vec![others[0], others[1]];
    ids.insert(grasp, grasped);
    SequenceMeta {
        num_frames: frames,
        ycb_ids: ids,
        ycb_grasp_ind: grasp,
        side: if quirks && (i % 10 == 7 || i % 20 == 19) {
            Side::Left
        } else {
            Side::Right
        },
        mano_calib: SUBJECTS[subject].to_string(),
    }
}

/// The label of frame `f` of camera `c` of a sequence (`unlabelled`: as the release marks a
/// frame without annotation).
fn frame_label(rng: &mut SynthRng, meta: &SequenceMeta, c: usize, unlabelled: bool) -> Label {
    let k = camera(c);
    let to_f32 = |v: f64| f64::from(v as f32);
    let pose_y = meta
        .ycb_ids
        .iter()
        .map(|_| {
            let r = Rotation3::from_euler_angles(
                rng.range(-3.0, 3.0),
                rng.range(-1.5, 1.5),
                rng.range(-3.0, 3.0),
            );
            let t = [
                rng.range(-0.1, 0.1),
                rng.range(-0.08, 0.08),
                rng.range(0.5, 0.8),
            ];
            let m = r.matrix();
            let mut p = [0.0; 12];
            for row in 0..3 {
                for col in 0..3 {
                    p[4 * row + col] = to_f32(m[(row, col)]);
                }
                p[4 * row + 3] = to_f32(t[row]);
            }
            p
        })
        .collect::<Vec<_>>();
    let mut label = Label {
        joint_3d: [[-1.0; 3]; NUM_HAND_JOINTS],
        joint_2d: [[-1.0; 2]; NUM_HAND_JOINTS],
        pose_y,
        pose_m: Some([0.0; 51]),
    };
    if unlabelled {
        return label;
    }
    let g = &label.pose_y[meta.ycb_grasp_ind];
    let wrist = [g[3] + 0.07, g[7] + rng.range(-0.02, 0.02), g[11] + 0.03];
    for j in 0..NUM_HAND_JOINTS {
        let (finger, bone) = if j == 0 {
            (0, 0)
        } else {
            ((j - 1) / 4, (j - 1) % 4 + 1)
        };
        let p = [
            wrist[0] - 0.02 * bone as f64,
            wrist[1] + 0.018 * (finger as f64 - 2.0) + 0.002 * rng.normal(),
            wrist[2] - 0.01 * bone as f64,
        ];
        label.joint_3d[j] = p.map(to_f32);
        label.joint_2d[j] = k.project(label.joint_3d[j]).map(to_f32);
    }
    label.pose_m = Some(std::array::from_fn(|i| to_f32(0.01 * (i as f64 - 25.0))));
    label
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, bytes).map_err(DataError::from)
}

/// The grey placeholder colour frame.
fn grey_jpeg() -> Result<Vec<u8>> {
    let rgb = vec![GREY; (IMAGE_WIDTH * IMAGE_HEIGHT * 3) as usize];
    let mut out = Vec::new();
    jpeg_encoder::Encoder::new(&mut out, 90)
        .encode(
            &rgb,
            IMAGE_WIDTH as u16,
            IMAGE_HEIGHT as u16,
            jpeg_encoder::ColorType::Rgb,
        )
        .map_err(|e| DataError::invalid("grey placeholder", e.to_string()))?;
    Ok(out)
}

/// Renders a labelled frame of camera `c` as JPEG: the label's hand and the grasped object's
/// model (`models`, by id) moved by its `pose_y`.
pub fn render_frame(
    label: &Label,
    meta: &SequenceMeta,
    c: usize,
    models: &std::collections::BTreeMap<i64, hope_geom::Mesh>,
    seed: u64,
) -> Result<Vec<u8>> {
    use crate::render::{
        encode_jpeg, frame_scene, object_color, PosedObject, RenderCamera, SequenceLook,
        SubjectLook,
    };
    let k = camera(c);
    let joints_mm = label.joint_3d.map(|p| p.map(|v| v * 1000.0));
    let pose = &label.pose_y[meta.ycb_grasp_ind];
    let r = hope_geom::nalgebra::Matrix3::from_fn(|i, j| pose[4 * i + j]);
    let t = Vector3::new(pose[3], pose[7], pose[11]) * 1000.0;
    let to_camera = hope_geom::RigidTransform::from_rt(r, t)
        .map_err(|e| DataError::invalid("synthetic DexYCB frame", e.to_string()))?;
    let id = meta.grasped_id();
    let object = PosedObject {
        model_m: &models[&id],
        to_camera: &to_camera,
        color: object_color(YCB_CLASSES[id as usize - 1]),
    };
    let intrinsics = hope_geom::PinholeIntrinsics {
        fx: k.fx,
        fy: k.fy,
        cx: k.ppx,
        cy: k.ppy,
    };
    let size = (IMAGE_WIDTH, IMAGE_HEIGHT);
    let camera = RenderCamera::scaled(&intrinsics, size, size);
    let mut rng = SynthRng::new(seed, &[0x7e4d]);
    let subject = SubjectLook::of_subject((seed % 10) as u32 + 1, seed);
    let look = SequenceLook::sample(&mut rng, size);
    encode_jpeg(
        &frame_scene(&subject, &look, &joints_mm, Some(object), seed).render(&camera),
        90,
    )
}

/// The models of [`model_obj`], parsed, by id.
fn models() -> Result<std::collections::BTreeMap<i64, hope_geom::Mesh>> {
    (1..=YCB_CLASSES.len() as i64)
        .map(|id| {
            hope_geom::mesh::parse_obj(&model_obj(id), hope_geom::mesh::ObjObjects::Merged, 1.0)
                .map(|m| (id, m))
                .map_err(|e| DataError::invalid("synthetic model", e))
        })
        .collect()
}

/// Writes one sequence folder; returns (frames, unlabelled).
fn write_sequence(
    root: &Path,
    config: &SynthConfig,
    subject: usize,
    i: usize,
    color: &[u8],
    models: &std::collections::BTreeMap<i64, hope_geom::Mesh>,
) -> Result<(usize, usize)> {
    let dir = root.join(SUBJECTS[subject]).join(sequence_name(subject, i));
    let meta = sequence_meta(subject, i, config.frames, config.quirks);
    write(&dir.join(META_FILE), meta_yaml(&meta, &SERIALS).as_bytes())?;
    let (mut frames, mut unlabelled) = (0, 0);
    for (c, serial) in SERIALS.iter().enumerate() {
        for f in 0..config.frames {
            let mut rng = SynthRng::new(
                config.seed,
                &[subject as u64, i as u64, c as u64, u64::from(f)],
            );
            let none = config.quirks && i == 1 && f == 0;
            let label = frame_label(&mut rng, &meta, c, none);
            let cam = dir.join(serial);
            write(&cam.join(label_file(f)), &label_npz(&label, 0))?;
            if config.render && !none {
                let seed = config.seed ^ (((subject * 100 + i) as u64) << 8) ^ c as u64;
                write(
                    &cam.join(color_file(f)),
                    &render_frame(&label, &meta, c, models, seed)?,
                )?;
            } else {
                write(&cam.join(color_file(f)), color)?;
            }
            frames += 1;
            unlabelled += usize::from(none);
        }
    }
    Ok((frames, unlabelled))
}

/// Writes a tree under `root`.
pub fn write_tree(root: &Path, config: &SynthConfig) -> Result<SynthReport> {
    for (c, serial) in SERIALS.iter().enumerate() {
        write(
            &root.join(intrinsics_file(serial)),
            intrinsics_yaml(&camera(c)).as_bytes(),
        )?;
    }
    for &s in &config.subjects {
        let betas: Vec<f64> = (0..10)
            .map(|b| f64::from((0.1 * (b as f64 - 4.5) + 0.01 * s as f64) as f32))
            .collect();
        write(
            &root.join(mano_file(SUBJECTS[s])),
            mano_yaml(&betas).as_bytes(),
        )?;
    }
    for id in 1..=YCB_CLASSES.len() as i64 {
        let path = root.join(model_file(id).expect("ids 1–21"));
        write(&path, model_obj(id).as_bytes())?;
    }
    let color = grey_jpeg()?;
    let models = models()?;
    let jobs: Vec<(usize, usize)> = config
        .subjects
        .iter()
        .flat_map(|&s| (0..SEQUENCES_PER_SUBJECT).map(move |i| (s, i)))
        .collect();
    let written: Vec<Result<(usize, usize)>> = jobs
        .par_iter()
        .map(|&(s, i)| write_sequence(root, config, s, i, &color, &models))
        .collect();
    let mut report = SynthReport {
        sequences: jobs.len(),
        ..SynthReport::default()
    };
    for w in written {
        let (frames, unlabelled) = w?;
        report.frames += frames;
        report.unlabelled += unlabelled;
    }
    report.left_sequences = jobs
        .iter()
        .filter(|&&(s, i)| sequence_meta(s, i, config.frames, config.quirks).side == Side::Left)
        .count();
    if let (true, Some(&s)) = (config.quirks, config.subjects.first()) {
        let last = config.frames.saturating_sub(1);
        let path = root
            .join(SUBJECTS[s])
            .join(sequence_name(s, 2))
            .join(SERIALS[0])
            .join(label_file(last));
        let bytes = std::fs::read(&path).map_err(DataError::io(&path))?;
        write(&path, &bytes[..bytes.len() / 2])?;
        report.truncated = Some(path);
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rendered_frame_shows_the_hand_where_its_label_projects_it() {
        let meta = sequence_meta(0, 12, 1, false);
        let mut rng = SynthRng::new(5, &[1]);
        let label = frame_label(&mut rng, &meta, 3, false);
        let models = models().unwrap();
        let render = |l: &Label| {
            let jpeg = render_frame(l, &meta, 3, &models, 9).unwrap();
            image::load_from_memory(&jpeg).unwrap().to_rgb8()
        };
        let img = render(&label);
        assert_eq!(img.dimensions(), (IMAGE_WIDTH, IMAGE_HEIGHT));
        // The same scene with the hand moved 25 cm aside: the background is the same, the
        // pixels around the label's wrist are not.
        let mut moved = label.clone();
        for p in &mut moved.joint_3d {
            p[1] += 0.25;
        }
        let other = render(&moved);
        assert_eq!(img.get_pixel(2, 2), other.get_pixel(2, 2));
        let [u, v] = label.joint_2d[0];
        let differs = (-3..=3)
            .flat_map(|dy| {
                (-3..=3).map(move |dx| ((u + f64::from(dx)) as u32, (v + f64::from(dy)) as u32))
            })
            .filter(|&(x, y)| img.get_pixel(x, y) != other.get_pixel(x, y))
            .count();
        assert!(
            differs > 10,
            "{differs} of 49 pixels around the wrist differ"
        );
    }
}
