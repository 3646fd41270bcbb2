//! A z-buffered triangle rasteriser on the CPU: flat Lambert shading per face, depth test on
//! `1/z` interpolated in screen space (exact for planar triangles), pixel centres sampled.

use crate::render::camera::RenderCamera;

/// How a mesh is lit: its colour under a directional light plus ambient light. Lighting is
/// two-sided (`|n·l|`), so meshes need no consistent winding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shading {
    /// Albedo, RGB in [0, 1].
    pub color: [f32; 3],
    /// Unit direction towards the light, camera frame.
    pub light: [f32; 3],
    /// Ambient share in [0, 1].
    pub ambient: f32,
}

impl Shading {
    fn face_rgb(&self, n: [f32; 3]) -> [u8; 3] {
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-20);
        let lambert =
            ((n[0] * self.light[0] + n[1] * self.light[1] + n[2] * self.light[2]) / len).abs();
        let k = self.ambient + (1.0 - self.ambient) * lambert;
        self.color
            .map(|c| (c * k * 255.0 + 0.5).clamp(0.0, 255.0) as u8)
    }
}

/// An RGB image with a depth buffer.
#[derive(Debug, Clone)]
pub struct Canvas {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// Row-major RGB bytes, `3·width·height`.
    pub rgb: Vec<u8>,
    /// `1/z` of the nearest surface drawn at each pixel, 0 where nothing was drawn.
    pub inv_depth: Vec<f32>,
}

impl Canvas {
    /// A black canvas with an empty depth buffer.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Canvas {
            width,
            height,
            rgb: vec![0; 3 * n],
            inv_depth: vec![0.0; n],
        }
    }

    /// Draws triangles given by camera-frame vertices (z forward, camera units) and index
    /// triples; a triangle with a vertex nearer than `camera.near` is left out.
    pub fn draw_mesh(
        &mut self,
        camera: &RenderCamera,
        vertices: &[[f32; 3]],
        faces: &[[u32; 3]],
        shading: &Shading,
    ) {
        let screen: Vec<[f32; 3]> = vertices
            .iter()
            .map(|&v| {
                if v[2] > camera.near {
                    camera.project(v)
                } else {
                    [f32::NAN; 3]
                }
            })
            .collect();
        for f in faces {
            let [a, b, c] = f.map(|i| i as usize);
            let (pa, pb, pc) = (screen[a], screen[b], screen[c]);
            if pa[2].is_nan() || pb[2].is_nan() || pc[2].is_nan() {
                continue;
            }
            let (va, vb, vc) = (vertices[a], vertices[b], vertices[c]);
            let e1 = [vb[0] - va[0], vb[1] - va[1], vb[2] - va[2]];
            let e2 = [vc[0] - va[0], vc[1] - va[1], vc[2] - va[2]];
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            self.fill_triangle(pa, pb, pc, shading.face_rgb(n));
        }
    }

    /// Fills one screen-space triangle (`(u, v, 1/z)` per vertex) where it is nearer than what
    /// is drawn.
    pub fn fill_triangle(&mut self, p0: [f32; 3], p1: [f32; 3], p2: [f32; 3], rgb: [u8; 3]) {
        let area = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p1[1] - p0[1]) * (p2[0] - p0[0]);
        if area.abs() < 1e-9 || !area.is_finite() {
            return;
        }
        let (w, h) = (self.width as i64, self.height as i64);
        let min_x = (p0[0].min(p1[0]).min(p2[0]).ceil() as i64).max(0);
        let max_x = (p0[0].max(p1[0]).max(p2[0]).floor() as i64).min(w - 1);
        let min_y = (p0[1].min(p1[1]).min(p2[1]).ceil() as i64).max(0);
        let max_y = (p0[1].max(p1[1]).max(p2[1]).floor() as i64).min(h - 1);
        if min_x > max_x || min_y > max_y {
            return;
        }
        let inv_area = 1.0 / area;
        // Edge function of the edge (a, b) at pixel (x, y), scaled so that it is the barycentric
        // weight of the opposite vertex: e(x, y) = (A·x + B·y + C) / area.
        let edge = |a: [f32; 3], b: [f32; 3]| {
            let ea = (a[1] - b[1]) * inv_area;
            let eb = (b[0] - a[0]) * inv_area;
            let ec = (a[0] * b[1] - a[1] * b[0]) * inv_area;
            (ea, eb, ec)
        };
        let (a0, b0, c0) = edge(p1, p2);
        let (a1, b1, c1) = edge(p2, p0);
        let (a2, b2, c2) = edge(p0, p1);
        // 1/z is affine in screen space: dz/dx, dz/dy, z at the origin.
        let zx = a0 * p0[2] + a1 * p1[2] + a2 * p2[2];
        let zy = b0 * p0[2] + b1 * p1[2] + b2 * p2[2];
        let zc = c0 * p0[2] + c1 * p1[2] + c2 * p2[2];
        let width = self.width as usize;
        let edges = [(a0, b0, c0), (a1, b1, c1), (a2, b2, c2)];
        for y in min_y..=max_y {
            let yf = y as f32;
            // The span of x where every weight a·x + (b·y + c) is ≥ 0, solved per edge instead
            // of testing every pixel of the bounding box (long thin triangles cover little of it).
            let (mut lo, mut hi) = (min_x as f32, max_x as f32);
            for &(a, b, c) in &edges {
                let k = b * yf + c;
                if a > 0.0 {
                    lo = lo.max(-k / a);
                } else if a < 0.0 {
                    hi = hi.min(-k / a);
                } else if k < 0.0 {
                    hi = lo - 1.0;
                }
            }
            if lo > hi {
                continue;
            }
            let (x_lo, x_hi) = (lo.ceil() as i64, hi.floor() as i64);
            let row = y as usize * width;
            let mut z = zx * x_lo as f32 + zy * yf + zc;
            for x in x_lo..=x_hi {
                // The solved bounds can be off by rounding at the very edge pixel; the weight
                // test keeps coverage exact there.
                let xf = x as f32;
                if (x == x_lo || x == x_hi)
                    && !edges.iter().all(|&(a, b, c)| a * xf + b * yf + c >= 0.0)
                {
                    z += zx;
                    continue;
                }
                let i = row + x as usize;
                if z > self.inv_depth[i] {
                    self.inv_depth[i] = z;
                    self.rgb[3 * i..3 * i + 3].copy_from_slice(&rgb);
                }
                z += zx;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const WHITE: Shading = Shading {
        color: [1.0, 1.0, 1.0],
        light: [0.0, 0.0, -1.0],
        ambient: 1.0,
    };

    fn camera() -> RenderCamera {
        RenderCamera {
            fx: 100.0,
            fy: 100.0,
            cx: 31.5,
            cy: 31.5,
            width: 64,
            height: 64,
            near: 1.0,
        }
    }

    fn square(z: f32, half: f32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        (
            vec![
                [-half, -half, z],
                [half, -half, z],
                [half, half, z],
                [-half, half, z],
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    #[test]
    fn a_square_covers_exactly_the_pixel_centres_inside_its_projection() {
        let mut c = Canvas::new(64, 64);
        let (v, f) = square(100.0, 10.0); // ±10 px around the centre
        c.draw_mesh(&camera(), &v, &f, &WHITE);
        let lit = c.inv_depth.iter().filter(|&&z| z > 0.0).count();
        // Pixel centres in [21.5, 41.5]: 20 per side.
        assert_eq!(lit, 20 * 20);
        assert!((c.inv_depth[32 * 64 + 32] - 0.01).abs() < 1e-7);
    }

    #[test]
    fn the_nearer_surface_wins_whatever_the_drawing_order() {
        for near_first in [true, false] {
            let mut c = Canvas::new(64, 64);
            let far = Shading {
                color: [1.0, 0.0, 0.0],
                ..WHITE
            };
            let (vn, f) = square(100.0, 5.0);
            let (vf, _) = square(200.0, 20.0);
            if near_first {
                c.draw_mesh(&camera(), &vn, &f, &WHITE);
                c.draw_mesh(&camera(), &vf, &f, &far);
            } else {
                c.draw_mesh(&camera(), &vf, &f, &far);
                c.draw_mesh(&camera(), &vn, &f, &WHITE);
            }
            let centre = 3 * (32 * 64 + 32);
            assert_eq!(&c.rgb[centre..centre + 3], &[255, 255, 255]);
            let side = 3 * (32 * 64 + 38);
            assert_eq!(&c.rgb[side..side + 3], &[255, 0, 0]);
        }
    }

    #[test]
    fn triangles_behind_the_near_plane_are_left_out() {
        let mut c = Canvas::new(64, 64);
        let (v, f) = square(0.5, 1.0);
        c.draw_mesh(&camera(), &v, &f, &WHITE);
        assert!(c.inv_depth.iter().all(|&z| z == 0.0));
    }
}
