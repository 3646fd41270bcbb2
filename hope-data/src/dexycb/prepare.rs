//! DexYCB → HOPE `.npy`, streaming: per part of a setup (`s0` train/val/test, …) the frames in
//! the toolkit's dataset order, 21 joints (m, camera frame) and the 8 corners of the grasped
//! object's box. Label archives are read and frames annotated on all of rayon's threads in
//! rounds merged in order; the points go straight to spooled files ([`crate::spool`]), so
//! memory grows only with the image paths. The output is a frame-by-frame pass's, byte for byte.
//!
//! Beside HOPE's three arrays each part gets `hands-{part}.npy` (`right` / `left`: the
//! sequence's hand, before any mirroring) and `dataset_index-{part}.npy` (int64: the frame's
//! index in the toolkit's `get_dataset('<setup>_<part>')`, which the HPE results file names).
//! Unlabelled frames (`joint_3d` all −1, which the HPE evaluator skips) are left out of every
//! part and counted per part in the summary; unreadable labels, missing colour frames and
//! missing models are reported skips (errors with `strict`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hope_geom::mesh::{load_obj, ObjObjects};
use hope_geom::nalgebra::Point3;
use hope_geom::skeleton::NUM_NODES;
use hope_geom::ObbMethod;
use rayon::prelude::*;

use super::annotate::{annotate, FrameNodes};
use super::index::{FrameRef, Index};
use super::label::{read_label_with, Arrays};
use super::meta::Side;
use super::split::Setup;
use super::{model_file, YCB_CLASSES};
use crate::error::{DataError, Result};
use crate::npy::{i64_npy, strings_npy, write_atomic};
use crate::part::Part;
use crate::prepared::{object_fields, Export, Skipped};
use crate::spool::{SplitSpool, SpooledSplit};

/// Frames read in parallel between two merges.
pub const FRAMES_PER_ROUND: usize = 1024;

/// Options of [`prepare`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PrepareOptions {
    /// The toolkit's setup (`s0` default).
    pub setup: Setup,
    /// The parts to write (all three by default; a tree holding some subjects can write the
    /// parts they make up).
    pub parts: Vec<Part>,
    /// How to box the object models (in their model frame).
    pub obb: ObbMethod,
    /// Mirror left-hand frames to right hands (x negated, pixels mirrored about the principal
    /// point), for a one-handed model.
    pub mirror_left: bool,
    /// An unreadable label, a missing colour frame or model is an error instead of a skip.
    pub strict: bool,
}

impl Default for PrepareOptions {
    fn default() -> Self {
        Self {
            setup: Setup::S0,
            parts: Part::ALL.to_vec(),
            obb: ObbMethod::default(),
            mirror_left: false,
            strict: false,
        }
    }
}

/// What one part kept and left out.
#[derive(Debug, Clone, PartialEq)]
pub struct PartData {
    /// The kept frames: their colour frames (`kept.images`) and spooled points.
    pub kept: SpooledSplit,
    /// Their dataset indices.
    pub dataset_index: Vec<i64>,
    /// Whether each kept frame shows a left hand.
    pub left: Vec<bool>,
    /// Frames of the split without a label (`joint_3d` all −1), left out.
    pub unlabelled: usize,
    /// Frames of the split.
    pub split_frames: usize,
}

/// What [`prepare`] computed.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The DexYCB root.
    pub root: PathBuf,
    /// The options the frames were prepared with.
    pub options: PrepareOptions,
    /// The parts asked for.
    pub parts: BTreeMap<Part, PartData>,
    /// Frames left out with reasons (unlabelled frames are counted per part instead).
    pub skipped: Vec<Skipped>,
    /// Each grasped model's box corners (model frame, m), by DexYCB id.
    pub models: BTreeMap<i64, [Point3<f64>; 8]>,
    /// Largest |projection of `joint_3d` − `joint_2d`| over kept frames, px.
    pub joints_2d_check_px: Option<f64>,
}

/// A model's box, or why its frames are skipped.
type ModelBox = std::result::Result<[Point3<f64>; 8], String>;

/// The box of DexYCB object `id`; `Err(Err(e))` stops the run (the model is unreadable).
fn box_model(root: &Path, id: i64, obb: ObbMethod) -> std::result::Result<ModelBox, DataError> {
    let Some(rel) = model_file(id) else {
        return Ok(Err(format!(
            "ycb id {id} is outside 1–{}",
            YCB_CLASSES.len()
        )));
    };
    let path = root.join(rel);
    if !path.is_file() {
        return Ok(Err(format!("model {} not found", path.display())));
    }
    let mesh = load_obj(&path, ObjObjects::Merged, 1.0).map_err(|source| DataError::Geom {
        path: path.clone(),
        source,
    })?;
    let b = obb
        .compute(&mesh.vertices)
        .map_err(|source| DataError::Geom { path, source })?;
    Ok(Ok(b.corners()))
}

/// What became of one frame.
enum Outcome {
    Kept(Box<FrameNodes>),
    Unlabelled,
    Skip(String),
}

fn read_frame(
    index: &Index,
    f: &FrameRef<'_>,
    boxes: &BTreeMap<i64, ModelBox>,
    mirror_left: bool,
) -> Outcome {
    let color = f.color();
    if !color.is_file() {
        return Outcome::Skip(format!("colour frame {} missing", color.display()));
    }
    let label = match read_label_with(&f.label(), Arrays::Poses) {
        Ok(l) => l,
        Err(e) => return Outcome::Skip(e.to_string()),
    };
    if !label.is_labelled() {
        return Outcome::Unlabelled;
    }
    let meta = &f.sequence.meta;
    let rest = match &boxes[&meta.grasped_id()] {
        Ok(rest) => rest,
        Err(reason) => return Outcome::Skip(reason.clone()),
    };
    let k = &index.intrinsics[&f.serial];
    let mirror = mirror_left && meta.side == Side::Left;
    match annotate(&label, meta, k, rest, mirror) {
        Ok(nodes) => Outcome::Kept(Box::new(nodes)),
        Err(reason) => Outcome::Skip(format!("{}: {reason}", f.label().display())),
    }
}

/// Annotates every frame of the indexed parts, spooling the points into `out`; `progress` is
/// called with the frames done. [`Export::write`] then moves them into place.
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
        models: BTreeMap::new(),
        joints_2d_check_px: None,
    };
    let mut ids: Vec<i64> = index
        .sequences
        .iter()
        .map(|s| s.meta.grasped_id())
        .collect();
    ids.sort_unstable();
    ids.dedup();
    let boxed: Vec<_> = ids
        .par_iter()
        .map(|&id| box_model(&index.root, id, options.obb))
        .collect();
    let mut boxes = BTreeMap::new();
    for (id, b) in ids.into_iter().zip(boxed) {
        let b = b?;
        if let Ok(corners) = &b {
            prepared.models.insert(id, *corners);
        }
        boxes.insert(id, b);
    }
    for &part in index.parts.keys() {
        let data = prepare_part(
            index,
            part,
            out,
            options,
            &boxes,
            &mut prepared,
            &mut progress,
        )?;
        prepared.parts.insert(part, data);
    }
    Ok(prepared)
}

fn prepare_part(
    index: &Index,
    part: Part,
    out: &Path,
    options: &PrepareOptions,
    boxes: &BTreeMap<i64, ModelBox>,
    prepared: &mut Prepared,
    progress: &mut impl FnMut(usize),
) -> Result<PartData> {
    let n = index.len(part);
    let mut spool = SplitSpool::create(out, "", part, NUM_NODES, n)?;
    let (mut dataset_index, mut left, mut unlabelled) = (Vec::new(), Vec::new(), 0);
    let mut frames = index.frames(part).peekable();
    while frames.peek().is_some() {
        let round: Vec<FrameRef<'_>> = frames.by_ref().take(FRAMES_PER_ROUND).collect();
        let outcomes: Vec<Outcome> = round
            .par_iter()
            .map(|f| read_frame(index, f, boxes, options.mirror_left))
            .collect();
        for (f, outcome) in round.iter().zip(outcomes) {
            match outcome {
                Outcome::Unlabelled => unlabelled += 1,
                Outcome::Skip(reason) => {
                    let image = f.color();
                    Skipped {
                        part,
                        image,
                        reason,
                    }
                    .record(&mut prepared.skipped, options.strict)?;
                }
                Outcome::Kept(nodes) => {
                    spool.push(&f.color(), &nodes.points3d, &nodes.points2d)?;
                    let check = nodes.joints_2d_check_px;
                    prepared.joints_2d_check_px = Some(
                        prepared
                            .joints_2d_check_px
                            .map_or(check, |m: f64| m.max(check)),
                    );
                    dataset_index.push(f.index as i64);
                    left.push(f.sequence.meta.side == Side::Left);
                }
            }
        }
        progress(round.len());
    }
    Ok(PartData {
        kept: spool.finish()?,
        dataset_index,
        left,
        unlabelled,
        split_frames: n,
    })
}

/// `cargo xtask prepare dexycb` as one call: indexes the setup's parts under `root`, prepares
/// every frame and writes the `.npy` files and `summary.json` into `out`. `progress` is called
/// with the frames done and the frames in the split.
pub fn prepare_tree(
    root: &Path,
    out: &Path,
    options: &PrepareOptions,
    mut progress: impl FnMut(usize, usize),
) -> Result<Prepared> {
    let index = Index::build(root, options.setup, &options.parts)?;
    let total: usize = Part::ALL.iter().map(|&p| index.len(p)).sum();
    let prepared = prepare(&index, out, options, |n| progress(n, total))?;
    prepared.write(out)?;
    Ok(prepared)
}

impl Export for Prepared {
    fn kept(&self, part: Part) -> usize {
        self.parts.get(&part).map_or(0, |d| d.kept.images.len())
    }

    fn skipped(&self) -> &[Skipped] {
        &self.skipped
    }

    fn root(&self) -> &Path {
        &self.root
    }

    /// `setup`, `obb`, `mirror_left`, per part `split_frames`, `unlabelled_frames`,
    /// `left_frames` and `mirrored_frames`, the grasped `models` (id → name) and
    /// `joints_2d_check_px`.
    fn summary_fields(&self) -> serde_json::Map<String, serde_json::Value> {
        let per_part = |f: &dyn Fn(&PartData) -> usize| {
            self.parts
                .iter()
                .map(|(part, d)| (part.name().to_string(), f(d).into()))
                .collect::<serde_json::Map<_, _>>()
        };
        let left = |d: &PartData| d.left.iter().filter(|&&l| l).count();
        let mirror = self.options.mirror_left;
        object_fields(serde_json::json!({
            "dataset": "dexycb",
            "setup": self.options.setup.name(),
            "obb": self.options.obb.name(),
            "mirror_left": mirror,
            "split_frames": per_part(&|d| d.split_frames),
            "unlabelled_frames": per_part(&|d| d.unlabelled),
            "left_frames": per_part(&left),
            "mirrored_frames": per_part(&|d| if mirror { left(d) } else { 0 }),
            "models": self
                .models
                .keys()
                .map(|&id| (id.to_string(), YCB_CLASSES[id as usize - 1].into()))
                .collect::<serde_json::Map<_, _>>(),
            "joints_2d_check_px": self.joints_2d_check_px,
        }))
    }

    /// Writes `images-`, `hands-` and `dataset_index-{part}.npy` and moves the spooled
    /// `points2d-` / `points3d-{part}.npy` into `dir` (once: the spooled files move).
    fn write_npy(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        for (part, d) in &self.parts {
            let name = part.name();
            written.extend(d.kept.persist(dir)?);
            let sides: Vec<String> = d
                .left
                .iter()
                .map(|&l| if l { Side::Left } else { Side::Right }.name().to_string())
                .collect();
            let path = dir.join(format!("hands-{name}.npy"));
            write_atomic(&path, &strings_npy(&sides))?;
            written.push(path);
            let path = dir.join(format!("dataset_index-{name}.npy"));
            write_atomic(&path, &i64_npy(&d.dataset_index))?;
            written.push(path);
        }
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::super::synth::{camera, write_tree, SynthConfig};
    use super::*;
    use crate::npy::read_npy;
    use hope_pickle::npy::Npy;

    /// Subject 7 (s1's validation subject), `frames` per camera.
    fn tree(frames: u32, quirks: bool) -> (tempfile::TempDir, PathBuf) {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("dexycb");
        let config = SynthConfig {
            subjects: vec![6],
            frames,
            quirks,
            seed: 3,
            render: false,
        };
        write_tree(&root, &config).unwrap();
        (tmp, root)
    }

    fn s1_val() -> PrepareOptions {
        PrepareOptions {
            setup: Setup::S1,
            parts: vec![Part::Val],
            ..PrepareOptions::default()
        }
    }

    fn array(path: &Path) -> (Vec<usize>, Vec<f64>) {
        match read_npy(&std::fs::read(path).unwrap()).unwrap() {
            Npy::Array(a) => (a.shape.clone(), a.to_f64_c_order()),
            Npy::Strings { shape, .. } => panic!("strings {shape:?}"),
        }
    }

    fn strings(path: &Path) -> Vec<String> {
        match read_npy(&std::fs::read(path).unwrap()).unwrap() {
            Npy::Strings { values, .. } => values,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_synthetic_split_exports_in_dataset_order_with_the_labels_and_boxes() {
        let (tmp, root) = tree(2, false);
        let out = tmp.path().join("out");
        let p = prepare_tree(&root, &out, &s1_val(), |_, _| {}).unwrap();
        let n = 100 * 8 * 2;
        assert_eq!(p.kept(Part::Val), n);
        assert!(p.skipped.is_empty(), "{:?}", p.skipped.first());
        let images = strings(&out.join("images-val.npy"));
        let (shape3, p3) = array(&out.join("points3d-val.npy"));
        let (shape2, p2) = array(&out.join("points2d-val.npy"));
        assert_eq!((shape3, shape2), (vec![n, 29, 3], vec![n, 29, 2]));
        let (_, index) = array(&out.join("dataset_index-val.npy"));
        assert_eq!(index, (0..n).map(|i| i as f64).collect::<Vec<_>>());
        // Order: sequences, then cameras, then frames; frame 3 is sequence 0, camera 1, frame 1.
        let idx = Index::build(&root, Setup::S1, &[Part::Val]).unwrap();
        let f = idx.frames(Part::Val).nth(3).unwrap();
        assert_eq!((f.serial, f.frame), (1, 1));
        assert_eq!(images[3], f.color().to_string_lossy());
        let label = super::super::label::read_label(&f.label()).unwrap();
        let row3 = &p3[3 * 29 * 3..4 * 29 * 3];
        let row2 = &p2[3 * 29 * 2..4 * 29 * 2];
        assert_eq!(
            &row3[..63],
            label.joint_3d.iter().flatten().copied().collect::<Vec<_>>()
        );
        assert_eq!(
            &row2[..42],
            label.joint_2d.iter().flatten().copied().collect::<Vec<_>>()
        );
        // The corners: the grasped object's PCA box moved by its pose and projected.
        let meta = &f.sequence.meta;
        let rest = p.models[&meta.grasped_id()];
        for (i, c) in rest.iter().enumerate() {
            let q = super::super::annotate::apply_pose(&label.pose_y[meta.ycb_grasp_ind], c);
            assert_eq!(row3[63 + 3 * i..66 + 3 * i], q);
            assert_eq!(row2[42 + 2 * i..44 + 2 * i], camera(1).project(q));
        }
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["setup"], "s1");
        assert_eq!(summary["frames"]["val"], n);
        assert!(summary["joints_2d_check_px"].as_f64().unwrap() < 1e-3);
        assert_eq!(strings(&out.join("hands-val.npy")), vec!["right"; n]);
        // Nothing spooled is left behind.
        let names: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.starts_with('.')), "{names:?}");
    }

    #[test]
    fn quirks_are_counted_skipped_and_mirrored() {
        let (tmp, root) = tree(2, true);
        let out = tmp.path().join("out");
        let options = PrepareOptions {
            mirror_left: true,
            ..s1_val()
        };
        let p = prepare_tree(&root, &out, &options, |_, _| {}).unwrap();
        let d = &p.parts[&Part::Val];
        // Frame 0 of the second sequence, all 8 cameras, unlabelled; one archive truncated.
        assert_eq!(d.unlabelled, 8);
        assert_eq!(p.skipped.len(), 1, "{:?}", p.skipped);
        assert!(
            p.skipped[0].reason.contains("not a readable .npz archive"),
            "{:?}",
            p.skipped
        );
        assert!(
            p.skipped[0].reason.contains("labels_000001.npz"),
            "{:?}",
            p.skipped
        );
        assert_eq!(d.kept.images.len(), 1600 - 8 - 1);
        assert_eq!(d.left.iter().filter(|&&l| l).count(), 15 * 16);
        let hands = strings(&out.join("hands-val.npy"));
        assert_eq!(hands.iter().filter(|h| *h == "left").count(), 15 * 16);
        // A mirrored frame is the unmirrored one with x negated.
        let plain = prepare_tree(&root, &tmp.path().join("plain"), &s1_val(), |_, _| {}).unwrap();
        assert_eq!(plain.parts[&Part::Val].kept.images, d.kept.images);
        let (_, a) = array(&tmp.path().join("plain/points3d-val.npy"));
        let (_, m) = array(&out.join("points3d-val.npy"));
        let first_left = d.left.iter().position(|&l| l).unwrap();
        for (i, (x, y)) in a.chunks(3).zip(m.chunks(3)).enumerate() {
            let left = d.left[i / 29];
            assert_eq!(y[0], if left { -x[0] } else { x[0] });
            assert_eq!(y[1..], x[1..]);
        }
        assert!(first_left > 0);
        let strict = PrepareOptions {
            strict: true,
            ..s1_val()
        };
        let e = prepare_tree(&root, &tmp.path().join("strict"), &strict, |_, _| {})
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("labels_000001.npz") && e.contains("(--strict)"),
            "{e}"
        );
    }

    #[test]
    fn many_threads_equal_one_thread_and_a_missing_subject_is_named() {
        let (tmp, root) = tree(1, true);
        let run = |threads: usize, dir: &str| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let out = tmp.path().join(dir);
            pool.install(|| prepare_tree(&root, &out, &s1_val(), |_, _| {}).unwrap());
            ["images", "points2d", "points3d", "hands", "dataset_index"]
                .map(|f| std::fs::read(out.join(format!("{f}-val.npy"))).unwrap())
        };
        assert!(run(1, "one") == run(4, "four"));
        let e = prepare_tree(
            &root,
            &tmp.path().join("s0"),
            &PrepareOptions::default(),
            |_, _| {},
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("20200709-subject-01: missing: s0 train needs subject"),
            "{e}"
        );
    }
}
