//! Parsers of FPHA's text files. Every error names the file and the 1-based line.
//!
//! Quirks handled (see `shared/docs/datasets.md`): empty files (three real `skeleton.txt` are
//! empty) and CRLF line endings (one real file) are accepted and reported through
//! [`TextInfo`]; numbers may be separated by any run of whitespace and use any float syntax.

use std::path::{Path, PathBuf};

use hope_geom::skeleton::{FPHA_TO_HOPE, NUM_HAND_JOINTS};

use crate::error::{DataError, Result};

/// Facts about a text file worth reporting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TextInfo {
    /// No data line at all.
    pub empty: bool,
    /// Lines end in `\r\n`.
    pub crlf: bool,
}

/// One frame of `skeleton.txt`: 21 joints in FPHA's native order, mm, depth-camera ("world")
/// frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkeletonFrame {
    /// Frame index (the image suffix).
    pub frame: u32,
    /// Joints in native order (Wrist, TMCP, IMCP, MMCP, RMCP, PMCP, TPIP, TDIP, TTIP, …).
    pub native: [[f64; 3]; NUM_HAND_JOINTS],
}

impl SkeletonFrame {
    /// Joints in HOPE order (`hope[k] = native[FPHA_TO_HOPE[k]]`).
    pub fn hope_order(&self) -> [[f64; 3]; NUM_HAND_JOINTS] {
        std::array::from_fn(|k| self.native[FPHA_TO_HOPE[k]])
    }
}

/// A parsed `skeleton.txt`.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonFile {
    /// The file.
    pub path: PathBuf,
    /// Frames in file order (frame indices strictly increasing).
    pub frames: Vec<SkeletonFrame>,
    /// Empty / CRLF.
    pub info: TextInfo,
}

/// One frame of `object_pose.txt`: the 4×4 model (mm) → world matrix listed column by column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFrame {
    /// Frame index.
    pub frame: u32,
    /// The 16 values as read, in f64.
    pub column_major: [f64; 16],
    /// The same text read as f32 — what the official script uses (`astype(np.float32)`).
    pub column_major_f32: [f32; 16],
}

/// A parsed `object_pose.txt`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseFile {
    /// The file.
    pub path: PathBuf,
    /// Frames in file order (frame indices strictly increasing).
    pub frames: Vec<PoseFrame>,
    /// Empty / CRLF.
    pub info: TextInfo,
}

/// Reads a text file, noting CRLF endings.
pub(crate) fn read_text(path: &Path) -> Result<(String, TextInfo)> {
    let text = std::fs::read_to_string(path).map_err(DataError::io(path))?;
    let crlf = text.contains("\r\n");
    let empty = text.trim().is_empty();
    Ok((text, TextInfo { empty, crlf }))
}

/// Non-blank lines with their 1-based numbers, `\r` stripped.
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty())
}

/// `FFFF` + a fixed number of finite values per line, frame indices strictly increasing.
fn parse_frames<const N: usize>(
    text: &str,
    path: &Path,
    what: &str,
    mut f: impl FnMut(u32, &[&str], usize) -> Result<()>,
) -> Result<()> {
    let mut last: Option<u32> = None;
    let mut fields: Vec<&str> = Vec::with_capacity(N + 1);
    for (line, content) in data_lines(text) {
        let err = |message: String| DataError::Parse {
            path: path.to_path_buf(),
            line,
            message,
        };
        fields.clear();
        fields.extend(content.split_ascii_whitespace());
        if fields.len() != N + 1 {
            return Err(err(format!(
                "{what}: expected {} fields (frame index + {N} numbers), got {}",
                N + 1,
                fields.len()
            )));
        }
        let frame: u32 = fields[0].parse().map_err(|_| {
            err(format!(
                "frame index '{}' is not a non-negative integer",
                fields[0]
            ))
        })?;
        if let Some(prev) = last {
            if frame <= prev {
                return Err(err(format!(
                    "frame index {frame} out of order (after {prev})"
                )));
            }
        }
        last = Some(frame);
        f(frame, &fields[1..], line)?;
    }
    Ok(())
}

fn number(field: &str, path: &Path, line: usize, k: usize) -> Result<f64> {
    let v: f64 = field.parse().map_err(|_| DataError::Parse {
        path: path.to_path_buf(),
        line,
        message: format!("value {} ('{field}') is not a number", k + 1),
    })?;
    if !v.is_finite() {
        return Err(DataError::Parse {
            path: path.to_path_buf(),
            line,
            message: format!("value {} is not finite ({field})", k + 1),
        });
    }
    Ok(v)
}

/// Parses `skeleton.txt` text (`FFFF x1 y1 z1 … x21 y21 z21`).
pub fn parse_skeleton_str(text: &str, path: &Path, info: TextInfo) -> Result<SkeletonFile> {
    let mut frames = Vec::new();
    parse_frames::<{ 3 * NUM_HAND_JOINTS }>(text, path, "skeleton line", |frame, values, line| {
        let mut native = [[0.0; 3]; NUM_HAND_JOINTS];
        for (k, field) in values.iter().enumerate() {
            native[k / 3][k % 3] = number(field, path, line, k)?;
        }
        frames.push(SkeletonFrame { frame, native });
        Ok(())
    })?;
    Ok(SkeletonFile {
        path: path.to_path_buf(),
        frames,
        info,
    })
}

/// Reads and parses a `skeleton.txt`.
pub fn parse_skeleton(path: &Path) -> Result<SkeletonFile> {
    let (text, info) = read_text(path)?;
    parse_skeleton_str(&text, path, info)
}

/// Parses `object_pose.txt` text (`FFFF` + 16 numbers, column by column).
pub fn parse_object_pose_str(text: &str, path: &Path, info: TextInfo) -> Result<PoseFile> {
    let mut frames = Vec::new();
    parse_frames::<16>(text, path, "object pose line", |frame, values, line| {
        let mut column_major = [0.0; 16];
        let mut column_major_f32 = [0.0f32; 16];
        for (k, field) in values.iter().enumerate() {
            column_major[k] = number(field, path, line, k)?;
            // Parsing the text as f32 directly rounds once, as numpy's astype(np.float32) does.
            column_major_f32[k] = field.parse().unwrap_or(column_major[k] as f32);
        }
        frames.push(PoseFrame {
            frame,
            column_major,
            column_major_f32,
        });
        Ok(())
    })?;
    Ok(PoseFile {
        path: path.to_path_buf(),
        frames,
        info,
    })
}

/// Reads and parses an `object_pose.txt`.
pub fn parse_object_pose(path: &Path) -> Result<PoseFile> {
    let (text, info) = read_text(path)?;
    parse_object_pose_str(&text, path, info)
}

/// `data_split_action_recognition.txt`: `Training N`, N lines `Subject_k/<action>/<seq> <label>`,
/// `Test M`, M lines.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ActionSplitFile {
    /// Training sequences `(subject, action, seq)` with their 0-based labels.
    pub train: Vec<((String, String, u32), u32)>,
    /// Test sequences.
    pub test: Vec<((String, String, u32), u32)>,
}

/// Parses the action-recognition split file.
pub fn parse_action_split(path: &Path) -> Result<ActionSplitFile> {
    let (text, _) = read_text(path)?;
    let mut out = ActionSplitFile::default();
    let mut current: Option<(bool, usize, usize)> = None; // (is_train, declared, header line)
    let finish = |cur: Option<(bool, usize, usize)>, out: &ActionSplitFile| -> Result<()> {
        if let Some((train, declared, line)) = cur {
            let got = if train {
                out.train.len()
            } else {
                out.test.len()
            };
            if got != declared {
                return Err(DataError::Parse {
                    path: path.to_path_buf(),
                    line,
                    message: format!("header declares {declared} sequences, {got} follow"),
                });
            }
        }
        Ok(())
    };
    for (line, content) in data_lines(&text) {
        let err = |message: String| DataError::Parse {
            path: path.to_path_buf(),
            line,
            message,
        };
        let fields: Vec<&str> = content.split_ascii_whitespace().collect();
        match fields.as_slice() {
            [head @ ("Training" | "Test"), n] => {
                finish(current, &out)?;
                let n: usize = n
                    .parse()
                    .map_err(|_| err(format!("count '{n}' is not an integer")))?;
                current = Some((*head == "Training", n, line));
            }
            [seq, label] => {
                let Some((train, _, _)) = current else {
                    return Err(err(
                        "sequence before a 'Training N' or 'Test N' header".into()
                    ));
                };
                let parts: Vec<&str> = seq.split('/').collect();
                let [subject, action, idx] = parts[..] else {
                    return Err(err(format!(
                        "expected Subject_k/<action>/<seq>, got '{seq}'"
                    )));
                };
                let idx: u32 = idx
                    .parse()
                    .map_err(|_| err(format!("sequence '{idx}' is not an integer")))?;
                let label: u32 = label
                    .parse()
                    .map_err(|_| err(format!("label '{label}' is not an integer")))?;
                let entry = ((subject.to_string(), action.to_string(), idx), label);
                if train {
                    out.train.push(entry)
                } else {
                    out.test.push(entry)
                }
            }
            _ => {
                return Err(err(format!(
                    "expected 'Training N', 'Test N' or '<sequence> <label>', got '{content}'"
                )))
            }
        }
    }
    finish(current, &out)?;
    Ok(out)
}

/// One line of `action_object_info.txt` (1-based ids, irregular whitespace).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ActionInfo {
    /// 1-based action id.
    pub action_id: u32,
    /// Action name.
    pub action: String,
    /// Remaining fields (object id and name).
    pub rest: Vec<String>,
}

/// Parses `action_object_info.txt`; a header line (first field not a number) is skipped.
pub fn parse_action_object_info(path: &Path) -> Result<Vec<ActionInfo>> {
    let (text, _) = read_text(path)?;
    let mut out = Vec::new();
    for (line, content) in data_lines(&text) {
        let fields: Vec<&str> = content.split_ascii_whitespace().collect();
        match fields[0].parse::<u32>() {
            Ok(action_id) if fields.len() >= 2 => out.push(ActionInfo {
                action_id,
                action: fields[1].to_string(),
                rest: fields[2..].iter().map(|s| s.to_string()).collect(),
            }),
            Err(_) if out.is_empty() => continue, // the header
            _ => {
                return Err(DataError::Parse {
                    path: path.to_path_buf(),
                    line,
                    message: format!("expected '<id> <action> …', got '{content}'"),
                })
            }
        }
    }
    Ok(out)
}

/// Parses `Subjects_info/Subject_N_info.txt`: 3 header lines, then `<action> <seq>  <frames>`.
pub fn parse_subject_info(path: &Path) -> Result<Vec<(String, u32, u32)>> {
    let (text, _) = read_text(path)?;
    let mut out = Vec::new();
    for (i, content) in text.lines().enumerate().skip(3) {
        let line = i + 1;
        let fields: Vec<&str> = content.split_ascii_whitespace().collect();
        if fields.is_empty() {
            continue;
        }
        let err = |m: String| DataError::Parse {
            path: path.to_path_buf(),
            line,
            message: m,
        };
        let [action, seq, frames] = fields[..] else {
            return Err(err(format!(
                "expected '<action> <seq> <frames>', got '{}'",
                content.trim_end()
            )));
        };
        let seq = seq
            .parse()
            .map_err(|_| err(format!("sequence '{seq}' is not an integer")))?;
        let frames = frames
            .parse()
            .map_err(|_| err(format!("frame count '{frames}' is not an integer")))?;
        out.push((action.to_string(), seq, frames));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn skeleton_line(frame: u32, base: f64) -> String {
        let mut s = format!("{frame:04}");
        for k in 0..63 {
            s += &format!(" {:.6}", base + k as f64);
        }
        s
    }

    #[test]
    fn skeleton_parses_with_crlf_and_reorders() {
        let text = format!(
            "{}\r\n{}\r\n",
            skeleton_line(0, 0.0),
            skeleton_line(1, 100.0)
        );
        let f = parse_skeleton_str(
            &text,
            Path::new("s.txt"),
            TextInfo {
                crlf: true,
                empty: false,
            },
        )
        .unwrap();
        assert_eq!(f.frames.len(), 2);
        assert_eq!(f.frames[1].native[1], [103.0, 104.0, 105.0]);
        // HOPE joint 2 (thumb PIP) is native joint 6.
        assert_eq!(f.frames[0].hope_order()[2], f.frames[0].native[6]);
    }

    #[test]
    fn skeleton_errors_name_file_and_line() {
        let bad_count = format!("{}\n0001 1 2 3\n", skeleton_line(0, 0.0));
        let err = parse_skeleton_str(&bad_count, Path::new("a/skeleton.txt"), TextInfo::default())
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("a/skeleton.txt:2:") && err.contains("expected 64 fields"),
            "{err}"
        );
        let nan = skeleton_line(0, 0.0).replace(" 5.000000", " nan");
        let err = parse_skeleton_str(&nan, Path::new("s"), TextInfo::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains(":1:") && err.contains("not finite"), "{err}");
        let word = skeleton_line(0, 0.0).replace(" 5.000000", " x");
        assert!(
            parse_skeleton_str(&word, Path::new("s"), TextInfo::default())
                .unwrap_err()
                .to_string()
                .contains("not a number")
        );
        let order = format!("{}\n{}\n", skeleton_line(3, 0.0), skeleton_line(2, 0.0));
        let err = parse_skeleton_str(&order, Path::new("s"), TextInfo::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains(":2:") && err.contains("out of order"), "{err}");
        assert!(parse_skeleton_str("", Path::new("s"), TextInfo::default())
            .unwrap()
            .frames
            .is_empty());
    }

    #[test]
    fn object_pose_any_whitespace_and_f32() {
        let text =
            "0000\t1 0 0 0  0 1 0 0 0 0 1 0 10.1 20 30 1\n0002 1e0 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n";
        let f = parse_object_pose_str(text, Path::new("p.txt"), TextInfo::default()).unwrap();
        assert_eq!(f.frames[1].frame, 2);
        assert_eq!(f.frames[0].column_major[12], 10.1);
        assert_eq!(f.frames[0].column_major_f32[12], 10.1f32);
        assert!(parse_object_pose_str("0000 1 2\n", Path::new("p"), TextInfo::default()).is_err());
    }
}
