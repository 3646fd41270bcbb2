//! Validation of an H2O tree for one camera: each pose list read, every listed frame's
//! `hand_pose` and `obj_pose` parsed with their exact counts (on all cores), the unannotated
//! hands and object-less frames counted per part, missing colour frames and intrinsics named.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::index::Index;
use super::parse::{read_hand_pose, read_intrinsics, read_obj_pose};
use crate::error::Result;
use crate::part::Part;

/// The errors a report prints (all are kept).
const ERRORS_PRINTED: usize = 20;

/// One part's counts.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PartCheck {
    /// Frames the list names.
    pub listed: usize,
    /// Frames whose left hand is not annotated.
    pub left_unannotated: usize,
    /// … right hand.
    pub right_unannotated: usize,
    /// Frames whose object is background (class 0).
    pub no_object: usize,
}

/// What [`check`] found.
#[derive(Debug, Clone, Default)]
pub struct CheckReport {
    /// The root.
    pub root: PathBuf,
    /// The camera checked.
    pub camera: u8,
    /// Counts of each part whose list could be read.
    pub parts: BTreeMap<Part, PartCheck>,
    /// Colour frames missing.
    pub missing_rgb: Vec<PathBuf>,
    /// Malformed or missing files (lists, poses, intrinsics), each naming the file.
    pub errors: Vec<String>,
}

impl CheckReport {
    /// Problems: errors and missing colour frames.
    pub fn problems(&self) -> usize {
        self.errors.len() + self.missing_rgb.len()
    }
}

/// Checks `camera`'s frames of the three parts under `root`.
pub fn check(root: &Path, camera: u8) -> Result<CheckReport> {
    let mut report = CheckReport {
        root: root.to_path_buf(),
        camera,
        ..CheckReport::default()
    };
    for part in Part::ALL {
        let index = match Index::build(root, camera, &[part]) {
            Ok(i) => i,
            Err(e) => {
                report.errors.push(e.to_string());
                continue;
            }
        };
        let frames = &index.parts[&part];
        let mut counts = PartCheck {
            listed: frames.len(),
            ..PartCheck::default()
        };
        let mut cameras: Vec<PathBuf> = frames.iter().map(|f| f.intrinsics()).collect();
        cameras.sort();
        cameras.dedup();
        for c in cameras {
            if let Err(e) = read_intrinsics(&c) {
                report.errors.push(e.to_string());
            }
        }
        let read: Vec<_> = frames
            .par_iter()
            .map(|f| {
                let rgb = f.rgb();
                let missing = (!rgb.is_file()).then_some(rgb);
                (
                    missing,
                    read_hand_pose(&f.hand_pose()),
                    read_obj_pose(&f.obj_pose()),
                )
            })
            .collect();
        for (missing, hand, obj) in read {
            report.missing_rgb.extend(missing);
            match hand {
                Ok(h) => {
                    counts.left_unannotated += usize::from(h.left.is_none());
                    counts.right_unannotated += usize::from(h.right.is_none());
                }
                Err(e) => report.errors.push(e.to_string()),
            }
            match obj {
                Ok(o) => counts.no_object += usize::from(o.class == 0),
                Err(e) => report.errors.push(e.to_string()),
            }
        }
        report.parts.insert(part, counts);
    }
    Ok(report)
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "H2O tree {} (cam{})", self.root.display(), self.camera)?;
        writeln!(
            f,
            "\n{:<5} {:>7} {:>16} {:>17} {:>9}",
            "part", "listed", "left unannotated", "right unannotated", "no object"
        )?;
        for (part, c) in &self.parts {
            writeln!(
                f,
                "{:<5} {:>7} {:>16} {:>17} {:>9}",
                part.name(),
                c.listed,
                c.left_unannotated,
                c.right_unannotated,
                c.no_object
            )?;
        }
        writeln!(f, "\ncolour frames missing: {}", self.missing_rgb.len())?;
        for p in self.missing_rgb.iter().take(5) {
            writeln!(f, "  missing: {}", p.display())?;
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
