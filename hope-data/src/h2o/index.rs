//! The frames of an H2O tree, from the release's pose lists (`pose_lists/pose_{part}.txt`: its
//! train = subjects 1, 2 and subject3/{h1,h2,k1}; val = subject3/{k2,o1,o2}; test = subject 4),
//! in list order. The lists name the egocentric camera (`cam4`); another camera's frames are
//! the same numbers in its folder (the cameras are synchronised).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::pose_list;
use crate::error::{DataError, Result};
use crate::part::Part;

/// One frame of one camera.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// `subjectN/scene/seq`, as the list names it.
    pub sequence: String,
    /// The camera folder (`<root>/<sequence>/cam<c>`).
    pub camera_dir: PathBuf,
    /// The frame number's six digits.
    pub number: String,
}

impl Frame {
    /// `cam<c>/rgb/<number>.png`.
    pub fn rgb(&self) -> PathBuf {
        self.camera_dir
            .join("rgb")
            .join(format!("{}.png", self.number))
    }

    /// `cam<c>/hand_pose/<number>.txt`.
    pub fn hand_pose(&self) -> PathBuf {
        self.camera_dir
            .join("hand_pose")
            .join(format!("{}.txt", self.number))
    }

    /// `cam<c>/obj_pose/<number>.txt`.
    pub fn obj_pose(&self) -> PathBuf {
        self.camera_dir
            .join("obj_pose")
            .join(format!("{}.txt", self.number))
    }

    /// `cam<c>/cam_intrinsics.txt`.
    pub fn intrinsics(&self) -> PathBuf {
        self.camera_dir.join(super::INTRINSICS_FILE)
    }
}

/// The listed frames of each part, for one camera.
#[derive(Debug, Clone)]
pub struct Index {
    /// The root.
    pub root: PathBuf,
    /// The camera (0–4).
    pub camera: u8,
    /// Frames per part, in list order.
    pub parts: BTreeMap<Part, Vec<Frame>>,
}

/// One line of a pose list: `subjectN/scene/seq/cam4/rgb/NNNNNN.png` → (sequence, number).
fn parse_line(list: &Path, line: usize, text: &str) -> Result<(String, String)> {
    let bad = || DataError::Parse {
        path: list.to_path_buf(),
        line,
        message: format!("expected subjectN/scene/seq/cam4/rgb/NNNNNN.png, got '{text}'"),
    };
    let parts: Vec<&str> = text.split('/').collect();
    match parts.as_slice() {
        [subject, scene, seq, "cam4", "rgb", file] if subject.starts_with("subject") => {
            let number = file.strip_suffix(".png").ok_or_else(bad)?;
            if number.len() != 6 || !number.bytes().all(|b| b.is_ascii_digit()) {
                return Err(bad());
            }
            Ok((format!("{subject}/{scene}/{seq}"), number.to_string()))
        }
        _ => Err(bad()),
    }
}

impl Index {
    /// Reads the pose lists of `parts` under `root` for `camera`. A missing list is an error
    /// naming it (the lists come with the release's code, github taeinkwon/h2odataset).
    pub fn build(root: &Path, camera: u8, parts: &[Part]) -> Result<Self> {
        if !root.is_dir() {
            return Err(DataError::invalid(root, "not a folder"));
        }
        if camera >= super::CAMERAS {
            return Err(DataError::invalid(
                root,
                format!("camera {camera}: H2O has cam0–cam4"),
            ));
        }
        let mut index = Index {
            root: root.to_path_buf(),
            camera,
            parts: BTreeMap::new(),
        };
        for &part in parts {
            let list = root.join(pose_list(part));
            let text = std::fs::read_to_string(&list).map_err(|e| {
                DataError::invalid(
                    &list,
                    format!(
                        "{e} (the release's pose lists, pose_lists/ of github \
                         taeinkwon/h2odataset, belong here)"
                    ),
                )
            })?;
            let mut frames = Vec::new();
            for (i, line) in text.lines().enumerate() {
                let line_text = line.trim();
                if line_text.is_empty() {
                    continue;
                }
                let (sequence, number) = parse_line(&list, i + 1, line_text)?;
                frames.push(Frame {
                    camera_dir: root.join(&sequence).join(format!("cam{camera}")),
                    sequence,
                    number,
                });
            }
            index.parts.insert(part, frames);
        }
        Ok(index)
    }

    /// Frames of all parts.
    pub fn len(&self) -> usize {
        self.parts.values().map(Vec::len).sum()
    }

    /// No frame.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_lines_parse_and_a_bad_one_is_named() {
        let list = Path::new("pose_lists/pose_val.txt");
        assert_eq!(
            parse_line(list, 1, "subject3/k2/0/cam4/rgb/000020.png").unwrap(),
            ("subject3/k2/0".to_string(), "000020".to_string())
        );
        let e = parse_line(list, 7, "subject3/k2/0/cam1/rgb/000020.png")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("pose_lists/pose_val.txt:7: expected subjectN/"),
            "{e}"
        );
        assert!(parse_line(list, 1, "subject3/k2/0/cam4/rgb/20.png").is_err());
    }
}
