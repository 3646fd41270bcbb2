//! The frames of an ObMan tree: `{train,val,test}/{rgb,meta}/%08d.{jpg,pkl}`, sparse ids.

use std::path::{Path, PathBuf};

use crate::error::{DataError, Result};
use crate::listing::sorted_stems;
use crate::part::Part;

/// One frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// train, val or test.
    pub part: Part,
    /// The id (file stem, e.g. `00000012`).
    pub id: String,
    /// RGB image path (`rgb/<id>.jpg`).
    pub rgb: PathBuf,
    /// Meta pickle.
    pub meta: PathBuf,
}

/// Every frame of an ObMan tree.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Index {
    /// The ObMan root.
    pub root: PathBuf,
    /// Frames of `train`, then `val`, then `test`, ids sorted in each.
    pub frames: Vec<Frame>,
}

impl Index {
    /// Lists `root/{train,val,test}/meta/*.pkl`, ids sorted; an error when none of the three
    /// folders exists.
    pub fn build(root: &Path) -> Result<Self> {
        Ok(Index {
            root: root.to_path_buf(),
            frames: list_frames(root)?,
        })
    }
}

fn list_frames(root: &Path) -> Result<Vec<Frame>> {
    let mut frames = Vec::new();
    let mut found = false;
    for part in Part::ALL {
        let meta_dir = root.join(part.name()).join("meta");
        if !meta_dir.is_dir() {
            continue;
        }
        found = true;
        for id in sorted_stems(&meta_dir, &["pkl"])? {
            frames.push(Frame {
                part,
                rgb: root.join(part.name()).join("rgb").join(format!("{id}.jpg")),
                meta: meta_dir.join(format!("{id}.pkl")),
                id,
            });
        }
    }
    if !found {
        return Err(DataError::invalid(
            root,
            "no ObMan split found (expected train/meta, val/meta or test/meta)",
        ));
    }
    Ok(frames)
}
