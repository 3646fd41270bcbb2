//! H2O's one-line text files, with their exact counts: `hand_pose` (128 numbers: left flag +
//! 21×3, right flag + 21×3, metres; OpenPose joint order, which is HOPE's — the authors in
//! taeinkwon/h2odataset issues #13 and #22), `obj_pose` (64: the class,
//! then 21 points: 0 the centre, 1–8 the corners, 9–20 the edge midpoints) and
//! `cam_intrinsics.txt` (`fx fy cx cy width height`). A wrong count or a word that is no
//! number is an error naming the file, the line and what was expected.

use std::path::Path;

use hope_geom::skeleton::NUM_HAND_JOINTS;

use crate::error::{DataError, Result};

/// Numbers in a `hand_pose` file.
pub const HAND_POSE_NUMBERS: usize = 2 * (1 + 3 * NUM_HAND_JOINTS);
/// Numbers in an `obj_pose` file.
pub const OBJ_POSE_NUMBERS: usize = 1 + 3 * OBJ_POSE_POINTS;
/// Points in an `obj_pose` file: the centre, 8 corners, 12 edge midpoints.
pub const OBJ_POSE_POINTS: usize = 21;
/// Numbers in `cam_intrinsics.txt`.
pub const INTRINSICS_NUMBERS: usize = 6;

/// A frame's two hands (m, camera frame, HOPE order); `None` where the flag is 0.
#[derive(Debug, Clone, PartialEq)]
pub struct HandPose {
    /// The left hand.
    pub left: Option<[[f64; 3]; NUM_HAND_JOINTS]>,
    /// The right hand.
    pub right: Option<[[f64; 3]; NUM_HAND_JOINTS]>,
}

/// A frame's object: its class and 21 points (m, camera frame).
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectPose {
    /// Index into [`super::OBJECT_CLASSES`] (0: no object).
    pub class: u8,
    /// Centre, corners 1–8, edge midpoints.
    pub points: [[f64; 3]; OBJ_POSE_POINTS],
}

/// A camera's pinhole intrinsics, px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x.
    pub fx: f64,
    /// Focal length along y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
    /// Image width.
    pub width: f64,
    /// Image height.
    pub height: f64,
}

impl Intrinsics {
    /// `(fx·x/z + cx, fy·y/z + cy)` of a camera-frame point (m).
    pub fn project(&self, p: [f64; 3]) -> [f64; 2] {
        [
            self.fx * p[0] / p[2] + self.cx,
            self.fy * p[1] / p[2] + self.cy,
        ]
    }
}

/// The numbers of a one-line file, exactly `count` of them.
pub fn numbers(path: &Path, text: &str, count: usize, what: &str) -> Result<Vec<f64>> {
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .collect();
    let (line, body) = match lines.as_slice() {
        [(i, l)] => (i + 1, *l),
        [] => {
            return Err(DataError::invalid(
                path,
                format!("empty, expected {count} numbers ({what})"),
            ))
        }
        [_, (i, _), ..] => {
            return Err(DataError::Parse {
                path: path.to_path_buf(),
                line: i + 1,
                message: format!("a second line; expected one line of {count} numbers ({what})"),
            })
        }
    };
    let parse_err = |message: String| DataError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let values = body
        .split_whitespace()
        .enumerate()
        .map(|(k, w)| {
            w.parse::<f64>()
                .map_err(|_| parse_err(format!("number {} '{w}' is not a number", k + 1)))
        })
        .collect::<Result<Vec<f64>>>()?;
    if values.len() != count {
        return Err(parse_err(format!(
            "{} numbers, expected {count} ({what})",
            values.len()
        )));
    }
    Ok(values)
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(DataError::io(path))
}

fn flag(path: &Path, v: f64, hand: &str) -> Result<bool> {
    match v {
        0.0 => Ok(false),
        1.0 => Ok(true),
        _ => Err(DataError::Parse {
            path: path.to_path_buf(),
            line: 1,
            message: format!("{hand} hand flag {v}, expected 0 or 1"),
        }),
    }
}

fn joints(values: &[f64]) -> [[f64; 3]; NUM_HAND_JOINTS] {
    std::array::from_fn(|j| [values[3 * j], values[3 * j + 1], values[3 * j + 2]])
}

/// Parses a `hand_pose` file's text.
pub fn parse_hand_pose(path: &Path, text: &str) -> Result<HandPose> {
    let v = numbers(
        path,
        text,
        HAND_POSE_NUMBERS,
        "left flag + 21×3, right flag + 21×3",
    )?;
    let half = HAND_POSE_NUMBERS / 2;
    let (l, r) = v.split_at(half);
    Ok(HandPose {
        left: flag(path, l[0], "left")?.then(|| joints(&l[1..])),
        right: flag(path, r[0], "right")?.then(|| joints(&r[1..])),
    })
}

/// Reads a `hand_pose` file.
pub fn read_hand_pose(path: &Path) -> Result<HandPose> {
    parse_hand_pose(path, &read(path)?)
}

/// Parses an `obj_pose` file's text.
pub fn parse_obj_pose(path: &Path, text: &str) -> Result<ObjectPose> {
    let v = numbers(path, text, OBJ_POSE_NUMBERS, "class + 21×3")?;
    let class = v[0];
    if !(class >= 0.0 && class < super::OBJECT_CLASSES.len() as f64 && class.fract() == 0.0) {
        return Err(DataError::Parse {
            path: path.to_path_buf(),
            line: 1,
            message: format!(
                "object class {class}, expected 0–{}",
                super::OBJECT_CLASSES.len() - 1
            ),
        });
    }
    Ok(ObjectPose {
        class: class as u8,
        points: std::array::from_fn(|p| [v[1 + 3 * p], v[2 + 3 * p], v[3 + 3 * p]]),
    })
}

/// Reads an `obj_pose` file.
pub fn read_obj_pose(path: &Path) -> Result<ObjectPose> {
    parse_obj_pose(path, &read(path)?)
}

/// Reads a `cam_intrinsics.txt`.
pub fn read_intrinsics(path: &Path) -> Result<Intrinsics> {
    let v = numbers(
        path,
        &read(path)?,
        INTRINSICS_NUMBERS,
        "fx fy cx cy width height",
    )?;
    Ok(Intrinsics {
        fx: v[0],
        fy: v[1],
        cx: v[2],
        cy: v[3],
        width: v[4],
        height: v[5],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(values: &[f64]) -> String {
        values
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(" ")
            + "\n"
    }

    #[test]
    fn both_hands_and_their_flags_parse() {
        let p = Path::new("hand_pose/000000.txt");
        let mut v = vec![0.0; HAND_POSE_NUMBERS];
        v[64] = 1.0;
        for k in 0..63 {
            v[65 + k] = k as f64 * 0.001;
        }
        let h = parse_hand_pose(p, &line(&v)).unwrap();
        assert_eq!(h.left, None);
        assert_eq!(h.right.unwrap()[20], [0.060, 0.061, 0.062]);
        let e = parse_hand_pose(p, &line(&v[..127]))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "hand_pose/000000.txt:1: 127 numbers, expected 128 (left flag + 21×3, right flag + 21×3)"
        );
        v[0] = 2.0;
        let e = parse_hand_pose(p, &line(&v)).unwrap_err().to_string();
        assert!(e.contains("left hand flag 2, expected 0 or 1"), "{e}");
        let e = parse_hand_pose(p, "0 1 x\n").unwrap_err().to_string();
        assert!(e.contains(":1: number 3 'x' is not a number"), "{e}");
        let e = parse_hand_pose(p, &(line(&v) + &line(&v)))
            .unwrap_err()
            .to_string();
        assert!(e.contains(":2: a second line"), "{e}");
    }

    #[test]
    fn an_object_pose_parses_and_a_bad_class_is_named() {
        let p = Path::new("obj_pose/000003.txt");
        let mut v: Vec<f64> = (0..OBJ_POSE_NUMBERS).map(|k| k as f64).collect();
        v[0] = 5.0;
        let o = parse_obj_pose(p, &line(&v)).unwrap();
        assert_eq!(o.class, 5);
        assert_eq!(o.points[1], [4.0, 5.0, 6.0]);
        v[0] = 9.0;
        let e = parse_obj_pose(p, &line(&v)).unwrap_err().to_string();
        assert!(e.contains("object class 9, expected 0–8"), "{e}");
        let e = parse_obj_pose(p, "").unwrap_err().to_string();
        assert!(e.contains("empty, expected 64 numbers"), "{e}");
    }
}
