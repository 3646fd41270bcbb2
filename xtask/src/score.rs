//! `cargo xtask score --pred P.npy --gt G.npy …`: scores predictions against ground truth and
//! prints a JSON object (`mpjpe_mm`, `auc`, `pck`, `per_joint_mm`, breakdowns, PCP), optionally
//! writing a report folder with plots. `score --protocol dexycb --results FILE --root DIR
//! --split s0_test`: DexYCB's HPE evaluator ([`hope_eval::protocol::dexycb`]).

use std::path::PathBuf;

use hope_eval::report::{score_arrays, ScoreRequest, StoredOrder, Units as StoredUnits};
use hope_eval::Alignment;

use crate::npy::read_keypoints;

/// Units of the input arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Units {
    /// Metres (HO-3D, ObMan): multiplied by 1000.
    M,
    /// Millimetres (FPHA).
    Mm,
}

/// Joint order of the input arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Order {
    /// HOPE order (21 hand joints, then 8 corners).
    Hope,
    /// HO-3D's native hand order (reordered to HOPE order before scoring).
    Ho3dNative,
}

/// A dataset's own evaluation protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Protocol {
    /// DexYCB's HPE evaluator: `--results FILE --root DIR --split s0_test`.
    Dexycb,
}

/// The flags of `score`.
#[derive(clap::Args, Debug, Clone)]
pub struct ScoreArgs {
    /// Predictions.
    #[arg(long, required_unless_present = "protocol")]
    pub pred: Option<PathBuf>,
    /// Ground truth.
    #[arg(long, required_unless_present = "protocol")]
    pub gt: Option<PathBuf>,
    /// Score as a dataset's official evaluator does, on its own files (instead of --pred/--gt).
    #[arg(long, value_enum)]
    pub protocol: Option<Protocol>,
    /// `--protocol dexycb`: the results file (`id,x1,y1,z1,…` per line, mm).
    #[arg(long, required_if_eq("protocol", "dexycb"))]
    pub results: Option<PathBuf>,
    /// `--protocol dexycb`: the DexYCB root the ground truth is read from.
    #[arg(long, required_if_eq("protocol", "dexycb"))]
    pub root: Option<PathBuf>,
    /// `--protocol dexycb`: the toolkit's dataset name, `<setup>_<part>` (s0_test …).
    #[arg(long, default_value = "s0_test")]
    pub split: String,
    /// none | root | procrustes | scale-trans.
    #[arg(long, default_value = "none")]
    pub align: Alignment,
    /// Units of both arrays.
    #[arg(long, value_enum, default_value = "mm")]
    pub units: Units,
    /// Joint order of both arrays.
    #[arg(long, value_enum, default_value = "hope")]
    pub order: Order,
    /// Score the wrist only (HO-3D evaluation frames).
    #[arg(long)]
    pub wrist_only: bool,
    /// Also write a report folder (metrics, CSVs, report.md, plots; with `--protocol dexycb`:
    /// metrics.json and the three PCK curves).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Prints [`score`]'s JSON.
pub fn run(args: &ScoreArgs) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(&score(args)?)?);
    Ok(())
}

/// `--protocol dexycb`: the toolkit's split name, its ground truth through hope-data, the
/// results file as `HPEEvaluator` reads it; the three rows it prints.
fn score_dexycb(
    args: &ScoreArgs,
    results: &std::path::Path,
    root: &std::path::Path,
) -> anyhow::Result<serde_json::Value> {
    use hope_data::dexycb::{hpe_ground_truth, Setup};
    use hope_eval::protocol::dexycb::{parse_results, score, Score};
    let (setup, part) = args
        .split
        .split_once('_')
        .and_then(|(s, p)| Some((Setup::parse(s)?, hope_data::Part::parse(p)?)))
        .ok_or_else(|| {
            anyhow::anyhow!(
                "--split {}: expected <s0|s1|s2|s3>_<train|val|test>",
                args.split
            )
        })?;
    let text = std::fs::read_to_string(results)
        .map_err(|e| anyhow::anyhow!("{}: {e}", results.display()))?;
    let parsed = parse_results(&text).map_err(|e| anyhow::anyhow!("{}: {e}", results.display()))?;
    let gt = hpe_ground_truth(root, setup, part)?;
    let s = score(&gt, &parsed)?;
    let row = |r: &Score| serde_json::json!({"mpjpe_mm": r.mpjpe_mm, "auc": r.auc});
    let json = serde_json::json!({
        "protocol": "dexycb (the toolkit's hpe_eval.py)",
        "split": args.split,
        "frames": s.frames,
        "units": "mm",
        "absolute": row(&s.absolute),
        "root-relative": row(&s.root_relative),
        "procrustes": row(&s.procrustes),
    });
    if let Some(dir) = &args.report {
        let files = dexycb_report(dir, &json, &s)?;
        eprintln!("report: {} files in {}", files.len(), dir.display());
    }
    Ok(json)
}

/// `--report DIR` of `--protocol dexycb`: `metrics.json` (what is printed) and `pck.png` /
/// `pck.svg`, the three PCK curves the toolkit's page draws, AUC in the legend.
fn dexycb_report(
    dir: &std::path::Path,
    json: &serde_json::Value,
    s: &hope_eval::protocol::dexycb::HpeScores,
) -> anyhow::Result<Vec<PathBuf>> {
    use hope_eval::plots::{render, Curve, CurvePlot};
    let metrics = dir.join("metrics.json");
    hope_data::npy::write_atomic(&metrics, serde_json::to_string_pretty(json)?.as_bytes())?;
    let curve = |label: &str, r: &hope_eval::protocol::dexycb::Score| Curve {
        label: label.into(),
        x: s.thresholds.clone(),
        y: r.pck_curve.clone(),
        auc: Some(r.auc),
    };
    let plot = CurvePlot {
        title: format!(
            "DexYCB {} — {} frames (the toolkit's HPE protocol)",
            json["split"].as_str().unwrap_or(""),
            s.frames
        ),
        x_label: "error threshold (mm)".into(),
        y_label: "3D PCK (%)".into(),
        curves: vec![
            curve("absolute", &s.absolute),
            curve("root-relative", &s.root_relative),
            curve("procrustes", &s.procrustes),
        ],
    };
    let mut files = vec![metrics];
    files.extend(render(&plot, &dir.join("pck"))?);
    Ok(files)
}

/// Scores and, with `--report`, writes the report folder
/// ([`hope_eval::report::score_arrays`]); returns the JSON summary.
pub fn score(args: &ScoreArgs) -> anyhow::Result<serde_json::Value> {
    if let Some(Protocol::Dexycb) = args.protocol {
        let (Some(results), Some(root)) = (&args.results, &args.root) else {
            anyhow::bail!("--protocol dexycb needs --results and --root");
        };
        return score_dexycb(args, results, root);
    }
    let (Some(pred), Some(gt)) = (&args.pred, &args.gt) else {
        anyhow::bail!("score needs --pred and --gt (or --protocol)");
    };
    let request = ScoreRequest {
        units: match args.units {
            Units::M => StoredUnits::M,
            Units::Mm => StoredUnits::Mm,
        },
        order: match args.order {
            Order::Hope => StoredOrder::Hope,
            Order::Ho3dNative => StoredOrder::Ho3dNative,
        },
        alignment: args.align,
        wrist_only: args.wrist_only,
        labels: [pred, gt].map(|p| p.display().to_string()),
        name: pred
            .file_stem()
            .map_or("prediction".into(), |s| s.to_string_lossy().into_owned()),
        report: args.report.clone(),
    };
    let scored = score_arrays(read_keypoints(pred)?, read_keypoints(gt)?, &request)?;
    if let Some(dir) = &args.report {
        eprintln!("report: {} files in {}", scored.files.len(), dir.display());
    }
    Ok(scored.scored.json)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn write_npy(path: &Path, shape: &[usize], data: &[f32]) {
        let values: Vec<f64> = data.iter().map(|&v| f64::from(v)).collect();
        std::fs::write(path, hope_data::npy::f32_npy(shape, &values)).unwrap();
    }

    #[test]
    fn scores_npy_files_and_writes_a_report() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("xtask-score");
        std::fs::create_dir_all(&dir).unwrap();
        // 3 frames × 29 keypoints in metres; the prediction is off by 3-4-0 mm everywhere.
        let gt: Vec<f32> = (0..3 * 29 * 3).map(|v| (v % 23) as f32 * 0.01).collect();
        let pred: Vec<f32> = gt
            .iter()
            .enumerate()
            .map(|(i, v)| v + [0.003, 0.004, 0.0][i % 3])
            .collect();
        write_npy(&dir.join("gt.npy"), &[3, 29, 3], &gt);
        write_npy(&dir.join("pred.npy"), &[3, 29, 3], &pred);
        let args = ScoreArgs {
            pred: Some(dir.join("pred.npy")),
            gt: Some(dir.join("gt.npy")),
            protocol: None,
            results: None,
            root: None,
            split: "s0_test".into(),
            align: Alignment::None,
            units: Units::M,
            order: Order::Hope,
            wrist_only: false,
            report: Some(dir.join("report")),
        };
        run(&args).unwrap();
        let metrics: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("report/metrics.json")).unwrap(),
        )
        .unwrap();
        let mpjpe = metrics["methods"][0]["mpjpe_mm"].as_f64().unwrap();
        assert!((mpjpe - 5.0).abs() < 1e-3, "{mpjpe}");
        for f in [
            "report.md",
            "per_joint.csv",
            "curves.csv",
            "pck.png",
            "pck.svg",
            "per_finger.png",
            "frame0_3d.svg",
        ] {
            assert!(dir.join("report").join(f).exists(), "{f} missing");
        }
        // A 2D array is refused with its shape.
        write_npy(&dir.join("bad.npy"), &[3, 29, 2], &vec![0.0; 3 * 29 * 2]);
        let bad = ScoreArgs {
            gt: Some(dir.join("bad.npy")),
            report: None,
            ..args
        };
        let err = run(&bad).unwrap_err().to_string();
        assert!(err.contains("N×K×3"), "{err}");
    }

    #[test]
    fn the_dexycb_protocol_scores_a_results_file_against_a_tree() {
        use hope_data::dexycb::{hpe_ground_truth, write_tree, Setup, SynthConfig};
        use hope_eval::protocol::dexycb::results_text;
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("dexycb");
        let config = SynthConfig {
            subjects: vec![6],
            ..SynthConfig::tiny()
        };
        write_tree(&root, &config).unwrap();
        let gt = hpe_ground_truth(&root, Setup::S1, hope_data::Part::Val).unwrap();
        // Every joint 3-4-0 mm off: 5 mm absolute, 0 root-relative.
        let pred: Vec<_> = gt
            .iter()
            .map(|(i, j)| (*i, std::array::from_fn(|k| j[k] + [3.0, 4.0, 0.0][k % 3])))
            .collect();
        let results = tmp.path().join("results.txt");
        std::fs::write(&results, results_text(&pred)).unwrap();
        let args = ScoreArgs {
            pred: None,
            gt: None,
            protocol: Some(Protocol::Dexycb),
            results: Some(results.clone()),
            root: Some(root),
            split: "s1_val".into(),
            align: Alignment::None,
            units: Units::Mm,
            order: Order::Hope,
            wrist_only: false,
            report: Some(tmp.path().join("report")),
        };
        let json = score(&args).unwrap();
        assert_eq!(json["frames"], 800);
        for f in ["metrics.json", "pck.png", "pck.svg"] {
            assert!(tmp.path().join("report").join(f).is_file(), "{f}");
        }
        assert!((json["absolute"]["mpjpe_mm"].as_f64().unwrap() - 5.0).abs() < 1e-9);
        assert!(json["root-relative"]["mpjpe_mm"].as_f64().unwrap() < 1e-9);
        let text = results_text(&pred[1..]);
        std::fs::write(&results, text).unwrap();
        let e = score(&args).unwrap_err().to_string();
        assert!(
            e.contains(&format!("missing image id in result file: {}", gt[0].0)),
            "{e}"
        );
        let bad = ScoreArgs {
            split: "s1-val".into(),
            ..args
        };
        assert!(score(&bad)
            .unwrap_err()
            .to_string()
            .contains("--split s1-val"));
    }
}
