//! The pinhole camera a frame is rendered with: a dataset camera's intrinsics, scaled to the size
//! the frame is rendered at.

use hope_geom::camera::rescale_pixel;
use hope_geom::PinholeIntrinsics;

/// Intrinsics in f32 for the rasteriser, at the rendered size. Pixel centres are at integer
/// coordinates (OpenCV's convention, as hope-geom's `project`): pixel `(i, j)` covers
/// `[i − ½, i + ½) × [j − ½, j + ½)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderCamera {
    /// Focal length along u (px of the rendered image).
    pub fx: f32,
    /// Focal length along v (px).
    pub fy: f32,
    /// Principal point u (px).
    pub cx: f32,
    /// Principal point v (px).
    pub cy: f32,
    /// Rendered width (px).
    pub width: u32,
    /// Rendered height (px).
    pub height: u32,
    /// Triangles with a vertex closer than this (camera units) are not drawn.
    pub near: f32,
}

impl RenderCamera {
    /// `intrinsics` of a `native` `(width, height)` image, scaled to render at `size`: a pixel
    /// `(u, v)` of the native image lands at [`rescale_pixel`]`((u, v), native, size)`.
    pub fn scaled(intrinsics: &PinholeIntrinsics, native: (u32, u32), size: (u32, u32)) -> Self {
        let sx = size.0 as f64 / native.0 as f64;
        let sy = size.1 as f64 / native.1 as f64;
        let [cx, cy] = rescale_pixel([intrinsics.cx, intrinsics.cy], native, size);
        RenderCamera {
            fx: (intrinsics.fx * sx) as f32,
            fy: (intrinsics.fy * sy) as f32,
            cx: cx as f32,
            cy: cy as f32,
            width: size.0,
            height: size.1,
            near: 10.0,
        }
    }

    /// `(u, v, 1/z)` of a camera-frame point.
    #[inline]
    pub fn project(&self, p: [f32; 3]) -> [f32; 3] {
        let iz = 1.0 / p[2];
        [
            self.fx * p[0] * iz + self.cx,
            self.fy * p[1] * iz + self.cy,
            iz,
        ]
    }
}
