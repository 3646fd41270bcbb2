//! The FPHA tree and a flat, deterministic index of its sequences and frames. Annotation files
//! are read only when a sequence's data is asked for ([`Index::load`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{DataError, Result};
use crate::fpha::parse::{parse_object_pose, parse_skeleton, PoseFile, SkeletonFile};
use crate::listing::sorted_dirs;

/// Colour frames: `Video_files/Subject_N/<action>/<seq>/color/color_%04d.jpeg`.
pub const VIDEO_DIR: &str = "Video_files";
/// Hand annotation folder names, in order of preference (releases and loaders differ).
pub const HAND_ANNOTATION_DIRS: [&str; 2] =
    ["Hand_pose_annotation_v1", "Hand_pose_annotation_v1_1"];
/// Object pose annotation folder names, in order of preference.
pub const OBJECT_ANNOTATION_DIRS: [&str; 2] = [
    "Object_6D_pose_annotation_v1_1",
    "Object_6D_pose_annotation_v1",
];
/// Object models: `Object_models/<name>_model/<name>_model.ply`, in metres.
pub const MODELS_DIR: &str = "Object_models";
/// Per-subject info files.
pub const SUBJECTS_INFO_DIR: &str = "Subjects_info";
/// The action-recognition split.
pub const ACTION_SPLIT_FILE: &str = "data_split_action_recognition.txt";
/// Action and object ids.
pub const ACTION_OBJECT_INFO_FILE: &str = "action_object_info.txt";
/// The objects with 6D pose annotations (HOPE-Net's FPHA subset).
pub const POSED_OBJECTS: [&str; 4] = ["juice_bottle", "liquid_soap", "milk", "salt"];
/// Colour image size `(width, height)`.
pub const COLOR_SIZE: (u32, u32) = hope_geom::camera::FPHA_COLOR_SIZE;

/// The object of an action: the action name minus its first word (`open_juice_bottle` → `juice_bottle`).
pub fn object_of_action(action: &str) -> &str {
    action.split_once('_').map_or("", |(_, rest)| rest)
}

/// Where a model may be: `<name>_model/<name>_model.ply`, and for the juice bottle also
/// `juice_model/juice_model.ply` (copies differ).
pub fn model_candidates(models_dir: &Path, object: &str) -> Vec<PathBuf> {
    let mut names = vec![object.to_string()];
    if object == "juice_bottle" {
        names.push("juice".into());
    }
    names
        .iter()
        .map(|n| {
            models_dir
                .join(format!("{n}_model"))
                .join(format!("{n}_model.ply"))
        })
        .collect()
}

/// The folders of an FPHA root that exist.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FphaRoot {
    /// The root given.
    pub root: PathBuf,
    /// `Video_files`, if present.
    pub video: Option<PathBuf>,
    /// The hand annotation folder, if present (either name).
    pub hand: Option<PathBuf>,
    /// The object pose folder, if present (either name).
    pub object: Option<PathBuf>,
    /// `Object_models`, if present.
    pub models: Option<PathBuf>,
}

impl FphaRoot {
    /// Looks at a root folder; it must exist and hold at least one known part.
    pub fn open(root: &Path) -> Result<Self> {
        if !root.is_dir() {
            return Err(DataError::invalid(root, "not a folder"));
        }
        let first = |names: &[&str]| names.iter().map(|n| root.join(n)).find(|p| p.is_dir());
        let r = FphaRoot {
            root: root.to_path_buf(),
            video: first(&[VIDEO_DIR]),
            hand: first(&HAND_ANNOTATION_DIRS),
            object: first(&OBJECT_ANNOTATION_DIRS),
            models: first(&[MODELS_DIR]),
        };
        if r.video.is_none() && r.hand.is_none() && r.object.is_none() {
            return Err(DataError::invalid(
                root,
                format!(
                    "no FPHA folder found (expected {VIDEO_DIR}, {} or {})",
                    HAND_ANNOTATION_DIRS[0], OBJECT_ANNOTATION_DIRS[0]
                ),
            ));
        }
        Ok(r)
    }

    /// Names of the parts that are absent.
    pub fn absent(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        if self.video.is_none() {
            out.push(VIDEO_DIR);
        }
        if self.hand.is_none() {
            out.push(HAND_ANNOTATION_DIRS[0]);
        }
        if self.object.is_none() {
            out.push(OBJECT_ANNOTATION_DIRS[0]);
        }
        if self.models.is_none() {
            out.push(MODELS_DIR);
        }
        out
    }
}

/// `(subject number, action, sequence)`, sorting numerically by subject and sequence.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SequenceKey {
    /// N of `Subject_N`.
    pub subject: u32,
    /// Action name.
    pub action: String,
    /// Sequence number (unpadded folder name).
    pub seq: u32,
}

impl SequenceKey {
    /// `Subject_N/<action>/<seq>`.
    pub fn rel_path(&self) -> PathBuf {
        PathBuf::from(format!("Subject_{}", self.subject))
            .join(&self.action)
            .join(self.seq.to_string())
    }

    /// The subject folder name.
    pub fn subject_name(&self) -> String {
        format!("Subject_{}", self.subject)
    }
}

/// One sequence and which of its files exist.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sequence {
    /// Subject, action, sequence.
    pub key: SequenceKey,
    /// The object if it is one of the posed objects.
    pub object: Option<String>,
    /// `skeleton.txt`, if present.
    pub skeleton: Option<PathBuf>,
    /// `object_pose.txt`, if present.
    pub object_pose: Option<PathBuf>,
    /// The `color` folder, if present.
    pub color_dir: Option<PathBuf>,
    /// The `depth` folder, if present.
    pub depth_dir: Option<PathBuf>,
}

/// One colour frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameRef {
    /// Index into [`Index::sequences`].
    pub sequence: usize,
    /// Frame index (image suffix, = skeleton frame index).
    pub frame: u32,
    /// The colour image.
    pub color: PathBuf,
    /// The depth image path (it may not exist).
    pub depth: PathBuf,
}

/// A sequence's annotations, read on demand.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceData {
    /// The parsed `skeleton.txt`.
    pub skeleton: Option<SkeletonFile>,
    /// The parsed `object_pose.txt`.
    pub object_pose: Option<PoseFile>,
}

/// Every sequence found in any of the three trees, and every colour frame, sorted by subject
/// (numerically), action, sequence (numerically) and frame.
#[derive(Debug, Clone)]
pub struct Index {
    /// The root.
    pub root: FphaRoot,
    /// Sequences, sorted.
    pub sequences: Vec<Sequence>,
    /// Colour frames, sorted.
    pub frames: Vec<FrameRef>,
    /// Folder names that did not fit the layout (e.g. a non-numeric sequence), reported.
    pub ignored: Vec<PathBuf>,
}

impl Index {
    /// Lists the tree (folders and image names only; no annotation is parsed).
    pub fn build(root: &Path) -> Result<Self> {
        let root = FphaRoot::open(root)?;
        let mut sequences: BTreeMap<SequenceKey, Sequence> = BTreeMap::new();
        let mut ignored = Vec::new();
        for (base, part) in [(&root.hand, 0), (&root.object, 1), (&root.video, 2)] {
            let Some(base) = base else { continue };
            for (key, dir) in list_sequences(base, &mut ignored)? {
                let object = object_of_action(&key.action).to_string();
                let entry = sequences.entry(key.clone()).or_insert_with(|| Sequence {
                    object: POSED_OBJECTS.contains(&object.as_str()).then_some(object),
                    key,
                    skeleton: None,
                    object_pose: None,
                    color_dir: None,
                    depth_dir: None,
                });
                match part {
                    0 => entry.skeleton = Some(dir.join("skeleton.txt")).filter(|p| p.is_file()),
                    1 => {
                        entry.object_pose =
                            Some(dir.join("object_pose.txt")).filter(|p| p.is_file())
                    }
                    _ => {
                        entry.color_dir = Some(dir.join("color")).filter(|p| p.is_dir());
                        entry.depth_dir = Some(dir.join("depth")).filter(|p| p.is_dir());
                    }
                }
            }
        }
        let sequences: Vec<Sequence> = sequences.into_values().collect();
        let mut frames = Vec::new();
        for (s, seq) in sequences.iter().enumerate() {
            let Some(color) = &seq.color_dir else {
                continue;
            };
            let mut seq_frames: Vec<(u32, PathBuf)> = Vec::new();
            for entry in std::fs::read_dir(color).map_err(DataError::io(color))? {
                let path = entry.map_err(DataError::io(color))?.path();
                match color_frame_number(&path) {
                    Some(n) => seq_frames.push((n, path)),
                    None => ignored.push(path),
                }
            }
            seq_frames.sort();
            let depth_dir = color.with_file_name("depth");
            frames.extend(seq_frames.into_iter().map(|(frame, color)| FrameRef {
                sequence: s,
                frame,
                depth: depth_dir.join(format!("depth_{frame:04}.png")),
                color,
            }));
        }
        ignored.sort();
        Ok(Index {
            root,
            sequences,
            frames,
            ignored,
        })
    }

    /// Reads and parses a sequence's annotation files.
    pub fn load(&self, sequence: usize) -> Result<SequenceData> {
        let seq = &self.sequences[sequence];
        Ok(SequenceData {
            skeleton: seq.skeleton.as_deref().map(parse_skeleton).transpose()?,
            object_pose: seq
                .object_pose
                .as_deref()
                .map(parse_object_pose)
                .transpose()?,
        })
    }

    /// The frames of one sequence (a contiguous range of [`Index::frames`]).
    pub fn frames_of(&self, sequence: usize) -> &[FrameRef] {
        let start = self.frames.partition_point(|f| f.sequence < sequence);
        let end = self.frames.partition_point(|f| f.sequence <= sequence);
        &self.frames[start..end]
    }
}

/// `color_0012.jpeg` (or .jpg/.png) → 12.
fn color_frame_number(path: &Path) -> Option<u32> {
    let name = path.file_name()?.to_str()?;
    let (stem, ext) = name.rsplit_once('.')?;
    if !["jpeg", "jpg", "png"].contains(&ext.to_ascii_lowercase().as_str()) {
        return None;
    }
    stem.strip_prefix("color_")?.parse().ok()
}

/// `base/Subject_N/<action>/<seq>` folders.
fn list_sequences(base: &Path, ignored: &mut Vec<PathBuf>) -> Result<Vec<(SequenceKey, PathBuf)>> {
    let mut out = Vec::new();
    for subject_dir in sorted_dirs(base)? {
        let name = subject_dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("");
        let Some(subject) = name.strip_prefix("Subject_").and_then(|n| n.parse().ok()) else {
            ignored.push(subject_dir);
            continue;
        };
        for action_dir in sorted_dirs(&subject_dir)? {
            let action = action_dir
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("")
                .to_string();
            for seq_dir in sorted_dirs(&action_dir)? {
                match seq_dir
                    .file_name()
                    .and_then(|n| n.to_str())
                    .and_then(|n| n.parse().ok())
                {
                    Some(seq) => out.push((
                        SequenceKey {
                            subject,
                            action: action.clone(),
                            seq,
                        },
                        seq_dir,
                    )),
                    None => ignored.push(seq_dir),
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(object_of_action("open_juice_bottle"), "juice_bottle");
        assert_eq!(object_of_action("put_salt"), "salt");
        assert_eq!(color_frame_number(Path::new("a/color_0012.jpeg")), Some(12));
        assert_eq!(color_frame_number(Path::new("a/depth_0012.png")), None);
        let c = model_candidates(Path::new("M"), "juice_bottle");
        assert_eq!(c[1], Path::new("M/juice_model/juice_model.ply"));
        let k = SequenceKey {
            subject: 2,
            action: "put_salt".into(),
            seq: 10,
        };
        assert_eq!(k.rel_path(), Path::new("Subject_2/put_salt/10"));
        // Numeric order: 2 < 10.
        assert!(
            SequenceKey {
                seq: 2,
                ..k.clone()
            } < k
        );
    }
}
