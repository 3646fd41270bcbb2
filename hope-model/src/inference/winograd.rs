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

use super::kernels::{bias_residual_relu, matmul, Image, Workspace};

/// Positions in a transformed tile.
const XI: usize = 16;

/// `Bᵀ d` for a column `d` of 4 (applied to the rows, then to the columns, of an input tile).
#[inline(always)]
fn bt(d: [f32; 4]) -> [f32; 4] {
    [d[0] - d[2], d[1] + d[2], d[2] - d[1], d[1] - d[3]]
}

/// `G g` for a column `g` of 3 (the filter's rows, then its columns).
#[inline(always)]
fn g(g: [f32; 3]) -> [f32; 4] {
    [
        g[0],
        0.5 * (g[0] + g[1] + g[2]),
        0.5 * (g[0] - g[1] + g[2]),
        g[2],
    ]
}

/// `Aᵀ m` for a column `m` of 4 (a transformed tile's rows, then its columns).
#[inline(always)]
fn at(m: [f32; 4]) -> [f32; 2] {
    [m[0] + m[1] + m[2], m[1] - m[2] - m[3]]
}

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
        for (oi, f) in weight.chunks_exact(9).enumerate() {
            // G f (4×3): `g` on each of the filter's columns; then (G f) Gᵀ: `g` on each row.
            let columns: [[f32; 4]; 3] = std::array::from_fn(|j| g([f[j], f[3 + j], f[6 + j]]));
            for a in 0..4 {
                let row = g([columns[0][a], columns[1][a], columns[2][a]]);
                for (b, &v) in row.iter().enumerate() {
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
    ///
    /// Over 100 lines: the three Winograd stages (input transform, one GEMM per tile element,
    /// output transform with the epilogue) share the tile buffers inside one parallel loop.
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
            // Channel by channel in parallel: split each ξ plane into per-channel rows.
            let mut rows: Vec<Vec<&mut [f32]>> = (0..self.in_c).map(|_| Vec::new()).collect();
            for plane in v.chunks_mut(self.in_c * tiles) {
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
                        let t = bt([r0[j], r1[j], r2[j], r3[j]]);
                        (s[0][j], s[1][j], s[2][j], s[3][j]) = (t[0], t[1], t[2], t[3]);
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
                            let t = bt([q[0], q[1], q[2], q[3]]);
                            (o0[tx], o1[tx], o2[tx], o3[tx]) = (t[0], t[1], t[2], t[3]);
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
                        // Z = Aᵀ M (2×4): `at` on each column; then Y = Z A (2×2): on each row.
                        let z: [[f32; 2]; 4] = std::array::from_fn(|j| {
                            at([mx[j][tx], mx[4 + j][tx], mx[8 + j][tx], mx[12 + j][tx]])
                        });
                        let y0 = at([z[0][0], z[1][0], z[2][0], z[3][0]]);
                        let y1 = at([z[0][1], z[1][1], z[2][1], z[3][1]]);
                        (r0[2 * tx], r0[2 * tx + 1]) = (y0[0], y0[1]);
                        (r1[2 * tx], r1[2 * tx + 1]) = (y1[0], y1[1]);
                    }
                    for (i, row) in [&*r0, &*r1].into_iter().enumerate() {
                        let oy = 2 * ty + i;
                        if oy >= h {
                            break;
                        }
                        let dst = &mut out[oy * w..(oy + 1) * w];
                        dst.copy_from_slice(&row[..w]);
                        let res = residual.map(|r| &r.data[o * h * w + oy * w..][..w]);
                        bias_residual_relu(dst, b, res, relu);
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
