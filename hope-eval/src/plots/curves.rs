//! PCK / PCP curves, several methods on one chart, AUC in the legend.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::ticks::{format_tick, linear_axis};
use super::{draw_legend, text, Figure, FONT, PALETTE};

/// One curve.
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend label.
    pub label: String,
    /// Thresholds.
    pub x: Vec<f64>,
    /// Fractions in [0, 1].
    pub y: Vec<f64>,
    /// Shown in the legend when present.
    pub auc: Option<f64>,
}

/// A chart of curves (y in [0, 1] shown as %).
#[derive(Debug, Clone)]
pub struct CurvePlot {
    /// Title.
    pub title: String,
    /// X axis label, with units (e.g. "error threshold (mm)").
    pub x_label: String,
    /// Y axis label (e.g. "3D PCK (%)").
    pub y_label: String,
    /// The curves.
    pub curves: Vec<Curve>,
}

impl Figure for CurvePlot {
    fn size(&self) -> (u32, u32) {
        (800, 560)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        area.fill(&WHITE).map_err(text)?;
        let (x0, x1) = self
            .curves
            .iter()
            .flat_map(|c| c.x.iter())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let (x0, x1) = if x0 < x1 { (x0, x1) } else { (0.0, 1.0) };
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, 24))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(60)
            .build_cartesian_2d(linear_axis(x0..x1), linear_axis(0.0..100.0))
            .map_err(text)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .x_label_formatter(&|v| format_tick(*v))
            .y_label_formatter(&|v| format_tick(*v))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()
            .map_err(text)?;
        for (i, c) in self.curves.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let label = match c.auc {
                Some(a) => format!("{} (AUC {a:.3})", c.label),
                None => c.label.clone(),
            };
            chart
                .draw_series(LineSeries::new(
                    c.x.iter().zip(&c.y).map(|(&x, &y)| (x, 100.0 * y)),
                    color.stroke_width(2),
                ))
                .map_err(text)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        Ok(())
    }
}
