//! Validation of an HO-3D tree without writing anything: every meta pickle parsed, per-sequence
//! counts, the consistency of the object corners, and (with the YCB models) the rest corners
//! against each model's box.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use hope_geom::nalgebra::Point3;

use super::annotate::{corner_consistency, rest_corners_vs_model, ycb_model_path};
use super::meta::{HandJoints, Meta};
use super::Index;
use crate::error::{DataError, Result};
use crate::pickle;

/// Per-sequence counts of a check.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SequenceCounts {
    /// Frames listed.
    pub frames: usize,
    /// … whose meta has `None` values (unannotated).
    pub with_none: usize,
    /// … with a wrist-only hand (the evaluation half).
    pub wrist_only: usize,
}

/// What [`check`] found.
#[derive(Debug, Clone, Default)]
pub struct CheckReport {
    /// The root.
    pub root: PathBuf,
    /// Top-level parts that are absent.
    pub absent: Vec<String>,
    /// Per (subset folder, sequence).
    pub sequences: BTreeMap<(String, String), SequenceCounts>,
    /// Unreadable or malformed meta files (each names its file). These make the check fail.
    pub errors: Vec<String>,
    /// Frames whose meta has `None` values.
    pub frames_with_none: usize,
    /// Frames listed in `train.txt`/`evaluation.txt` without an RGB image.
    pub missing_rgb: usize,
    /// Largest distance between `objCorners3D` and `objCorners3DRest · R(objRot)ᵀ + objTrans`, m.
    pub corner_check_max_m: f64,
    /// With models: the YCB objects whose model was not found or not readable.
    pub missing_models: Vec<String>,
    /// With models: the largest distance between `objCorners3DRest` and the model's
    /// axis-aligned box corners, m (`None` when no model could be compared).
    pub rest_vs_model_max_m: Option<f64>,
    /// Whether a models folder was given.
    pub models_checked: bool,
}

impl CheckReport {
    /// Whether any meta file is malformed.
    pub fn has_errors(&self) -> bool {
        !self.errors.is_empty()
    }
}

/// Checks the HO-3D tree at `root`; with `models` (the YCB models folder,
/// `<objName>/textured_simple.obj`) also the rest corners against each model's box.
pub fn check(root: &Path, models: Option<&Path>) -> Result<CheckReport> {
    let index = Index::build(root)?;
    let mut report = CheckReport {
        root: root.to_path_buf(),
        absent: index.absent.iter().map(|s| s.to_string()).collect(),
        missing_rgb: index.missing_rgb.len(),
        models_checked: models.is_some(),
        ..Default::default()
    };
    let mut model_corners: BTreeMap<String, Option<[Point3<f64>; 8]>> = BTreeMap::new();
    for f in &index.frames {
        let counts = report
            .sequences
            .entry((f.subset.dir().to_string(), f.sequence.clone()))
            .or_default();
        counts.frames += 1;
        let meta = pickle::load(&f.meta).and_then(|v| {
            Meta::from_value(&v).map_err(|message| DataError::Invalid {
                path: f.meta.clone(),
                message,
            })
        });
        let m = match meta {
            Ok(m) => m,
            Err(err) => {
                report.errors.push(err.to_string());
                continue;
            }
        };
        if !m.none_keys.is_empty() {
            report.frames_with_none += 1;
            counts.with_none += 1;
        }
        if matches!(m.hand_joints, Some(HandJoints::WristOnly(_))) {
            counts.wrist_only += 1;
        }
        if let Some(d) = corner_consistency(&m) {
            report.corner_check_max_m = report.corner_check_max_m.max(d);
        }
        if let (Some(dir), Some(name)) = (models, &m.obj_name) {
            let corners = model_corners.entry(name.clone()).or_insert_with(|| {
                let path = ycb_model_path(dir, name);
                let mesh =
                    hope_geom::mesh::load_obj(&path, hope_geom::mesh::ObjObjects::Merged, 1.0)
                        .ok()?;
                hope_geom::obb::aabb(&mesh.vertices)
                    .ok()
                    .map(|b| b.corners())
            });
            if let Some(d) = corners.as_ref().and_then(|c| rest_corners_vs_model(&m, c)) {
                report.rest_vs_model_max_m =
                    Some(report.rest_vs_model_max_m.map_or(d, |w| w.max(d)));
            }
        }
    }
    report.missing_models = model_corners
        .into_iter()
        .filter(|(_, c)| c.is_none())
        .map(|(n, _)| n)
        .collect();
    Ok(report)
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "HO-3D tree {}", self.root.display())?;
        if !self.absent.is_empty() {
            writeln!(f, "absent: {}", self.absent.join(", "))?;
        }
        writeln!(
            f,
            "\n{:<11} {:<10} {:>7} {:>10} {:>11}",
            "subset", "sequence", "frames", "with None", "wrist only"
        )?;
        for ((subset, seq), c) in &self.sequences {
            writeln!(
                f,
                "{subset:<11} {seq:<10} {:>7} {:>10} {:>11}",
                c.frames, c.with_none, c.wrist_only
            )?;
        }
        writeln!(
            f,
            "\nframes with None values: {}; listed frames without RGB: {}",
            self.frames_with_none, self.missing_rgb
        )?;
        writeln!(
            f,
            "objCorners3D vs Rest·R(objRot)ᵀ + objTrans: max difference {:.2e} m",
            self.corner_check_max_m
        )?;
        if self.models_checked {
            if !self.missing_models.is_empty() {
                writeln!(
                    f,
                    "YCB models not found or unreadable: {:?}",
                    self.missing_models
                )?;
            }
            match self.rest_vs_model_max_m {
                Some(w) => writeln!(
                    f,
                    "objCorners3DRest vs the YCB models' axis-aligned boxes: max distance {w:.2e} m"
                )?,
                None => writeln!(
                    f,
                    "objCorners3DRest could not be compared with any YCB model"
                )?,
            }
        }
        for e in self.errors.iter().take(20) {
            writeln!(f, "error: {e}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ho3d::synth::{write_tree, SynthConfig};

    #[test]
    fn a_synthetic_tree_checks_and_a_broken_meta_is_named() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("hope-ho3d-check");
        let synth = write_tree(&root, &SynthConfig::tiny()).unwrap();
        let report = check(&root, Some(&root.join("models"))).unwrap();
        assert!(!report.has_errors(), "{report}");
        let frames: usize = report.sequences.values().map(|c| c.frames).sum();
        assert_eq!(frames, synth.train_frames + synth.evaluation_frames);
        // Every unannotated frame has `None` values (others may too: optional keys).
        assert!(report.frames_with_none >= synth.frames_without_annotation.max(1));
        let eval = &report.sequences[&("evaluation".to_string(), "SM1".to_string())];
        assert_eq!(eval.wrist_only, eval.frames);
        assert!(report.corner_check_max_m < 1e-6, "{report}");
        assert!(
            report.rest_vs_model_max_m.is_some_and(|d| d < 1e-6),
            "{report}"
        );
        assert!(report.to_string().contains("MC6"));

        let broken = root.join("train/MC6/meta/0001.pkl");
        std::fs::write(&broken, b"\x80\x04not a pickle").unwrap();
        let report = check(&root, None).unwrap();
        assert_eq!(report.errors.len(), 1);
        assert!(report.errors[0].contains("0001.pkl"), "{:?}", report.errors);
        std::fs::remove_dir_all(&root).unwrap();
    }
}
