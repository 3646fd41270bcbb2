//! The frames of an HO-3D tree: `{train,evaluation}/SEQ/{rgb,meta}/NNNN.{png|jpg,pkl}`, from
//! `train.txt` / `evaluation.txt` when present, else from the `rgb/` folders.

use std::path::{Path, PathBuf};

use super::{Subset, RGB_EXTENSIONS};
use crate::error::{DataError, Result};
use crate::listing::{sorted_dirs, sorted_stems};

/// One frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// Train or evaluation.
    pub subset: Subset,
    /// Sequence name (e.g. `ABF10`).
    pub sequence: String,
    /// Frame name (e.g. `0000`).
    pub frame: String,
    /// The RGB image (it may be missing; see [`Index::missing_rgb`]).
    pub rgb: PathBuf,
    /// The meta pickle.
    pub meta: PathBuf,
}

/// All frames, sorted by subset, sequence and frame.
#[derive(Debug, Clone, Default)]
pub struct Index {
    /// The root.
    pub root: PathBuf,
    /// Frames.
    pub frames: Vec<Frame>,
    /// Subsets whose frame list came from `train.txt` / `evaluation.txt`.
    pub from_lists: Vec<Subset>,
    /// Listed frames whose RGB image is missing.
    pub missing_rgb: Vec<String>,
    /// Subsets that are absent.
    pub absent: Vec<&'static str>,
}

impl Index {
    /// Lists a tree.
    pub fn build(root: &Path) -> Result<Self> {
        if !root.is_dir() {
            return Err(DataError::invalid(root, "not a folder"));
        }
        let mut index = Index {
            root: root.to_path_buf(),
            ..Default::default()
        };
        for subset in [Subset::Train, Subset::Evaluation] {
            let dir = root.join(subset.dir());
            if !dir.is_dir() {
                index.absent.push(subset.dir());
                continue;
            }
            let list = root.join(format!("{}.txt", subset.dir()));
            let mut entries: Vec<(String, String)> = Vec::new();
            if list.is_file() {
                index.from_lists.push(subset);
                let text = std::fs::read_to_string(&list).map_err(DataError::io(&list))?;
                for (i, line) in text.lines().enumerate() {
                    let line = line.trim();
                    if line.is_empty() {
                        continue;
                    }
                    let (seq, frame) = line.split_once('/').ok_or_else(|| DataError::Parse {
                        path: list.clone(),
                        line: i + 1,
                        message: format!("expected SEQ/NNNN, got '{line}'"),
                    })?;
                    entries.push((seq.to_string(), frame.to_string()));
                }
            } else {
                for seq_dir in sorted_dirs(&dir)? {
                    let seq = seq_dir
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    let rgb = seq_dir.join("rgb");
                    if !rgb.is_dir() {
                        continue;
                    }
                    for stem in sorted_stems(&rgb, &RGB_EXTENSIONS)? {
                        entries.push((seq.clone(), stem));
                    }
                }
            }
            entries.sort();
            entries.dedup();
            for (sequence, frame) in entries {
                let seq_dir = dir.join(&sequence);
                let rgb = RGB_EXTENSIONS
                    .iter()
                    .map(|e| seq_dir.join("rgb").join(format!("{frame}.{e}")))
                    .find(|p| p.is_file());
                let rgb = match rgb {
                    Some(p) => p,
                    None => {
                        index
                            .missing_rgb
                            .push(format!("{}/{sequence}/rgb/{frame}.png|jpg", subset.dir()));
                        seq_dir
                            .join("rgb")
                            .join(format!("{frame}.{}", RGB_EXTENSIONS[0]))
                    }
                };
                let meta = seq_dir.join("meta").join(format!("{frame}.pkl"));
                index.frames.push(Frame {
                    subset,
                    sequence,
                    frame,
                    rgb,
                    meta,
                });
            }
        }
        if index.absent.len() == 2 {
            return Err(DataError::invalid(
                root,
                "no HO-3D folder found (expected train/ or evaluation/)",
            ));
        }
        Ok(index)
    }
}
