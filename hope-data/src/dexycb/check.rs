//! Validation of a DexYCB tree for one setup: every part indexed as the toolkit would (a
//! missing subject, a subject folder without 100 sequences or an unreadable YAML file is an
//! error naming it), every frame's colour file and label archive read (on all cores), and the
//! dataset's quirks counted: unlabelled frames, left hands, models missing.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::index::Index;
use super::label::read_label;
use super::meta::Side;
use super::model_file;
use super::split::Setup;
use super::SUBJECTS;
use crate::error::{DataError, Result};
use crate::part::Part;

/// The errors a report prints (all are kept).
const ERRORS_PRINTED: usize = 20;

/// One part's counts.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PartCheck {
    /// Frames of the split.
    pub frames: usize,
    /// Frames without a label (`joint_3d` all −1; the evaluator skips them).
    pub unlabelled: usize,
    /// Frames of left-hand sequences.
    pub left: usize,
    /// Sequences of the split.
    pub sequences: usize,
    /// … with a left hand.
    pub left_sequences: usize,
}

/// What [`check`] found.
#[derive(Debug, Clone, Default)]
pub struct CheckReport {
    /// The root.
    pub root: PathBuf,
    /// The setup checked.
    pub setup: Setup,
    /// Subject folders present, and missing.
    pub subjects_present: Vec<&'static str>,
    /// Subject folders missing.
    pub subjects_missing: Vec<&'static str>,
    /// Counts of each part that could be indexed.
    pub parts: BTreeMap<Part, PartCheck>,
    /// Grasped objects' models not found (their paths).
    pub missing_models: Vec<PathBuf>,
    /// Colour frames missing.
    pub missing_color: Vec<PathBuf>,
    /// Everything malformed or unreadable, each naming its file.
    pub errors: Vec<String>,
}

impl CheckReport {
    /// Problems that stop a faithful export: [`CheckReport::errors`], missing colour frames
    /// and missing models.
    pub fn problems(&self) -> usize {
        self.errors.len() + self.missing_color.len() + self.missing_models.len()
    }
}

/// A frame's colour and label files, read.
enum FrameCheck {
    Labelled,
    Unlabelled,
    Bad(String),
}

/// Checks `setup`'s three parts under `root`.
pub fn check(root: &Path, setup: Setup) -> Result<CheckReport> {
    if !root.is_dir() {
        return Err(DataError::invalid(root, "not a folder"));
    }
    let mut report = CheckReport {
        root: root.to_path_buf(),
        setup,
        ..CheckReport::default()
    };
    for subject in SUBJECTS {
        if root.join(subject).is_dir() {
            report.subjects_present.push(subject);
        } else {
            report.subjects_missing.push(subject);
        }
    }
    let mut models = BTreeMap::new();
    for part in Part::ALL {
        let index = match Index::build(root, setup, &[part]) {
            Ok(i) => i,
            Err(e) => {
                report
                    .errors
                    .push(format!("{} {}: {e}", setup.name(), part.name()));
                continue;
            }
        };
        for s in &index.sequences {
            let id = s.meta.grasped_id();
            models
                .entry(id)
                .or_insert_with(|| model_file(id).map(|p| root.join(p)));
        }
        let frames: Vec<_> = index.frames(part).collect();
        let checks: Vec<(Option<PathBuf>, FrameCheck)> = frames
            .par_iter()
            .map(|f| {
                let color = f.color();
                let missing = (!color.is_file()).then_some(color);
                let label = match read_label(&f.label()) {
                    Ok(l) if l.is_labelled() => FrameCheck::Labelled,
                    Ok(_) => FrameCheck::Unlabelled,
                    Err(e) => FrameCheck::Bad(e.to_string()),
                };
                (missing, label)
            })
            .collect();
        let mut counts = PartCheck {
            frames: frames.len(),
            sequences: index.parts[&part].sequences.len(),
            left_sequences: index
                .sequences
                .iter()
                .filter(|s| s.meta.side == Side::Left)
                .count(),
            ..PartCheck::default()
        };
        for (f, (missing, label)) in frames.iter().zip(checks) {
            report.missing_color.extend(missing);
            match label {
                FrameCheck::Labelled => {}
                FrameCheck::Unlabelled => counts.unlabelled += 1,
                FrameCheck::Bad(e) => report.errors.push(e),
            }
            counts.left += usize::from(f.sequence.meta.side == Side::Left);
        }
        report.parts.insert(part, counts);
    }
    report.missing_color.sort();
    report.missing_color.dedup();
    for (id, path) in models {
        match path {
            None => report
                .errors
                .push(format!("a meta names ycb id {id}, outside 1–21")),
            Some(p) if !p.is_file() => report.missing_models.push(p),
            Some(_) => {}
        }
    }
    Ok(report)
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "DexYCB tree {} (setup {})",
            self.root.display(),
            self.setup.name()
        )?;
        writeln!(
            f,
            "subjects: {} present, {} missing{}",
            self.subjects_present.len(),
            self.subjects_missing.len(),
            if self.subjects_missing.is_empty() {
                String::new()
            } else {
                format!(" ({})", self.subjects_missing.join(", "))
            }
        )?;
        writeln!(
            f,
            "\n{:<5} {:>9} {:>8} {:>10} {:>11} {:>14}",
            "part", "sequences", "frames", "unlabelled", "left frames", "left sequences"
        )?;
        for (part, c) in &self.parts {
            writeln!(
                f,
                "{:<5} {:>9} {:>8} {:>10} {:>11} {:>14}",
                part.name(),
                c.sequences,
                c.frames,
                c.unlabelled,
                c.left,
                c.left_sequences
            )?;
        }
        writeln!(
            f,
            "\ncolour frames missing: {}; grasped models missing: {}",
            self.missing_color.len(),
            self.missing_models.len()
        )?;
        for p in self.missing_color.iter().take(5) {
            writeln!(f, "  missing: {}", p.display())?;
        }
        for p in &self.missing_models {
            writeln!(f, "  missing model: {}", p.display())?;
        }
        for e in self.errors.iter().take(ERRORS_PRINTED) {
            writeln!(f, "error: {e}")?;
        }
        if self.errors.len() > ERRORS_PRINTED {
            writeln!(
                f,
                "… and {} more errors",
                self.errors.len() - ERRORS_PRINTED
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::synth::{write_tree, SynthConfig};
    use super::*;

    #[test]
    fn every_quirk_is_reported_and_each_bad_file_named() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("dexycb");
        let config = SynthConfig {
            subjects: vec![6],
            frames: 2,
            quirks: true,
            seed: 1,
            render: false,
        };
        let synth = write_tree(&root, &config).unwrap();
        // One colour frame and one model gone; a stray file in the subject folder.
        let seq = Index::build(&root, Setup::S1, &[Part::Val]).unwrap();
        let f = seq.frames(Part::Val).nth(5).unwrap();
        std::fs::remove_file(f.color()).unwrap();
        let model = root.join(model_file(f.sequence.meta.grasped_id()).unwrap());
        std::fs::remove_file(&model).unwrap();
        let report = check(&root, Setup::S1).unwrap();
        let val = &report.parts[&Part::Val];
        assert_eq!(val.frames, 1600);
        assert_eq!(val.unlabelled, synth.unlabelled);
        assert_eq!(val.left_sequences, synth.left_sequences);
        assert_eq!(val.left, synth.left_sequences * 16);
        assert_eq!(report.missing_color, vec![f.color()]);
        assert_eq!(report.missing_models, vec![model]);
        // s1 train and test need the other subjects; the truncated archive is named.
        assert_eq!(report.subjects_missing.len(), 9);
        let text = report.to_string();
        let truncated = synth.truncated.unwrap();
        assert!(
            report
                .errors
                .iter()
                .any(|e| e.contains(&*truncated.to_string_lossy())),
            "{text}"
        );
        assert!(
            text.contains("s1 train:") && text.contains("missing: s1 train needs"),
            "{text}"
        );
        assert_eq!(report.problems(), 2 + 1 + 1 + 1, "{text}");
        std::fs::write(root.join(SUBJECTS[6]).join("notes.txt"), "x").unwrap();
        let report = check(&root, Setup::S1).unwrap();
        let text = report.to_string();
        assert!(
            text.contains("101 entries, expected 100") && text.contains("notes.txt"),
            "{text}"
        );
    }
}
