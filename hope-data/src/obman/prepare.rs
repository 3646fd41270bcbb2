//! From an ObMan tree and a local ShapeNet root to the HOPE `.npy` files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hope_geom::mesh::{load_obj, ObjObjects};
use hope_geom::nalgebra::Point3;
use hope_geom::skeleton::NUM_HAND_JOINTS;
use hope_geom::ObbMethod;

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

/// Annotates every frame of the index with the models of the local ShapeNet root `shapenet`;
/// `progress` is called with the number of frames done.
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
    for f in &index.frames {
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
        let meta = match pickle::load(&f.meta)
            .and_then(|v| Meta::from_value(&v).map_err(|m| DataError::invalid(&f.meta, m)))
        {
            Ok(m) => m,
            Err(e) => {
                skip(&mut out, e.to_string())?;
                continue;
            }
        };
        let model = match meta.model_path(shapenet) {
            Ok(p) => p,
            Err(why) => {
                skip(&mut out, format!("{}: {why}", f.meta.display()))?;
                continue;
            }
        };
        if !out.models.contains_key(&model) {
            if !model.is_file() {
                skip(
                    &mut out,
                    format!("ShapeNet model {} not found", model.display()),
                )?;
                continue;
            }
            let mesh =
                load_obj(&model, ObjObjects::Merged, 1.0).map_err(|source| DataError::Geom {
                    path: model.clone(),
                    source,
                })?;
            let obb = obb
                .compute(&mesh.vertices)
                .map_err(|source| DataError::Geom {
                    path: model.clone(),
                    source,
                })?;
            out.models.insert(model.clone(), obb.corners());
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
}
