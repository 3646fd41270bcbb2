//! HO-3D → HOPE `.npy`, as the official `datasets/ho/make_data.py`: joints reordered to HOPE
//! order (evaluation frames: the wrist repeated for all 21 nodes), `objCorners3D` appended, the
//! OpenGL → OpenCV flip `diag(1, −1, −1)`, projection with the frame's `camMat`. Units metres.
//! The arrays keep numpy's dtype promotion: float32 when the joints and corners are float32.
//!
//! Unlike the official script, which crashes on them, frames whose meta is unreadable or lacks
//! a needed field (`None`) are reported and skipped (an error with `strict`). The corners are
//! also checked against `objCorners3DRest · R(objRot)ᵀ + objTrans`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::annotate::{annotate, corner_consistency};
use super::meta::Meta;
use super::{Index, Subset, VAL_SEQUENCE};
use crate::error::Result;
use crate::npy::{bool_npy, write_atomic, write_split};
use crate::part::Part;
use crate::pickle;
use crate::prepared::{object_fields, Export, Skipped};

/// The arrays of one part.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PartData {
    /// RGB paths.
    pub images: Vec<String>,
    /// N×29×2 px.
    pub points2d: Vec<f64>,
    /// N×29×3 metres, OpenCV camera frame.
    pub points3d: Vec<f64>,
    /// Whether each frame's 21 hand nodes are the wrist repeated (evaluation frames).
    pub wrist_only: Vec<bool>,
    /// Every frame's joints and corners were float32 (so numpy would save points3d as float32).
    pub single: bool,
    /// … and its `camMat` too (points2d float32).
    pub single_2d: bool,
}

/// What [`prepare`] computed.
#[derive(Debug, Clone, Default)]
pub struct Prepared {
    /// The HO-3D root.
    pub root: PathBuf,
    /// The options the frames were prepared with.
    pub options: PrepareOptions,
    /// Frames listed in `train.txt` / `evaluation.txt` without an RGB file.
    pub listed_rgb_missing: Vec<String>,
    /// Train (all but MC6), val (MC6), test (evaluation/).
    pub parts: BTreeMap<Part, PartData>,
    /// Frames left out, with reasons.
    pub skipped: Vec<Skipped>,
    /// Frames with at least one `None` field, and which.
    pub frames_with_none: Vec<(PathBuf, Vec<String>)>,
    /// Largest |objCorners3D − (Rest · R(objRot)ᵀ + objTrans)| over frames with all three, m.
    pub corner_check_max_m: Option<f64>,
}

/// Options of [`prepare`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PrepareOptions {
    /// A frame whose meta is unreadable or unannotated is an error instead of a reported skip.
    pub strict: bool,
}

/// Annotates every frame of the index.
pub fn prepare(
    index: &Index,
    options: &PrepareOptions,
    mut progress: impl FnMut(usize),
) -> Result<Prepared> {
    let strict = options.strict;
    let mut out = Prepared {
        root: index.root.clone(),
        options: *options,
        listed_rgb_missing: index.missing_rgb.clone(),
        ..Prepared::default()
    };
    for part in Part::ALL {
        out.parts.insert(
            part,
            PartData {
                single: true,
                single_2d: true,
                ..Default::default()
            },
        );
    }
    for f in &index.frames {
        progress(1);
        let part = match f.subset {
            Subset::Evaluation => Part::Test,
            Subset::Train if f.sequence == VAL_SEQUENCE => Part::Val,
            Subset::Train => Part::Train,
        };
        let skip = |out: &mut Prepared, image: &Path, reason: String| {
            let image = image.to_path_buf();
            Skipped {
                part,
                image,
                reason,
            }
            .record(&mut out.skipped, strict)
        };
        let value = match std::fs::read(&f.meta) {
            Err(e) => {
                skip(&mut out, &f.rgb, format!("{}: {e}", f.meta.display()))?;
                continue;
            }
            Ok(bytes) => match pickle::from_slice(&bytes) {
                Ok(v) => v,
                Err(e) => {
                    skip(&mut out, &f.rgb, format!("{}: {e}", f.meta.display()))?;
                    continue;
                }
            },
        };
        let meta = match Meta::from_value(&value) {
            Ok(m) => m,
            Err(e) => {
                skip(&mut out, &f.rgb, format!("{}: {e}", f.meta.display()))?;
                continue;
            }
        };
        if !meta.none_keys.is_empty() {
            out.frames_with_none
                .push((f.meta.clone(), meta.none_keys.clone()));
        }
        if let Some(d) = corner_consistency(&meta) {
            out.corner_check_max_m = Some(out.corner_check_max_m.map_or(d, |m: f64| m.max(d)));
        }
        let (p3, p2, wrist_only, single, single_2d) = match annotate(&meta) {
            Ok(a) => a,
            Err(reason) => {
                skip(&mut out, &f.rgb, format!("{}: {reason}", f.meta.display()))?;
                continue;
            }
        };
        if f.subset == Subset::Train && wrist_only {
            skip(
                &mut out,
                &f.rgb,
                format!("{}: a training frame with the wrist only", f.meta.display()),
            )?;
            continue;
        }
        let data = out.parts.get_mut(&part).expect("every part is present");
        data.images.push(f.rgb.to_string_lossy().into_owned());
        data.points3d.extend(p3.iter().flatten());
        data.points2d.extend(p2.iter().flatten());
        data.wrist_only.push(wrist_only);
        data.single &= single;
        data.single_2d &= single_2d;
    }
    Ok(out)
}

/// `cargo xtask prepare ho3d` as one call: indexes the tree at `root`, prepares every frame and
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

    /// `dtype_points3d` and `dtype_points2d` per part (numpy's promotion: `float32` when every
    /// frame's arrays were), `wrist_only_frames`, `frames_with_none_values` (`{meta, keys}`),
    /// `corner_check_max_m` and `listed_rgb_missing`.
    fn summary_fields(&self) -> serde_json::Map<String, serde_json::Value> {
        let dtype = |single: bool| if single { "float32" } else { "float64" };
        let per_part = |f: &dyn Fn(&PartData) -> &'static str| {
            self.parts
                .iter()
                .map(|(part, d)| (part.name().to_string(), f(d).into()))
                .collect::<serde_json::Map<_, _>>()
        };
        object_fields(serde_json::json!({
            "dtype_points3d": per_part(&|d| dtype(d.single)),
            "dtype_points2d": per_part(&|d| dtype(d.single_2d)),
            "wrist_only_frames": self
                .parts
                .values()
                .map(|d| d.wrist_only.iter().filter(|&&w| w).count())
                .sum::<usize>(),
            "frames_with_none_values": self
                .frames_with_none
                .iter()
                .map(|(m, k)| serde_json::json!({"meta": m.display().to_string(), "keys": k}))
                .collect::<Vec<_>>(),
            "corner_check_max_m": self.corner_check_max_m,
            "listed_rgb_missing": self.listed_rgb_missing,
        }))
    }

    /// Writes `images-`, `points2d-`, `points3d-` and `wrist_only-{part}.npy`.
    fn write_npy(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        for (part, d) in &self.parts {
            written.extend(write_split(
                dir,
                part.name(),
                &d.images,
                &d.points2d,
                &d.points3d,
                [d.single_2d, d.single],
            )?);
            let path = dir.join(format!("wrist_only-{}.npy", part.name()));
            write_atomic(&path, &bool_npy(&d.wrist_only))?;
            written.push(path);
        }
        Ok(written)
    }
}
