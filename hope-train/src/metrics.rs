//! `RUN/metrics.csv` (one row per epoch) and `RUN/curves.png` + `.svg`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::loss::TermValues;
use crate::Result;

/// One epoch of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsRow {
    /// Epochs completed since the start of the run (1-based).
    pub epoch: usize,
    /// The stage's name.
    pub stage: String,
    /// Epoch within the stage (1-based).
    pub stage_epoch: usize,
    /// Steps taken since the start of the run, after this epoch.
    pub step: usize,
    /// Learning rate of the epoch (its schedule's, before a stage's per-step anneal).
    pub lr: f64,
    /// Mean weighted loss over the epoch's steps.
    pub loss: f64,
    /// Mean MSE of the initial 2D (px²), where the stage has the term.
    pub loss_init2d: Option<f64>,
    /// Mean MSE of the refined 2D (px²).
    pub loss_2d: Option<f64>,
    /// Mean MSE of the 3D (label units²).
    pub loss_3d: Option<f64>,
    /// Validation EPE of the initial 2D, px.
    pub val_init2d_px: Option<f64>,
    /// Validation EPE of the refined 2D, px.
    pub val_2d_px: Option<f64>,
    /// Validation MPJPE, mm.
    pub val_mpjpe_mm: Option<f64>,
    /// Wall-clock seconds of the epoch (training and validation).
    pub seconds: f64,
}

/// The loss sums of the epoch in progress (kept in the checkpoint so that an epoch resumed in
/// the middle reports the same means).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpochSums {
    /// Frames summed.
    pub frames: usize,
    /// Σ frames · weighted loss.
    pub total: f64,
    /// Σ frames · initial-2D MSE.
    pub init2d: Option<f64>,
    /// Σ frames · refined-2D MSE.
    pub refined2d: Option<f64>,
    /// Σ frames · 3D MSE.
    pub points3d: Option<f64>,
}

impl EpochSums {
    /// Adds a step's values, weighted by its frames.
    pub fn add(&mut self, v: &TermValues, frames: usize) {
        let w = frames as f64;
        self.frames += frames;
        self.total += w * f64::from(v.total);
        let acc = |s: &mut Option<f64>, x: Option<f32>| {
            if let Some(x) = x {
                *s = Some(s.unwrap_or(0.0) + w * f64::from(x));
            }
        };
        acc(&mut self.init2d, v.init2d);
        acc(&mut self.refined2d, v.refined2d);
        acc(&mut self.points3d, v.points3d);
    }

    /// A sum divided by the frames.
    pub fn mean(&self, sum: f64) -> f64 {
        sum / self.frames.max(1) as f64
    }
}

/// The CSV header.
pub const CSV_HEADER: &str = "epoch,stage,stage_epoch,step,lr,loss,loss_init2d,loss_2d,loss_3d,val_init2d_px,val_2d_px,val_mpjpe_mm,seconds";

/// The rows as CSV (empty fields for absent values).
pub fn csv(rows: &[MetricsRow]) -> String {
    let opt = |v: Option<f64>| v.map(|v| format!("{v}")).unwrap_or_default();
    let mut out = format!("{CSV_HEADER}\n");
    for r in rows {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{:.3}",
            r.epoch,
            r.stage,
            r.stage_epoch,
            r.step,
            r.lr,
            r.loss,
            opt(r.loss_init2d),
            opt(r.loss_2d),
            opt(r.loss_3d),
            opt(r.val_init2d_px),
            opt(r.val_2d_px),
            opt(r.val_mpjpe_mm),
            r.seconds
        );
    }
    out
}

/// Writes `metrics.csv` into `run` (atomically) and, with the `plots` feature, `curves.png` and
/// `curves.svg`; returns the files written.
pub fn write(run: &Path, rows: &[MetricsRow]) -> Result<Vec<PathBuf>> {
    let path = run.join("metrics.csv");
    hope_geom::io::write_atomic(&path, csv(rows).as_bytes())?;
    let mut files = vec![path];
    #[cfg(feature = "plots")]
    if !rows.is_empty() {
        files.extend(curves(run, rows)?);
    }
    Ok(files)
}

/// Losses (log scale) and validation errors against the epoch, one panel each.
#[cfg(feature = "plots")]
fn curves(run: &Path, rows: &[MetricsRow]) -> Result<Vec<PathBuf>> {
    use hope_eval::plots::{render, Series, SeriesPanel, SeriesPlot};
    let series = |label: &str, get: &dyn Fn(&MetricsRow) -> Option<f64>| Series {
        label: label.into(),
        points: rows
            .iter()
            .filter_map(|r| get(r).map(|v| (r.epoch as f64, v)))
            .collect(),
    };
    let keep = |s: Vec<Series>| s.into_iter().filter(|s| !s.points.is_empty()).collect();
    let plot = SeriesPlot {
        x_label: "epoch".into(),
        panels: vec![
            SeriesPanel {
                title: "training loss (epoch means)".into(),
                y_label: "MSE".into(),
                log_y: true,
                series: keep(vec![
                    series("weighted total", &|r| Some(r.loss)),
                    series("initial 2D (px²)", &|r| r.loss_init2d),
                    series("refined 2D (px²)", &|r| r.loss_2d),
                    series("3D (units²)", &|r| r.loss_3d),
                ]),
            },
            SeriesPanel {
                title: "validation".into(),
                y_label: "error (px, mm)".into(),
                log_y: false,
                series: keep(vec![
                    series("initial 2D EPE (px)", &|r| r.val_init2d_px),
                    series("refined 2D EPE (px)", &|r| r.val_2d_px),
                    series("3D MPJPE (mm)", &|r| r.val_mpjpe_mm),
                ]),
            },
        ],
    };
    Ok(render(&plot, &run.join("curves"))?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_has_one_line_per_epoch_and_empty_absent_values() {
        let rows = vec![MetricsRow {
            epoch: 1,
            stage: "graphunet".into(),
            stage_epoch: 1,
            step: 4,
            lr: 1e-3,
            loss: 2.5,
            loss_3d: Some(2.5),
            val_mpjpe_mm: Some(10.0),
            seconds: 0.5,
            ..Default::default()
        }];
        let text = csv(&rows);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], CSV_HEADER);
        assert_eq!(lines[1], "1,graphunet,1,4,0.001,2.5,,,2.5,,,10,0.500");
        assert_eq!(lines[1].split(',').count(), CSV_HEADER.split(',').count());
    }
}
