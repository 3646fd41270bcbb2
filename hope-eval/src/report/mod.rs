//! A report folder: `metrics.json`, `per_joint.csv`, `curves.csv` and `report.md` (plus the plots,
//! with the `plots` feature). Every file is written to a temporary name and renamed into place.

#[cfg(feature = "plots")]
mod figures;
mod request;
mod score;

use std::path::{Path, PathBuf};

use hope_geom::skeleton::{HOPE_JOINT_NAMES, NUM_HAND_JOINTS};
use serde_json::json;

use hope_geom::io::write_atomic;

use crate::breakdown::{breakdown, Breakdown};
use crate::error::{EvalError, Result};
use crate::pck::Measures;
use crate::pcp::PcpCurve;

#[cfg(feature = "plots")]
pub use figures::figures;
pub use request::{score_arrays, ScoreRequest, ScoredArrays, StoredOrder, Units};
pub use score::{score, Scored};

/// The name of keypoint `j` in HOPE order (`corner_0` … for object corners, `kp_j` beyond).
pub fn keypoint_name(j: usize) -> String {
    match j {
        j if j < NUM_HAND_JOINTS => HOPE_JOINT_NAMES[j].to_string(),
        j if j < NUM_HAND_JOINTS + 8 => format!("corner_{}", j - NUM_HAND_JOINTS),
        j => format!("kp_{j}"),
    }
}

/// A 2–3 character code of keypoint `j` for crowded axes: `W`, `T1`…`T4` (thumb MCP…TIP),
/// `I`, `M`, `R`, `L` likewise, `C0`…`C7` for the box corners.
pub fn short_keypoint_name(j: usize) -> String {
    match j {
        0 => "W".into(),
        j if j < NUM_HAND_JOINTS => format!(
            "{}{}",
            ["T", "I", "M", "R", "L"][(j - 1) / 4],
            (j - 1) % 4 + 1
        ),
        j if j < NUM_HAND_JOINTS + 8 => format!("C{}", j - NUM_HAND_JOINTS),
        j => j.to_string(),
    }
}

/// One evaluated method: its measures and, optionally, its PCP curve.
#[derive(Debug, Clone)]
pub struct MethodResult {
    /// Label in tables and legends.
    pub name: String,
    /// PCK/EPE measures.
    pub measures: Measures,
    /// PCP curve, if computed.
    pub pcp: Option<PcpCurve>,
}

/// What a report says about its inputs.
#[derive(Debug, Clone, Default)]
pub struct ReportInfo {
    /// Free-form key/value lines (inputs, alignment, units…), kept in order.
    pub fields: Vec<(String, String)>,
}

/// The JSON summary of one method: `mpjpe_mm` (the EPE mean, in the input's units — mm by the
/// crate's convention), `median_mm`, `auc`, `pck` (curve and thresholds), `per_joint_mm`,
/// and the breakdowns.
pub fn method_json(result: &MethodResult) -> serde_json::Value {
    let m = &result.measures;
    let b = breakdown(m);
    let opt = |v: Option<f64>| v.map_or(serde_json::Value::Null, |x| json!(x));
    json!({
        "method": result.name,
        "mpjpe_mm": m.epe_mean,
        "median_mm": m.epe_median,
        "auc": m.auc,
        "pck": { "thresholds": m.thresholds, "curve": m.pck_curve },
        "per_joint_mm": m.per_joint.iter().map(|j| opt(j.as_ref().map(|j| j.epe_mean))).collect::<Vec<_>>(),
        "per_joint_names": (0..m.per_joint.len()).map(keypoint_name).collect::<Vec<_>>(),
        "per_joint_type_mm": b.by_joint_type.iter().map(|(t, v)| (t.name().to_string(), opt(*v))).collect::<serde_json::Map<_, _>>(),
        "per_finger_mm": b.by_finger.iter().map(|(f, v)| (f.name().to_string(), opt(*v))).collect::<serde_json::Map<_, _>>(),
        "hand_mm": opt(b.hand),
        "object_mm": opt(b.object),
        "pcp": result.pcp.as_ref().map(|p| json!({
            "thresholds": p.thresholds, "fraction": p.fraction, "auc": p.auc, "skipped_poses": p.skipped_poses,
        })),
    })
}

/// Writes the report folder for one or more methods; returns the files written.
pub fn write_report(
    dir: &Path,
    info: &ReportInfo,
    methods: &[MethodResult],
) -> Result<Vec<PathBuf>> {
    if methods.is_empty() {
        return Err(EvalError::Parameter(
            "a report needs at least one method".into(),
        ));
    }
    let mut written = Vec::new();
    let info_json: serde_json::Map<_, _> = info
        .fields
        .iter()
        .map(|(k, v)| (k.clone(), json!(v)))
        .collect();
    let metrics = json!({ "info": info_json, "methods": methods.iter().map(method_json).collect::<Vec<_>>() });
    let text = serde_json::to_string_pretty(&metrics).expect("JSON values serialise");
    for (name, bytes) in [
        ("metrics.json", text),
        ("per_joint.csv", per_joint_csv(methods)),
        ("curves.csv", curves_csv(methods)),
        ("report.md", markdown(info, methods)),
    ] {
        let path = dir.join(name);
        write_atomic(&path, bytes.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

fn per_joint_csv(methods: &[MethodResult]) -> String {
    let mut s = String::from("method,joint,name,samples,epe_mean,epe_median,auc\n");
    for m in methods {
        for (j, jm) in m.measures.per_joint.iter().enumerate() {
            match jm {
                Some(jm) => {
                    s += &format!(
                        "{},{j},{},{},{},{},{}\n",
                        m.name,
                        keypoint_name(j),
                        jm.samples,
                        jm.epe_mean,
                        jm.epe_median,
                        jm.auc
                    )
                }
                None => s += &format!("{},{j},{},0,,,\n", m.name, keypoint_name(j)),
            }
        }
    }
    s
}

fn curves_csv(methods: &[MethodResult]) -> String {
    let mut s = String::from("method,curve,threshold,value\n");
    for m in methods {
        for (t, v) in m.measures.thresholds.iter().zip(&m.measures.pck_curve) {
            s += &format!("{},pck,{t},{v}\n", m.name);
        }
        if let Some(p) = &m.pcp {
            for (t, v) in p.thresholds.iter().zip(&p.fraction) {
                s += &format!("{},pcp,{t},{v}\n", m.name);
            }
        }
    }
    s
}

fn markdown(info: &ReportInfo, methods: &[MethodResult]) -> String {
    let mut s = String::from("# Evaluation report\n\n");
    for (k, v) in &info.fields {
        s += &format!("- **{k}**: {v}\n");
    }
    s += "\n## Summary\n\n| method | MPJPE | median | AUC (PCK) | AUC (PCP) |\n|---|---:|---:|---:|---:|\n";
    for m in methods {
        let pcp = m
            .pcp
            .as_ref()
            .map_or("–".to_string(), |p| format!("{:.3}", p.auc));
        s += &format!(
            "| {} | {:.2} | {:.2} | {:.3} | {pcp} |\n",
            m.name, m.measures.epe_mean, m.measures.epe_median, m.measures.auc
        );
    }
    let breakdowns: Vec<Breakdown> = methods.iter().map(|m| breakdown(&m.measures)).collect();
    let fmt = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.2}"));
    s += "\n## Per joint type\n\n| method | Wrist | MCP | PIP | DIP | TIP | hand | object |\n|---|---:|---:|---:|---:|---:|---:|---:|\n";
    for (m, b) in methods.iter().zip(&breakdowns) {
        let cells: Vec<String> = b.by_joint_type.iter().map(|(_, v)| fmt(*v)).collect();
        s += &format!(
            "| {} | {} | {} | {} |\n",
            m.name,
            cells.join(" | "),
            fmt(b.hand),
            fmt(b.object)
        );
    }
    s += "\n## Per finger\n\n| method | thumb | index | middle | ring | little |\n|---|---:|---:|---:|---:|---:|\n";
    for (m, b) in methods.iter().zip(&breakdowns) {
        let cells: Vec<String> = b.by_finger.iter().map(|(_, v)| fmt(*v)).collect();
        s += &format!("| {} | {} |\n", m.name, cells.join(" | "));
    }
    s += "\n## Per keypoint (mean error)\n\n| keypoint |";
    for m in methods {
        s += &format!(" {} |", m.name);
    }
    s += "\n|---|";
    s += &"---:|".repeat(methods.len());
    s += "\n";
    let k = methods[0].measures.per_joint.len();
    for j in 0..k {
        s += &format!("| {} |", keypoint_name(j));
        for m in methods {
            s += &format!(
                " {} |",
                fmt(m
                    .measures
                    .per_joint
                    .get(j)
                    .and_then(|x| x.as_ref())
                    .map(|x| x.epe_mean))
            );
        }
        s += "\n";
    }
    s += "\nFiles: `metrics.json`, `per_joint.csv`, `curves.csv`; plots as PNG and SVG where drawn.\n";
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::keypoints::Keypoints;
    use crate::pck::{evaluate, PckRange};

    #[test]
    fn short_names() {
        let names: Vec<String> = [0, 1, 4, 9, 20, 21, 28, 30]
            .iter()
            .map(|&j| short_keypoint_name(j))
            .collect();
        assert_eq!(names, ["W", "T1", "T4", "M1", "L4", "C0", "C7", "30"]);
    }

    #[test]
    fn writes_every_file() {
        let gt = Keypoints::new(vec![0.0; 29 * 3], [1, 29, 3]).unwrap();
        let pred =
            Keypoints::new((0..29 * 3).map(|v| v as f64 / 10.0).collect(), [1, 29, 3]).unwrap();
        let m = evaluate(&pred, &gt, None, &PckRange::default_3d_mm()).unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-eval-report");
        let info = ReportInfo {
            fields: vec![("alignment".into(), "none".into())],
        };
        let files = write_report(
            &dir,
            &info,
            &[MethodResult {
                name: "m".into(),
                measures: m,
                pcp: None,
            }],
        )
        .unwrap();
        assert_eq!(files.len(), 4);
        let csv = std::fs::read_to_string(dir.join("per_joint.csv")).unwrap();
        assert_eq!(csv.lines().count(), 30);
        assert!(csv.contains("m,21,corner_0,1,"));
        let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
        assert!(md.contains("| little_tip |") && md.contains("**alignment**: none"));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap())
                .unwrap();
        assert_eq!(
            json["methods"][0]["per_joint_mm"].as_array().unwrap().len(),
            29
        );
        assert!(
            json["methods"][0]["object_mm"].as_f64().unwrap()
                > json["methods"][0]["hand_mm"].as_f64().unwrap()
        );
    }
}
