//! Qualitative 2D overlay: predicted vs ground-truth skeleton and object box on the image.

use std::path::{Path, PathBuf};

use hope_geom::obb::BOX_EDGES_BINARY;
use hope_geom::skeleton::{HAND_BONES, NUM_HAND_JOINTS};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{init_font, text, Figure, FONT, PALETTE};
use hope_geom::io::write_atomic;

use crate::error::{EvalError, Result};

/// Skeletons (21 or 29 HOPE-order keypoints, pixels) drawn in image coordinates.
#[derive(Debug, Clone)]
pub struct Overlay2d {
    /// Image size `(width, height)` in pixels.
    pub size: (u32, u32),
    /// Ground truth.
    pub gt: Vec<[f64; 2]>,
    /// Prediction (empty: draw the ground truth alone, e.g. to look at an annotation).
    pub pred: Vec<[f64; 2]>,
}

/// The segments to draw for `k` keypoints: hand bones, then box edges when corners are present.
pub(crate) fn segments(k: usize) -> Vec<[usize; 2]> {
    let mut s: Vec<[usize; 2]> = HAND_BONES
        .iter()
        .copied()
        .filter(|[a, b]| *a < k && *b < k)
        .collect();
    if k >= NUM_HAND_JOINTS + 8 {
        s.extend(
            BOX_EDGES_BINARY
                .iter()
                .map(|[a, b]| [a + NUM_HAND_JOINTS, b + NUM_HAND_JOINTS]),
        );
    }
    s
}

impl Figure for Overlay2d {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let style = OverlayStyle::for_height(self.size.1);
        for (row, (pose, color, label)) in [
            (&self.gt, PALETTE[2], "ground truth"),
            (&self.pred, PALETTE[1], "prediction"),
        ]
        .into_iter()
        .enumerate()
        {
            if pose.is_empty() {
                continue;
            }
            let px = |j: usize| (pose[j][0].round() as i32, pose[j][1].round() as i32);
            for [a, b] in segments(pose.len()) {
                area.draw(&PathElement::new(
                    vec![px(a), px(b)],
                    color.stroke_width(style.line),
                ))
                .map_err(text)?;
            }
            for j in 0..pose.len() {
                area.draw(&Circle::new(px(j), style.radius, color.filled()))
                    .map_err(text)?;
            }
            let y = style.margin + row as i32 * style.row;
            area.draw(&Text::new(
                label,
                (style.margin, y),
                (FONT, style.font).into_font().color(&color),
            ))
            .map_err(text)?;
        }
        Ok(())
    }
}

/// The legend's font size as a fraction of the frame height: the same share of a 1920×1080
/// frame (45 px) as of a 640×480 one (20 px).
pub const LEGEND_FONT_FRACTION: f64 = 1.0 / 24.0;

/// The frame height the overlay's line widths and dot sizes are given for (they scale with it).
const STYLE_HEIGHT: f64 = 480.0;

/// Sizes in pixels of an overlay on a frame of a given height: fonts, lines and dots scale with
/// the frame, so a 1920×1080 frame looks as a 640×480 one does.
#[derive(Debug, Clone, Copy, PartialEq)]
struct OverlayStyle {
    /// Legend font size.
    font: f64,
    /// Bone and box edge width.
    line: u32,
    /// Keypoint dot radius.
    radius: i32,
    /// Legend distance from the top-left corner.
    margin: i32,
    /// Distance between the legend's rows.
    row: i32,
}

impl OverlayStyle {
    fn for_height(height: u32) -> Self {
        let h = f64::from(height.max(1));
        let unit = h / STYLE_HEIGHT;
        let font = h * LEGEND_FONT_FRACTION;
        Self {
            font,
            line: (3.0 * unit).round().max(1.0) as u32,
            radius: (4.0 * unit).round().max(2.0) as i32,
            margin: (10.0 * unit).round() as i32,
            row: (1.2 * font).round() as i32,
        }
    }
}

/// Images narrower than this (px) are drawn enlarged by a whole factor, so that skeletons and
/// labels stay legible on small frames.
pub const MIN_OVERLAY_WIDTH: u32 = 640;

/// `image` and `overlay` enlarged `k` times (pixel centres as `hope_geom::camera::rescale_pixel`).
fn enlarged(
    image: Option<&image::RgbImage>,
    overlay: &Overlay2d,
    k: u32,
) -> (Option<image::RgbImage>, Overlay2d) {
    let (w, h) = overlay.size;
    let scale = |v: &[[f64; 2]]| -> Vec<[f64; 2]> {
        v.iter()
            .map(|&p| hope_geom::camera::rescale_pixel(p, (w, h), (w * k, h * k)))
            .collect()
    };
    (
        image.map(|img| {
            image::imageops::resize(img, w * k, h * k, image::imageops::FilterType::Triangle)
        }),
        Overlay2d {
            size: (w * k, h * k),
            gt: scale(&overlay.gt),
            pred: scale(&overlay.pred),
        },
    )
}

/// Writes `STEM.png` (the skeletons over `image`, or over white without one) and `STEM.svg`
/// (the skeletons alone, in the image's pixel coordinates). An image narrower than
/// [`MIN_OVERLAY_WIDTH`] is drawn enlarged by the smallest whole factor that reaches it.
pub fn overlay_2d(
    image: Option<&image::RgbImage>,
    overlay: &Overlay2d,
    stem: &Path,
) -> Result<Vec<PathBuf>> {
    let k = MIN_OVERLAY_WIDTH.div_ceil(overlay.size.0.max(1));
    if k > 1 && image.is_none_or(|img| img.dimensions() == overlay.size) {
        let (image, overlay) = enlarged(image, overlay, k);
        return overlay_2d(image.as_ref(), &overlay, stem);
    }
    init_font();
    let (w, h) = overlay.size;
    let png_path = stem.with_extension("png");
    let fail = |m: String| EvalError::Output {
        path: png_path.display().to_string(),
        message: m,
    };
    let mut buffer = match image {
        Some(img) if img.dimensions() == (w, h) => img.as_raw().clone(),
        Some(img) => {
            return Err(fail(format!(
                "image is {:?}, overlay size {:?}",
                img.dimensions(),
                (w, h)
            )))
        }
        None => vec![255u8; (w * h * 3) as usize],
    };
    {
        let area = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        overlay.draw(&area).map_err(fail)?;
        area.present().map_err(|e| fail(e.to_string()))?;
    }
    let mut png = Vec::new();
    image::RgbImage::from_raw(w, h, buffer)
        .ok_or_else(|| fail("buffer size".into()))?
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| fail(e.to_string()))?;
    write_atomic(&png_path, &png)?;
    let mut svg = String::new();
    {
        let area = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        area.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        overlay.draw(&area).map_err(fail)?;
        area.present().map_err(|e| fail(e.to_string()))?;
    }
    let svg_path = stem.with_extension("svg");
    write_atomic(&svg_path, svg.as_bytes())?;
    Ok(vec![png_path, svg_path])
}
