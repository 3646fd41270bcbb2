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
        for (pose, color, label) in [
            (&self.gt, PALETTE[2], "ground truth"),
            (&self.pred, PALETTE[1], "prediction"),
        ] {
            if pose.is_empty() {
                continue;
            }
            let px = |j: usize| (pose[j][0].round() as i32, pose[j][1].round() as i32);
            for [a, b] in segments(pose.len()) {
                area.draw(&PathElement::new(vec![px(a), px(b)], color.stroke_width(3)))
                    .map_err(text)?;
            }
            for j in 0..pose.len() {
                area.draw(&Circle::new(px(j), 4, color.filled()))
                    .map_err(text)?;
            }
            let row = if label == "ground truth" { 10 } else { 34 };
            area.draw(&Text::new(
                label,
                (10, row),
                (FONT, 20).into_font().color(&color),
            ))
            .map_err(text)?;
        }
        Ok(())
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
