//! Heat map of a square matrix — the learned adjacency matrices of HOPE-Net (paper Figure 8).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::ticks::{format_tick, linear_axis};
use super::{text, Figure, FONT};

/// An `n × n` matrix, row-major, drawn with a blue (low) → white → red (high) scale.
#[derive(Debug, Clone)]
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// Row-major values.
    pub values: Vec<f64>,
    /// Side length.
    pub n: usize,
}

impl HeatMap {
    fn color(&self, v: f64, lo: f64, hi: f64) -> RGBColor {
        let t = if hi > lo {
            ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let mix = |a: f64, b: f64, u: f64| (a + (b - a) * u).round() as u8;
        if t < 0.5 {
            let u = t / 0.5;
            RGBColor(
                mix(49.0, 255.0, u),
                mix(54.0, 255.0, u),
                mix(149.0, 255.0, u),
            )
        } else {
            let u = (t - 0.5) / 0.5;
            RGBColor(
                mix(255.0, 165.0, u),
                mix(255.0, 0.0, u),
                mix(255.0, 38.0, u),
            )
        }
    }
}

impl Figure for HeatMap {
    fn size(&self) -> (u32, u32) {
        (760, 700)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        if self.values.len() != self.n * self.n || self.n == 0 {
            return Err(format!(
                "{} values for a {n}×{n} matrix",
                self.values.len(),
                n = self.n
            ));
        }
        area.fill(&WHITE).map_err(text)?;
        let (lo, hi) = self
            .values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let (plot, legend) = area.split_horizontally(660);
        let n = self.n as i32;
        let mut chart = ChartBuilder::on(&plot)
            .caption(&self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(36)
            .build_cartesian_2d(0..n, n..0)
            .map_err(text)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .label_style((FONT, 12))
            .draw()
            .map_err(text)?;
        chart
            .draw_series(
                (0..self.n)
                    .flat_map(|i| (0..self.n).map(move |j| (i, j)))
                    .map(|(i, j)| {
                        let c = self.color(self.values[i * self.n + j], lo, hi);
                        Rectangle::new(
                            [(j as i32, i as i32), (j as i32 + 1, i as i32 + 1)],
                            c.filled(),
                        )
                    }),
            )
            .map_err(text)?;
        // Colour bar.
        let steps = 50;
        let mut bar = ChartBuilder::on(&legend)
            .margin_top(60)
            .margin_bottom(48)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..1.0, linear_axis(lo..hi.max(lo + 1e-12)))
            .map_err(text)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_label_formatter(&|v| format_tick(*v))
            .label_style((FONT, 12))
            .draw()
            .map_err(text)?;
        bar.draw_series((0..steps).map(|s| {
            let a = lo + (hi - lo) * s as f64 / steps as f64;
            let b = lo + (hi - lo) * (s + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                self.color((a + b) / 2.0, lo, hi).filled(),
            )
        }))
        .map_err(text)?;
        Ok(())
    }
}
