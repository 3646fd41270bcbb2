//! A 3D pose drawn from two viewpoints: the camera's (x right, y down) and from above (x, z).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::overlay::segments;
use super::ticks::{format_tick, linear_axis};
use super::{text, Figure, FONT, PALETTE};

/// Ground truth and prediction, 21 or 29 HOPE-order camera-frame points (mm).
#[derive(Debug, Clone)]
pub struct TwoViews3d {
    /// Title.
    pub title: String,
    /// Ground truth.
    pub gt: Vec<[f64; 3]>,
    /// Prediction.
    pub pred: Vec<[f64; 3]>,
}

impl Figure for TwoViews3d {
    fn size(&self) -> (u32, u32) {
        (1100, 560)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        area.fill(&WHITE).map_err(text)?;
        let area = area.titled(&self.title, (FONT, 22)).map_err(text)?;
        let panels = area.split_evenly((1, 2));
        // (x index, y index, flip y, caption)
        let views = [
            (
                0usize,
                1usize,
                true,
                "camera view: x → right, y → down (mm)",
            ),
            (0, 2, false, "top view: x → right, z → depth (mm)"),
        ];
        for (panel, (ax, ay, flip, caption)) in panels.iter().zip(views) {
            let all = self.gt.iter().chain(&self.pred);
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for p in all {
                for (k, a) in [ax, ay].into_iter().enumerate() {
                    lo[k] = lo[k].min(p[a]);
                    hi[k] = hi[k].max(p[a]);
                }
            }
            // Equal scales on both axes, with a margin.
            let half = ((hi[0] - lo[0]).max(hi[1] - lo[1]) / 2.0 * 1.1).max(1.0);
            let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
            let y_range = if flip {
                (c[1] + half)..(c[1] - half)
            } else {
                (c[1] - half)..(c[1] + half)
            };
            let mut chart = ChartBuilder::on(panel)
                .caption(caption, (FONT, 16))
                .margin(12)
                .x_label_area_size(32)
                .y_label_area_size(52)
                .build_cartesian_2d(
                    linear_axis((c[0] - half)..(c[0] + half)),
                    linear_axis(y_range),
                )
                .map_err(text)?;
            chart
                .configure_mesh()
                .x_label_formatter(&|v| format_tick(*v))
                .y_label_formatter(&|v| format_tick(*v))
                .label_style((FONT, 12))
                .draw()
                .map_err(text)?;
            for (pose, color) in [(&self.gt, PALETTE[2]), (&self.pred, PALETTE[1])] {
                let pt = |j: usize| (pose[j][ax], pose[j][ay]);
                chart
                    .draw_series(
                        segments(pose.len()).into_iter().map(|[a, b]| {
                            PathElement::new(vec![pt(a), pt(b)], color.stroke_width(2))
                        }),
                    )
                    .map_err(text)?;
                chart
                    .draw_series((0..pose.len()).map(|j| Circle::new(pt(j), 3, color.filled())))
                    .map_err(text)?;
            }
        }
        Ok(())
    }
}
