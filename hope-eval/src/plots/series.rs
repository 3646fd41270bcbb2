//! Values against a step axis (training curves): one or more panels stacked vertically, each
//! with its own y axis, linear or logarithmic.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::ticks::{
    format_log_tick, format_tick, label_area_width, linear_axis, linear_ticks, log_axis, log_ticks,
    LINEAR_TICKS,
};
use super::{draw_legend, text, Figure, FONT, PALETTE};

/// Font sizes (px) of the panel title, the tick labels and the axis descriptions.
const TITLE_PX: u32 = 22;
const LABEL_PX: u32 = 13;
const DESC_PX: u32 = 15;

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
    // Log panels are drawn on log10 of the values, with our ticks (plotters' own log axis
    // labels narrow ranges badly or not at all).
    let (y_range, y_ticks) = if panel.log_y {
        let r = y0 * 0.9..y1 * 1.1;
        (r.clone(), log_ticks(r.start, r.end))
    } else {
        let pad = 0.05 * (y1 - y0);
        let r = (y0 - pad)..(y1 + pad);
        (r.clone(), linear_ticks(r.start, r.end, LINEAR_TICKS))
    };
    let y_labels: Vec<String> = y_ticks.iter().map(|&t| format_tick(t)).collect();
    let y_axis = if panel.log_y {
        log_axis(y_range)
    } else {
        linear_axis(y_range)
    };
    let y_format = |v: &f64| {
        if panel.log_y {
            format_log_tick(*v)
        } else {
            format_tick(*v)
        }
    };
    let y_of = |y: f64| if panel.log_y { y.log10() } else { y };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, TITLE_PX))
        .margin(14)
        .x_label_area_size(44)
        // Room for the widest tick label and the axis description beside it.
        .y_label_area_size(label_area_width(&y_labels, LABEL_PX) + DESC_PX + 8)
        .build_cartesian_2d(linear_axis(x0..x1), y_axis)
        .map_err(text)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .x_label_formatter(&|v| format_tick(*v))
        .y_label_formatter(&y_format)
        .label_style((FONT, LABEL_PX))
        .axis_desc_style((FONT, DESC_PX))
        .draw()
        .map_err(text)?;
    for ((s, pts), &color) in panel.series.iter().zip(&points).zip(PALETTE.iter().cycle()) {
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|&(x, y)| (x, y_of(y))),
                color.stroke_width(2),
            ))
            .map_err(text)?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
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
