//! The frames of a DexYCB split in the toolkit's order (`DexYCBDataset(setup, split)`): the
//! split's subjects in order, each subject's sequences at the split's positions of its sorted
//! folder listing, then the split's cameras, then the frames `0..num_frames`. A frame's
//! position in that order is its dataset index (what the HPE evaluator's results file names).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::meta::{read_betas, read_intrinsics, read_meta, Intrinsics, SequenceMeta};
use super::split::Setup;
use super::{
    color_file, intrinsics_file, label_file, mano_file, SEQUENCES_PER_SUBJECT, SERIALS, SUBJECTS,
};
use crate::error::{DataError, Result};
use crate::part::Part;

/// One sequence: `<root>/<subject>/<name>/`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    /// Index into [`SUBJECTS`].
    pub subject: usize,
    /// Folder name (`YYYYMMDD_HHMMSS`).
    pub name: String,
    /// The folder.
    pub dir: PathBuf,
    /// Its `meta.yml`.
    pub meta: SequenceMeta,
    /// The subject's MANO shape (`calibration/mano_<calib>/mano.yml`).
    pub betas: Vec<f64>,
}

/// The frames of one part: sequences (indices into [`Index::sequences`]) × cameras × frames.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PartFrames {
    /// Sequences in order.
    pub sequences: Vec<usize>,
    /// Cameras (indices into [`SERIALS`]) in order.
    pub serials: Vec<usize>,
}

/// A split's frames, one [`PartFrames`] per part asked for.
#[derive(Debug, Clone)]
pub struct Index {
    /// The root.
    pub root: PathBuf,
    /// The setup.
    pub setup: Setup,
    /// Every sequence a part uses (each once).
    pub sequences: Vec<Sequence>,
    /// The colour intrinsics of every camera a part uses, by index into [`SERIALS`].
    pub intrinsics: BTreeMap<usize, Intrinsics>,
    /// The parts.
    pub parts: BTreeMap<Part, PartFrames>,
}

/// One frame of a part.
#[derive(Debug, Clone, Copy)]
pub struct FrameRef<'a> {
    /// Its dataset index in the part (the toolkit's `idx`).
    pub index: usize,
    /// Its sequence.
    pub sequence: &'a Sequence,
    /// Its camera (index into [`SERIALS`]).
    pub serial: usize,
    /// Its frame number.
    pub frame: u32,
}

impl FrameRef<'_> {
    /// `<sequence>/<serial>/`.
    pub fn dir(&self) -> PathBuf {
        self.sequence.dir.join(SERIALS[self.serial])
    }

    /// The colour frame.
    pub fn color(&self) -> PathBuf {
        self.dir().join(color_file(self.frame))
    }

    /// The label archive.
    pub fn label(&self) -> PathBuf {
        self.dir().join(label_file(self.frame))
    }
}

/// A subject's sequence folders: the sorted names of every entry of `dir` (the toolkit sorts
/// `os.listdir`, files included), which must number [`SEQUENCES_PER_SUBJECT`].
pub fn subject_sequences(dir: &Path) -> Result<Vec<String>> {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(DataError::io(dir))? {
        let entry = entry.map_err(DataError::io(dir))?;
        names.push(entry.file_name().to_string_lossy().into_owned());
    }
    names.sort();
    if names.len() != SEQUENCES_PER_SUBJECT {
        let files: Vec<&String> = names.iter().filter(|n| !dir.join(n).is_dir()).collect();
        return Err(DataError::invalid(
            dir,
            format!(
                "{} entries, expected {SEQUENCES_PER_SUBJECT} sequence folders (the splits pick \
                 sequences by position){}",
                names.len(),
                if files.is_empty() {
                    String::new()
                } else {
                    format!("; not folders: {files:?}")
                }
            ),
        ));
    }
    Ok(names)
}

impl Index {
    /// Indexes the `parts` of `setup` under `root`: reads each sequence's meta, its MANO
    /// calibration and the cameras' intrinsics, as the toolkit's constructor does. A subject
    /// folder a part needs that is missing or does not hold 100 entries, or an unreadable YAML
    /// file, is an error naming it.
    pub fn build(root: &Path, setup: Setup, parts: &[Part]) -> Result<Self> {
        if !root.is_dir() {
            return Err(DataError::invalid(root, "not a folder"));
        }
        let mut index = Index {
            root: root.to_path_buf(),
            setup,
            sequences: Vec::new(),
            intrinsics: BTreeMap::new(),
            parts: BTreeMap::new(),
        };
        let mut listed: BTreeMap<usize, Vec<String>> = BTreeMap::new();
        let mut by_dir: BTreeMap<PathBuf, usize> = BTreeMap::new();
        let mut betas: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        for &part in parts {
            let selection = setup.selection(part);
            let mut frames = PartFrames {
                sequences: Vec::new(),
                serials: selection.serials.clone(),
            };
            for &s in &selection.serials {
                if let std::collections::btree_map::Entry::Vacant(e) = index.intrinsics.entry(s) {
                    e.insert(read_intrinsics(&root.join(intrinsics_file(SERIALS[s])))?);
                }
            }
            for &subject in &selection.subjects {
                let subject_dir = root.join(SUBJECTS[subject]);
                if let std::collections::btree_map::Entry::Vacant(e) = listed.entry(subject) {
                    if !subject_dir.is_dir() {
                        return Err(DataError::invalid(
                            &subject_dir,
                            format!(
                                "missing: {} {} needs subject {} (or ask for other parts)",
                                setup.name(),
                                part.name(),
                                SUBJECTS[subject]
                            ),
                        ));
                    }
                    e.insert(subject_sequences(&subject_dir)?);
                }
                for &position in &selection.sequences {
                    let name = &listed[&subject][position];
                    let dir = subject_dir.join(name);
                    if let Some(&i) = by_dir.get(&dir) {
                        frames.sequences.push(i);
                        continue;
                    }
                    let meta = read_meta(&dir.join(super::META_FILE))?;
                    if !betas.contains_key(&meta.mano_calib) {
                        let b = read_betas(&root.join(mano_file(&meta.mano_calib)))?;
                        betas.insert(meta.mano_calib.clone(), b);
                    }
                    index.sequences.push(Sequence {
                        subject,
                        name: name.clone(),
                        betas: betas[&meta.mano_calib].clone(),
                        dir: dir.clone(),
                        meta,
                    });
                    by_dir.insert(dir, index.sequences.len() - 1);
                    frames.sequences.push(index.sequences.len() - 1);
                }
            }
            index.parts.insert(part, frames);
        }
        Ok(index)
    }

    /// Frames of `part` (0 when it was not indexed).
    pub fn len(&self, part: Part) -> usize {
        self.parts.get(&part).map_or(0, |p| {
            p.sequences
                .iter()
                .map(|&s| self.sequences[s].meta.num_frames as usize * p.serials.len())
                .sum()
        })
    }

    /// No frame in any part.
    pub fn is_empty(&self) -> bool {
        Part::ALL.iter().all(|&p| self.len(p) == 0)
    }

    /// The frames of `part` in dataset-index order.
    pub fn frames(&self, part: Part) -> impl Iterator<Item = FrameRef<'_>> + '_ {
        let p = self.parts.get(&part);
        let sequences = p.map_or(&[][..], |p| &p.sequences[..]);
        let serials = p.map_or(&[][..], |p| &p.serials[..]);
        sequences
            .iter()
            .flat_map(move |&s| {
                let sequence = &self.sequences[s];
                serials.iter().flat_map(move |&serial| {
                    (0..sequence.meta.num_frames).map(move |frame| (sequence, serial, frame))
                })
            })
            .enumerate()
            .map(|(index, (sequence, serial, frame))| FrameRef {
                index,
                sequence,
                serial,
                frame,
            })
    }
}
