//! Plots as PNG and SVG, drawn with plotters and an embedded DejaVu Sans (no system fonts).
//!
//! Each plot is a [`Figure`]; [`render`] draws it twice — into an RGB buffer encoded as PNG and
//! into an SVG string — and writes `STEM.png` and `STEM.svg` atomically.

mod bars;
mod curves;
mod heatmap;
mod overlay;
mod series;
pub mod ticks;
mod views3d;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

pub use self::bars::BarChart;
pub use self::curves::{Curve, CurvePlot};
pub use self::heatmap::HeatMap;
pub use self::overlay::{overlay_2d, Overlay2d, LEGEND_FONT_FRACTION};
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
        check_labels(&svg, size);
    }

    /// A `<text>` of plotters' SVG output.
    #[derive(Debug)]
    struct SvgText {
        x: f64,
        y: f64,
        anchor: String,
        size: f64,
        rotated: bool,
        text: String,
    }

    fn svg_texts(svg: &str) -> Vec<SvgText> {
        svg.split("<text ")
            .skip(1)
            .map(|chunk| {
                let (attrs, rest) = chunk.split_once('>').unwrap();
                let attr = |name: &str| {
                    attrs
                        .split(&format!(" {name}=\""))
                        .nth(1)
                        .or_else(|| attrs.strip_prefix(&format!("{name}=\"")))
                        .and_then(|v| v.split('"').next())
                        .unwrap_or("")
                        .to_string()
                };
                SvgText {
                    x: attr("x").parse().unwrap(),
                    y: attr("y").parse().unwrap(),
                    anchor: attr("text-anchor"),
                    size: attr("font-size").parse().unwrap(),
                    rotated: attrs.contains("rotate("),
                    text: rest.split("</text>").next().unwrap().trim().to_string(),
                }
            })
            .collect()
    }

    /// A label that looks like a number: digits with signs, points and exponents only.
    fn numeric(text: &str) -> bool {
        text.chars().any(|c| c.is_ascii_digit())
            && text
                .chars()
                .all(|c| c.is_ascii_digit() || "-+.e".contains(c))
    }

    /// `positions` (pixels) are where an axis puts `values`: linear in the values or in their
    /// log10, within pixel rounding, and in order.
    fn on_one_axis(positions: &[f64], values: &[f64]) -> bool {
        let fits = |v: &dyn Fn(f64) -> f64| {
            let (p0, p1) = (positions[0], positions[positions.len() - 1]);
            let (v0, v1) = (v(values[0]), v(values[values.len() - 1]));
            v1 != v0
                && positions
                    .iter()
                    .zip(values)
                    .all(|(&p, &x)| (p0 + (v(x) - v0) / (v1 - v0) * (p1 - p0) - p).abs() <= 2.0)
        };
        let monotonic =
            values.windows(2).all(|w| w[1] > w[0]) || values.windows(2).all(|w| w[1] < w[0]);
        monotonic && (fits(&|x| x) || (values.iter().all(|&x| x > 0.0) && fits(&|x| x.log10())))
    }

    /// Every text of `svg` (a chart of `size`) lies inside the canvas; every label that looks
    /// like a number parses as one (no `0000000001`); the numbers along each axis are where
    /// the axis puts them (linear or log spacing, in order).
    fn check_labels(svg: &str, (w, h): (u32, u32)) {
        let texts = svg_texts(svg);
        for t in &texts {
            // DejaVu Sans: ~0.6 em a character (digits 0.64, lower case less).
            let width = t.text.chars().count() as f64 * 0.62 * t.size;
            let (left, right) = match (t.rotated, t.anchor.as_str()) {
                (true, _) => (t.x - t.size, t.x + t.size),
                (false, "end") => (t.x - width, t.x),
                (false, "middle") => (t.x - width / 2.0, t.x + width / 2.0),
                _ => (t.x, t.x + width),
            };
            assert!(
                left >= -1.0 && right <= f64::from(w) + 1.0 && (0.0..=f64::from(h)).contains(&t.y),
                "{t:?} leaves the {w}×{h} canvas"
            );
            if numeric(&t.text) {
                let v: f64 = t
                    .text
                    .parse()
                    .unwrap_or_else(|_| panic!("{t:?} is no number"));
                assert!(v.is_finite(), "{t:?}");
                let digits = t.text.trim_start_matches('-');
                assert!(
                    !(digits.starts_with('0')
                        && digits[1..].starts_with(|c: char| c.is_ascii_digit())),
                    "{t:?}: a number with leading zeros"
                );
            }
        }
        // Axes: numbers sharing an x (y axis, right-aligned) or a y (x axis, centred), one axis
        // per run of them not crossed by the other axes' labels (stacked or side-by-side
        // panels share label columns or rows).
        let mut lines: std::collections::BTreeMap<(bool, i64), Vec<(f64, f64)>> =
            Default::default();
        for t in texts.iter().filter(|t| numeric(&t.text) && !t.rotated) {
            let v: f64 = t.text.parse().unwrap();
            match t.anchor.as_str() {
                "end" => lines
                    .entry((true, t.x.round() as i64))
                    .or_default()
                    .push((t.y, v)),
                "middle" => lines
                    .entry((false, t.y.round() as i64))
                    .or_default()
                    .push((t.x, v)),
                _ => {}
            }
        }
        for ((vertical, at), mut ticks) in lines {
            ticks.sort_by(|a, b| a.0.total_cmp(&b.0));
            // Where the labels of the crossing direction lie along this one.
            let crossing: Vec<f64> = texts
                .iter()
                .filter(|t| !t.rotated && t.anchor == if vertical { "middle" } else { "end" })
                .map(|t| if vertical { t.y } else { t.x })
                .collect();
            let mut axis: Vec<(f64, f64)> = Vec::new();
            for tick in ticks.into_iter().chain([(f64::INFINITY, f64::NAN)]) {
                let crossed = axis
                    .last()
                    .is_some_and(|last| crossing.iter().any(|&c| c > last.0 && c < tick.0));
                if crossed || tick.0.is_infinite() {
                    if axis.len() >= 2 {
                        let (p, v): (Vec<f64>, Vec<f64>) = axis.iter().copied().unzip();
                        assert!(
                            on_one_axis(&p, &v),
                            "the {} axis at {at} labels {v:?} at {p:?}",
                            if vertical { "y" } else { "x" }
                        );
                    }
                    axis.clear();
                }
                axis.push(tick);
            }
        }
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

    /// Loss panels over several decades, half a decade and 1e-10: their tick labels are
    /// numbers, where the axis puts them ([`check_labels`]); decades are labelled by their
    /// powers of ten, and no panel is left without ticks.
    #[test]
    fn log_axes_are_labelled_with_numbers() {
        let tmp = tempfile::tempdir().unwrap();
        let line = |f: &dyn Fn(f64) -> f64| Series {
            label: "loss".into(),
            points: (1..=12).map(|e| (f64::from(e), f(f64::from(e)))).collect(),
        };
        let panel = |log_y, f: &dyn Fn(f64) -> f64| SeriesPanel {
            title: "training loss".into(),
            y_label: "MSE".into(),
            log_y,
            series: vec![line(f), line(&|e| f(e) * 0.8)],
        };
        let plot = SeriesPlot {
            x_label: "epoch".into(),
            panels: vec![
                panel(true, &|e| 4000.0 / e.powi(4)),
                panel(true, &|e| 0.5 + 0.01 * e),
                panel(true, &|e| 1e-10 * (1.0 + e / 4.0)),
                panel(false, &|e| 50.0 - e),
            ],
        };
        let files = render(&plot, &tmp.path().join("curves")).unwrap();
        check(&files, plot.size());
        let texts = svg_texts(&std::fs::read_to_string(&files[1]).unwrap());
        let panel_h = f64::from(plot.size().1) / 4.0;
        for k in 0..4 {
            let ticks: Vec<f64> = texts
                .iter()
                .filter(|t| t.anchor == "end" && (t.y / panel_h).floor() as usize == k)
                .map(|t| t.text.parse().unwrap())
                .collect();
            assert!(ticks.len() >= ticks::MIN_LOG_TICKS, "panel {k}: {ticks:?}");
            if k == 0 {
                assert!(
                    ticks.iter().all(|t| t.log10().fract().abs() < 1e-9),
                    "{ticks:?}"
                );
            }
        }
    }

    /// The legend's lettering is the same share of a 640×480 and a 1920×1080 frame.
    #[test]
    fn the_overlay_legend_scales_with_the_frame() {
        let tmp = tempfile::tempdir().unwrap();
        let mut shares = Vec::new();
        for (w, h) in [(640u32, 480u32), (1920, 1080)] {
            // The skeleton in the lower right quarter, away from the legend.
            let gt: Vec<[f64; 2]> = hand(0.0)
                .iter()
                .map(|p| [0.75 * f64::from(w) + p[0], 0.75 * f64::from(h) + p[1]])
                .collect();
            let ov = Overlay2d {
                size: (w, h),
                gt,
                pred: Vec::new(),
            };
            let files = overlay_2d(None, &ov, &tmp.path().join(format!("ov{w}"))).unwrap();
            let png = image::open(&files[0]).unwrap().to_rgb8();
            let green = PALETTE[2];
            let rows: Vec<u32> = (0..h / 3)
                .filter(|&y| {
                    (0..w / 2).any(|x| png.get_pixel(x, y).0 == [green.0, green.1, green.2])
                })
                .collect();
            let height = f64::from(rows.last().unwrap() - rows.first().unwrap() + 1);
            shares.push(height / f64::from(h));
        }
        // "ground truth" runs from its ascenders to the descender of its g: ~0.9 em.
        for s in &shares {
            assert!(
                (0.6..1.1).contains(&(s / LEGEND_FONT_FRACTION)),
                "{shares:?}"
            );
        }
        assert!((shares[0] / shares[1] - 1.0).abs() < 0.15, "{shares:?}");
    }
}
