//! 3×3 stride-1 convolutions by Winograd's minimal filtering F(2×2, 3×3) (Lavin & Gray, "Fast
//! Algorithms for Convolutional Neural Networks", 2016): each 2×2 block of outputs is computed
//! from a 4×4 tile of the input with 16 multiplications per (input, output) channel pair instead
//! of 36, i.e. 2.25× fewer multiply-adds than im2col + GEMM.
//!
//! With `d` a 4×4 input tile, `g` a 3×3 filter and `⊙` the element-wise product, the 2×2 output
//! is `Aᵀ [(G g Gᵀ) ⊙ (Bᵀ d B)] A`. Summed over input channels, the element-wise products become
//! 16 matrix products, one per position `ξ` of the 4×4 transformed tile:
//! `M[ξ] (out × tiles) = U[ξ] (out × in) · V[ξ] (in × tiles)`, `U = G g Gᵀ` ([`filters_into`]:
//! once when the engine is built, on every call in training) and `V = Bᵀ d B` (per call).
//!
//! The transforms, the filters and the blocked convolution ([`conv3x3_then`]) are shared with
//! the training convolutions ([`crate::conv`]); [`Winograd`] is the engine's layer.

use rayon::prelude::*;

use crate::epilogue::bias_residual_relu;
use crate::gemm::{gemm_into, Operand};
pub(crate) use crate::image::deinterleave;
use crate::image::Image;
use crate::scratch::{give_scratch, take_scratch, Workspace};

mod blocks;
pub(crate) use blocks::{block_rows, conv3x3, conv3x3_then, InputTransform, TileBlocks};

/// Positions in a transformed tile.
pub(crate) const XI: usize = 16;

/// Tiles per thread below which the engine's layers split by output channels
/// ([`Winograd::by_channels`]) rather than by tile rows. Per layer at batch 1 on this 2-core
/// machine (best of 60, ms, one run per thread; by tile rows / by channels / im2col): 64
/// channels at 56² 0.98–1.07 / 1.40–1.51 / 1.67–1.93; 128 at 28² 0.77 / 0.90 / 1.39; 256 at 14²
/// (49 tiles) 0.82–0.90 / 0.90 / 1.44–1.46; 512 at 7² (16 tiles) 1.54–1.68 / 0.88–0.96 / 1.59.
/// The 14² layer splits by channels: by tile rows it was a tie, and its 7 tile rows (one block)
/// make only one run per thread, which a preempted thread holds up, where its channel groups
/// are handed out as threads come free.
const MIN_TILES_PER_THREAD: usize = 64;

/// Output channels per group in [`Winograd::by_channels`], at least.
const MIN_GROUP_CHANNELS: usize = 16;

/// Groups of output channels per rayon thread, at most, in [`Winograd::by_channels`].
const GROUPS_PER_THREAD: usize = 4;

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
/// ends, `bottom` (each at most `2 · tiles` long), and runs `then(k, row)` on each as soon as it
/// is written (`k` 0 for `top`, 1 for `bottom`: the convolution's epilogue).
pub(crate) fn output_rows(
    m: [&[f32]; 16],
    z: &mut [f32],
    top: &mut [f32],
    bottom: Option<&mut [f32]>,
    then: impl Fn(usize, &mut [f32]),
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
    for (k, (zi, row)) in [(&*z0, Some(top)), (&*z1, bottom)].into_iter().enumerate() {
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
        then(k, row);
    }
}

/// Writes into `u` (`[out, 16, in]`, every value) the transformed filters
/// `U[o · 16 · in + ξ · in + i] = (G g_{o,i} Gᵀ)[ξ]` of the 3×3 weights `weight`
/// (`[co, ci, 3, 3]`, row-major): `U[ξ]` is the `out × in` matrix at offset `ξ · in` with rows
/// `16 · in` apart. With `adjoint`, those of the input gradient's convolution: `ci`
/// outputs from `co` inputs, `g_{i,o}(a, b) = W[o, i, 2 − a, 2 − b]`.
///
/// Output channel by output channel in parallel, each writing its own contiguous `[16, in]`
/// block: the training step transforms every Winograd layer's weights twice (forward and input
/// gradient); filter by filter into `[out · in, 16]` and transposed, it took longer than the
/// convolution's GEMMs for a 512-channel layer.
pub(crate) fn filters_into(weight: &[f32], co: usize, ci: usize, adjoint: bool, u: &mut [f32]) {
    assert_eq!(weight.len(), co * ci * 9, "3×3 weights");
    let (outs, ins) = if adjoint { (ci, co) } else { (co, ci) };
    assert_eq!(
        u.len(),
        outs * XI * ins,
        "transformed filters [out, 16, in]"
    );
    // At least 1: filters without inputs have no block to hand out.
    let chunk = (XI * ins).max(1);
    u.par_chunks_mut(chunk).enumerate().for_each_init(
        || (vec![0f32; 9 * ins], vec![0f32; 12 * ins]),
        |(taps, columns), (o, block)| {
            // taps[(3a + b) · in + i]: tap (a, b) of filter (o, i), which is W[o, i], or W[i, o]
            // flipped for the adjoint; then every step is a pass over `in` contiguous values.
            for i in 0..ins {
                let f = if adjoint {
                    &weight[(i * ci + o) * 9..][..9]
                } else {
                    &weight[(o * ci + i) * 9..][..9]
                };
                for (k, &v) in f.iter().enumerate() {
                    let k = if adjoint { 8 - k } else { k };
                    taps[k * ins + i] = v;
                }
            }
            let tap = |a: usize, b: usize| &taps[(3 * a + b) * ins..][..ins];
            // G f (4×3): G on each of the filter's columns; column b's entry a is at
            // columns[(3a + b) · in].
            for b in 0..3 {
                let (t0, t1, t2) = (tap(0, b), tap(1, b), tap(2, b));
                let row = |a: usize| 3 * a + b;
                expand(columns, ins, [row(0), row(1), row(2), row(3)], t0, t1, t2);
            }
            // (G f) Gᵀ: G on each of its rows, into U[4a + b].
            for a in 0..4 {
                let c = |b: usize| &columns[(3 * a + b) * ins..][..ins];
                let (c0, c1, c2) = (c(0), c(1), c(2));
                let q = |b: usize| 4 * a + b;
                expand(block, ins, [q(0), q(1), q(2), q(3)], c0, c1, c2);
            }
        },
    );
}

/// [`filters_into`] a scratch buffer (return it with [`give_scratch`]): the training step
/// transforms its weights on every call, and a fresh buffer would fault in 16 MB for 512
/// channels each time.
pub(crate) fn filters(weight: &[f32], co: usize, ci: usize, adjoint: bool) -> Vec<f32> {
    let mut u = take_scratch(co * XI * ci);
    filters_into(weight, co, ci, adjoint, &mut u);
    u
}

/// `G g` for `g = (p, q, r)` on `len`-long rows: rows `at[0..4]` of `dst` become `p`,
/// `(p + q + r) / 2`, `(p − q + r) / 2` and `r`.
fn expand(dst: &mut [f32], len: usize, at: [usize; 4], p: &[f32], q: &[f32], r: &[f32]) {
    dst[at[0] * len..][..len].copy_from_slice(p);
    let row = &mut dst[at[1] * len..][..len];
    for (((d, &p), &q), &r) in row.iter_mut().zip(p).zip(q).zip(r) {
        *d = 0.5 * (p + q + r);
    }
    let row = &mut dst[at[2] * len..][..len];
    for (((d, &p), &q), &r) in row.iter_mut().zip(p).zip(q).zip(r) {
        *d = 0.5 * (p - q + r);
    }
    dst[at[3] * len..][..len].copy_from_slice(r);
}

/// The transformed filters of one 3×3 convolution (stride 1, padding 1).
#[derive(Debug, Clone)]
pub(crate) struct Winograd {
    out_c: usize,
    in_c: usize,
    /// `[out, 16, in]`, from [`filters_into`].
    u: Vec<f32>,
}

impl Winograd {
    /// From 3×3 weights `[out, in · 3 · 3]`, row-major.
    pub fn new(weight: &[f32], out_c: usize, in_c: usize) -> Self {
        let mut u = vec![0.0; out_c * XI * in_c];
        filters_into(weight, out_c, in_c, false, &mut u);
        Self { out_c, in_c, u }
    }

    /// `relu?(conv(x) + bias + residual?)` for a 3×3 convolution with stride 1 and padding 1:
    /// [`conv3x3_then`] on one image (runs of tile rows handed out to the threads), or on small
    /// images [`by_channels`](Self::by_channels); the bias, residual and ReLU are applied to
    /// each output row as it is written.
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
        let (oc, h, w) = (self.out_c, x.h, x.w);
        if let Some(r) = residual {
            assert_eq!([r.c, r.h, r.w], [oc, h, w], "residual [out, H, W]");
        }
        let mut data = ws.take(oc * h * w);
        let epilogue = |o: usize, oy: usize, row: &mut [f32]| {
            let res = residual.map(|r| &r.data[(o * h + oy) * w..][..w]);
            bias_residual_relu(row, bias[o], res, relu);
        };
        let tiles = h.div_ceil(2) * w.div_ceil(2);
        if tiles >= MIN_TILES_PER_THREAD * rayon::current_num_threads() {
            conv3x3_then(&x.data, [1, x.c, h, w], &self.u, oc, &mut data, epilogue);
        } else {
            self.by_channels(x, &mut data, epilogue);
        }
        Image { c: oc, h, w, data }
    }

    /// The convolution of a small image (ResNet's 14² and 7² layers at 224²) split by output
    /// channels: `V` for the whole image on this thread, then, group of output channels by
    /// group in parallel, the 16 GEMMs and the output transform. Split by tile rows, every
    /// thread would read all of `U` (16 MB for 512 channels) for a few dozen tiles.
    fn by_channels(
        &self,
        x: &Image,
        data: &mut [f32],
        epilogue: impl Fn(usize, usize, &mut [f32]) + Sync,
    ) {
        let (c, h, w) = (self.in_c, x.h, x.w);
        let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
        let tiles = th * tw;
        let mut v = take_scratch(XI * c * tiles);
        InputTransform::new(tw).run(&x.data, [1, c, h, w], 0, th, &mut v);
        // Groups that rayon hands out as threads come free (a thread the host preempts does not
        // hold up the layer), each at least MIN_GROUP_CHANNELS wide.
        let threads = rayon::current_num_threads();
        let groups = self
            .out_c
            .div_ceil(MIN_GROUP_CHANNELS)
            .clamp(threads.min(self.out_c), GROUPS_PER_THREAD * threads);
        let group = self.out_c.div_ceil(groups.max(1));
        // At least 1: a layer without output channels has no chunk to hand out.
        data.par_chunks_mut((group * h * w).max(1))
            .with_max_len(1)
            .enumerate()
            .for_each(|(g, out)| {
                let (first, count) = (g * group, out.len() / (h * w));
                let mut m = take_scratch(XI * count * tiles);
                for xi in 0..XI {
                    gemm_into(
                        &mut m[xi * count * tiles..(xi + 1) * count * tiles],
                        [count, tiles, c],
                        Operand::row_major(&self.u[first * XI * c + xi * c..], XI * c),
                        Operand::row_major(&v[xi * c * tiles..(xi + 1) * c * tiles], tiles),
                        false,
                    );
                }
                let mut z = vec![0f32; 8 * tw];
                for (o, plane) in out.chunks_exact_mut(h * w).enumerate() {
                    for ty in 0..th {
                        let mrow: [&[f32]; XI] = std::array::from_fn(|xi| {
                            &m[(xi * count + o) * tiles + ty * tw..][..tw]
                        });
                        let (top, rest) = plane[2 * ty * w..].split_at_mut(w);
                        let bottom = (2 * ty + 1 < h).then(|| &mut rest[..w]);
                        output_rows(mrow, &mut z, top, bottom, |k, row| {
                            epilogue(first + o, 2 * ty + k, row)
                        });
                    }
                }
                give_scratch(m);
            });
        give_scratch(v);
    }
}
