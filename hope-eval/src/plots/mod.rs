//! Plots as PNG and SVG, drawn with plotters and an embedded DejaVu Sans (no system fonts).
//!
//! Each plot is a [`Figure`]; [`render`] draws it twice — into an RGB buffer encoded as PNG and
//! into an SVG string — and writes `STEM.png` and `STEM.svg` atomically.

mod bars;
mod curves;
mod heatmap;
mod overlay;
mod series;
mod views3d;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

pub use self::bars::BarChart;
pub use self::curves::{Curve, CurvePlot};
pub use self::heatmap::HeatMap;
pub use self::overlay::{overlay_2d, Overlay2d};
pub use self::series::{Series, SeriesPanel, SeriesPlot};
pub use self::views3d::TwoViews3d;
use hope_geom::io::write_atomic;

use crate::error::{EvalError, Result};

/// The font family every plot uses (registered from the embedded DejaVu Sans).
pub const FONT: &str = "sans-serif";

/// Colours of successive series: ground truth first, then predictions.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Something that can be drawn on any plotters backend.
pub trait Figure {
    /// Pixel size `(width, height)`.
    fn size(&self) -> (u32, u32);

    /// Draws on `area`; errors as text.
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Registers the embedded font once.
fn init_font() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        // A font that fails to parse would be a broken dependency, not bad input.
        register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans parses"));
        register_font(FONT, FontStyle::Bold, dejavu::sans::bold())
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans Bold parses"));
    });
}

/// Draws `figure` to `STEM.png` and `STEM.svg`; returns both paths.
pub fn render(figure: &impl Figure, stem: &Path) -> Result<Vec<PathBuf>> {
    init_font();
    let (w, h) = figure.size();
    let fail = |path: &Path, message: String| EvalError::Output {
        path: path.display().to_string(),
        message,
    };
    let png_path = stem.with_extension("png");
    let mut buffer = vec![255u8; (w * h * 3) as usize];
    {
        let area = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        figure.draw(&area).map_err(|m| fail(&png_path, m))?;
        area.present().map_err(|e| fail(&png_path, e.to_string()))?;
    }
    let mut png = Vec::new();
    image::RgbImage::from_raw(w, h, buffer)
        .ok_or_else(|| fail(&png_path, "buffer size".into()))?
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| fail(&png_path, e.to_string()))?;
    write_atomic(&png_path, &png)?;

    let svg_path = stem.with_extension("svg");
    let mut svg = String::new();
    {
        let area = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        figure.draw(&area).map_err(|m| fail(&svg_path, m))?;
        area.present().map_err(|e| fail(&svg_path, e.to_string()))?;
    }
    write_atomic(&svg_path, svg.as_bytes())?;
    Ok(vec![png_path, svg_path])
}

/// Draws the series legend the way every chart here does (white, framed, 15 px text).
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(text)
}

/// Maps any displayable error to text (plotters' errors are generic over the backend).
pub(crate) fn text<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(files: &[PathBuf], size: (u32, u32)) {
        let png = image::open(&files[0]).unwrap();
        assert_eq!((png.width(), png.height()), size);
        // Something other than the white background was drawn.
        assert!(png.to_rgb8().pixels().any(|p| p.0 != [255, 255, 255]));
        let svg = std::fs::read_to_string(&files[1]).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
    }

    fn hand(offset: f64) -> Vec<[f64; 3]> {
        (0..29)
            .map(|j| {
                let t = j as f64;
                [
                    40.0 * (t * 0.5).sin() + offset,
                    30.0 * (t * 0.3).cos(),
                    400.0 + t,
                ]
            })
            .collect()
    }

    #[test]
    fn every_plot_renders() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let x: Vec<f64> = (0..50).map(f64::from).collect();
        let curves = CurvePlot {
            title: "3D PCK".into(),
            x_label: "error threshold (mm)".into(),
            y_label: "PCK (%)".into(),
            curves: vec![
                Curve {
                    label: "ours".into(),
                    x: x.clone(),
                    y: x.iter().map(|v| v / 49.0).collect(),
                    auc: Some(0.5),
                },
                Curve {
                    label: "paper".into(),
                    x: x.clone(),
                    y: x.iter().map(|v| (v / 49.0).sqrt()).collect(),
                    auc: None,
                },
            ],
        };
        check(&render(&curves, &dir.join("pck")).unwrap(), curves.size());
        let bars = BarChart {
            title: "per finger".into(),
            y_label: "mean error (mm)".into(),
            categories: ["thumb", "index", "middle", "ring", "little"]
                .map(String::from)
                .to_vec(),
            series: vec![(
                "a".into(),
                vec![Some(10.0), Some(12.0), None, Some(8.0), Some(9.0)],
            )],
        };
        check(&render(&bars, &dir.join("fingers")).unwrap(), bars.size());
        let heat = HeatMap {
            title: "A".into(),
            values: (0..29 * 29).map(|v| (v % 7) as f64 - 3.0).collect(),
            n: 29,
        };
        check(&render(&heat, &dir.join("adjacency")).unwrap(), heat.size());
        assert!(render(
            &HeatMap {
                title: "bad".into(),
                values: vec![1.0; 3],
                n: 2
            },
            &dir.join("bad")
        )
        .is_err());
        let views = TwoViews3d {
            title: "frame 0".into(),
            gt: hand(0.0),
            pred: hand(5.0),
        };
        check(&render(&views, &dir.join("views")).unwrap(), views.size());
        let to2d = |p: &[[f64; 3]]| {
            p.iter()
                .map(|q| [q[0] * 3.0 + 320.0, q[1] * 3.0 + 240.0])
                .collect::<Vec<_>>()
        };
        let ov = Overlay2d {
            size: (640, 480),
            gt: to2d(&hand(0.0)),
            pred: to2d(&hand(5.0)),
        };
        let img = image::RgbImage::from_pixel(640, 480, image::Rgb([30, 30, 30]));
        check(
            &overlay_2d(Some(&img), &ov, &dir.join("overlay")).unwrap(),
            (640, 480),
        );
        let small = image::RgbImage::new(10, 10);
        assert!(overlay_2d(Some(&small), &ov, &dir.join("overlay-bad")).is_err());
    }
}
