//! DexYCB's HPE protocol, as the toolkit's `HPEEvaluator` runs it (facts from
//! NVlabs/dex-ycb-toolkit `hpe_eval.py` and the FreiHAND `EvalUtil` / `align_w_scale` it
//! imports): a results file of one line per frame, `id,x1,y1,z1,…,x21,y21,z21` (64
//! comma-separated fields, mm, HOPE's joint order), scored against the split's labelled frames
//! (`joint_3d` ≠ −1, times 1000 in float32) without alignment, root-relative and after
//! Procrustes alignment with scale; MPJPE (mm) and AUC over 0–50 mm in 100 thresholds.
//!
//! Reading follows `_load_results`: every line must split into exactly 64 fields (a blank line
//! too: the toolkit raises on it), the id is parsed as Python's `int` and the coordinates as
//! its `float` (surrounding whitespace allowed), a repeated id keeps its last line, ids that
//! name no labelled frame are ignored; a labelled frame without a line is an error.

use std::collections::BTreeMap;

use crate::align::{align, Alignment, JointOrder};
use crate::error::{EvalError, Result};
use crate::keypoints::Keypoints;
use crate::pck::{Accumulator, PckRange};

/// Fields of a results line: the id and 21 × 3 coordinates.
pub const RESULT_FIELDS: usize = 1 + 3 * JOINTS;
/// Hand joints scored.
pub const JOINTS: usize = 21;

/// One frame's 21 joints, row-major, mm.
pub type Joints = [f64; 3 * JOINTS];

/// Python's `int(text)`: surrounding whitespace, an optional sign, decimal digits with single
/// underscores between them.
fn python_int(text: &str) -> Option<i64> {
    let t = text.trim();
    let digits = t.strip_prefix(['+', '-']).unwrap_or(t);
    let ok = !digits.is_empty()
        && !digits.starts_with('_')
        && !digits.ends_with('_')
        && !digits.contains("__")
        && digits.bytes().all(|b| b.is_ascii_digit() || b == b'_');
    ok.then(|| t.replace('_', "").parse().ok()).flatten()
}

/// Python's `float(text)`: surrounding whitespace, `inf` / `nan` spellings, underscores only
/// between digits.
fn python_float(text: &str) -> Option<f64> {
    let t = text.trim();
    if t.contains('_') {
        let b = t.as_bytes();
        let between_digits = (0..b.len()).filter(|&i| b[i] == b'_').all(|i| {
            i > 0 && i + 1 < b.len() && b[i - 1].is_ascii_digit() && b[i + 1].is_ascii_digit()
        });
        return between_digits
            .then(|| t.replace('_', "").parse().ok())
            .flatten();
    }
    t.parse().ok()
}

/// Parses a results file's text as `HPEEvaluator._load_results` does; errors quote the line.
pub fn parse_results(text: &str) -> Result<BTreeMap<i64, Joints>> {
    let mut results = BTreeMap::new();
    for (n, line) in text.split_inclusive('\n').enumerate() {
        let quoted = || format!("line {}: {:?}", n + 1, line.trim_end_matches('\n'));
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != RESULT_FIELDS {
            return Err(EvalError::Input(format!(
                "{}: {} comma-separated fields, expected {RESULT_FIELDS} (an image id and 21 × 3 \
                 coordinates in mm)",
                quoted(),
                fields.len()
            )));
        }
        let id = python_int(fields[0]).ok_or_else(|| {
            EvalError::Input(format!(
                "{}: image id {:?} is not an integer",
                quoted(),
                fields[0]
            ))
        })?;
        let mut joints = [0.0; 3 * JOINTS];
        for (k, (v, f)) in joints.iter_mut().zip(&fields[1..]).enumerate() {
            *v = python_float(f).ok_or_else(|| {
                EvalError::Input(format!(
                    "{}: field {} {:?} is not a number",
                    quoted(),
                    k + 2,
                    f
                ))
            })?;
        }
        results.insert(id, joints);
    }
    Ok(results)
}

/// One alignment's numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    /// Mean per-joint position error, mm.
    pub mpjpe_mm: f64,
    /// Area under the PCK curve over 0–50 mm, in [0, 1].
    pub auc: f64,
    /// The PCK curve (mean over joints) at [`HpeScores::thresholds`], as the toolkit plots it.
    pub pck_curve: Vec<f64>,
}

/// The three rows the toolkit prints.
#[derive(Debug, Clone, PartialEq)]
pub struct HpeScores {
    /// Labelled frames scored.
    pub frames: usize,
    /// The PCK thresholds, mm (`linspace(0, 50, 100)`).
    pub thresholds: Vec<f64>,
    /// No alignment.
    pub absolute: Score,
    /// Both poses relative to their root (the wrist).
    pub root_relative: Score,
    /// The prediction aligned to the ground truth by Procrustes with scale.
    pub procrustes: Score,
}

/// Scores `results` against the labelled frames `gt` (dataset index, joints in mm), in `gt`'s
/// order; a frame without a result is an error naming its index.
pub fn score(gt: &[(usize, Joints)], results: &BTreeMap<i64, Joints>) -> Result<HpeScores> {
    let mut g = Vec::with_capacity(gt.len() * 3 * JOINTS);
    let mut p = Vec::with_capacity(gt.len() * 3 * JOINTS);
    for (i, joints) in gt {
        let pred = i64::try_from(*i)
            .ok()
            .and_then(|i| results.get(&i))
            .ok_or_else(|| EvalError::Input(format!("missing image id in result file: {i}")))?;
        g.extend(joints);
        p.extend(pred);
    }
    let shape = [gt.len(), JOINTS, 3];
    let (g, p) = (Keypoints::new(g, shape)?, Keypoints::new(p, shape)?);
    let range = PckRange::default_3d_mm();
    let measure = |pred: &Keypoints| -> Result<Score> {
        let m = Accumulator::from_arrays(pred, &g, None)?.measures(&range)?;
        Ok(Score {
            mpjpe_mm: m.epe_mean,
            auc: m.auc,
            pck_curve: m.pck_curve,
        })
    };
    Ok(HpeScores {
        frames: gt.len(),
        thresholds: range.thresholds()?,
        absolute: measure(&p)?,
        root_relative: measure(&align(&p, &g, Alignment::Root, JointOrder::Hope)?)?,
        procrustes: measure(&align(&p, &g, Alignment::Procrustes, JointOrder::Hope)?)?,
    })
}

/// A results file's text for predictions `pred` (dataset index, joints in mm), as the toolkit
/// reads it: `id,x1,y1,z1,…` one line per frame, shortest round-trip decimals.
pub fn results_text(pred: &[(usize, Joints)]) -> String {
    let mut out = String::with_capacity(pred.len() * 64 * 12);
    for (i, joints) in pred {
        out += &i.to_string();
        for v in joints {
            out.push(',');
            out += &format!("{v:?}");
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(shift: f64) -> Joints {
        std::array::from_fn(|k| k as f64 * 3.0 + shift)
    }

    #[test]
    fn results_read_as_the_toolkit_reads_them() {
        let text = results_text(&[(3, frame(0.0)), (7, frame(1.5))]);
        let r = parse_results(&text).unwrap();
        assert_eq!(r[&3], frame(0.0));
        assert_eq!(r[&7], frame(1.5));
        // Spaces after commas, a '+' sign, underscores in digits; a repeated id keeps its last line.
        let spaced = text.replace(',', ", ").replacen("7,", "+7,", 1);
        assert_eq!(parse_results(&spaced).unwrap()[&7], frame(1.5));
        let again = format!("{text}1_0,{}", &text.lines().next().unwrap()[2..]);
        assert_eq!(parse_results(&again).unwrap()[&10], frame(0.0));
        let twice = format!("{}\n3,{}\n", text.trim_end(), vec!["1"; 63].join(","));
        assert_eq!(parse_results(&twice).unwrap()[&3], [1.0; 63]);
    }

    #[test]
    fn a_malformed_line_is_quoted() {
        let text = results_text(&[(3, frame(0.0))]);
        let e = parse_results(&format!("{text}\n")).unwrap_err().to_string();
        assert!(
            e.contains("line 2: \"\": 1 comma-separated fields, expected 64"),
            "{e}"
        );
        let e = parse_results(&text.replacen("3,", "x,", 1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("image id \"x\" is not an integer"), "{e}");
        let e = parse_results(&text.replacen(",3.0,", ",3.0.0,", 1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("field 3 \"3.0.0\" is not a number"), "{e}");
        let e = parse_results("1,2\n").unwrap_err().to_string();
        assert!(e.contains("2 comma-separated fields"), "{e}");
    }

    #[test]
    fn scores_are_zero_for_the_truth_and_a_missing_frame_is_named() {
        let gt = vec![(0, frame(0.0)), (5, frame(10.0))];
        let truth: BTreeMap<i64, Joints> = gt.iter().map(|(i, j)| (*i as i64, *j)).collect();
        let s = score(&gt, &truth).unwrap();
        assert_eq!(s.frames, 2);
        assert_eq!(s.absolute.mpjpe_mm, 0.0);
        // Errors of exactly 0 count at the first threshold (0 ≤ 0): AUC 1. (Any error above 0
        // loses that point: 1 − 0.5/99 = 0.99495 at best.)
        assert_eq!(s.absolute.auc, 1.0);
        // Shifted by 10 mm: 10 mm absolute, 0 root-relative and after Procrustes.
        let shifted: BTreeMap<i64, Joints> = gt
            .iter()
            .map(|(i, j)| (*i as i64, j.map(|v| v + 10.0 / 3f64.sqrt())))
            .collect();
        let s = score(&gt, &shifted).unwrap();
        assert!(
            (s.absolute.mpjpe_mm - 10.0).abs() < 1e-9,
            "{}",
            s.absolute.mpjpe_mm
        );
        assert!(s.root_relative.mpjpe_mm < 1e-9 && s.procrustes.mpjpe_mm < 1e-6);
        let mut partial = truth.clone();
        partial.remove(&5);
        let e = score(&gt, &partial).unwrap_err().to_string();
        assert!(e.contains("missing image id in result file: 5"), "{e}");
    }
}
