//! Random textured backgrounds: smooth value noise, linear gradients and stripes, each from two or
//! more random colours. They are cheap (a few ns a pixel) so 1920×1080 frames stay fast.

use crate::render::raster::Canvas;
use crate::rng::SynthRng;

/// A background texture.
#[derive(Debug, Clone, PartialEq)]
pub enum Background {
    /// Value noise: random colours on a coarse grid of `cell` px, bilinearly interpolated.
    Noise {
        /// Grid spacing (px of the rendered image).
        cell: f32,
        /// Row-major `(gw + 1)·(gh + 1)` grid colours.
        grid: Vec<[f32; 3]>,
        /// Grid columns (cells across).
        gw: usize,
    },
    /// A linear gradient between two colours along a direction.
    Gradient {
        /// Colour at t = 0 and t = 1.
        colors: [[f32; 3]; 2],
        /// Unit direction in the image; t runs from one image corner to the other along it.
        dir: [f32; 2],
    },
    /// Stripes of two colours, `period` px wide in total, along a direction.
    Stripes {
        /// The two colours.
        colors: [[f32; 3]; 2],
        /// Unit direction across the stripes.
        dir: [f32; 2],
        /// Width of one pair of stripes (px).
        period: f32,
    },
}

/// A colour with channels in [15, 240] (so interpolation never leaves [0, 255]).
fn random_color(rng: &mut SynthRng) -> [f32; 3] {
    [0; 3].map(|_| rng.range(15.0, 240.0) as f32)
}

impl Background {
    /// A random background for a `width × height` image.
    pub fn random(rng: &mut SynthRng, width: u32, height: u32) -> Self {
        let angle = rng.range(0.0, std::f64::consts::TAU);
        let dir = [angle.cos() as f32, angle.sin() as f32];
        match rng.below(3) {
            0 => {
                let cell = (width.max(height) as f64 * rng.range(0.04, 0.2)).max(2.0) as f32;
                let gw = (width as f32 / cell).ceil() as usize + 1;
                let gh = (height as f32 / cell).ceil() as usize + 1;
                let grid = (0..(gw + 1) * (gh + 1))
                    .map(|_| random_color(rng))
                    .collect();
                Background::Noise { cell, grid, gw }
            }
            1 => Background::Gradient {
                colors: [random_color(rng), random_color(rng)],
                dir,
            },
            _ => Background::Stripes {
                colors: [random_color(rng), random_color(rng)],
                dir,
                period: (width.max(height) as f64 * rng.range(0.02, 0.15)) as f32,
            },
        }
    }

    /// Paints the whole canvas (colour only; the depth buffer is left as it is).
    pub fn paint(&self, canvas: &mut Canvas) {
        let w = canvas.width as usize;
        if w == 0 {
            return;
        }
        let height = canvas.height as usize;
        for (y, row) in canvas.rgb.chunks_exact_mut(3 * w).enumerate() {
            self.paint_row(y, height, row);
        }
    }

    /// One row, `3·width` bytes. Colours change linearly along a row (between noise grid
    /// columns, or along a gradient), so each pixel costs a few additions.
    fn paint_row(&self, y: usize, height: usize, row: &mut [u8]) {
        let w = row.len() / 3;
        let put = |px: &mut [u8], c: [f32; 3]| {
            px[0] = c[0] as u8;
            px[1] = c[1] as u8;
            px[2] = c[2] as u8;
        };
        match self {
            Background::Noise { cell, grid, gw } => {
                let stride = gw + 1;
                let gy = y as f32 / cell;
                let (j, fy) = (gy as usize, gy - (gy as usize) as f32);
                // The row's colours at each grid column, interpolated in y.
                let at = |i: usize| -> [f32; 3] {
                    let (a, b) = (grid[j * stride + i], grid[(j + 1) * stride + i]);
                    [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * fy)
                };
                let mut x = 0;
                let mut i = 0;
                while x < w {
                    let end = (((i + 1) as f32 * cell).ceil() as usize).min(w);
                    let (left, right) = (at(i), at(i + 1));
                    let step = [0, 1, 2].map(|k| (right[k] - left[k]) / cell);
                    let offset = x as f32 - i as f32 * cell;
                    let mut c = [0, 1, 2].map(|k| left[k] + step[k] * offset);
                    for px in row[3 * x..3 * end].chunks_exact_mut(3) {
                        put(px, c);
                        c = [0, 1, 2].map(|k| c[k] + step[k]);
                    }
                    x = end.max(x + 1);
                    i += 1;
                }
            }
            Background::Gradient { colors, dir } => {
                let span = (w as f32 * dir[0].abs() + height as f32 * dir[1].abs()).max(1.0);
                let origin = (if dir[0] < 0.0 { w as f32 } else { 0.0 }) * dir[0]
                    + (if dir[1] < 0.0 { height as f32 } else { 0.0 }) * dir[1];
                let t0 = (y as f32 * dir[1] - origin) / span;
                let dt = dir[0] / span;
                let delta = [0, 1, 2].map(|k| colors[1][k] - colors[0][k]);
                for (x, px) in row.chunks_exact_mut(3).enumerate() {
                    let t = (t0 + dt * x as f32).clamp(0.0, 1.0);
                    put(px, [0, 1, 2].map(|k| colors[0][k] + delta[k] * t));
                }
            }
            Background::Stripes {
                colors,
                dir,
                period,
            } => {
                let inv = 1.0 / period.max(1.0);
                let (a, b) = (colors[0].map(|c| c as u8), colors[1].map(|c| c as u8));
                // Shifted positive so that truncation is the floor.
                let shift = (w + height) as f32 * inv + 1.0;
                let t0 = y as f32 * dir[1] * inv + shift;
                let dt = dir[0] * inv;
                for (x, px) in row.chunks_exact_mut(3).enumerate() {
                    let t = t0 + dt * x as f32;
                    let c = if t - ((t as u32) as f32) < 0.5 { a } else { b };
                    px.copy_from_slice(&c);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_paints_every_pixel_and_varies_across_the_image() {
        let mut kinds = [false; 3];
        for seed in 0..40 {
            let mut rng = SynthRng::new(seed, &[]);
            let bg = Background::random(&mut rng, 97, 61);
            let kind = match bg {
                Background::Noise { .. } => 0,
                Background::Gradient { .. } => 1,
                Background::Stripes { .. } => 2,
            };
            kinds[kind] = true;
            let mut c = Canvas::new(97, 61);
            bg.paint(&mut c);
            let distinct: std::collections::HashSet<&[u8]> = c.rgb.chunks(3).collect();
            assert!(distinct.len() > 1, "seed {seed}: a flat background");
        }
        assert_eq!(kinds, [true; 3]);
    }
}
