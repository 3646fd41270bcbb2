//! H2O → HOPE `.npy`, streaming: per part (the release's pose lists), one camera's frames in
//! list order, a hand's 21 joints and the object's 8 corners from `obj_pose` (m, camera frame)
//! with their pixels. `Hands::Both` also writes `images-both-`, `points2d-both-` and
//! `points3d-both-{part}.npy`: 50 nodes (left hand, right hand, corners) for the frames with
//! both hands annotated. A frame whose chosen hand's flag is 0, whose object is background
//! (class 0), or whose file is missing or malformed is a reported skip naming the file (an
//! error with `strict`); the unannotated hands are counted per hand and part in the summary.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hope_geom::skeleton::NUM_HAND_JOINTS;
use rayon::prelude::*;

use super::annotate::{nodes, ONE_HAND_NODES, TWO_HAND_NODES};
use super::index::{Frame, Index};
use super::parse::{
    read_hand_pose, read_intrinsics, read_obj_pose, HandPose, Intrinsics, ObjectPose,
};
use super::{EGO_CAMERA, OBJECT_CLASSES};
use crate::error::Result;
use crate::part::Part;
use crate::prepared::{object_fields, Export, Skipped};
use crate::spool::{SplitSpool, SpooledSplit};

/// Frames read in parallel between two merges.
const FRAMES_PER_ROUND: usize = 1024;

/// Which hand (or both) the nodes hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Hands {
    /// The right hand (29 nodes).
    #[default]
    Right,
    /// The left hand (29 nodes, not mirrored).
    Left,
    /// The right hand's 29-node files and the 50-node `-both-` files.
    Both,
}

impl Hands {
    /// `right`, `left` or `both`.
    pub fn name(self) -> &'static str {
        match self {
            Hands::Right => "right",
            Hands::Left => "left",
            Hands::Both => "both",
        }
    }
}

impl std::str::FromStr for Hands {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        [Hands::Right, Hands::Left, Hands::Both]
            .into_iter()
            .find(|h| h.name() == s)
            .ok_or_else(|| format!("expected right, left or both, got '{s}'"))
    }
}

/// Options of [`prepare`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PrepareOptions {
    /// The camera (4, the egocentric one, by default; 0–3 are fixed).
    pub camera: u8,
    /// Which hand.
    pub hands: Hands,
    /// The parts to write.
    pub parts: Vec<Part>,
    /// A skipped frame is an error instead.
    pub strict: bool,
}

impl Default for PrepareOptions {
    fn default() -> Self {
        Self {
            camera: EGO_CAMERA,
            hands: Hands::default(),
            parts: Part::ALL.to_vec(),
            strict: false,
        }
    }
}

/// What one part kept and met.
#[derive(Debug, Clone, PartialEq)]
pub struct PartData {
    /// Frames the pose list names.
    pub listed: usize,
    /// The 29-node files' frames.
    pub one_hand: SpooledSplit,
    /// The 50-node files' frames (with `Hands::Both`).
    pub both: Option<SpooledSplit>,
    /// Frames whose left hand is not annotated (flag 0).
    pub left_unannotated: usize,
    /// … right hand.
    pub right_unannotated: usize,
    /// Frames whose object is background (class 0).
    pub no_object: usize,
    /// Frames per object class (of the frames read).
    pub classes: BTreeMap<u8, usize>,
}

/// What [`prepare`] computed.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The H2O root.
    pub root: PathBuf,
    /// The options.
    pub options: PrepareOptions,
    /// The parts.
    pub parts: BTreeMap<Part, PartData>,
    /// Frames left out, with reasons.
    pub skipped: Vec<Skipped>,
}

/// A frame's files, read.
type Read = std::result::Result<(HandPose, ObjectPose), String>;

fn read_frame(f: &Frame) -> Read {
    let rgb = f.rgb();
    if !rgb.is_file() {
        return Err(format!("colour frame {} missing", rgb.display()));
    }
    let hand = read_hand_pose(&f.hand_pose()).map_err(|e| e.to_string())?;
    let obj = read_obj_pose(&f.obj_pose()).map_err(|e| e.to_string())?;
    Ok((hand, obj))
}

/// Annotates every listed frame of the index, spooling into `out`; `progress` gets the frames
/// done. [`Export::write`] then moves the files into place.
pub fn prepare(
    index: &Index,
    out: &Path,
    options: &PrepareOptions,
    mut progress: impl FnMut(usize),
) -> Result<Prepared> {
    let mut prepared = Prepared {
        root: index.root.clone(),
        options: options.clone(),
        parts: BTreeMap::new(),
        skipped: Vec::new(),
    };
    let mut cameras: BTreeMap<PathBuf, std::result::Result<Intrinsics, String>> = BTreeMap::new();
    for (&part, frames) in &index.parts {
        let n = frames.len();
        let mut one = SplitSpool::create(out, "", part, ONE_HAND_NODES, n)?;
        let mut both = match options.hands {
            Hands::Both => Some(SplitSpool::create(out, "-both", part, TWO_HAND_NODES, n)?),
            _ => None,
        };
        let (mut left_unannotated, mut right_unannotated, mut no_object) = (0, 0, 0);
        let mut classes = BTreeMap::new();
        for round in frames.chunks(FRAMES_PER_ROUND) {
            let read: Vec<Read> = round.par_iter().map(read_frame).collect();
            for (f, r) in round.iter().zip(read) {
                let camera = f.intrinsics();
                let k = cameras
                    .entry(camera.clone())
                    .or_insert_with(|| read_intrinsics(&camera).map_err(|e| e.to_string()))
                    .clone();
                let mut skip = |reason: String| {
                    let image = f.rgb();
                    Skipped {
                        part,
                        image,
                        reason,
                    }
                    .record(&mut prepared.skipped, options.strict)
                };
                let ((hand, obj), k) = match (r, k) {
                    (Err(reason), _) | (_, Err(reason)) => {
                        skip(reason)?;
                        continue;
                    }
                    (Ok(r), Ok(k)) => (r, k),
                };
                *classes.entry(obj.class).or_default() += 1;
                left_unannotated += usize::from(hand.left.is_none());
                right_unannotated += usize::from(hand.right.is_none());
                if obj.class == 0 {
                    no_object += 1;
                    skip(format!(
                        "{}: no object (class 0, background)",
                        f.obj_pose().display()
                    ))?;
                    continue;
                }
                if let (Some(b), Some(l), Some(r)) = (both.as_mut(), &hand.left, &hand.right) {
                    let (p3, p2) = nodes(&[l, r], &obj, &k);
                    b.push(&f.rgb(), &p3, &p2)?;
                }
                let (chosen, side) = match options.hands {
                    Hands::Left => (&hand.left, "left"),
                    Hands::Right | Hands::Both => (&hand.right, "right"),
                };
                let Some(joints) = chosen else {
                    skip(format!(
                        "{}: the {side} hand is not annotated (flag 0)",
                        f.hand_pose().display()
                    ))?;
                    continue;
                };
                let joints: &[[f64; 3]; NUM_HAND_JOINTS] = joints;
                let (p3, p2) = nodes(&[joints], &obj, &k);
                one.push(&f.rgb(), &p3, &p2)?;
            }
            progress(round.len());
        }
        let data = PartData {
            listed: n,
            one_hand: one.finish()?,
            both: both.map(SplitSpool::finish).transpose()?,
            left_unannotated,
            right_unannotated,
            no_object,
            classes,
        };
        prepared.parts.insert(part, data);
    }
    Ok(prepared)
}

/// `cargo xtask prepare h2o` as one call: indexes the pose lists of `options.parts` under
/// `root`, prepares every frame and writes the `.npy` files and `summary.json` into `out`.
pub fn prepare_tree(
    root: &Path,
    out: &Path,
    options: &PrepareOptions,
    mut progress: impl FnMut(usize, usize),
) -> Result<Prepared> {
    let index = Index::build(root, options.camera, &options.parts)?;
    let total = index.len();
    let prepared = prepare(&index, out, options, |n| progress(n, total))?;
    prepared.write(out)?;
    Ok(prepared)
}

impl Export for Prepared {
    fn kept(&self, part: Part) -> usize {
        self.parts.get(&part).map_or(0, |d| d.one_hand.images.len())
    }

    fn skipped(&self) -> &[Skipped] {
        &self.skipped
    }

    fn root(&self) -> &Path {
        &self.root
    }

    /// `camera`, `hands`, per part `listed_frames`, `left_unannotated`, `right_unannotated`,
    /// `no_object`, `both_hands_frames` (with `both`) and `classes` (name → frames).
    fn summary_fields(&self) -> serde_json::Map<String, serde_json::Value> {
        let per_part = |f: &dyn Fn(&PartData) -> serde_json::Value| {
            self.parts
                .iter()
                .map(|(part, d)| (part.name().to_string(), f(d)))
                .collect::<serde_json::Map<_, _>>()
        };
        object_fields(serde_json::json!({
            "dataset": "h2o",
            "camera": self.options.camera,
            "hands": self.options.hands.name(),
            "listed_frames": per_part(&|d| d.listed.into()),
            "left_unannotated": per_part(&|d| d.left_unannotated.into()),
            "right_unannotated": per_part(&|d| d.right_unannotated.into()),
            "no_object": per_part(&|d| d.no_object.into()),
            "both_hands_frames": per_part(&|d| d.both.as_ref().map(|b| b.images.len()).into()),
            "classes": per_part(&|d| d
                .classes
                .iter()
                .map(|(&c, &n)| (OBJECT_CLASSES[c as usize].to_string(), n.into()))
                .collect::<serde_json::Map<_, _>>()
                .into()),
        }))
    }

    /// Writes `images-{part}.npy` (and `images-both-`) and moves the spooled points into `dir`
    /// (once: the spooled files move).
    fn write_npy(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        for d in self.parts.values() {
            for kept in std::iter::once(&d.one_hand).chain(&d.both) {
                written.extend(kept.persist(dir)?);
            }
        }
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::super::annotate::corners;
    use super::super::parse::{read_hand_pose, read_obj_pose};
    use super::super::synth::{camera, write_tree, SynthConfig};
    use super::*;
    use crate::npy::read_npy;
    use hope_pickle::npy::Npy;

    fn array(path: &Path) -> (Vec<usize>, Vec<f64>) {
        match read_npy(&std::fs::read(path).unwrap()).unwrap() {
            Npy::Array(a) => (a.shape.clone(), a.to_f64_c_order()),
            other => panic!("{other:?}"),
        }
    }

    fn strings(path: &Path) -> Vec<String> {
        match read_npy(&std::fs::read(path).unwrap()).unwrap() {
            Npy::Strings { values, .. } => values,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn both_hands_and_the_corners_come_out_equal_to_the_text_files() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("h2o");
        let synth = write_tree(
            &root,
            &SynthConfig {
                quirks: true,
                ..SynthConfig::tiny()
            },
        )
        .unwrap();
        let out = tmp.path().join("out");
        let options = PrepareOptions {
            hands: Hands::Both,
            ..PrepareOptions::default()
        };
        let p = prepare_tree(&root, &out, &options, |_, _| {}).unwrap();
        let train = &p.parts[&Part::Train];
        assert_eq!(train.listed, synth.listed[0]);
        // Quirks of the first sequence: no object (frame 0), no left hand (1), no right hand
        // (2); the second sequence's first hand_pose has 127 numbers.
        assert_eq!(
            (
                train.no_object,
                train.left_unannotated,
                train.right_unannotated
            ),
            (1, 1, 1)
        );
        let reasons: Vec<&str> = p.skipped.iter().map(|s| s.reason.as_str()).collect();
        assert_eq!(reasons.len(), 3, "{reasons:?}");
        assert!(reasons[0].contains("no object (class 0"), "{reasons:?}");
        assert!(
            reasons[1].contains("the right hand is not annotated (flag 0)"),
            "{reasons:?}"
        );
        assert!(
            reasons[2].contains("127 numbers, expected 128"),
            "{reasons:?}"
        );
        let images = strings(&out.join("images-train.npy"));
        let both_images = strings(&out.join("images-both-train.npy"));
        assert_eq!(images.len(), synth.listed[0] - 3);
        assert_eq!(both_images.len(), synth.listed[0] - 4);
        let (s3, p3) = array(&out.join("points3d-train.npy"));
        let (s50, p50) = array(&out.join("points3d-both-train.npy"));
        let (_, q50) = array(&out.join("points2d-both-train.npy"));
        assert_eq!((s3[1], s50[1]), (29, 50));
        let k = camera(4);
        for (i, image) in both_images.iter().enumerate() {
            let dir = Path::new(image).parent().unwrap().parent().unwrap();
            let name = Path::new(image).file_stem().unwrap().to_string_lossy();
            let hand = read_hand_pose(&dir.join(format!("hand_pose/{name}.txt"))).unwrap();
            let obj = read_obj_pose(&dir.join(format!("obj_pose/{name}.txt"))).unwrap();
            let row = &p50[i * 150..(i + 1) * 150];
            let text: Vec<f64> = hand
                .left
                .unwrap()
                .iter()
                .chain(&hand.right.unwrap())
                .chain(&corners(&obj))
                .flatten()
                .copied()
                .collect();
            assert_eq!(row, text.as_slice(), "{image}");
            assert_eq!(q50[i * 100 + 84..i * 100 + 86], k.project(corners(&obj)[0]));
            // The 29-node row of the same frame: the right hand, then the same corners.
            let j = images.iter().position(|x| x == image).unwrap();
            assert_eq!(p3[j * 87..(j + 1) * 87], row[63..]);
        }
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["right_unannotated"]["train"], 1);
        assert_eq!(summary["both_hands_frames"]["train"], both_images.len());
        assert_eq!(summary["camera"], 4);
    }

    #[test]
    fn another_camera_and_the_left_hand() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("h2o");
        let synth = write_tree(&root, &SynthConfig::tiny()).unwrap();
        let options = PrepareOptions {
            camera: 2,
            hands: Hands::Left,
            parts: vec![Part::Val],
            ..PrepareOptions::default()
        };
        let out = tmp.path().join("out");
        let p = prepare_tree(&root, &out, &options, |_, _| {}).unwrap();
        assert_eq!(p.kept(Part::Val), synth.listed[1]);
        let images = strings(&out.join("images-val.npy"));
        assert!(
            images.iter().all(|i| i.contains("/cam2/rgb/")),
            "{:?}",
            images[0]
        );
        // Validation lists leave out each sequence's frame 0.
        assert!(images.iter().all(|i| !i.ends_with("000000.png")));
        let (_, p3) = array(&out.join("points3d-val.npy"));
        let f = Path::new(&images[0]).parent().unwrap().parent().unwrap();
        let hand = read_hand_pose(&f.join("hand_pose/000001.txt")).unwrap();
        assert_eq!(
            p3[..63],
            hand.left
                .unwrap()
                .iter()
                .flatten()
                .copied()
                .collect::<Vec<_>>()
        );
        let e = prepare_tree(
            &root,
            &out,
            &PrepareOptions {
                camera: 5,
                ..PrepareOptions::default()
            },
            |_, _| {},
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("camera 5: H2O has cam0–cam4"), "{e}");
        std::fs::remove_file(root.join("pose_lists/pose_test.txt")).unwrap();
        let e = prepare_tree(&root, &out, &PrepareOptions::default(), |_, _| {})
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("pose_test.txt") && e.contains("taeinkwon/h2odataset"),
            "{e}"
        );
    }

    #[test]
    fn check_counts_every_quirk_and_names_the_malformed_file() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("h2o");
        let synth = write_tree(
            &root,
            &SynthConfig {
                quirks: true,
                ..SynthConfig::tiny()
            },
        )
        .unwrap();
        let r = super::super::check(&root, 4).unwrap();
        let train = &r.parts[&Part::Train];
        assert_eq!(
            (train.listed, train.no_object, train.right_unannotated),
            (synth.listed[0], 1, 1)
        );
        let malformed = synth.malformed.unwrap();
        assert_eq!(r.errors.len(), 1, "{:?}", r.errors);
        assert!(
            r.errors[0].contains(&*malformed.to_string_lossy()),
            "{:?}",
            r.errors
        );
        assert_eq!(r.problems(), 1);
        assert!(r.to_string().contains("right unannotated"));
    }
}
