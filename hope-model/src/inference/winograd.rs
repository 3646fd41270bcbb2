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
pub(crate) const XI: usize = 16;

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

/// `dst = p + sign · q`, element by element (`sign` ±1).
#[inline(always)]
pub(crate) fn combine(dst: &mut [f32], p: &[f32], q: &[f32], sign: f32) {
    for ((d, &p), &q) in dst.iter_mut().zip(p).zip(q) {
        *d = p + sign * q;
    }
}

/// A row's columns `2t` into `at_even[t]` and `2t + 1` into `at_odd[t]`, each zero past the
/// row's end.
pub(crate) fn deinterleave(src: &[f32], at_even: &mut [f32], at_odd: &mut [f32]) {
    let w = src.len();
    let pairs = src.chunks_exact(2);
    if let [last] = pairs.remainder() {
        at_even[w / 2] = *last;
    }
    for ((e, o), pair) in at_even.iter_mut().zip(at_odd.iter_mut()).zip(pairs) {
        (*e, *o) = (pair[0], pair[1]);
    }
    at_even[w.div_ceil(2)..].fill(0.0);
    at_odd[w / 2..].fill(0.0);
}

/// `· B` on a row of tiles: `s` is one row of `Bᵀ d` over padded columns, split into its even
/// columns `e` and odd columns `o` (`tiles + 1` each); tile `t` reads padded columns
/// `2t … 2t + 3`, i.e. `e[t], o[t], e[t + 1], o[t + 1]`, and its four values go to `out[b][t]`.
/// Contiguous passes (gathering each tile's window, the transforms took longer than the GEMMs).
pub(crate) fn b_columns(e: &[f32], o: &[f32], out: [&mut [f32]; 4]) {
    let tiles = out[0].len();
    let (e0, e1, o0, o1) = (&e[..tiles], &e[1..=tiles], &o[..tiles], &o[1..=tiles]);
    let [v0, v1, v2, v3] = out;
    combine(v0, e0, e1, -1.0);
    combine(v1, o0, e1, 1.0);
    combine(v2, e1, o0, -1.0);
    combine(v3, o0, o1, -1.0);
}

/// The output transform `Aᵀ M A` of one row of tiles: `m[ξ]` the 16 rows of `M` (one value per
/// tile), `z` scratch of `8 · tiles`; writes the two output rows `top` and, unless the image
/// ends, `bottom` (each at most `2 · tiles` long).
pub(crate) fn output_rows(
    m: [&[f32]; 16],
    z: &mut [f32],
    top: &mut [f32],
    bottom: Option<&mut [f32]>,
) {
    let tiles = m[0].len();
    // Z = Aᵀ M: 2 × 4 rows over the tiles.
    let (z0, z1) = z[..8 * tiles].split_at_mut(4 * tiles);
    for j in 0..4 {
        let (m0, m1, m2, m3) = (m[j], m[4 + j], m[8 + j], m[12 + j]);
        let (a, b) = (&mut z0[j * tiles..][..tiles], &mut z1[j * tiles..][..tiles]);
        for (((a, &p0), &p1), &p2) in a.iter_mut().zip(m0).zip(m1).zip(m2) {
            *a = p0 + p1 + p2;
        }
        for (((b, &p1), &p2), &p3) in b.iter_mut().zip(m1).zip(m2).zip(m3) {
            *b = p1 - p2 - p3;
        }
    }
    // Y = Z A: each row's even and odd columns.
    for (zi, row) in [(&*z0, Some(top)), (&*z1, bottom)] {
        let Some(row) = row else { continue };
        let zr = |j: usize| &zi[j * tiles..(j + 1) * tiles];
        let (q0, q1, q2, q3) = (zr(0), zr(1), zr(2), zr(3));
        let w = row.len();
        let (pairs, tail) = row.split_at_mut(w / 2 * 2);
        for (t, pair) in pairs.chunks_exact_mut(2).enumerate() {
            let y = at([q0[t], q1[t], q2[t], q3[t]]);
            (pair[0], pair[1]) = (y[0], y[1]);
        }
        if let [last] = tail {
            let t = w / 2;
            *last = at([q0[t], q1[t], q2[t], q3[t]])[0];
        }
    }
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
                // One row of `s` split by column parity.
                let mut eo = vec![0.0f32; 2 * (tw + 1)];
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
                        let (e, o) = eo.split_at_mut(tw + 1);
                        deinterleave(sa, e, o);
                        b_columns(e, o, [o0, o1, o2, o3]);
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
            || vec![0.0f32; 8 * tw],
            |z, (o, out)| {
                let b = bias[o];
                for ty in 0..th {
                    let mx: [&[f32]; XI] =
                        std::array::from_fn(|xi| &m[xi * oc * tiles + o * tiles + ty * tw..][..tw]);
                    let (top, rest) = out[2 * ty * w..].split_at_mut(w);
                    let bottom = (2 * ty + 1 < h).then(|| &mut rest[..w]);
                    output_rows(mx, z, top, bottom);
                    for oy in 2 * ty..(2 * ty + 2).min(h) {
                        let dst = &mut out[oy * w..(oy + 1) * w];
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
