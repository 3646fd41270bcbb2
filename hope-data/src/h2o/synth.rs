//! Synthetic H2O trees in the release's format, for tests: four subjects × six scenes ×
//! `sequences`, five cameras each seeing one world scene (two hands and a box) from its own
//! pose, the one-line text files (`hand_pose` 128 numbers, `obj_pose` 64 with the corners
//! numbered as H2O's figure, `cam_pose`, `hand_pose_mano`, `obj_pose_rt`), each camera's
//! `cam_intrinsics.txt`, a grey 1280×720 PNG and a constant 16-bit depth PNG per frame,
//! `verb_label` (and on cam4 `action_label`) per frame, and the release's lists: the pose lists
//! of its split rule (the validation sequences' lists leave out frame 0, as the real lists leave
//! out frames) and `action_labels/action_{part}.txt`. With `quirks`: frames without a left hand, without a right hand, without an object
//! (class 0), and one `hand_pose` with 127 numbers.

use std::path::{Path, PathBuf};

use hope_geom::nalgebra::{Matrix3, Point3, Rotation3, Vector3};
use hope_geom::obb::{CornerOrder, Obb};
use hope_geom::skeleton::NUM_HAND_JOINTS;

use super::parse::Intrinsics;
use super::{pose_list, CAMERAS, IMAGE_HEIGHT, IMAGE_WIDTH, INTRINSICS_FILE};
use crate::error::{DataError, Result};
use crate::npy::write_atomic;
use crate::part::Part;
use crate::rng::SynthRng;

/// The scenes of every subject.
pub const SCENES: [&str; 6] = ["h1", "h2", "k1", "k2", "o1", "o2"];

/// The release's split: subjects 1–2 and subject 3's h1, h2, k1 train; subject 3's k2, o1, o2
/// validate; subject 4 tests.
pub fn part_of(subject: u8, scene: &str) -> Part {
    match (subject, scene) {
        (4, _) => Part::Test,
        (3, "k2" | "o1" | "o2") => Part::Val,
        _ => Part::Train,
    }
}

/// What to write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SynthConfig {
    /// Sequences per scene.
    pub sequences: u32,
    /// Frames per sequence.
    pub frames: u32,
    /// Add the quirks.
    pub quirks: bool,
    /// Seed.
    pub seed: u64,
}

impl SynthConfig {
    /// One sequence per scene, three frames.
    pub fn tiny() -> Self {
        Self {
            sequences: 1,
            frames: 3,
            quirks: false,
            seed: 0,
        }
    }
}

/// What [`write_tree`] wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SynthReport {
    /// Frames per camera.
    pub frames: usize,
    /// Frames listed per part.
    pub listed: [usize; 3],
    /// The malformed `hand_pose` (with `quirks`).
    pub malformed: Option<PathBuf>,
}

/// Camera `c`'s intrinsics.
pub fn camera(c: u8) -> Intrinsics {
    let c = f64::from(c);
    Intrinsics {
        fx: 636.0 + 2.0 * c,
        fy: 636.5 + c,
        cx: 640.25 - c,
        cy: 360.5 + 0.5 * c,
        width: f64::from(IMAGE_WIDTH),
        height: f64::from(IMAGE_HEIGHT),
    }
}

/// Camera `c`'s world → camera pose.
fn camera_pose(c: u8) -> (Rotation3<f64>, Vector3<f64>) {
    let a = 0.15 * f64::from(c);
    (
        Rotation3::from_euler_angles(0.05 * a, a, -0.1 * a),
        Vector3::new(0.02 * a, -0.01, 0.05 * a),
    )
}

fn line(values: impl IntoIterator<Item = f64>) -> String {
    let words: Vec<String> = values.into_iter().map(|v| format!("{v:.8}")).collect();
    words.join(" ") + "\n"
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, bytes).map_err(DataError::from)
}

/// A hand of 21 joints around `wrist` (world, m).
fn hand(rng: &mut SynthRng, wrist: Vector3<f64>, side: f64) -> [[f64; 3]; NUM_HAND_JOINTS] {
    std::array::from_fn(|j| {
        let (finger, bone) = if j == 0 {
            (0, 0)
        } else {
            ((j - 1) / 4, (j - 1) % 4 + 1)
        };
        let p = wrist
            + Vector3::new(
                side * 0.02 * bone as f64,
                0.018 * (finger as f64 - 2.0) + 0.002 * rng.normal(),
                -0.008 * bone as f64,
            );
        [p.x, p.y, p.z]
    })
}

/// The 21 `obj_pose` points of a box: centre, corners in H2O's numbering, edge midpoints.
fn object_points(obb: &Obb) -> [[f64; 3]; 21] {
    let c = obb.corners_in(CornerOrder::BottomTop);
    const EDGES: [[usize; 2]; 12] = [
        [0, 1],
        [1, 2],
        [2, 3],
        [3, 0],
        [4, 5],
        [5, 6],
        [6, 7],
        [7, 4],
        [0, 4],
        [1, 5],
        [2, 6],
        [3, 7],
    ];
    let mut out = [[0.0; 3]; 21];
    out[0] = [obb.center.x, obb.center.y, obb.center.z];
    for (k, p) in c.iter().enumerate() {
        out[1 + k] = [p.x, p.y, p.z];
    }
    for (e, [a, b]) in EDGES.iter().enumerate() {
        let m = (c[*a].coords + c[*b].coords) / 2.0;
        out[9 + e] = [m.x, m.y, m.z];
    }
    out
}

/// A grey 1280×720 PNG.
fn grey_png() -> Result<Vec<u8>> {
    let img = image::RgbImage::from_pixel(IMAGE_WIDTH, IMAGE_HEIGHT, image::Rgb([128, 128, 128]));
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| DataError::invalid("grey placeholder", e.to_string()))?;
    Ok(png)
}

/// A constant 1280×720 16-bit depth PNG (mm).
fn depth_png() -> Result<Vec<u8>> {
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_pixel(
        IMAGE_WIDTH,
        IMAGE_HEIGHT,
        image::Luma([600]),
    );
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| DataError::invalid("depth placeholder", e.to_string()))?;
    Ok(png)
}

/// One frame of the world: the object's box and class, both hands and their flags (world
/// frame, m).
struct WorldFrame {
    obb: Obb,
    class: u8,
    hands: [[[f64; 3]; NUM_HAND_JOINTS]; 2],
    flags: [f64; 2],
}

/// Writes camera `c`'s files of frame `name` into `dir`; `short_hand`: the `hand_pose` loses
/// its last number (the malformed quirk).
fn write_camera_frame(
    dir: &Path,
    name: &str,
    w: &WorldFrame,
    c: u8,
    images: &[Vec<u8>; 2],
    short_hand: bool,
) -> Result<()> {
    let (r, t) = camera_pose(c);
    let to_cam = |p: [f64; 3]| {
        let q = r * Vector3::from(p) + t;
        [q.x, q.y, q.z]
    };
    let file = |folder: &str, ext: &str| dir.join(folder).join(format!("{name}.{ext}"));
    let mut hp = Vec::new();
    for (hand, flag) in w.hands.iter().zip(w.flags) {
        hp.push(flag);
        hp.extend(hand.iter().flat_map(|&p| to_cam(p)));
    }
    if short_hand {
        hp.pop();
    }
    write(&file("hand_pose", "txt"), line(hp).as_bytes())?;
    let mut op = vec![f64::from(w.class)];
    op.extend(object_points(&w.obb).iter().flat_map(|&p| to_cam(p)));
    write(&file("obj_pose", "txt"), line(op).as_bytes())?;
    let cam_to_world = (r.inverse().to_homogeneous()
        * hope_geom::nalgebra::Translation3::from(-t).to_homogeneous())
    .transpose();
    write(
        &file("cam_pose", "txt"),
        line(cam_to_world.iter().copied()).as_bytes(),
    )?;
    let mut mano = Vec::new();
    for flag in w.flags {
        mano.push(flag);
        mano.extend(std::iter::repeat_n(0.0, 61));
    }
    write(&file("hand_pose_mano", "txt"), line(mano).as_bytes())?;
    let mut rt = vec![f64::from(w.class)];
    rt.extend(w.obb.rotation.to_homogeneous().transpose().iter().copied());
    write(&file("obj_pose_rt", "txt"), line(rt).as_bytes())?;
    write(&file("rgb", "png"), &images[0])?;
    write(&file("depth", "png"), &images[1])?;
    // Verb 1 (grab) throughout; the action is "grab <object>", its class.
    write(&file("verb_label", "txt"), b"1\n")?;
    if c == super::EGO_CAMERA {
        write(
            &file("action_label", "txt"),
            format!("{}\n", w.class).as_bytes(),
        )?;
    }
    Ok(())
}

/// Writes one sequence's five cameras (`images`: the colour and the depth PNG).
fn write_sequence(
    root: &Path,
    config: &SynthConfig,
    seq: &str,
    class: u8,
    images: &[Vec<u8>; 2],
    n: u64,
) -> Result<()> {
    for f in 0..config.frames {
        let mut rng = SynthRng::new(config.seed, &[n, u64::from(f)]);
        let centre = Vector3::new(
            rng.range(-0.05, 0.05),
            rng.range(-0.03, 0.03),
            rng.range(0.45, 0.6),
        );
        let obb = Obb {
            center: Point3::from(centre),
            rotation: Matrix3::from(Rotation3::from_euler_angles(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-3.0, 3.0),
            )),
            half_extents: Vector3::new(0.03, 0.05, 0.07 + 0.01 * f64::from(class)),
        };
        let left = hand(&mut rng, centre + Vector3::new(0.09, 0.0, 0.0), -1.0);
        let right = hand(&mut rng, centre - Vector3::new(0.09, 0.0, 0.0), 1.0);
        let quirk = |k: u32| config.quirks && n == 0 && f == k;
        let flag = |k: u32| if quirk(k) { 0.0 } else { 1.0 };
        let world = WorldFrame {
            obb,
            class: if quirk(0) { 0 } else { class },
            hands: [left, right],
            flags: [flag(1), flag(2)],
        };
        for c in 0..CAMERAS {
            let dir = root.join(seq).join(format!("cam{c}"));
            let short = config.quirks && n == 1 && f == 0 && c == super::EGO_CAMERA;
            write_camera_frame(&dir, &format!("{f:06}"), &world, c, images, short)?;
        }
    }
    for c in 0..CAMERAS {
        let k = camera(c);
        let text = line([k.fx, k.fy, k.cx, k.cy, k.width, k.height]);
        write(
            &root.join(seq).join(format!("cam{c}")).join(INTRINSICS_FILE),
            text.as_bytes(),
        )?;
    }
    Ok(())
}

/// Writes a tree under `root`.
pub fn write_tree(root: &Path, config: &SynthConfig) -> Result<SynthReport> {
    let images = [grey_png()?, depth_png()?];
    let mut lists: [String; 3] = Default::default();
    let header = "id path action_label start_act end_act start_frame end_frame\n";
    let mut actions: [String; 3] = std::array::from_fn(|_| header.to_string());
    let mut report = SynthReport::default();
    let mut n = 0u64;
    for subject in 1..=4u8 {
        for (s, scene) in SCENES.iter().enumerate() {
            for q in 0..config.sequences {
                let seq = format!("subject{subject}/{scene}/{q}");
                let class = (s as u8 + subject) % 8 + 1;
                write_sequence(root, config, &seq, class, &images, n)?;
                let part = part_of(subject, scene);
                let last = config.frames.saturating_sub(1);
                let id = actions[part as usize].lines().count();
                actions[part as usize] += &format!("{id} {seq} {class} 0 {last} 0 {last}\n");
                let first = u32::from(part == Part::Val);
                for f in first..config.frames {
                    lists[part as usize] += &format!("{seq}/cam4/rgb/{f:06}.png\n");
                    report.listed[part as usize] += 1;
                }
                report.frames += config.frames as usize;
                if config.quirks && n == 1 {
                    report.malformed = Some(root.join(&seq).join("cam4/hand_pose/000000.txt"));
                }
                n += 1;
            }
        }
    }
    for part in Part::ALL {
        write(&root.join(pose_list(part)), lists[part as usize].as_bytes())?;
        let actions_file = Path::new("action_labels").join(format!("action_{}.txt", part.name()));
        write(&root.join(actions_file), actions[part as usize].as_bytes())?;
    }
    Ok(report)
}
