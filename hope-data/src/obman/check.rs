//! Validation of an ObMan tree without writing anything: every meta pickle parsed, frames per
//! part, and (with a local ShapeNet root) whether each frame's model is there.

use std::collections::BTreeSet;
use std::fmt;
use std::path::{Path, PathBuf};

use super::index::Index;
use super::meta::Meta;
use crate::error::Result;
use crate::part::Part;
use crate::pickle;

/// What [`check`] found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CheckReport {
    /// The root.
    pub root: PathBuf,
    /// Frames per part, in [`Part::ALL`] order.
    pub frames: [usize; 3],
    /// Unreadable or malformed meta files (each names its file and key). These make the check
    /// fail.
    pub errors: Vec<String>,
    /// Whether a ShapeNet root was given.
    pub shapenet_checked: bool,
    /// With a ShapeNet root: frames whose model file is not there.
    pub frames_without_model: usize,
    /// … and those model paths (each once, sorted).
    pub missing_models: BTreeSet<PathBuf>,
}

impl CheckReport {
    /// Whether any meta file is unreadable or malformed.
    pub fn has_errors(&self) -> bool {
        !self.errors.is_empty()
    }
}

/// Checks the ObMan tree at `root`; with `shapenet` (the local ShapeNetCore.v2 folder) also that
/// every frame's model is there.
pub fn check(root: &Path, shapenet: Option<&Path>) -> Result<CheckReport> {
    let index = Index::build(root)?;
    let mut report = CheckReport {
        root: root.to_path_buf(),
        shapenet_checked: shapenet.is_some(),
        ..Default::default()
    };
    for f in &index.frames {
        report.frames[f.part as usize] += 1;
        let meta = pickle::load(&f.meta)
            .map_err(|e| e.to_string())
            .and_then(|v| Meta::from_value(&v).map_err(|e| format!("{}: {e}", f.meta.display())));
        match meta {
            Err(e) => report.errors.push(e),
            Ok(m) => {
                if let Some(sn) = shapenet {
                    match m.model_path(sn) {
                        Ok(p) if p.is_file() => {}
                        Ok(p) => {
                            report.frames_without_model += 1;
                            report.missing_models.insert(p);
                        }
                        Err(why) => report.errors.push(format!("{}: {why}", f.meta.display())),
                    }
                }
            }
        }
    }
    Ok(report)
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "ObMan tree {}", self.root.display())?;
        for part in Part::ALL {
            writeln!(
                f,
                "{:<5} {:>7} frames",
                part.name(),
                self.frames[part as usize]
            )?;
        }
        if self.shapenet_checked {
            writeln!(
                f,
                "frames whose ShapeNet model is missing: {} ({} models)",
                self.frames_without_model,
                self.missing_models.len()
            )?;
            for p in self.missing_models.iter().take(5) {
                writeln!(f, "  {}", p.display())?;
            }
        }
        for e in self.errors.iter().take(20) {
            writeln!(f, "error: {e}")?;
        }
        if self.errors.len() > 20 {
            writeln!(f, "… and {} more errors", self.errors.len() - 20)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obman::synth::{write_tree, SynthConfig};

    #[test]
    fn a_synthetic_tree_checks_and_a_missing_model_and_a_broken_meta_are_named() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-obman-check");
        let (root, shapenet) = (dir.join("obman"), dir.join("ShapeNetCore.v2"));
        let config = SynthConfig {
            quirks: true,
            ..SynthConfig::tiny(&shapenet)
        };
        let synth = write_tree(&root, &config).unwrap();
        let report = check(&root, Some(&shapenet)).unwrap();
        assert!(!report.has_errors(), "{report}");
        assert_eq!(report.frames.iter().sum::<usize>(), synth.frames);
        assert_eq!(report.frames_without_model, 1, "{report}");
        assert!(report.to_string().contains("missing/models"), "{report}");

        let broken = root.join("val/meta/00000003.pkl");
        std::fs::write(&broken, b"\x80\x04not a pickle").unwrap();
        let report = check(&root, None).unwrap();
        assert_eq!(report.errors.len(), 1);
        assert!(report.errors[0].contains("00000003.pkl"), "{report}");
        assert!(report.to_string().contains("error: "), "{report}");
        let _ = std::fs::remove_dir_all(dir);
    }
}
