//! Values against a step axis (training curves): one or more panels stacked vertically, each
//! with its own y axis, linear or logarithmic.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{draw_legend, text, Figure, FONT, PALETTE};

/// One line: `(x, y)` points in order; non-finite values are left out.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// The points.
    pub points: Vec<(f64, f64)>,
}

/// One panel of lines sharing a y axis.
#[derive(Debug, Clone)]
pub struct SeriesPanel {
    /// Title.
    pub title: String,
    /// Y axis label, with units.
    pub y_label: String,
    /// A logarithmic y axis (for losses spanning decades); non-positive values are left out.
    pub log_y: bool,
    /// The lines.
    pub series: Vec<Series>,
}

/// Panels stacked vertically over a shared x axis label.
#[derive(Debug, Clone)]
pub struct SeriesPlot {
    /// X axis label, with units (e.g. "epoch").
    pub x_label: String,
    /// The panels, top to bottom.
    pub panels: Vec<SeriesPanel>,
}

impl Figure for SeriesPlot {
    fn size(&self) -> (u32, u32) {
        (900, 420 * self.panels.len().max(1) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        area.fill(&WHITE).map_err(text)?;
        let areas = area.split_evenly((self.panels.len().max(1), 1));
        for (panel, area) in self.panels.iter().zip(&areas) {
            draw_panel(panel, &self.x_label, area)?;
        }
        Ok(())
    }
}

fn draw_panel<DB: DrawingBackend>(
    panel: &SeriesPanel,
    x_label: &str,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    let keep = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite() && (!panel.log_y || y > 0.0);
    let points: Vec<Vec<(f64, f64)>> = panel
        .series
        .iter()
        .map(|s| s.points.iter().copied().filter(keep).collect())
        .collect();
    let all = points.iter().flatten();
    let (x0, x1, y0, y1) = all.fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), &(x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)),
    );
    let (x0, x1) = if !x0.is_finite() {
        (0.0, 1.0)
    } else if x0 < x1 {
        (x0, x1)
    } else {
        (x0 - 0.5, x0 + 0.5)
    };
    let (y0, y1) = if !y0.is_finite() {
        (1.0, 10.0)
    } else if y0 < y1 {
        (y0, y1)
    } else {
        (y0 * 0.5, y0 * 1.5 + 1e-9)
    };
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&panel.title, (FONT, 22))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(70);
    let series_colors = PALETTE.iter().cycle();
    macro_rules! lines {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(&panel.y_label)
                .label_style((FONT, 13))
                .axis_desc_style((FONT, 15))
                .draw()
                .map_err(text)?;
            for ((s, pts), &color) in panel.series.iter().zip(&points).zip(series_colors) {
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                    .map_err(text)?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
            }
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }};
    }
    if panel.log_y {
        lines!(builder
            .build_cartesian_2d(x0..x1, (y0 * 0.9..y1 * 1.1).log_scale())
            .map_err(text)?);
    } else {
        let pad = 0.05 * (y1 - y0);
        lines!(builder
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            .map_err(text)?);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_single_point_and_log_panels_render() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-series");
        let panel = |log_y: bool, points: Vec<(f64, f64)>| SeriesPanel {
            title: "t".into(),
            y_label: "y".into(),
            log_y,
            series: vec![Series {
                label: "s".into(),
                points,
            }],
        };
        let plot = SeriesPlot {
            x_label: "epoch".into(),
            panels: vec![
                panel(true, vec![]),
                panel(true, vec![(1.0, 5.0)]),
                panel(false, vec![(1.0, 2.0), (2.0, f64::NAN), (3.0, 1.0)]),
                panel(true, vec![(1.0, 0.0), (2.0, 1e4), (3.0, 1e-2)]),
            ],
        };
        let files = super::super::render(&plot, &dir.join("curves")).unwrap();
        assert_eq!(files.len(), 2);
        assert!(files.iter().all(|f| f.metadata().unwrap().len() > 1000));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
