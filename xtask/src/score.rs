//! `cargo xtask score --pred P.npy --gt G.npy …`: scores predictions against ground truth and
//! prints a JSON object (`mpjpe_mm`, `auc`, `pck`, `per_joint_mm`, breakdowns, PCP), optionally
//! writing a report folder with plots.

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

/// The flags of `score`.
#[derive(clap::Args, Debug, Clone)]
pub struct ScoreArgs {
    /// Predictions.
    #[arg(long)]
    pub pred: PathBuf,
    /// Ground truth.
    #[arg(long)]
    pub gt: PathBuf,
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
    /// Also write a report folder (metrics, CSVs, report.md, plots).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Prints [`score`]'s JSON.
pub fn run(args: &ScoreArgs) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(&score(args)?)?);
    Ok(())
}

/// Scores and, with `--report`, writes the report folder
/// ([`hope_eval::report::score_arrays`]); returns the JSON summary.
pub fn score(args: &ScoreArgs) -> anyhow::Result<serde_json::Value> {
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
        labels: [&args.pred, &args.gt].map(|p| p.display().to_string()),
        name: args
            .pred
            .file_stem()
            .map_or("prediction".into(), |s| s.to_string_lossy().into_owned()),
        report: args.report.clone(),
    };
    let scored = score_arrays(
        read_keypoints(&args.pred)?,
        read_keypoints(&args.gt)?,
        &request,
    )?;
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
            pred: dir.join("pred.npy"),
            gt: dir.join("gt.npy"),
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
            gt: dir.join("bad.npy"),
            report: None,
            ..args
        };
        let err = run(&bad).unwrap_err().to_string();
        assert!(err.contains("N×K×3"), "{err}");
    }
}
