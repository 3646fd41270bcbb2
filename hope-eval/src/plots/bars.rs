//! Grouped bar charts: mean error per keypoint, per joint type or per finger, one colour per method.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::ticks::{format_tick, linear_axis};
use super::{draw_legend, text, Figure, FONT, PALETTE};

/// Bars for categories × methods; `None` values are left out. Labels are drawn horizontally:
/// keep them short for many categories (e.g. [`crate::report::short_keypoint_name`]).
#[derive(Debug, Clone)]
pub struct BarChart {
    /// Title.
    pub title: String,
    /// Y axis label with units (e.g. "mean error (mm)").
    pub y_label: String,
    /// Category labels along x.
    pub categories: Vec<String>,
    /// (method, one value per category).
    pub series: Vec<(String, Vec<Option<f64>>)>,
}

impl Figure for BarChart {
    fn size(&self) -> (u32, u32) {
        (
            (240 + 40 * self.categories.len() * self.series.len().max(1)).clamp(640, 2000) as u32,
            560,
        )
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        area.fill(&WHITE).map_err(text)?;
        let n_cat = self.categories.len().max(1);
        let n_ser = self.series.len().max(1);
        let top = self
            .series
            .iter()
            .flat_map(|(_, v)| v.iter().flatten())
            .fold(0.0f64, |a, &b| a.max(b));
        let top = if top > 0.0 { top * 1.15 } else { 1.0 };
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, 24))
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..n_cat as f64, linear_axis(0.0..top))
            .map_err(text)?;
        let cats = self.categories.clone();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n_cat * 2 + 1)
            .x_label_formatter(&|x| {
                let i = (x - 0.5).round();
                if (x - 0.5 - i).abs() < 1e-6 && i >= 0.0 {
                    cats.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .x_label_style((FONT, if n_cat > 12 { 12 } else { 14 }))
            .y_desc(&self.y_label)
            .y_label_formatter(&|v| format_tick(*v))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()
            .map_err(text)?;
        let width = 0.8 / n_ser as f64;
        for (s, (name, values)) in self.series.iter().enumerate() {
            let color = PALETTE[(s + 1) % PALETTE.len()];
            chart
                .draw_series(values.iter().enumerate().filter_map(|(c, v)| {
                    v.map(|v| {
                        let x = c as f64 + 0.1 + s as f64 * width;
                        Rectangle::new([(x, 0.0), (x + width * 0.95, v)], color.filled())
                    })
                }))
                .map_err(text)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 14, y + 6)], color.filled())
                });
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    }
}
