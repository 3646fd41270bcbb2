//! 3×3 stride-1 convolutions by Winograd's minimal filtering F(2×2, 3×3) (Lavin & Gray, "Fast
//! Algorithms for Convolutional Neural Networks", 2016): each 2×2 block of outputs is computed
//! from a 4×4 tile of the input with 16 multiplications per (input, output) channel pair instead
//! of 36, i.e. 2.25× fewer multiply-adds than im2col + GEMM.
//!
//! With `d` a 4×4 input tile, `g` a 3×3 filter and `⊙` the element-wise product, the 2×2 output
//! is `Aᵀ [(G g Gᵀ) ⊙ (Bᵀ d B)] A`. Summed over input channels, the element-wise products become
//! 16 matrix products, one per position `ξ` of the 4×4 transformed tile:
//! `M[ξ] (out × tiles) = U[ξ] (out × in) · V[ξ] (in × tiles)`, `U = G g Gᵀ` (transformed once,
//! when the engine is built) and `V = Bᵀ d B` (per call).

use rayon::prelude::*;

use super::conv2d::{matmul, Image, Workspace};

/// Positions in a transformed tile.
const XI: usize = 16;

/// The transformed filters of one 3×3 convolution (stride 1, padding 1).
#[derive(Debug, Clone)]
pub(crate) struct Winograd {
    out_c: usize,
    in_c: usize,
    /// `u[ξ · out · in + o · in + i]` = `(G g_{o,i} Gᵀ)[ξ]`.
    u: Vec<f32>,
}

impl Winograd {
    /// From 3×3 weights `[out, in · 3 · 3]`, row-major.
    pub fn new(weight: &[f32], out_c: usize, in_c: usize) -> Self {
        assert_eq!(weight.len(), out_c * in_c * 9, "3×3 weights");
        let mut u = vec![0.0; XI * out_c * in_c];
        for (oi, g) in weight.chunks_exact(9).enumerate() {
            // G g: 4×3, rows g0, (g0 + g1 + g2)/2, (g0 − g1 + g2)/2, g2 (g's rows).
            let row = |r: usize| [g[3 * r], g[3 * r + 1], g[3 * r + 2]];
            let (r0, r1, r2) = (row(0), row(1), row(2));
            let gg: [[f32; 3]; 4] = [
                r0,
                [0, 1, 2].map(|j| 0.5 * (r0[j] + r1[j] + r2[j])),
                [0, 1, 2].map(|j| 0.5 * (r0[j] - r1[j] + r2[j])),
                r2,
            ];
            // (G g) Gᵀ: the same on the columns.
            for (a, t) in gg.iter().enumerate() {
                let cols = [
                    t[0],
                    0.5 * (t[0] + t[1] + t[2]),
                    0.5 * (t[0] - t[1] + t[2]),
                    t[2],
                ];
                for (b, &v) in cols.iter().enumerate() {
                    u[(4 * a + b) * out_c * in_c + oi] = v;
                }
            }
        }
        Self { out_c, in_c, u }
    }

    /// `relu?(conv(x) + bias + residual?)` for a 3×3 convolution with stride 1 and padding 1.
    ///
    /// # Shapes
    /// - `x`: `[in, H, W]` → `[out, H, W]`; `residual`, if any: `[out, H, W]`; `bias`: `[out]`
    pub fn forward(
        &self,
        x: &Image,
        bias: &[f32],
        residual: Option<&Image>,
        relu: bool,
        ws: &mut Workspace,
    ) -> Image {
        assert_eq!(x.c, self.in_c, "input channels");
        let (h, w) = (x.h, x.w);
        let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
        let tiles = th * tw;
        // The input, zero-padded by one on the top and left and to 2·tiles + 2 in all: every
        // tile's 4×4 window is then inside it.
        let (ph, pw) = (2 * th + 2, 2 * tw + 2);
        let mut padded = ws.take(self.in_c * ph * pw);
        padded
            .par_chunks_mut(ph * pw)
            .zip(x.data.par_chunks(h * w))
            .for_each(|(dst, src)| {
                dst.fill(0.0);
                for (y, row) in src.chunks_exact(w).enumerate() {
                    dst[(y + 1) * pw + 1..][..w].copy_from_slice(row);
                }
            });
        // V[ξ] = (Bᵀ d B)[ξ] for every channel and tile: `v[ξ · in · tiles + c · tiles + t]`.
        let mut v = ws.take(XI * self.in_c * tiles);
        {
            let per_xi = self.in_c * tiles;
            let mut planes: Vec<&mut [f32]> = v.chunks_mut(per_xi).collect();
            // Channel by channel in parallel: split each ξ plane into per-channel rows.
            let mut rows: Vec<Vec<&mut [f32]>> = (0..self.in_c).map(|_| Vec::new()).collect();
            for plane in planes.iter_mut() {
                for (c, row) in plane.chunks_mut(tiles).enumerate() {
                    rows[c].push(row);
                }
            }
            rows.par_iter_mut().enumerate().for_each(|(c, out)| {
                let img = &padded[c * ph * pw..(c + 1) * ph * pw];
                let mut s = [
                    vec![0.0f32; pw],
                    vec![0.0; pw],
                    vec![0.0; pw],
                    vec![0.0; pw],
                ];
                for ty in 0..th {
                    // Bᵀ d on whole rows: rows 2ty … 2ty + 3 of the padded image.
                    let r = |k: usize| &img[(2 * ty + k) * pw..(2 * ty + k + 1) * pw];
                    let (r0, r1, r2, r3) = (r(0), r(1), r(2), r(3));
                    for j in 0..pw {
                        s[0][j] = r0[j] - r2[j];
                        s[1][j] = r1[j] + r2[j];
                        s[2][j] = r2[j] - r1[j];
                        s[3][j] = r1[j] - r3[j];
                    }
                    // … then · B on each tile's four columns.
                    for (a, sa) in s.iter().enumerate() {
                        let [o0, o1, o2, o3, ..] = &mut out[4 * a..] else {
                            unreachable!("16 rows")
                        };
                        let row = ty * tw..(ty + 1) * tw;
                        let (o0, o1) = (&mut o0[row.clone()], &mut o1[row.clone()]);
                        let (o2, o3) = (&mut o2[row.clone()], &mut o3[row]);
                        for tx in 0..tw {
                            let q = &sa[2 * tx..2 * tx + 4];
                            o0[tx] = q[0] - q[2];
                            o1[tx] = q[1] + q[2];
                            o2[tx] = q[2] - q[1];
                            o3[tx] = q[1] - q[3];
                        }
                    }
                }
            });
        }
        // M[ξ] = U[ξ] · V[ξ]: 16 products, in parallel.
        let (oc, ic) = (self.out_c, self.in_c);
        let mut m = ws.take(XI * oc * tiles);
        m.par_chunks_mut(oc * tiles)
            .zip(v.par_chunks(ic * tiles))
            .zip(self.u.par_chunks(oc * ic))
            .for_each(|((m, v), u)| matmul(u, v, m, oc, ic, tiles, false));
        // Y = Aᵀ M A per tile, a row of tiles at a time (M's rows are contiguous over the
        // tiles of a row), into two output rows; then bias, residual and ReLU on whole rows.
        let mut data = ws.take(oc * h * w);
        data.par_chunks_mut(h * w).enumerate().for_each_init(
            || [vec![0.0f32; 2 * tw], vec![0.0f32; 2 * tw]],
            |rows, (o, out)| {
                let b = bias[o];
                for ty in 0..th {
                    let mx: [&[f32]; XI] =
                        std::array::from_fn(|xi| &m[xi * oc * tiles + o * tiles + ty * tw..][..tw]);
                    let [r0, r1] = rows;
                    for tx in 0..tw {
                        // Z = Aᵀ M (2×4), then Y = Z A (2×2).
                        let z0: [f32; 4] =
                            std::array::from_fn(|j| mx[j][tx] + mx[4 + j][tx] + mx[8 + j][tx]);
                        let z1: [f32; 4] =
                            std::array::from_fn(|j| mx[4 + j][tx] - mx[8 + j][tx] - mx[12 + j][tx]);
                        r0[2 * tx] = z0[0] + z0[1] + z0[2];
                        r0[2 * tx + 1] = z0[1] - z0[2] - z0[3];
                        r1[2 * tx] = z1[0] + z1[1] + z1[2];
                        r1[2 * tx + 1] = z1[1] - z1[2] - z1[3];
                    }
                    for (i, row) in [&*r0, &*r1].into_iter().enumerate() {
                        let oy = 2 * ty + i;
                        if oy >= h {
                            break;
                        }
                        let dst = &mut out[oy * w..(oy + 1) * w];
                        let src = &row[..w];
                        match residual {
                            Some(r) => {
                                let res = &r.data[o * h * w + oy * w..][..w];
                                for ((d, &v), &r) in dst.iter_mut().zip(src).zip(res) {
                                    *d = v + b + r;
                                }
                            }
                            None => dst.iter_mut().zip(src).for_each(|(d, &v)| *d = v + b),
                        }
                        if relu {
                            dst.iter_mut().for_each(|v| *v = v.max(0.0));
                        }
                    }
                }
            },
        );
        for buffer in [padded, v, m] {
            ws.give_buffer(buffer);
        }
        Image { c: oc, h, w, data }
    }
}
