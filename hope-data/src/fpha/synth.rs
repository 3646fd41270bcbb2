//! Writes synthetic FPHA-format trees — for tests, the demo and benchmarks (the real dataset is
//! licensed and cannot be downloaded). Hands are plausible kinematic chains around the real
//! data's mean wrist position; objects are smooth 6D trajectories next to the hand; models are
//! small asymmetric meshes in metres. Optional quirks reproduce the real release's: an empty
//! `skeleton.txt`, a CRLF file, a missing pose line, a skeleton shorter than the image list.
//!
//! With [`SynthImages::Render`] the hands and objects come from [`crate::render`] instead: hands
//! sampled from the real FPHA statistics, holding the tree's own models, each frame rendered
//! (z-buffered, occlusion real) through the FPHA colour camera and written as a JPEG. The
//! annotations are the same files as always, so the rendered tree is read, checked and prepared
//! like any FPHA tree.

use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hope_geom::camera::{fpha_color_extrinsic, FPHA_COLOR_INTRINSICS};
use hope_geom::nalgebra::{Point3, Vector3};
use hope_geom::skeleton::{FPHA_TO_HOPE, NUM_HAND_JOINTS};
use hope_geom::{Mesh, RigidTransform};

use crate::error::{DataError, Result};
use crate::fpha::index::{
    object_of_action, ACTION_OBJECT_INFO_FILE, ACTION_SPLIT_FILE, COLOR_SIZE, HAND_ANNOTATION_DIRS,
    MODELS_DIR, OBJECT_ANNOTATION_DIRS, SUBJECTS_INFO_DIR, VIDEO_DIR,
};
use crate::render::{
    hand_joints, object_in_hand, GraspPose, RenderCamera, SequenceLook, SubjectLook,
};
use crate::rng::{Lcg64, SynthRng};

mod batch;
use batch::{render_frames, RenderJob, RenderSequence, RENDER_BATCH_FRAMES};

/// What the colour "images" are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SynthImages {
    /// Empty files with the right names (enough for listing and export).
    Placeholder,
    /// Real 1920×1080 JPEGs (one image encoded once, written for every frame).
    Jpeg,
    /// Every frame rendered: the hand holding the object, on a textured background, at
    /// [`SynthConfig::size`] (the FPHA colour camera scaled to it). Hand and object poses are
    /// the renderer's grasps instead of the scripted motion.
    Render,
}

/// JPEG quality of rendered frames.
pub const RENDER_JPEG_QUALITY: u8 = 88;

/// What tree to write.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    /// Subject numbers.
    pub subjects: Vec<u32>,
    /// Actions; those of posed objects get object poses.
    pub actions: Vec<String>,
    /// Sequences per (subject, action), numbered from 1.
    pub sequences: u32,
    /// Frames per sequence.
    pub frames: u32,
    /// Images.
    pub images: SynthImages,
    /// `(width, height)` of rendered frames (px); annotations stay in the 1920×1080 colour
    /// camera's pixels whatever the size.
    pub size: (u32, u32),
    /// Add the real release's quirks.
    pub quirks: bool,
    /// Seed of the deterministic variation.
    pub seed: u64,
}

impl SynthConfig {
    /// A tiny tree: 2 subjects, a juice and a salt action (binary and ASCII PLY) plus a
    /// hand-only action, 3 sequences of 6 frames, quirks on.
    pub fn tiny() -> Self {
        SynthConfig {
            subjects: vec![1, 2],
            actions: ["open_juice_bottle", "put_salt", "charge_cell_phone"]
                .map(String::from)
                .to_vec(),
            sequences: 3,
            frames: 6,
            images: SynthImages::Placeholder,
            size: COLOR_SIZE,
            quirks: true,
            seed: 1,
        }
    }

    /// Like FPHA's object subset: 6 subjects × the 4 posed-object actions × 9 sequences = 216
    /// sequences of `frames` frames, placeholder images, no quirks (benchmarks).
    pub fn fpha_like(frames: u32) -> Self {
        SynthConfig {
            subjects: (1..=6).collect(),
            actions: [
                "open_juice_bottle",
                "pour_liquid_soap",
                "pour_milk",
                "put_salt",
            ]
            .map(String::from)
            .to_vec(),
            sequences: 9,
            frames,
            images: SynthImages::Placeholder,
            size: COLOR_SIZE,
            quirks: false,
            seed: 7,
        }
    }
}

/// What was written, for checking.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SynthReport {
    /// Colour frames written.
    pub frames: usize,
    /// Frames of posed-object sequences (those `prepare` reads).
    pub object_frames: usize,
    /// Of those, frames that lack a skeleton or pose line on purpose.
    pub frames_missing_annotation: usize,
    /// Files written with quirks, and which.
    pub quirks: Vec<(PathBuf, &'static str)>,
}

/// Writes the model of a posed object in metres, and whether it is written as ASCII PLY.
pub fn object_model(object: &str) -> (Mesh, bool) {
    match object {
        "juice_bottle" => (bottle(0.034, 1.15, 0.21), false),
        "milk" => (bottle(0.036, 1.25, 0.2), true),
        "liquid_soap" => (bottle(0.028, 1.6, 0.18), false),
        _ => (bottle(0.02, 1.3, 0.09), true), // salt
    }
}

/// An elliptical bottle with a neck: rings × segments plus two cap centres.
pub fn bottle(radius: f64, ellipticity: f64, height: f64) -> Mesh {
    let (rings, segments) = (16usize, 24usize);
    let mut vertices = Vec::new();
    for r in 0..rings {
        let h = r as f64 / (rings - 1) as f64;
        let rad = if h < 0.65 {
            radius
        } else {
            radius * (1.0 - 0.55 * ((h - 0.65) / 0.35).sqrt())
        };
        for s in 0..segments {
            let a = s as f64 / segments as f64 * TAU;
            vertices.push(Point3::new(
                ellipticity * rad * a.cos(),
                rad * a.sin(),
                height * (h - 0.45),
            ));
        }
    }
    let idx = |r: usize, s: usize| (r * segments + s % segments) as u32;
    let mut faces = Vec::new();
    for r in 0..rings - 1 {
        for s in 0..segments {
            faces.push([idx(r, s), idx(r, s + 1), idx(r + 1, s + 1)]);
            faces.push([idx(r, s), idx(r + 1, s + 1), idx(r + 1, s)]);
        }
    }
    let (bottom, top) = (vertices.len() as u32, vertices.len() as u32 + 1);
    vertices.push(Point3::new(0.0, 0.0, -0.45 * height));
    vertices.push(Point3::new(0.0, 0.0, 0.55 * height + 0.01));
    for s in 0..segments {
        faces.push([bottom, idx(0, s + 1), idx(0, s)]);
        faces.push([top, idx(rings - 1, s), idx(rings - 1, s + 1)]);
    }
    Mesh::new(vertices, faces).expect("generated mesh is valid")
}

/// Fixed per-subject bone lengths (mm) of [wrist→MCP, MCP→PIP, PIP→DIP, DIP→TIP] per finger.
fn bone_lengths(subject: u32) -> [[f64; 4]; 5] {
    let s = 1.0 + 0.04 * (subject as f64 - 3.0);
    [
        [35.0, 32.0, 28.0, 22.0],
        [85.0, 40.0, 24.0, 20.0],
        [82.0, 44.0, 27.0, 21.0],
        [78.0, 41.0, 26.0, 20.0],
        [72.0, 32.0, 19.0, 18.0],
    ]
    .map(|f| f.map(|l| (l * s).round()))
}

/// A plausible right hand in a camera frame (OpenCV axes, mm), HOPE order: the wrist around the
/// real FPHA mean (62, 58, 355) mm, fingers up the image, per-subject fixed bone lengths.
pub(crate) fn synthetic_hand_camera_mm(
    subject: u32,
    t: f64,
    phase: f64,
) -> [[f64; 3]; NUM_HAND_JOINTS] {
    let wrist_c = Point3::new(
        62.0 + 40.0 * (t + phase).sin(),
        58.0 + 30.0 * (0.7 * t + phase).cos(),
        355.0 + 50.0 * (0.5 * t).sin(),
    );
    let palm = RigidTransform::from_axis_angle(
        &[
            0.3 * (t + phase).sin(),
            0.3 * t.cos(),
            0.4 * (0.5 * t + phase).sin(),
        ],
        &[3],
        Vector3::zeros(),
    )
    .expect("finite");
    let lengths = bone_lengths(subject);
    let mut hope = [[0.0; 3]; NUM_HAND_JOINTS];
    hope[0] = wrist_c.coords.into();
    for (f, len) in lengths.iter().enumerate() {
        let spread = (f as f64 - 2.0) * 0.22 + if f == 0 { -0.5 } else { 0.0 };
        let curl = 0.25 + 0.25 * (1.3 * t + f as f64 + phase).sin().abs();
        let mut p = wrist_c;
        let mut angle: f64 = 0.0;
        for (b, l) in len.iter().enumerate() {
            // Fingers point up the image (−y), spread along x, and curl away from the camera.
            let dir = Vector3::new(
                spread.sin() * angle.cos(),
                -spread.cos() * angle.cos(),
                angle.sin(),
            );
            p += palm.apply_vector(&dir) * *l;
            hope[1 + 4 * f + b] = p.coords.into();
            angle += if b == 0 { 0.1 } else { curl };
        }
    }
    hope
}

/// The object pose of one frame: model (mm) → world, near the hand.
fn object_pose(wrist_world: [f64; 3], t: f64, phase: f64) -> RigidTransform {
    let rotvec = [
        1.2 + 0.5 * (t + phase).sin(),
        0.4 * (0.8 * t).cos() - 0.2,
        0.6 * t + phase,
    ];
    let offset = Vector3::new(20.0 + 20.0 * (0.5 * t).cos(), -60.0, 50.0);
    RigidTransform::from_axis_angle(&rotvec, &[3], Vector3::from(wrist_world) + offset)
        .expect("finite")
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(DataError::io(parent))?;
    }
    std::fs::write(path, bytes).map_err(DataError::io(path))
}

fn gray_jpeg() -> Result<Vec<u8>> {
    let (w, h) = COLOR_SIZE;
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([(60 + x / 16) as u8, (60 + y / 12) as u8, 90])
    });
    let mut out = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut out),
        image::ImageFormat::Jpeg,
    )
    .map_err(|e| DataError::invalid("synthetic image", e.to_string()))?;
    Ok(out)
}

/// How a sequence moves: the scripted hand of the placeholder trees, or rendered grasps.
// One per sequence, never in a collection: the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
enum Motion {
    Scripted {
        phase: f64,
    },
    Grasp {
        from: GraspPose,
        to: GraspPose,
        /// Model (mm) → hand frame, when an object is held.
        object_in_hand: Option<RigidTransform>,
        rng: SynthRng,
    },
}

/// One frame's poses: the hand in the world (mm, HOPE order), the hand in the colour camera,
/// and the object's model (mm) → world pose.
struct FramePose {
    world: [[f64; 3]; NUM_HAND_JOINTS],
    camera: [[f64; 3]; NUM_HAND_JOINTS],
    object: RigidTransform,
}

impl Motion {
    fn pose(&mut self, subject: u32, frame: u32, frames: u32) -> FramePose {
        let to_world = fpha_color_extrinsic().inverse();
        match self {
            Motion::Scripted { phase } => {
                let t = frame as f64 * 0.05;
                let camera = synthetic_hand_camera_mm(subject, t, *phase);
                let world = camera.map(|p| to_world.apply(&Point3::from(p)).coords.into());
                FramePose {
                    world,
                    camera,
                    object: object_pose(world[0], t, *phase),
                }
            }
            Motion::Grasp {
                from,
                to,
                object_in_hand,
                rng,
            } => {
                let t = frame as f64 / (frames.max(2) - 1) as f64;
                let eased = t * t * (3.0 - 2.0 * t);
                let pose = from.lerp(to, eased);
                let camera = hand_joints(&pose, &crate::render::bone_lengths(subject, rng));
                let world = camera.map(|p| to_world.apply(&Point3::from(p)).coords.into());
                let hand_to_world = to_world.compose(&pose.hand_to_camera());
                let object = match object_in_hand {
                    Some(o) => hand_to_world.compose(o),
                    // Hand-only sequences still write no pose; this one is never used.
                    None => hand_to_world,
                };
                FramePose {
                    world,
                    camera,
                    object,
                }
            }
        }
    }
}

/// One sequence's skeleton and object-pose lines, and its colour frames' render jobs (empty
/// when the frames were written as placeholders or one JPEG).
struct SequenceText {
    skel: String,
    poses: String,
    jobs: Vec<RenderJob>,
}

/// The frames of one sequence (colour frames under `color_dir`): each frame's pose from
/// `motion`, its skeleton line (FPHA's joint order), its pose line (the column-major 4×4) and
/// its colour frame; `quirk(n)` is whether the sequence carries quirk `n` (1: frame 2's pose
/// line missing, 2: CRLF line ends).
fn sequence_frames(
    color_dir: &Path,
    config: &SynthConfig,
    (subject, has_object): (u32, bool),
    (motion, seq_rng): (&mut Motion, &mut SynthRng),
    quirk: &dyn Fn(u32) -> bool,
    jpeg: Option<&[u8]>,
) -> Result<SequenceText> {
    let render = config.images == SynthImages::Render;
    let mut text = SequenceText {
        skel: String::new(),
        poses: String::new(),
        jobs: Vec::new(),
    };
    for frame in 0..config.frames {
        let FramePose {
            world: joints,
            camera: joints_camera,
            object: pose,
        } = motion.pose(subject, frame, config.frames);
        let mut native = [[0.0; 3]; NUM_HAND_JOINTS];
        for (k, &n) in FPHA_TO_HOPE.iter().enumerate() {
            native[n] = joints[k];
        }
        let _ = write!(text.skel, "{frame:04}");
        for v in native.iter().flatten() {
            let _ = write!(text.skel, " {v:.6}");
        }
        text.skel.push_str(if quirk(2) { "\r\n" } else { "\n" });
        let pose_matrix = pose.to_matrix();
        // A missing pose line (frame 2 of sequence 1).
        if !(quirk(1) && frame == 2) {
            let _ = write!(text.poses, "{frame:04}");
            for c in 0..4 {
                for r in 0..4 {
                    let _ = write!(text.poses, " {:.7e}", pose_matrix[(r, c)]);
                }
            }
            text.poses.push('\n');
        }
        let color = color_dir
            .join("color")
            .join(format!("color_{frame:04}.jpeg"));
        if render {
            text.jobs.push(RenderJob {
                path: color,
                joints: joints_camera,
                object: has_object.then(|| fpha_color_extrinsic().compose(&pose)),
                noise_seed: seq_rng.next_u64() ^ u64::from(frame),
            });
        } else {
            write(&color, jpeg.unwrap_or(&[]))?;
        }
    }
    Ok(text)
}

/// A sequence's `skeleton.txt` and (with an object) `object_pose.txt`, with quirks 2 (CRLF,
/// the last two lines missing) and 3 (an empty skeleton file) applied and every quirk and
/// missing annotation counted in `report`.
fn write_annotations(
    root: &Path,
    rel: &Path,
    config: &SynthConfig,
    (mut skel, poses): (String, String),
    has_object: bool,
    quirk: &dyn Fn(u32) -> bool,
    report: &mut SynthReport,
) -> Result<()> {
    let skel_path = root
        .join(HAND_ANNOTATION_DIRS[0])
        .join(rel)
        .join("skeleton.txt");
    if quirk(3) && config.sequences >= 3 {
        // Empty skeleton file (as three real ones are).
        skel.clear();
        report.frames_missing_annotation += config.frames as usize;
        report
            .quirks
            .push((skel_path.clone(), "empty skeleton.txt"));
    } else if quirk(2) {
        // CRLF endings, and the last two skeleton lines missing.
        let keep: Vec<&str> = skel.split_inclusive("\r\n").collect();
        skel = keep[..keep.len().saturating_sub(2)].concat();
        report.frames_missing_annotation += 2.min(config.frames as usize);
        report.quirks.push((
            skel_path.clone(),
            "CRLF, skeleton shorter than the image list",
        ));
    }
    write(&skel_path, skel.as_bytes())?;
    if has_object {
        let pose_path = root
            .join(OBJECT_ANNOTATION_DIRS[0])
            .join(rel)
            .join("object_pose.txt");
        if quirk(1) && config.frames > 2 {
            report.frames_missing_annotation += 1;
            report
                .quirks
                .push((pose_path.clone(), "missing pose line for frame 2"));
        }
        write(&pose_path, poses.as_bytes())?;
        report.object_frames += config.frames as usize;
    }
    Ok(())
}

/// The object models of `objects`, the action split file and the action/object info file.
fn write_models_and_lists(
    root: &Path,
    config: &SynthConfig,
    objects: &[&str],
    [split_train, split_test]: [&[String]; 2],
) -> Result<()> {
    for &object in objects {
        let (mesh, ascii) = object_model(object);
        let dir = root.join(MODELS_DIR).join(format!("{object}_model"));
        let bytes = if ascii {
            mesh.to_ascii_ply().into_bytes()
        } else {
            mesh.to_binary_ply(false)
        };
        write(&dir.join(format!("{object}_model.ply")), &bytes)?;
    }
    let mut split = format!("Training {}\n", split_train.len());
    split_train.iter().for_each(|l| {
        split.push_str(l);
        split.push('\n');
    });
    let _ = writeln!(split, "Test {}", split_test.len());
    split_test.iter().for_each(|l| {
        split.push_str(l);
        split.push('\n');
    });
    write(&root.join(ACTION_SPLIT_FILE), split.as_bytes())?;
    let mut info = String::from("action_id action_name object_id object_name\n");
    for (a, action) in config.actions.iter().enumerate() {
        let _ = writeln!(
            info,
            "{}   {action}  {}  {}",
            a + 1,
            a + 1,
            object_of_action(action)
        );
    }
    write(&root.join(ACTION_OBJECT_INFO_FILE), info.as_bytes())
}

/// A sequence's motion: with rendered frames the object model (if the action has a posed
/// `object`), the sequence's look and a grasp between two sampled poses, drawn from `seq_rng`;
/// else the scripted hand of `phase`.
fn sequence_motion(
    config: &SynthConfig,
    object: Option<&str>,
    phase: f64,
    seq_rng: &mut SynthRng,
) -> (Option<Mesh>, Option<SequenceLook>, Motion) {
    if config.images != SynthImages::Render {
        return (None, None, Motion::Scripted { phase });
    }
    let model = object.map(|o| object_model(o).0);
    let look = SequenceLook::sample(seq_rng, config.size);
    let from = GraspPose::sample(seq_rng);
    let to = GraspPose::sample(seq_rng);
    let object_in_hand = model.as_ref().map(|m| object_in_hand(m, seq_rng));
    let motion = Motion::Grasp {
        from,
        to,
        object_in_hand,
        rng: seq_rng.clone(),
    };
    (model, Some(look), motion)
}

/// Writes the tree under `root` (created if needed): one pass over subjects, actions and
/// sequences; a sequence's skeleton, object pose and colour frames come from one motion and one
/// random stream, written together.
pub fn write_tree(root: &Path, config: &SynthConfig) -> Result<SynthReport> {
    let mut report = SynthReport::default();
    let jpeg = match config.images {
        SynthImages::Jpeg => Some(gray_jpeg()?),
        SynthImages::Placeholder | SynthImages::Render => None,
    };
    let mut rng = Lcg64::new(config.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut split_train = Vec::new();
    let mut split_test = Vec::new();
    let mut objects_written = Vec::new();
    let render = config.images == SynthImages::Render;
    if render && (config.size.0 == 0 || config.size.1 == 0) {
        let (w, h) = config.size;
        let message = format!("rendered frames need a non-empty size, got {w}×{h}");
        return Err(DataError::invalid(root, message));
    }
    let camera = RenderCamera::scaled(&FPHA_COLOR_INTRINSICS, COLOR_SIZE, config.size);
    // Which sequence carries which quirk (the first posed-object action of the first subject).
    let posed: Vec<&String> = config
        .actions
        .iter()
        .filter(|a| crate::fpha::index::POSED_OBJECTS.contains(&object_of_action(a)))
        .collect();
    for &subject in &config.subjects {
        let mut info = format!(
            "Subject {subject}\nsynthetic, written by hope-data\naction sequence  frames\n"
        );
        let subject_look = SubjectLook::of_subject(subject, config.seed);
        // Sequences whose frames are still to be rendered (all of this subject's).
        let (mut pending, mut pending_frames) = (Vec::new(), 0);
        for (a, action) in config.actions.iter().enumerate() {
            let object = object_of_action(action);
            let has_object = posed.contains(&action);
            for seq in 1..=config.sequences {
                let rel = PathBuf::from(format!("Subject_{subject}"))
                    .join(action)
                    .join(seq.to_string());
                let phase = rng.next_signed() * 3.0;
                let mut seq_rng =
                    SynthRng::new(config.seed, &[u64::from(subject), a as u64, u64::from(seq)]);
                let (model, look, mut motion) =
                    sequence_motion(config, has_object.then_some(object), phase, &mut seq_rng);
                let first_posed =
                    has_object && subject == config.subjects[0] && posed.first() == Some(&action);
                let quirk = |n: u32| config.quirks && first_posed && seq == n;
                let SequenceText { skel, poses, jobs } = sequence_frames(
                    &root.join(VIDEO_DIR).join(&rel),
                    config,
                    (subject, has_object),
                    (&mut motion, &mut seq_rng),
                    &quirk,
                    jpeg.as_deref(),
                )?;
                if let Some(look) = look {
                    pending_frames += jobs.len();
                    pending.push(RenderSequence {
                        look,
                        object: model.map(|m| (m, crate::render::object_color(object))),
                        jobs,
                    });
                    if pending_frames >= RENDER_BATCH_FRAMES {
                        render_frames(&pending, &subject_look, &camera)?;
                        (pending, pending_frames) = (Vec::new(), 0);
                    }
                }
                report.frames += config.frames as usize;
                write_annotations(
                    root,
                    &rel,
                    config,
                    (skel, poses),
                    has_object,
                    &quirk,
                    &mut report,
                )?;
                if has_object && !objects_written.contains(&object) {
                    objects_written.push(object);
                }
                let entry = format!("{} {a}", rel.display());
                if seq % 2 == 1 {
                    split_train.push(entry)
                } else {
                    split_test.push(entry)
                }
                let _ = writeln!(info, "{action} {seq}  {}", config.frames);
            }
        }
        render_frames(&pending, &subject_look, &camera)?;
        write(
            &root
                .join(SUBJECTS_INFO_DIR)
                .join(format!("Subject_{subject}_info.txt")),
            info.as_bytes(),
        )?;
    }
    write_models_and_lists(root, config, &objects_written, [&split_train, &split_test])?;
    Ok(report)
}
