//! [`super`]'s 3×3 stride-1 convolutions (padding 1) by Winograd's F(2×2, 3×3), batched: the
//! forward; the input gradient, which for these layers is the same convolution of `dY` with the
//! filters flipped and their channels swapped; and the weight gradient ([`weight_grad()`]). 16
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

use crate::inference::kernels::{gemm_into, Operand};
use super::{give_scratch, take_scratch};
use crate::inference::winograd::{b_columns, combine, deinterleave, output_rows, XI};

mod weight_grad;
pub(super) use weight_grad::weight_grad;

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
    conv3x3_blocks(x, [n, c, h, w], u, co, out, block_rows(c + co, w));
}

/// Tile rows per block for `channels` (input plus output) and images `w` wide: about
/// [`BLOCK_VALUES`] of `V` and `M`, at least [`MIN_BLOCK_TILES`] tiles.
fn block_rows(channels: usize, w: usize) -> usize {
    let tw = w.div_ceil(2);
    (BLOCK_VALUES / (XI * channels * tw))
        .max(MIN_BLOCK_TILES.div_ceil(tw))
        .max(1)
}

/// The tile rows of all images (`image · th + ty`), cut into blocks of `block_rows`; each of
/// `parts` threads takes a contiguous run of blocks.
struct TileBlocks {
    rows: usize,
    block_rows: usize,
    blocks: usize,
    parts: usize,
}

impl TileBlocks {
    fn new(rows: usize, block_rows: usize) -> Self {
        let blocks = rows.div_ceil(block_rows);
        Self {
            rows,
            block_rows,
            blocks,
            parts: rayon::current_num_threads().clamp(1, blocks.max(1)),
        }
    }

    /// Part `part`'s blocks as (first tile row, tile rows).
    fn of(&self, part: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let per_part = self.blocks.div_ceil(self.parts);
        (part * per_part..((part + 1) * per_part).min(self.blocks)).map(|block| {
            let first = block * self.block_rows;
            (first, self.block_rows.min(self.rows - first))
        })
    }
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
    let tile_blocks = TileBlocks::new(n * th, block_rows);
    let dst = Rows {
        ptr: out.as_mut_ptr(),
        len: out.len(),
    };
    (0..tile_blocks.parts).into_par_iter().for_each(|part| {
        let tiles = block_rows * tw;
        let mut v = take_scratch(XI * c * tiles);
        let mut m = take_scratch(XI * co * tiles);
        let mut input = InputTransform::new(tw);
        let mut z = vec![0f32; 8 * tw];
        for (first, count) in tile_blocks.of(part) {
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

#[cfg(test)]
pub(super) mod tests {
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

    pub(super) fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    pub(super) fn values(len: usize, seed: u32) -> Vec<f32> {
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

    pub(super) fn max_rel(a: &[f32], b: &[f64]) -> f64 {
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
