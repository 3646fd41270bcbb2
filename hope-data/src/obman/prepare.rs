//! From an ObMan tree and a local ShapeNet root to the HOPE `.npy` files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hope_geom::mesh::{load_obj, ObjObjects};
use hope_geom::nalgebra::Point3;
use hope_geom::skeleton::NUM_HAND_JOINTS;
use hope_geom::ObbMethod;

use rayon::prelude::*;

use super::annotate::annotate;
use super::index::Index;
use super::meta::Meta;
use crate::error::{DataError, Result};
use crate::npy::write_split;
use crate::part::Part;
use crate::pickle;
use crate::prepared::{object_fields, Export, Skipped};

/// The arrays of one part and what was left out.
#[derive(Debug, Clone, Default)]
pub struct Prepared {
    /// The ObMan root.
    pub root: PathBuf,
    /// The local ShapeNet root the models came from.
    pub shapenet: PathBuf,
    /// The options the frames were prepared with.
    pub options: PrepareOptions,
    /// Train, val and test arrays.
    pub parts: BTreeMap<Part, PartData>,
    /// Frames skipped, with reasons (missing model, unreadable meta).
    pub skipped: Vec<Skipped>,
    /// Largest |projected joints − coords_2d|, px.
    pub joints_2d_check_px: Option<f64>,
    /// Models used.
    pub models: BTreeMap<PathBuf, [Point3<f64>; 8]>,
}

/// The arrays of one split part.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PartData {
    /// RGB paths (`<root>/<part>/rgb/<id>.jpg`).
    pub images: Vec<String>,
    /// N×29×2 px, ObMan's 256×256 image.
    pub points2d: Vec<f64>,
    /// N×29×3 metres, camera frame (OpenCV axes).
    pub points3d: Vec<f64>,
}

/// Options of [`prepare`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PrepareOptions {
    /// How to box the object models (in their rest frame).
    pub obb: ObbMethod,
    /// A missing model or an unreadable meta is an error instead of a reported skip.
    pub strict: bool,
}

/// One frame's meta, read (in parallel) before the merge: the meta and its model file, or why
/// the frame is skipped.
type ReadFrame = std::result::Result<(Meta, PathBuf), String>;

/// A model's box: its corners, why its frames are skipped (the file is missing), or the error
/// that stops `prepare` at the first frame needing it.
enum ModelBox {
    Corners([Point3<f64>; 8]),
    Missing(String),
    Failed(DataError),
}

/// Frames read in parallel between two merges.
const FRAMES_PER_ROUND: usize = 512;

/// The meta of frame `f` and the model it names, or the skip reason.
fn read_frame(meta_path: &Path, shapenet: &Path) -> ReadFrame {
    let meta = pickle::load(meta_path)
        .and_then(|v| Meta::from_value(&v).map_err(|m| DataError::invalid(meta_path, m)))
        .map_err(|e| e.to_string())?;
    let model = meta
        .model_path(shapenet)
        .map_err(|why| format!("{}: {why}", meta_path.display()))?;
    Ok((meta, model))
}

/// `model` loaded and boxed with `obb`.
fn box_model(model: &Path, obb: ObbMethod) -> ModelBox {
    if !model.is_file() {
        return ModelBox::Missing(format!("ShapeNet model {} not found", model.display()));
    }
    let geom = |source| DataError::Geom {
        path: model.to_path_buf(),
        source,
    };
    match load_obj(model, ObjObjects::Merged, 1.0).and_then(|m| obb.compute(&m.vertices)) {
        Ok(b) => ModelBox::Corners(b.corners()),
        Err(source) => ModelBox::Failed(geom(source)),
    }
}

/// Annotates every frame of the index with the models of the local ShapeNet root `shapenet`;
/// `progress` is called with the number of frames done. Metas are read and models boxed on
/// all of rayon's threads, in rounds merged in frame order, so the output (and the first
/// error) is a frame-by-frame pass's.
pub fn prepare(
    index: &Index,
    shapenet: &Path,
    options: &PrepareOptions,
    mut progress: impl FnMut(usize),
) -> Result<Prepared> {
    let PrepareOptions { obb, strict } = *options;
    let mut out = Prepared {
        root: index.root.clone(),
        shapenet: shapenet.to_path_buf(),
        options: *options,
        ..Prepared::default()
    };
    for part in Part::ALL {
        out.parts.insert(part, Default::default());
    }
    // Models not boxed yet, and boxes that stop the run or skip their frames.
    let mut boxes: BTreeMap<PathBuf, ModelBox> = BTreeMap::new();
    for round in index.frames.chunks(FRAMES_PER_ROUND) {
        let read: Vec<ReadFrame> = round
            .par_iter()
            .map(|f| read_frame(&f.meta, shapenet))
            .collect();
        let mut new: Vec<&PathBuf> = Vec::new();
        for (_, model) in read.iter().flatten() {
            if !out.models.contains_key(model)
                && !boxes.contains_key(model)
                && !new.contains(&model)
            {
                new.push(model);
            }
        }
        let boxed: Vec<ModelBox> = new.par_iter().map(|m| box_model(m, obb)).collect();
        boxes.extend(new.into_iter().cloned().zip(boxed));
        for (f, read) in round.iter().zip(read) {
            progress(1);
            let skip = |out: &mut Prepared, reason: String| -> Result<()> {
                if strict {
                    return Err(DataError::invalid(&f.meta, format!("{reason} (--strict)")));
                }
                out.skipped.push(Skipped {
                    part: f.part,
                    image: f.rgb.clone(),
                    reason,
                });
                Ok(())
            };
            let (meta, model) = match read {
                Ok(r) => r,
                Err(reason) => {
                    skip(&mut out, reason)?;
                    continue;
                }
            };
            if !out.models.contains_key(&model) {
                // Boxed this round (or, should a model slip through, now).
                match boxes
                    .remove(&model)
                    .unwrap_or_else(|| box_model(&model, obb))
                {
                    ModelBox::Corners(c) => {
                        out.models.insert(model.clone(), c);
                    }
                    ModelBox::Missing(reason) => {
                        // Every frame of a missing model is skipped with the same reason.
                        boxes.insert(model.clone(), ModelBox::Missing(reason.clone()));
                        skip(&mut out, reason)?;
                        continue;
                    }
                    ModelBox::Failed(e) => return Err(e),
                }
            }
            let (p3, p2) = annotate(&meta, &out.models[&model]);
            if let Some(given) = meta.joints_2d {
                let d = (0..NUM_HAND_JOINTS)
                    .map(|k| {
                        (p2[k][0] - given[k][0])
                            .abs()
                            .max((p2[k][1] - given[k][1]).abs())
                    })
                    .fold(0.0, f64::max);
                out.joints_2d_check_px = Some(out.joints_2d_check_px.map_or(d, |m: f64| m.max(d)));
            }
            let d = out.parts.get_mut(&f.part).expect("every part");
            d.images.push(f.rgb.to_string_lossy().into_owned());
            d.points3d.extend(p3.iter().flatten());
            d.points2d.extend(p2.iter().flatten());
        }
    }
    Ok(out)
}

/// `cargo xtask prepare obman` as one call: indexes the tree at `root`, prepares every frame
/// with the models of the local ShapeNet root `shapenet` and writes the `.npy` files and
/// `summary.json` into `out` ([`Export::write`]). A part whose every frame was refused is
/// listed in the summary's `refused_parts`; call [`Export::check_refusals`] to make that an
/// error. `progress` is called with the frames done and the frames in the tree.
pub fn prepare_tree(
    root: &Path,
    shapenet: &Path,
    out: &Path,
    options: &PrepareOptions,
    mut progress: impl FnMut(usize, usize),
) -> Result<Prepared> {
    let index = Index::build(root)?;
    let total = index.frames.len();
    let prepared = prepare(&index, shapenet, options, |n| progress(n, total))?;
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

    /// `shapenet`, `obb`, `models` (how many) and `projected_joints_vs_coords_2d_max_px` (the
    /// largest difference between our projection of `coords_3d` and the meta's `coords_2d`).
    fn summary_fields(&self) -> serde_json::Map<String, serde_json::Value> {
        object_fields(serde_json::json!({
            "shapenet": self.shapenet.display().to_string(),
            "obb": self.options.obb.name(),
            "models": self.models.len(),
            "projected_joints_vs_coords_2d_max_px": self.joints_2d_check_px,
        }))
    }

    /// Writes `images-`, `points2d-`, `points3d-{part}.npy`.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obman::synth::{write_tree, SynthConfig};

    #[test]
    fn synthetic_tree_end_to_end() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-obman");
        let (root, shapenet) = (dir.join("obman"), dir.join("ShapeNetCore.v2"));
        let config = SynthConfig {
            frames: 4,
            quirks: true,
            ..SynthConfig::tiny(&shapenet)
        };
        let n = write_tree(&root, &config).unwrap().frames;
        let index = Index::build(&root).unwrap();
        assert_eq!(index.frames.len(), n);
        assert_eq!(index.frames[1].id, "00000007");
        let options = PrepareOptions::default();
        let p = prepare(&index, &shapenet, &options, |_| {}).unwrap();
        assert_eq!(p.skipped.len(), 1);
        assert!(p.skipped[0].reason.contains("not found"), "{:?}", p.skipped);
        assert_eq!(p.parts[&Part::Train].images.len(), 3);
        // The val frame whose obj_path lacks ShapeNetCore.v2/ is found by class_id/sample_id.
        assert_eq!(p.parts[&Part::Val].images.len(), 4);
        assert_eq!(p.models.len(), 1);
        // Everything in front of the camera and inside the 256×256 render.
        for d in p.parts.values() {
            let (p2, p3) = (&d.points2d, &d.points3d);
            assert!(p3.chunks(3).all(|c| c[2] > 0.0));
            assert!(
                p2.chunks(2)
                    .all(|c| (0.0..256.0).contains(&c[0]) && (0.0..256.0).contains(&c[1])),
                "{p2:?}"
            );
        }
        assert_eq!(p.skipped[0].part, Part::Train);
        let strict = PrepareOptions {
            strict: true,
            ..options
        };
        assert!(prepare(&index, &shapenet, &strict, |_| {}).is_err());
        p.write(&dir.join("out")).unwrap();
        let summary = std::fs::read_to_string(dir.join("out/summary.json")).unwrap();
        assert!(summary.contains("\"models\": 1"), "{summary}");
        assert_eq!(
            crate::HopeSplit::load(&dir.join("out"), "test")
                .unwrap()
                .len(),
            4
        );
    }

    /// Several threads give a one-thread pass's arrays, skips and files, byte for byte (more
    /// frames than one parallel round, a missing model among them).
    #[test]
    fn many_threads_equal_one_thread() {
        let tmp = tempfile::tempdir().unwrap();
        let (root, shapenet) = (tmp.path().join("obman"), tmp.path().join("ShapeNetCore.v2"));
        let config = SynthConfig {
            frames: FRAMES_PER_ROUND / 2 + 7,
            quirks: true,
            ..SynthConfig::tiny(&shapenet)
        };
        write_tree(&root, &config).unwrap();
        let index = Index::build(&root).unwrap();
        assert!(index.frames.len() > FRAMES_PER_ROUND);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut done = 0;
            let p = pool.install(|| {
                prepare(&index, &shapenet, &PrepareOptions::default(), |n| done += n).unwrap()
            });
            assert_eq!(done, index.frames.len());
            let dir = tmp.path().join(format!("out{threads}"));
            p.write(&dir).unwrap();
            (p, dir)
        };
        let (one, one_dir) = run(1);
        let (many, many_dir) = run(4);
        assert!(!one.skipped.is_empty());
        assert_eq!(one.skipped, many.skipped);
        assert_eq!(one.parts, many.parts);
        assert_eq!(one.models, many.models);
        assert_eq!(one.joints_2d_check_px, many.joints_2d_check_px);
        for f in std::fs::read_dir(&one_dir).unwrap() {
            let name = f.unwrap().file_name();
            let a = std::fs::read(one_dir.join(&name)).unwrap();
            let b = std::fs::read(many_dir.join(&name)).unwrap();
            assert!(a == b, "{name:?} differs between 1 and 4 threads");
        }
    }
}
