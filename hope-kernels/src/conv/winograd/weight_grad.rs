//! The weight gradient of [`super::conv3x3`] by the same F(2×2, 3×3) transforms: `dW = Gᵀ S G`
//! with `S[ξ] = Σ_tiles (A dY Aᵀ)[ξ] · V[ξ]ᵀ`, in the same blocks of tile rows.

use rayon::prelude::*;

use crate::conv::products::sum_in_order;
use crate::gemm::{gemm_into, Operand};
use crate::parallel::par_chunks_zeroed;
use crate::scratch::{give_scratch, take_scratch};
use crate::winograd::{block_rows, combine, deinterleave, InputTransform, TileBlocks, XI};

/// `Gᵀ s` for a column `s` of 4 (the adjoint of [`crate::winograd::filters`]' `G g`).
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

/// The weight gradient of [`super::conv3x3`]: `dW` (`[co, c, 3, 3]`) of `y = conv3x3(x, W)`
/// from `dy`.
///
/// `y`'s tile is `Aᵀ [(G g Gᵀ) ⊙ V] A`, so `⟨dY, y⟩` summed over tiles is `⟨Gᵀ S G, g⟩` with
/// `S = Σ_tiles (A dY Aᵀ) ⊙ V`: per tile position 16 GEMMs `S[ξ] (co × c) += (A dY Aᵀ)[ξ]
/// (co × tiles) · V[ξ]ᵀ (tiles × c)`, whose inner dimension is the tiles (long), then
/// `Gᵀ S G` per filter. Output tiles past the image's edge have zero gradient there.
///
/// # Shapes
/// - `x`: `[n, c, h, w]`, `dy`: `[n, co, h, w]` → `[co, c, 3, 3]`
pub(in crate::conv) fn weight_grad(
    x: &[f32],
    dy: &[f32],
    [n, c, h, w]: [usize; 4],
    co: usize,
) -> Vec<f32> {
    let tiles = n * h.div_ceil(2) * w.div_ceil(2);
    if tiles < MIN_PART_TILES * rayon::current_num_threads() {
        weight_grad_whole(x, dy, [n, c, h, w], co)
    } else {
        weight_grad_blocks(x, dy, [n, c, h, w], co, block_rows(c + co, w))
    }
}

/// Fewest tiles per thread for which [`weight_grad`] gives each thread its own tiles and
/// partial sum ([`weight_grad_blocks`]); with fewer, the GEMMs' inner dimension is that short
/// while each thread still reads and writes all of `S` (16 · co · c values). At the demo's
/// 56² px, layer 4 (512 channels at 2², 64 tiles at batch 64) took 12.6 ms that way against
/// 9.9 ms in [`weight_grad_whole`]; layer 3 (256 at 4², 256 tiles) 7.1 against 7.8 ms.
const MIN_PART_TILES: usize = 64;

/// [`weight_grad`] in blocks of `block_rows` tile rows; each part (one per thread) sums its own
/// blocks, and the parts' sums are added in order (the same result on every run with the same
/// thread count).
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
    let tile_blocks = TileBlocks::per_thread(n * th, block_rows);
    let partials: Vec<Vec<f32>> = (0..tile_blocks.parts)
        .into_par_iter()
        .map(|part| {
            let tiles = block_rows * tw;
            let mut acc = take_scratch(XI * co * c);
            acc.fill(0.0);
            let mut v = take_scratch(XI * c * tiles);
            let mut mdy = take_scratch(XI * co * tiles);
            let mut input = InputTransform::new(tw);
            let mut grad = GradTransform::new(tw);
            for (first, count) in tile_blocks.of(part) {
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
    let sum = sum_in_order(partials, [XI * co, c], false);
    filters_of(&sum, co, c)
}

/// [`weight_grad`] for layers with few tiles: both transforms of the whole batch (one on each
/// of two threads), then the 16 GEMMs `S[ξ] = (A dY Aᵀ)[ξ] · V[ξ]ᵀ` over all tiles, spread over
/// the threads by position `ξ`; each `S[ξ]` is computed by one GEMM, so the result does not
/// depend on the thread count.
fn weight_grad_whole(x: &[f32], dy: &[f32], [n, c, h, w]: [usize; 4], co: usize) -> Vec<f32> {
    assert_eq!(x.len(), n * c * h * w, "input [n, c, h, w]");
    assert_eq!(dy.len(), n * co * h * w, "output gradient [n, co, h, w]");
    let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
    let (rows, tiles) = (n * th, n * th * tw);
    let mut v = take_scratch(XI * c * tiles);
    let mut mdy = take_scratch(XI * co * tiles);
    let (vs, mdys) = (&mut v[..XI * c * tiles], &mut mdy[..XI * co * tiles]);
    rayon::join(
        || InputTransform::new(tw).run(x, [n, c, h, w], 0, rows, vs),
        || GradTransform::new(tw).run(dy, [n, co, h, w], 0, rows, mdys),
    );
    let mut sum = take_scratch(XI * co * c);
    sum.par_chunks_mut(co * c).enumerate().for_each(|(xi, s)| {
        gemm_into(
            s,
            [co, c, tiles],
            Operand::row_major(&mdy[xi * co * tiles..(xi + 1) * co * tiles], tiles),
            Operand::col_major(&v[xi * c * tiles..(xi + 1) * c * tiles], tiles),
            false,
        );
    });
    give_scratch(v);
    give_scratch(mdy);
    let dw = filters_of(&sum, co, c);
    give_scratch(sum);
    dw
}

/// Input channels per pass of [`filters_of`]: its 12 intermediate rows stay in registers and L1.
const FILTER_LANES: usize = 64;

/// `dW[o, i] = Gᵀ S[o, i] G` (`[co, c, 3, 3]`) from `S` (`[16, co, c]`, position `4p + q` of
/// the 4×4 tile first): `gt` on each of S's tile columns, then on each row of the result,
/// computed for [`FILTER_LANES`] input channels at a time from 16 contiguous rows of `S`, so
/// the loops vectorise (reading the 16 values of one filter at a time, 1 M values apart, took
/// 6.9 ms of a 2² px layer's 512 × 512 weight gradient at batch 64).
fn filters_of(sum: &[f32], co: usize, c: usize) -> Vec<f32> {
    par_chunks_zeroed(co * c * 9, c * 9, |oc, out| {
        let mut t = [[[0f32; FILTER_LANES]; 3]; 4];
        let mut f = [[0f32; FILTER_LANES]; 9];
        for i0 in (0..c).step_by(FILTER_LANES) {
            let len = FILTER_LANES.min(c - i0);
            let row = |xi: usize| &sum[xi * co * c + oc * c + i0..][..len];
            for (q, tq) in t.iter_mut().enumerate() {
                let (r0, r1, r2, r3) = (row(q), row(4 + q), row(8 + q), row(12 + q));
                for l in 0..len {
                    let g = gt([r0[l], r1[l], r2[l], r3[l]]);
                    (tq[0][l], tq[1][l], tq[2][l]) = (g[0], g[1], g[2]);
                }
            }
            for a in 0..3 {
                for l in 0..len {
                    let g = gt([t[0][a][l], t[1][a][l], t[2][a][l], t[3][a][l]]);
                    (f[3 * a][l], f[3 * a + 1][l], f[3 * a + 2][l]) = (g[0], g[1], g[2]);
                }
            }
            for (l, filter) in out[i0 * 9..(i0 + len) * 9].chunks_exact_mut(9).enumerate() {
                for (k, v) in filter.iter_mut().enumerate() {
                    *v = f[k][l];
                }
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{max_rel, pool, values};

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
            // All tiles at once, the positions on one thread and on two.
            for threads in [1, 2] {
                let dw = pool(threads).install(|| weight_grad_whole(&x, &dy, [n, c, h, w], co));
                let e = max_rel(&dw, &reference);
                assert!(
                    e < 1e-5,
                    "n{n} {c}->{co} {h}x{w}, whole, {threads} threads: {e}"
                );
            }
        }
    }
}
