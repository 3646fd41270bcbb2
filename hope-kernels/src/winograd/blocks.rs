//! [`super`]'s 3×3 stride-1 convolution (padding 1) over a batch `[n, c, h, w]`, in blocks of
//! whole tile rows: the tiles of all images are cut into blocks (a block may span images) small
//! enough that one block's `V` and `M` stay in the cache between the input transform, the 16
//! GEMMs and the output transform (whole-layer buffers, tens of megabytes at 56² × batch 8, made
//! it memory-bound); runs of blocks are handed out to the threads, so a layer is one parallel
//! region with no barrier inside. The training step ([`crate::conv`]) and the inference
//! engine ([`super::Winograd`]) both run it.

use rayon::prelude::*;

use super::{b_columns, combine, deinterleave, output_rows, XI};
use crate::gemm::{gemm_into, Operand};
use crate::scratch::{give_scratch, take_scratch};

/// Values of `V` and `M` together (`16 · (in + out) · tiles`) that one block aims at: 256 K
/// values, 1 MiB, about one core's L2 cache.
const BLOCK_VALUES: usize = 1 << 18;

/// Fewest tiles per block: narrower GEMMs spend more on packing `U[ξ]` than on multiplying.
const MIN_BLOCK_TILES: usize = 64;

/// Runs of tile rows per rayon thread, at most, in the forward ([`TileBlocks::scheduled`]).
const RUNS_PER_THREAD: usize = 4;

/// The output `[n, co, h, w]`, written by several threads at rows no two of them share.
struct Rows {
    ptr: *mut f32,
    len: usize,
}

// SAFETY: `Rows` is only used by `conv3x3_blocks`, whose blocks write disjoint rows (see `row`).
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
pub(crate) struct InputTransform {
    half: usize,
    d: Vec<f32>,
    s: Vec<f32>,
}

impl InputTransform {
    pub(crate) fn new(tw: usize) -> Self {
        let half = tw + 1;
        Self {
            half,
            d: vec![0.0; 8 * half],
            s: vec![0.0; 8 * half],
        }
    }

    /// `V[ξ]` (`c × count·tw`, rows `ξ · c + ci`) of tile rows `first..first + count` (tile row
    /// `image · th + ty`) of `x` (`[n, c, h, w]`).
    pub(crate) fn run(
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

/// `out = conv3x3(x)` with stride 1 and padding 1, `u` from [`filters`](super::filters).
///
/// # Shapes
/// - `x`: `[n, c, h, w]`, `u`: `[co, 16, c]` → `out`: `[n, co, h, w]` (every value written).
pub(crate) fn conv3x3(x: &[f32], [n, c, h, w]: [usize; 4], u: &[f32], co: usize, out: &mut [f32]) {
    conv3x3_then(x, [n, c, h, w], u, co, out, |_, _, _| {});
}

/// [`conv3x3`], then `epilogue(plane, oy, row)` on every output row as soon as it is written
/// (`plane = image · co + channel`, `oy` the row in it), while the row is still in the cache:
/// the inference engine's bias, residual and ReLU.
pub(crate) fn conv3x3_then(
    x: &[f32],
    [n, c, h, w]: [usize; 4],
    u: &[f32],
    co: usize,
    out: &mut [f32],
    epilogue: impl Fn(usize, usize, &mut [f32]) + Sync,
) {
    conv3x3_blocks(x, [n, c, h, w], u, co, out, block_rows(c + co, w), epilogue);
}

/// Tile rows per block for `channels` (input plus output) and images `w` wide: about
/// [`BLOCK_VALUES`] of `V` and `M`, at least [`MIN_BLOCK_TILES`] tiles.
pub(crate) fn block_rows(channels: usize, w: usize) -> usize {
    let tw = w.div_ceil(2);
    (BLOCK_VALUES / (XI * channels * tw))
        .max(MIN_BLOCK_TILES.div_ceil(tw))
        .max(1)
}

/// The tile rows of all images (`image · th + ty`) in `parts` contiguous runs of nearly equal
/// length, each cut into blocks of at most `block_rows` (a batch-1 layer at 14² has 7 tile rows:
/// on two runs 3 and 4; whole blocks per run gave one run all 7).
pub(crate) struct TileBlocks {
    rows: usize,
    block_rows: usize,
    pub(crate) parts: usize,
}

impl TileBlocks {
    /// One run per rayon thread: for work that keeps one partial result per run (the weight
    /// gradient), so the sum does not depend on the scheduling.
    pub(crate) fn per_thread(rows: usize, block_rows: usize) -> Self {
        Self::new(rows, block_rows, rayon::current_num_threads())
    }

    /// Runs that rayon hands out as threads come free: [`RUNS_PER_THREAD`] per thread, fewer
    /// where there are fewer blocks (but at least one per thread while there are rows). With one
    /// run per thread, a thread the host preempted (this machine shows up to 60 % steal time)
    /// kept the other waiting at the end of every layer.
    pub(crate) fn scheduled(rows: usize, block_rows: usize) -> Self {
        let threads = rayon::current_num_threads();
        let blocks = rows.div_ceil(block_rows.max(1));
        Self::new(
            rows,
            block_rows,
            blocks.clamp(threads, RUNS_PER_THREAD * threads),
        )
    }

    fn new(rows: usize, block_rows: usize, parts: usize) -> Self {
        Self {
            rows,
            block_rows: block_rows.max(1),
            parts: parts.clamp(1, rows.max(1)),
        }
    }

    /// Part `part`'s blocks as (first tile row, tile rows).
    pub(crate) fn of(&self, part: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let (start, end) = (
            part * self.rows / self.parts,
            (part + 1) * self.rows / self.parts,
        );
        (start..end)
            .step_by(self.block_rows)
            .map(move |first| (first, self.block_rows.min(end - first)))
    }
}

/// [`conv3x3_then`] in blocks of `block_rows` tile rows (tests choose small ones).
fn conv3x3_blocks(
    x: &[f32],
    [n, c, h, w]: [usize; 4],
    u: &[f32],
    co: usize,
    out: &mut [f32],
    block_rows: usize,
    epilogue: impl Fn(usize, usize, &mut [f32]) + Sync,
) {
    assert_eq!(x.len(), n * c * h * w, "input [n, c, h, w]");
    assert_eq!(u.len(), co * XI * c, "transformed filters [co, 16, c]");
    assert_eq!(out.len(), n * co * h * w, "output [n, co, h, w]");
    let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
    let tile_blocks = TileBlocks::scheduled(n * th, block_rows);
    let dst = Rows {
        ptr: out.as_mut_ptr(),
        len: out.len(),
    };
    let tiles = block_rows * tw;
    // Buffers per rayon job (each takes one or more runs), returned when it ends.
    struct Buffers {
        v: Vec<f32>,
        m: Vec<f32>,
        input: InputTransform,
        z: Vec<f32>,
    }
    impl Drop for Buffers {
        fn drop(&mut self) {
            give_scratch(std::mem::take(&mut self.v));
            give_scratch(std::mem::take(&mut self.m));
        }
    }
    let buffers = || Buffers {
        v: take_scratch(XI * c * tiles),
        m: take_scratch(XI * co * tiles),
        input: InputTransform::new(tw),
        z: vec![0f32; 8 * tw],
    };
    (0..tile_blocks.parts)
        .into_par_iter()
        .with_max_len(1)
        .for_each_init(buffers, |b, part| {
            let Buffers { v, m, input, z } = b;
            for (first, count) in tile_blocks.of(part) {
                let bt_tiles = count * tw;
                input.run(x, [n, c, h, w], first, count, &mut v[..XI * c * bt_tiles]);
                // M[ξ] = U[ξ] · V[ξ].
                for xi in 0..XI {
                    gemm_into(
                        &mut m[xi * co * bt_tiles..(xi + 1) * co * bt_tiles],
                        [co, bt_tiles, c],
                        Operand::row_major(&u[xi * c..], XI * c),
                        Operand::row_major(
                            &v[xi * c * bt_tiles..(xi + 1) * c * bt_tiles],
                            bt_tiles,
                        ),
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
                        output_rows(mrow, z, row(2 * ty), bottom, |k, written| {
                            epilogue(image * co + o, 2 * ty + k, written)
                        });
                    }
                }
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{max_rel, pool, values};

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
            let u = super::super::filters(&wt, co, c, false);
            // Blocks spread over two threads (several parts writing through `Rows`) and on one.
            for (threads, block_rows) in [(2, 1), (2, 2), (1, 3), (2, 3), (2, 100)] {
                let mut out = vec![f32::NAN; n * co * h * w];
                pool(threads).install(|| {
                    conv3x3_blocks(&x, [n, c, h, w], &u, co, &mut out, block_rows, |_, _, _| {})
                });
                let e = max_rel(&out, &reference);
                assert!(
                    e < 1e-5,
                    "n{n} {c}->{co} {h}x{w}, {block_rows} rows a block: {e}"
                );
            }
        }
    }

    /// Every tile row in exactly one block, blocks of at most `block_rows`, and the threads'
    /// runs within one row of each other.
    #[test]
    fn tile_blocks_cover_every_row_once() {
        for threads in [1, 2, 3] {
            for (rows, block_rows) in [(7, 10), (7, 2), (1, 4), (224, 4), (13, 1), (5, 5)] {
                let blocks = pool(threads).install(|| {
                    [
                        TileBlocks::per_thread(rows, block_rows),
                        TileBlocks::scheduled(rows, block_rows),
                    ]
                });
                for blocks in blocks {
                    let mut next = 0;
                    let mut lengths = vec![];
                    for part in 0..blocks.parts {
                        let mut length = 0;
                        for (first, count) in blocks.of(part) {
                            assert_eq!(first, next, "{rows} rows, {block_rows} a block");
                            assert!((1..=block_rows).contains(&count));
                            next += count;
                            length += count;
                        }
                        lengths.push(length);
                    }
                    assert_eq!(next, rows, "{rows} rows covered");
                    let (lo, hi) = (lengths.iter().min(), lengths.iter().max());
                    assert!(hi.unwrap() - lo.unwrap() <= 1, "balanced: {lengths:?}");
                }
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
        conv3x3(
            &x,
            [n, c, h, w],
            &super::super::filters(&wt, co, c, false),
            co,
            &mut cx,
        );
        let mut ty = vec![0f32; n * c * h * w];
        conv3x3(
            &y,
            [n, co, h, w],
            &super::super::filters(&wt, co, c, true),
            c,
            &mut ty,
        );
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
