//! From an FPHA tree to the `.npy` files HOPE-Net trains on.
//!
//! Frames are the colour images of the sequences that have an object pose file (the official
//! script iterates the object-pose folder too), in sorted order. A frame whose skeleton line or
//! pose line is missing is reported with its image path and skipped — or, with `strict`, is an
//! error. (The official script keys on line position and, on the first missing line, silently
//! drops the rest of the sequence.)

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hope_geom::camera::FPHA_COLOR_SIZE;
use hope_geom::nalgebra::Point3;
use hope_geom::ObbMethod;

use rayon::prelude::*;

use crate::error::{DataError, Result};
use crate::fpha::annotate::{annotate_frame, object_corners_mm, Arithmetic};
use crate::fpha::index::{model_candidates, Index, ACTION_SPLIT_FILE};
use crate::fpha::parse::parse_action_split;
use crate::fpha::split::{Part, Split, SplitKind};
use crate::npy::write_split;
use crate::prepared::{object_fields, Export, Skipped};

/// Options of [`prepare`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PrepareOptions {
    /// How to box the object models.
    pub obb: ObbMethod,
    /// How to split sequences.
    pub split: SplitKind,
    /// Any skipped frame is an error.
    pub strict: bool,
    /// Official float32 rounding or f64 throughout.
    pub arithmetic: Arithmetic,
}

/// The arrays of one split part.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PartData {
    /// Image paths (`ROOT/Video_files/…`, as the official script builds them).
    pub images: Vec<String>,
    /// N×29×2, px.
    pub points2d: Vec<f64>,
    /// N×29×3, mm, colour camera.
    pub points3d: Vec<f64>,
    /// Frames with at least one of the 29 points outside the 1920×1080 image.
    pub outside_image: usize,
}

/// Everything [`prepare`] computed.
#[derive(Debug, Clone, Default)]
pub struct Prepared {
    /// The FPHA root.
    pub root: PathBuf,
    /// The options the frames were prepared with.
    pub options: PrepareOptions,
    /// Train, val and test arrays.
    pub parts: BTreeMap<Part, PartData>,
    /// Frames skipped, with reasons.
    pub skipped: Vec<Skipped>,
    /// Sequences of posed-object actions without an `object_pose.txt` (not part of the data).
    pub sequences_without_pose: Vec<PathBuf>,
    /// Frames of sequences the split leaves out (action split only).
    pub frames_not_in_split: usize,
    /// The model file used for each object, with its corners in the model frame (mm).
    pub models: BTreeMap<String, (PathBuf, [Point3<f64>; 8])>,
}

/// An object's model file and its box corners in the model frame (mm).
type ModelBox = (PathBuf, [Point3<f64>; 8]);

/// What [`prepare`] does with one sequence, decided before any file of it is read.
enum Plan<'a> {
    /// Not a posed-object sequence, or no frames: nothing.
    Nothing,
    /// An object action without `object_pose.txt`.
    WithoutPose,
    /// Frames the split leaves out.
    NotInSplit(usize),
    /// Frames to annotate, in `part`, boxing `object`.
    Frames { part: Part, object: &'a str },
}

/// One sequence's annotated frames and skips.
#[derive(Default)]
struct SequenceOut {
    part: Option<Part>,
    data: PartData,
    skipped: Vec<Skipped>,
    frames: usize,
}

/// Sequences annotated in parallel between two progress reports.
const SEQUENCES_PER_ROUND: usize = 32;

/// Computes the annotations of every frame, on all of rayon's threads, with the output (and
/// the first error, when there is one) that a sequence-by-sequence pass gives: sequences are
/// planned in order, each object model is boxed once (in parallel over the objects), the
/// sequences' files are parsed and annotated in parallel rounds, and the results are merged
/// in sequence order.
pub fn prepare(
    index: &Index,
    options: &PrepareOptions,
    mut progress: impl FnMut(usize),
) -> Result<Prepared> {
    let action_file = match options.split {
        SplitKind::Action => Some(parse_action_split(
            &index.root.root.join(ACTION_SPLIT_FILE),
        )?),
        _ => None,
    };
    let split = Split::new(options.split, action_file.as_ref())?;
    let plans = plan(index, &split);
    // Each object's model and box, once; an error surfaces at the first sequence needing it.
    let mut objects: Vec<&str> = Vec::new();
    for plan in &plans {
        if let Plan::Frames { object, .. } = plan {
            if !objects.contains(object) {
                objects.push(object);
            }
        }
    }
    let boxed: Vec<Result<ModelBox>> = objects
        .par_iter()
        .map(|object| model_box(index, object, options.obb))
        .collect();
    let mut models: BTreeMap<&str, Result<ModelBox>> = objects.iter().copied().zip(boxed).collect();

    let mut out = Prepared {
        root: index.root.root.clone(),
        options: *options,
        ..Prepared::default()
    };
    for part in Part::ALL {
        out.parts.insert(part, PartData::default());
    }
    let work: Vec<usize> = (0..plans.len()).collect();
    for round in work.chunks(SEQUENCES_PER_ROUND) {
        let results: Vec<Option<Result<SequenceOut>>> = round
            .par_iter()
            .map(|&s| match plans[s] {
                Plan::Frames { part, object } => match &models[object] {
                    Ok((_, corners)) => Some(annotate_sequence(index, s, part, corners, options)),
                    // The merge below returns the model's error.
                    Err(_) => None,
                },
                _ => None,
            })
            .collect();
        for (&s, result) in round.iter().zip(results) {
            match plans[s] {
                Plan::Nothing => {}
                Plan::WithoutPose => out
                    .sequences_without_pose
                    .push(index.sequences[s].key.rel_path()),
                Plan::NotInSplit(n) => out.frames_not_in_split += n,
                Plan::Frames { object, .. } => {
                    if !out.models.contains_key(object) {
                        // The first sequence of an object whose model failed: its error.
                        if models[object].is_err() {
                            if let Some(Err(e)) = models.remove(object) {
                                return Err(e);
                            }
                        }
                        if let Ok(model) = &models[object] {
                            out.models.insert(object.to_string(), model.clone());
                        }
                    }
                    let seq = result.expect("a sequence with a model was annotated")?;
                    let part = seq.part.expect("annotated sequences have a part");
                    let data = out.parts.get_mut(&part).expect("every part is present");
                    data.images.extend(seq.data.images);
                    data.points2d.extend(seq.data.points2d);
                    data.points3d.extend(seq.data.points3d);
                    data.outside_image += seq.data.outside_image;
                    out.skipped.extend(seq.skipped);
                    progress(seq.frames);
                }
            }
        }
    }
    Ok(out)
}

/// What [`prepare`] does with each sequence of `index`, in order.
fn plan<'a>(index: &'a Index, split: &Split) -> Vec<Plan<'a>> {
    index
        .sequences
        .iter()
        .enumerate()
        .map(|(s, seq)| {
            let Some(object) = &seq.object else {
                return Plan::Nothing;
            };
            let frames = index.frames_of(s).len();
            if seq.object_pose.is_none() {
                Plan::WithoutPose
            } else if let Some(part) = split.part(&seq.key) {
                if frames == 0 {
                    Plan::Nothing
                } else {
                    Plan::Frames { part, object }
                }
            } else {
                Plan::NotInSplit(frames)
            }
        })
        .collect()
}

/// The model file of `object` (the first of its candidate names that exists) and its box.
fn model_box(index: &Index, object: &str, obb: ObbMethod) -> Result<ModelBox> {
    let models = index
        .root
        .models
        .as_ref()
        .ok_or_else(|| DataError::invalid(&index.root.root, "no Object_models folder"))?;
    let candidates = model_candidates(models, object);
    let path = candidates.iter().find(|p| p.is_file()).ok_or_else(|| {
        DataError::invalid(
            &candidates[0],
            format!(
                "model of '{object}' not found (also tried {})",
                candidates[1..]
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )
    })?;
    Ok((path.clone(), object_corners_mm(path, obb)?))
}

/// Sequence `s`'s frames annotated with the object's `corners` (frames whose skeleton or pose
/// line is missing reported with the file that lacks it, or an error with `strict`).
fn annotate_sequence(
    index: &Index,
    s: usize,
    part: Part,
    corners: &[Point3<f64>; 8],
    options: &PrepareOptions,
) -> Result<SequenceOut> {
    let seq = &index.sequences[s];
    let frames = index.frames_of(s);
    let data = index.load(s)?;
    let pose_file = data.object_pose.expect("the pose file exists");
    let mut out = SequenceOut {
        part: Some(part),
        frames: frames.len(),
        ..SequenceOut::default()
    };
    for f in frames {
        let skeleton = data.skeleton.as_ref().and_then(|sk| {
            sk.frames
                .binary_search_by_key(&f.frame, |x| x.frame)
                .ok()
                .map(|i| &sk.frames[i])
        });
        let pose = pose_file
            .frames
            .binary_search_by_key(&f.frame, |x| x.frame)
            .ok()
            .map(|i| &pose_file.frames[i]);
        let (skeleton, pose) = match (skeleton, pose) {
            (Some(sk), Some(p)) => (sk, p),
            (sk, _) => {
                let reason = if sk.is_none() {
                    match &seq.skeleton {
                        None => "no skeleton.txt".to_string(),
                        Some(p) => format!("no line for frame {} in {}", f.frame, p.display()),
                    }
                } else {
                    format!(
                        "no line for frame {} in {}",
                        f.frame,
                        pose_file.path.display()
                    )
                };
                let image = f.color.clone();
                Skipped {
                    part,
                    image,
                    reason,
                }
                .record(&mut out.skipped, options.strict)?;
                continue;
            }
        };
        let a = annotate_frame(skeleton, pose, corners, options.arithmetic);
        out.data.images.push(f.color.to_string_lossy().into_owned());
        out.data.points3d.extend(a.points3d.iter().flatten());
        out.data.points2d.extend(a.points2d.iter().flatten());
        let outside = a.points2d.iter().any(|p| {
            !(p[0] >= 0.0
                && p[1] >= 0.0
                && p[0] < FPHA_COLOR_SIZE.0 as f64
                && p[1] < FPHA_COLOR_SIZE.1 as f64)
        });
        out.data.outside_image += usize::from(outside);
    }
    Ok(out)
}

/// `cargo xtask prepare fpha` as one call: indexes the tree at `root`, prepares every frame and
/// writes the `.npy` files and `summary.json` into `out` ([`Export::write`]). A part whose
/// every frame was refused is listed in the summary's `refused_parts`; call
/// [`Export::check_refusals`] to make that an error. `progress` is called with the frames
/// done and the frames in the tree.
pub fn prepare_tree(
    root: &Path,
    out: &Path,
    options: &PrepareOptions,
    mut progress: impl FnMut(usize, usize),
) -> Result<Prepared> {
    let index = Index::build(root)?;
    let total = index.frames.len();
    let prepared = prepare(&index, options, |n| progress(n, total))?;
    prepared.write(out)?;
    Ok(prepared)
}

impl Export for Prepared {
    fn kept(&self, part: Part) -> usize {
        self.parts.get(&part).map_or(0, |d| d.images.len())
    }

    fn skipped(&self) -> &[Skipped] {
        &self.skipped
    }

    fn root(&self) -> &Path {
        &self.root
    }

    /// `obb`, `split`, `arithmetic`, `corner_order`, the fraction of frames with a keypoint
    /// outside the 1920×1080 image (per part and in all), `sequences_without_object_pose`,
    /// `frames_not_in_split`, and the model file of each object.
    fn summary_fields(&self) -> serde_json::Map<String, serde_json::Value> {
        let fraction = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        let outside: serde_json::Map<_, _> = self
            .parts
            .iter()
            .map(|(part, d)| {
                (
                    part.name().to_string(),
                    fraction(d.outside_image, d.images.len()).into(),
                )
            })
            .collect();
        let all_outside: usize = self.parts.values().map(|d| d.outside_image).sum();
        object_fields(serde_json::json!({
            "obb": self.options.obb.name(),
            "split": self.options.split.name(),
            "arithmetic": self.options.arithmetic.name(),
            "corner_order": CORNER_ORDER,
            "fraction_with_keypoint_outside_image": outside,
            "fraction_with_keypoint_outside_image_all": fraction(all_outside, self.frames()),
            "sequences_without_object_pose": self
                .sequences_without_pose
                .iter()
                .map(|s| s.display().to_string())
                .collect::<Vec<_>>(),
            "frames_not_in_split": self.frames_not_in_split,
            "models": self
                .models
                .iter()
                .map(|(o, (path, _))| (o.clone(), path.display().to_string().into()))
                .collect::<serde_json::Map<_, _>>(),
        }))
    }

    /// Writes `images-`, `points2d-`, `points3d-{part}.npy` for every part into `dir`.
    fn write_npy(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        for (part, d) in &self.parts {
            written.extend(write_split(
                dir,
                part.name(),
                &d.images,
                &d.points2d,
                &d.points3d,
                [false, false],
            )?);
        }
        Ok(written)
    }
}

/// How the 8 box corners are ordered after the 21 joints (`summary.json`'s `corner_order`).
pub const CORNER_ORDER: &str =
    "binary: node 21 + i, i = 4*[axis0 max] + 2*[axis1 max] + [axis2 max]";
