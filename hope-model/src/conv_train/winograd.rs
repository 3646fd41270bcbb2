//! [`super`]'s 3×3 stride-1 convolutions (padding 1) by Winograd's F(2×2, 3×3), batched: the
//! forward; the input gradient, which for these layers is the same convolution of `dY` with the
//! filters flipped and their channels swapped; and the weight gradient ([`weight_grad`]). 16
//! multiplies per 2×2 outputs and channel pair instead of 36, and no im2col matrix to fill or
//! col2im to scatter.
//!
//! The transform is [`crate::inference::winograd`]'s: with `d` a 4×4 input tile and `g` a 3×3
//! filter, the 2×2 output is `Aᵀ [(G g Gᵀ) ⊙ (Bᵀ d B)] A`; summed over input channels, the
//! products become 16 GEMMs `M[ξ] (out × tiles) = U[ξ] (out × in) · V[ξ] (in × tiles)`. The
//! inference engine runs one image at a time; here the tiles of all images of a batch are cut
//! into blocks of whole tile rows (a block may span images), small enough that one block's
//! `V` and `M` stay in the cache between the input transform, the GEMMs and the output
//! transform (whole-layer buffers, tens of megabytes at 56² × batch 8, made it memory-bound).

use rayon::prelude::*;

use super::products::{gemm_into, Operand};
use super::{give_scratch, take_scratch};
use crate::inference::winograd::{b_columns, combine, deinterleave, output_rows, XI};

/// Values of `V` and `M` together (`16 · (in + out) · tiles`) that one block aims at: 256 K
/// values, 1 MiB, about one core's L2 cache.
const BLOCK_VALUES: usize = 1 << 18;

/// Fewest tiles per block: narrower GEMMs spend more on packing `U[ξ]` than on multiplying.
const MIN_BLOCK_TILES: usize = 64;

/// Fewest pixels per image for which [`applies`] takes this path.
const MIN_PIXELS: usize = 14 * 14;

/// Most input plus output channels (`c + co`) for which [`applies`] takes this path.
const MAX_CHANNELS: usize = 512;

/// Whether a convolution is one this module computes (forward, input and weight gradient), and
/// one where it is faster than im2col + GEMM: a 3×3 kernel, stride 1, padding 1, on images of
/// at least [`MIN_PIXELS`] with at most [`MAX_CHANNELS`] input plus output channels (ResNet's
/// layers 1–3 at 224²; layer 4, 512 channels at 7², is outside on both counts).
///
/// Measured per layer at batch 8 on this 2-core machine (best of 8–10, a host with 60 % steal
/// time, so only each line's pair compares):
/// - forward: 64 channels at 56² 9.8 ms against im2col's 13.5–16.1; 128 at 28² 9.8–10.2
///   against 12.0–12.2; 256 at 14² 8.9–9.6 against 11.0–12.1; 64 at 16² (the demo's 64² px)
///   1.1–1.6 against 1.1–1.7;
/// - weight gradient: 64 at 56² 15.8 against 23.8; 128 at 28² 16.2 against 22.4; 256 at 14²
///   16.3–18.9 against 24.5–28.8;
/// - layer 4 is a tie within the noise: forward 10.3 against 10.8–10.9 ms (2 ms of it
///   transforming 2.4 M weights, twice a step), weight gradient 45.6 against 47.1.
pub(super) fn applies([c, co, h, w]: [usize; 4], k: usize, stride: usize, padding: usize) -> bool {
    k == 3 && stride == 1 && padding == 1 && h * w >= MIN_PIXELS && c + co <= MAX_CHANNELS
}

/// The transformed filters `U[o · 16 · in + ξ · in + i] = (G g_{o,i} Gᵀ)[ξ]` (a scratch buffer:
/// return it with `give_scratch`) of the 3×3 weights
/// `weight` (`[co, ci, 3, 3]`, row-major): `U[ξ]` is the `out × in` matrix at offset `ξ · in`
/// with rows `16 · in` apart. With `adjoint`, those of the input gradient's convolution: `ci`
/// outputs from `co` inputs, `g_{i,o}(a, b) = W[o, i, 2 − a, 2 − b]`.
///
/// Output channel by output channel in parallel, each writing its own contiguous `[16, in]`
/// block: the training step transforms every Winograd layer's weights twice (forward and input
/// gradient); filter by filter into `[out · in, 16]` and transposed, it took longer than the
/// convolution's GEMMs for a 512-channel layer.
pub(super) fn filters(weight: &[f32], co: usize, ci: usize, adjoint: bool) -> Vec<f32> {
    assert_eq!(weight.len(), co * ci * 9, "3×3 weights");
    let (outs, ins) = if adjoint { (ci, co) } else { (co, ci) };
    // Every value is written; a scratch buffer saves faulting in 16 MB for 512 channels.
    let mut u = take_scratch(outs * XI * ins);
    u.par_chunks_mut(XI * ins).enumerate().for_each_init(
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
    u
}

/// The output `[n, co, h, w]`, written by several threads at rows no two of them share.
struct Rows {
    ptr: *mut f32,
    len: usize,
}

// SAFETY: `Rows` is only used by `conv3x3`, whose blocks write disjoint rows (see `row`).
unsafe impl Send for Rows {}
unsafe impl Sync for Rows {}

impl Rows {
    /// The `w` values from `start`.
    ///
    /// # Safety
    /// No other reference to these values may exist while the slice lives.
    #[allow(clippy::mut_from_ref)]
    unsafe fn row(&self, start: usize, w: usize) -> &mut [f32] {
        assert!(start + w <= self.len, "row inside the output");
        // SAFETY: in bounds (the assert); exclusive by the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(start), w) }
    }
}

/// The four `len`-long rows of `v` at `0, stride, 2·stride, 3·stride`.
fn four_rows(v: &mut [f32], stride: usize, len: usize) -> [&mut [f32]; 4] {
    let (r0, rest) = v.split_at_mut(stride);
    let (r1, rest) = rest.split_at_mut(stride);
    let (r2, rest) = rest.split_at_mut(stride);
    [
        &mut r0[..len],
        &mut r1[..len],
        &mut r2[..len],
        &mut rest[..len],
    ]
}

/// The input transform `V = Bᵀ d B` of whole tile rows, with its row buffers.
///
/// Four zero-padded input rows are split by column parity (padded column `2t` in `even[t]`,
/// `2t + 1` in `odd[t]`, `tw + 1` each), then combined by `Bᵀ`: tile `tx` reads padded columns
/// `2tx … 2tx + 3`, i.e. `even[tx], odd[tx], even[tx + 1], odd[tx + 1]`, so every step is a
/// contiguous, vectorisable pass (gathering each tile's 4×4 window, the transforms took longer
/// than the GEMMs).
struct InputTransform {
    half: usize,
    d: Vec<f32>,
    s: Vec<f32>,
}

impl InputTransform {
    fn new(tw: usize) -> Self {
        let half = tw + 1;
        Self {
            half,
            d: vec![0.0; 8 * half],
            s: vec![0.0; 8 * half],
        }
    }

    /// `V[ξ]` (`c × count·tw`, rows `ξ · c + ci`) of tile rows `first..first + count` (tile row
    /// `image · th + ty`) of `x` (`[n, c, h, w]`).
    fn run(
        &mut self,
        x: &[f32],
        [_, c, h, w]: [usize; 4],
        first: usize,
        count: usize,
        v: &mut [f32],
    ) {
        let (th, tw, half) = (h.div_ceil(2), w.div_ceil(2), self.half);
        let bt_tiles = count * tw;
        assert_eq!(v.len(), XI * c * bt_tiles, "V of the block");
        for ci in 0..c {
            for r in 0..count {
                let (image, ty) = ((first + r) / th, (first + r) % th);
                let plane = &x[(image * c + ci) * h * w..][..h * w];
                for (k, drow) in self.d.chunks_exact_mut(2 * half).enumerate() {
                    // Input row 2·ty + k − 1 at padded columns 1..=w; zero around it.
                    let (even, odd) = drow.split_at_mut(half);
                    let iy = (2 * ty + k).wrapping_sub(1);
                    if iy >= h {
                        even.fill(0.0);
                        odd.fill(0.0);
                        continue;
                    }
                    // Padded column 2t + 1 is input column 2t, 2t + 2 is 2t + 1.
                    deinterleave(&plane[iy * w..(iy + 1) * w], odd, &mut even[1..]);
                    even[0] = 0.0;
                }
                // s = Bᵀ d = (d0 − d2, d1 + d2, d2 − d1, d1 − d3), on even and odd columns
                // alike (rows of `2·half`).
                let n2 = 2 * half;
                let d = &self.d;
                let (d0, d1, d2, d3) = (&d[..n2], &d[n2..2 * n2], &d[2 * n2..3 * n2], &d[3 * n2..]);
                let (s0, rest) = self.s.split_at_mut(n2);
                let (s1, rest) = rest.split_at_mut(n2);
                let (s2, s3) = rest.split_at_mut(n2);
                combine(s0, d0, d2, -1.0);
                combine(s1, d1, d2, 1.0);
                combine(s2, d2, d1, -1.0);
                combine(s3, d1, d3, -1.0);
                // V[4a + b] = (s_a B)_b on each tile's columns: the same combinations of
                // columns 2tx … 2tx + 3, i.e. of e0 = even[tx], o0, e1 = even[tx + 1], o1.
                for a in 0..4 {
                    let (e, o) = self.s[2 * a * half..(2 * a + 2) * half].split_at(half);
                    let start = ((4 * a) * c + ci) * bt_tiles + r * tw;
                    b_columns(e, o, four_rows(&mut v[start..], c * bt_tiles, tw));
                }
            }
        }
    }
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

/// `out = conv3x3(x)` with stride 1 and padding 1, `u` from [`filters`].
///
/// # Shapes
/// - `x`: `[n, c, h, w]`, `u`: `[co, 16, c]` → `out`: `[n, co, h, w]` (every value written).
pub(super) fn conv3x3(x: &[f32], [n, c, h, w]: [usize; 4], u: &[f32], co: usize, out: &mut [f32]) {
    let tw = w.div_ceil(2);
    let block_rows = (BLOCK_VALUES / (XI * (c + co) * tw))
        .max(MIN_BLOCK_TILES.div_ceil(tw))
        .max(1);
    conv3x3_blocks(x, [n, c, h, w], u, co, out, block_rows);
}

/// [`conv3x3`] in blocks of `block_rows` tile rows (tests choose small ones).
fn conv3x3_blocks(
    x: &[f32],
    [n, c, h, w]: [usize; 4],
    u: &[f32],
    co: usize,
    out: &mut [f32],
    block_rows: usize,
) {
    assert_eq!(x.len(), n * c * h * w, "input [n, c, h, w]");
    assert_eq!(u.len(), co * XI * c, "transformed filters [co, 16, c]");
    assert_eq!(out.len(), n * co * h * w, "output [n, co, h, w]");
    let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
    // Tile rows of all images, `(image, ty)` as `image · th + ty`, cut into blocks; each thread
    // takes a contiguous run of blocks.
    let rows = n * th;
    let blocks = rows.div_ceil(block_rows);
    let parts = rayon::current_num_threads().clamp(1, blocks.max(1));
    let per_part = blocks.div_ceil(parts);
    let dst = Rows {
        ptr: out.as_mut_ptr(),
        len: out.len(),
    };
    (0..parts).into_par_iter().for_each(|part| {
        let tiles = block_rows * tw;
        let mut v = take_scratch(XI * c * tiles);
        let mut m = take_scratch(XI * co * tiles);
        let mut input = InputTransform::new(tw);
        let mut z = vec![0f32; 8 * tw];
        for block in part * per_part..((part + 1) * per_part).min(blocks) {
            let first = block * block_rows;
            let count = block_rows.min(rows - first);
            let bt_tiles = count * tw;
            input.run(x, [n, c, h, w], first, count, &mut v[..XI * c * bt_tiles]);
            // M[ξ] = U[ξ] · V[ξ].
            for xi in 0..XI {
                gemm_into(
                    &mut m[xi * co * bt_tiles..(xi + 1) * co * bt_tiles],
                    [co, bt_tiles, c],
                    Operand::row_major(&u[xi * c..], XI * c),
                    Operand::row_major(&v[xi * c * bt_tiles..(xi + 1) * c * bt_tiles], bt_tiles),
                    false,
                );
            }
            // Y = Aᵀ M A, a row of tiles at a time into two output rows.
            for o in 0..co {
                for r in 0..count {
                    let (image, ty) = ((first + r) / th, (first + r) % th);
                    let mrow: [&[f32]; XI] =
                        std::array::from_fn(|xi| &m[(xi * co + o) * bt_tiles + r * tw..][..tw]);
                    let row = |oy: usize| {
                        // SAFETY: output row (image, o, oy) belongs to tile row
                        // (image, ty = oy / 2), which is in this block only.
                        unsafe { dst.row(((image * co + o) * h + oy) * w, w) }
                    };
                    let bottom = (2 * ty + 1 < h).then(|| row(2 * ty + 1));
                    output_rows(mrow, &mut z, row(2 * ty), bottom);
                }
            }
        }
        give_scratch(v);
        give_scratch(m);
    });
}

/// `Gᵀ s` for a column `s` of 4 (the adjoint of [`expand`]'s `G g`).
#[inline(always)]
fn gt(s: [f32; 4]) -> [f32; 3] {
    [
        s[0] + 0.5 * (s[1] + s[2]),
        0.5 * (s[1] - s[2]),
        0.5 * (s[1] + s[2]) + s[3],
    ]
}

/// The output gradient's transform `A dY Aᵀ` of whole tile rows, with its row buffers: `A` on
/// dY's two rows (`R0, R0 + R1, R0 − R1, −R1`), then on the columns of each (`E, E + O, E − O,
/// −O` with `E`, `O` its even and odd columns), as contiguous passes. Outputs past the image's
/// edge have zero gradient.
struct GradTransform {
    /// The two rows' even and odd columns (`2 · tw` each), then one row combination's.
    e: Vec<f32>,
    o: Vec<f32>,
    ea: Vec<f32>,
    oa: Vec<f32>,
}

impl GradTransform {
    fn new(tw: usize) -> Self {
        Self {
            e: vec![0.0; 2 * tw],
            o: vec![0.0; 2 * tw],
            ea: vec![0.0; tw],
            oa: vec![0.0; tw],
        }
    }

    /// `(A dY Aᵀ)[ξ]` (`co × count·tw`, rows `ξ · co + o`) of tile rows `first..first + count`
    /// of `dy` (`[n, co, h, w]`).
    fn run(
        &mut self,
        dy: &[f32],
        [_, co, h, w]: [usize; 4],
        first: usize,
        count: usize,
        out: &mut [f32],
    ) {
        let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
        let bt_tiles = count * tw;
        assert_eq!(out.len(), XI * co * bt_tiles, "(A dY Aᵀ) of the block");
        let Self { e, o, ea, oa } = self;
        for oc in 0..co {
            for r in 0..count {
                let (image, ty) = ((first + r) / th, (first + r) % th);
                let plane = &dy[(image * co + oc) * h * w..][..h * w];
                for k in 0..2 {
                    let (ek, ok) = (&mut e[k * tw..][..tw], &mut o[k * tw..][..tw]);
                    let oy = 2 * ty + k;
                    if oy < h {
                        deinterleave(&plane[oy * w..(oy + 1) * w], ek, ok);
                    } else {
                        ek.fill(0.0);
                        ok.fill(0.0);
                    }
                }
                let (e0, e1) = e.split_at(tw);
                let (o0, o1) = o.split_at(tw);
                for a in 0..4 {
                    match a {
                        0 => {
                            ea.copy_from_slice(e0);
                            oa.copy_from_slice(o0);
                        }
                        1 => {
                            combine(ea, e0, e1, 1.0);
                            combine(oa, o0, o1, 1.0);
                        }
                        2 => {
                            combine(ea, e0, e1, -1.0);
                            combine(oa, o0, o1, -1.0);
                        }
                        _ => {
                            ea.iter_mut().zip(e1).for_each(|(d, &v)| *d = -v);
                            oa.iter_mut().zip(o1).for_each(|(d, &v)| *d = -v);
                        }
                    }
                    let base = |b: usize| ((4 * a + b) * co + oc) * bt_tiles + r * tw;
                    out[base(0)..][..tw].copy_from_slice(ea);
                    combine(&mut out[base(1)..][..tw], ea, oa, 1.0);
                    combine(&mut out[base(2)..][..tw], ea, oa, -1.0);
                    let row = &mut out[base(3)..][..tw];
                    row.iter_mut().zip(oa.iter()).for_each(|(d, &v)| *d = -v);
                }
            }
        }
    }
}

/// The weight gradient of [`conv3x3`]: `dW` (`[co, c, 3, 3]`) of `y = conv3x3(x, W)` from `dy`.
///
/// `y`'s tile is `Aᵀ [(G g Gᵀ) ⊙ V] A`, so `⟨dY, y⟩` summed over tiles is `⟨Gᵀ S G, g⟩` with
/// `S = Σ_tiles (A dY Aᵀ) ⊙ V`: per tile position 16 GEMMs `S[ξ] (co × c) += (A dY Aᵀ)[ξ]
/// (co × tiles) · V[ξ]ᵀ (tiles × c)`, whose inner dimension is the tiles (long), then
/// `Gᵀ S G` per filter. Output tiles past the image's edge have zero gradient there.
///
/// # Shapes
/// - `x`: `[n, c, h, w]`, `dy`: `[n, co, h, w]` → `[co, c, 3, 3]`
pub(super) fn weight_grad(x: &[f32], dy: &[f32], [n, c, h, w]: [usize; 4], co: usize) -> Vec<f32> {
    let tw = w.div_ceil(2);
    let block_rows = (BLOCK_VALUES / (XI * (c + co) * tw))
        .max(MIN_BLOCK_TILES.div_ceil(tw))
        .max(1);
    weight_grad_blocks(x, dy, [n, c, h, w], co, block_rows)
}

/// [`weight_grad`] in blocks of `block_rows` tile rows; each thread sums its own blocks, and the
/// threads' sums are added in order (the same result on every run with the same thread count).
fn weight_grad_blocks(
    x: &[f32],
    dy: &[f32],
    [n, c, h, w]: [usize; 4],
    co: usize,
    block_rows: usize,
) -> Vec<f32> {
    assert_eq!(x.len(), n * c * h * w, "input [n, c, h, w]");
    assert_eq!(dy.len(), n * co * h * w, "output gradient [n, co, h, w]");
    let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
    let rows = n * th;
    let blocks = rows.div_ceil(block_rows);
    let parts = rayon::current_num_threads().clamp(1, blocks.max(1));
    let per_part = blocks.div_ceil(parts);
    let partials: Vec<Vec<f32>> = (0..parts)
        .into_par_iter()
        .map(|part| {
            let tiles = block_rows * tw;
            let mut acc = take_scratch(XI * co * c);
            acc.fill(0.0);
            let mut v = take_scratch(XI * c * tiles);
            let mut mdy = take_scratch(XI * co * tiles);
            let mut input = InputTransform::new(tw);
            let mut grad = GradTransform::new(tw);
            for block in part * per_part..((part + 1) * per_part).min(blocks) {
                let first = block * block_rows;
                let count = block_rows.min(rows - first);
                let bt_tiles = count * tw;
                input.run(x, [n, c, h, w], first, count, &mut v[..XI * c * bt_tiles]);
                grad.run(
                    dy,
                    [n, co, h, w],
                    first,
                    count,
                    &mut mdy[..XI * co * bt_tiles],
                );
                // S[ξ] += (A dY Aᵀ)[ξ] · V[ξ]ᵀ
                for xi in 0..XI {
                    let len = |ch: usize| ch * bt_tiles;
                    gemm_into(
                        &mut acc[xi * co * c..(xi + 1) * co * c],
                        [co, c, bt_tiles],
                        Operand::row_major(&mdy[xi * len(co)..(xi + 1) * len(co)], bt_tiles),
                        Operand::col_major(&v[xi * len(c)..(xi + 1) * len(c)], bt_tiles),
                        true,
                    );
                }
            }
            give_scratch(v);
            give_scratch(mdy);
            acc
        })
        .collect();
    let mut partials = partials.into_iter();
    let mut sum = partials.next().unwrap_or_else(|| vec![0.0; XI * co * c]);
    for part in partials {
        sum.iter_mut().zip(&part).for_each(|(a, b)| *a += b);
        give_scratch(part);
    }
    // dW[o, i] = Gᵀ S[o, i] G: `gt` on S's columns, then on each row of the result.
    let mut dw = vec![0f32; co * c * 9];
    dw.par_chunks_mut(c * 9).enumerate().for_each(|(oc, out)| {
        for (i, f) in out.chunks_exact_mut(9).enumerate() {
            let at = |p: usize, q: usize| sum[(4 * p + q) * co * c + oc * c + i];
            let columns: [[f32; 3]; 4] =
                std::array::from_fn(|q| gt([at(0, q), at(1, q), at(2, q), at(3, q)]));
            for a in 0..3 {
                let row = gt([columns[0][a], columns[1][a], columns[2][a], columns[3][a]]);
                f[3 * a..3 * a + 3].copy_from_slice(&row);
            }
        }
    });
    give_scratch(sum);
    dw
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A direct 3×3 convolution (stride 1, padding 1) in f64.
    fn direct(x: &[f32], [n, c, h, w]: [usize; 4], wt: &[f32], co: usize) -> Vec<f64> {
        let mut out = vec![0f64; n * co * h * w];
        for b in 0..n {
            for o in 0..co {
                for oy in 0..h {
                    for ox in 0..w {
                        let mut acc = 0f64;
                        for i in 0..c {
                            for a in 0..3 {
                                for e in 0..3 {
                                    let (iy, ix) =
                                        ((oy + a).wrapping_sub(1), (ox + e).wrapping_sub(1));
                                    if iy < h && ix < w {
                                        acc += x[((b * c + i) * h + iy) * w + ix] as f64
                                            * wt[((o * c + i) * 3 + a) * 3 + e] as f64;
                                    }
                                }
                            }
                        }
                        out[((b * co + o) * h + oy) * w + ox] = acc;
                    }
                }
            }
        }
        out
    }

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    fn values(len: usize, seed: u32) -> Vec<f32> {
        let mut s = seed.wrapping_mul(2_654_435_761).max(1);
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                (s % 2001) as f32 / 1000.0 - 1.0
            })
            .collect()
    }

    fn max_rel(a: &[f32], b: &[f64]) -> f64 {
        let scale = b.iter().fold(0f64, |m, v| m.max(v.abs())).max(1e-30);
        a.iter()
            .zip(b)
            .fold(0f64, |m, (&x, &y)| m.max((x as f64 - y).abs()))
            / scale
    }

    /// Odd and even sizes, 1×1 and 1-row images, blocks of one tile row, of several rows, and
    /// blocks that span images: the direct convolution to 1e-5 relative.
    #[test]
    fn equals_the_direct_convolution() {
        for (n, c, co, h, w) in [
            (2, 3, 4, 7, 9),
            (3, 5, 2, 6, 6),
            (2, 2, 3, 1, 1),
            (1, 4, 4, 1, 5),
            (3, 8, 6, 5, 4),
        ] {
            let x = values(n * c * h * w, 1 + n as u32);
            let wt = values(co * c * 9, 7 + c as u32);
            let reference = direct(&x, [n, c, h, w], &wt, co);
            let u = filters(&wt, co, c, false);
            // Blocks spread over two threads (several parts writing through `Rows`) and on one.
            for (threads, block_rows) in [(2, 1), (2, 2), (1, 3), (2, 3), (2, 100)] {
                let mut out = vec![f32::NAN; n * co * h * w];
                pool(threads)
                    .install(|| conv3x3_blocks(&x, [n, c, h, w], &u, co, &mut out, block_rows));
                let e = max_rel(&out, &reference);
                assert!(
                    e < 1e-5,
                    "n{n} {c}->{co} {h}x{w}, {block_rows} rows a block: {e}"
                );
            }
        }
    }

    /// The weight gradient equals `dW[o, i, a, b] = Σ dy[o, y, x] · x[i, y + a − 1, x + b − 1]`
    /// in f64, for blocks of one, several and all tile rows.
    #[test]
    fn weight_gradient_equals_the_direct_sum() {
        for (n, c, co, h, w) in [
            (2, 3, 4, 7, 9),
            (3, 2, 5, 6, 6),
            (2, 2, 3, 1, 1),
            (1, 4, 2, 5, 1),
        ] {
            let x = values(n * c * h * w, 11 + h as u32);
            let dy = values(n * co * h * w, 13 + w as u32);
            let mut reference = vec![0f64; co * c * 9];
            for b in 0..n {
                for o in 0..co {
                    for i in 0..c {
                        for a in 0..3 {
                            for e in 0..3 {
                                let mut acc = 0f64;
                                for y in 0..h {
                                    for xx in 0..w {
                                        let (iy, ix) =
                                            ((y + a).wrapping_sub(1), (xx + e).wrapping_sub(1));
                                        if iy < h && ix < w {
                                            acc += dy[((b * co + o) * h + y) * w + xx] as f64
                                                * x[((b * c + i) * h + iy) * w + ix] as f64;
                                        }
                                    }
                                }
                                reference[((o * c + i) * 3 + a) * 3 + e] += acc;
                            }
                        }
                    }
                }
            }
            // Several threads' partial sums, and one.
            for (threads, block_rows) in [(2, 1), (2, 2), (1, 2), (2, 100)] {
                let dw = pool(threads)
                    .install(|| weight_grad_blocks(&x, &dy, [n, c, h, w], co, block_rows));
                let e = max_rel(&dw, &reference);
                assert!(
                    e < 1e-5,
                    "n{n} {c}->{co} {h}x{w}, {block_rows} rows a block: {e}"
                );
            }
        }
    }

    /// The adjoint filters give the input gradient: `⟨conv(x), y⟩ = ⟨x, conv_adjoint(y)⟩`.
    #[test]
    fn adjoint_filters_give_the_transpose() {
        let (n, c, co, h, w) = (2, 3, 5, 5, 7);
        let x = values(n * c * h * w, 3);
        let y = values(n * co * h * w, 4);
        let wt = values(co * c * 9, 5);
        let mut cx = vec![0f32; n * co * h * w];
        conv3x3(&x, [n, c, h, w], &filters(&wt, co, c, false), co, &mut cx);
        let mut ty = vec![0f32; n * c * h * w];
        conv3x3(&y, [n, co, h, w], &filters(&wt, co, c, true), c, &mut ty);
        let dot = |a: &[f32], b: &[f32]| {
            a.iter()
                .zip(b)
                .map(|(&p, &q)| p as f64 * q as f64)
                .sum::<f64>()
        };
        let (l, r) = (dot(&cx, &y), dot(&x, &ty));
        assert!((l - r).abs() < 1e-4 * l.abs().max(1.0), "{l} vs {r}");
    }
}
