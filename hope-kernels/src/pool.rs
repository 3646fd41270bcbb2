//! 2D max pooling: the window ([`PoolWindow`]), the engine's pool on one image ([`MaxPool`]),
//! and the training pool, which keeps each output's argmax for the backward pass
//! ([`max_pool_with_indices`], [`max_pool_backward`]).
//!
//! The training pool gives Burn's and PyTorch's result: each output's gradient goes to the first
//! maximum of its window in row-major order, or to its last NaN. It keeps `u32` offsets into each
//! input plane; flex (Burn 0.22) runs `max_pool2d_with_indices` as its 3D pool, which computes
//! every output's window bounds with integer divisions and keeps `i64` indices (at batch 8,
//! 224², the stem pool's forward and backward were ~8 % of a HOPE-Net-ResNet10 training step).

use rayon::prelude::*;

use crate::image::{split_plane, Image};
use crate::parallel::par_chunks_zeroed;
use crate::scratch::Workspace;

/// A max pool's window, `[rows, columns]`: kernel, stride and symmetric padding (padding counts
/// as −∞, as in PyTorch). Shared by the engine's pool ([`MaxPool`]) and the training one
/// ([`max_pool_with_indices`], [`max_pool_backward`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoolWindow {
    /// Kernel rows and columns.
    pub kernel: [usize; 2],
    /// Stride along rows and columns.
    pub stride: [usize; 2],
    /// Padding on each side of the rows and of the columns.
    pub pad: [usize; 2],
}

impl PoolWindow {
    /// A window of `kernel`, `stride` and symmetric padding `pad` (each `[rows, columns]`).
    pub fn new(kernel: [usize; 2], stride: [usize; 2], pad: [usize; 2]) -> Self {
        Self {
            kernel,
            stride,
            pad,
        }
    }

    /// Whether [`max_pool_with_indices`] takes the window over `[h, w]` planes: no stride of 0,
    /// padding of at most half the kernel (PyTorch's rule, so no window is all padding), a
    /// kernel that fits the padded plane, and planes small enough for `u32` offsets.
    pub fn fits(&self, [h, w]: [usize; 2]) -> bool {
        let (kernel, stride, pad) = (self.kernel, self.stride, self.pad);
        let fits = (0..2).all(|i| {
            kernel[i] > 0
                && stride[i] > 0
                && 2 * pad[i] <= kernel[i]
                && [h, w][i] + 2 * pad[i] >= kernel[i]
        });
        fits && u32::try_from(h * w).is_ok()
    }

    /// Output `[rows, columns]` over `[h, w]` planes.
    pub fn output(&self, input: [usize; 2]) -> [usize; 2] {
        crate::folded::output_size(input, self.kernel, self.stride, self.pad)
    }

    /// The input rows (`axis` 0) or columns (1) of output `o`'s window, clipped to `size`.
    pub fn span(&self, o: usize, axis: usize, size: usize) -> std::ops::Range<usize> {
        let start = (o * self.stride[axis]).saturating_sub(self.pad[axis]);
        let end = (o * self.stride[axis] + self.kernel[axis]).saturating_sub(self.pad[axis]);
        start.min(size)..end.min(size)
    }
}

/// Max pooling over one image, the inference engine's. A NaN input is passed over
/// (`f32::max`), where Burn's pool and the training one ([`max_pool_with_indices`]) let NaN win
/// its windows.
#[derive(Debug, Clone)]
pub struct MaxPool {
    window: PoolWindow,
}

impl MaxPool {
    /// Pooling with `window`.
    pub fn new(window: PoolWindow) -> Self {
        Self { window }
    }

    /// # Shapes
    /// - `x`: `[C, H, W]` → `[C, H', W']`
    pub fn forward(&self, x: &Image, ws: &mut Workspace) -> Image {
        let [oh, ow] = self.window.output([x.h, x.w]);
        let mut data = ws.take(x.c * oh * ow);
        let (s, w) = (self.window.stride[1], x.w);
        data.par_chunks_mut((oh * ow).max(1))
            .enumerate()
            .for_each_init(
                || (vec![f32::NEG_INFINITY; w], vec![0.0; s * w.div_ceil(s)]),
                |(rows, phases), (c, out)| self.plane(x, c, out, rows, phases),
            );
        Image {
            c: x.c,
            h: oh,
            w: ow,
            data,
        }
    }

    /// Plane `c` of the output (`out`, `[H', W']`), with buffers for one row maximum (`rows`,
    /// `w` long) and its column phases (`phases`).
    ///
    /// Separable: the maximum over the window's rows (whole rows at once), then over its
    /// columns of that, one tap at a time over all the output columns it lies inside. The row
    /// maximum is split by column phase, so that each tap reads a contiguous run (window by
    /// window, the stem's pool took ~0.9 ms of a 12–16 ms batch-1 forward).
    fn plane(&self, x: &Image, c: usize, out: &mut [f32], rows: &mut [f32], phases: &mut [f32]) {
        let window = &self.window;
        let ([k, s, p], w) = ([window.kernel[1], window.stride[1], window.pad[1]], x.w);
        let (wq, ow) = (w.div_ceil(s), window.output([x.h, x.w])[1]);
        let plane = x.plane(c);
        for (oy, out) in out.chunks_mut(ow.max(1)).enumerate() {
            rows.fill(f32::NEG_INFINITY);
            for iy in window.span(oy, 0, x.h) {
                let src = &plane[iy * w..(iy + 1) * w];
                rows.iter_mut().zip(src).for_each(|(r, &v)| *r = r.max(v));
            }
            split_plane(rows, phases, [1, w], s);
            out.fill(f32::NEG_INFINITY);
            for kx in 0..k {
                // Input column ox·s + kx − p is inside the row for ox in lo..hi.
                let lo = p.saturating_sub(kx).div_ceil(s).min(ow);
                let hi = (w + p).saturating_sub(kx).div_ceil(s).clamp(lo, ow);
                if lo == hi {
                    continue;
                }
                let first = lo * s + kx - p;
                let taps = &phases[(first % s) * wq + first / s..][..hi - lo];
                for (o, &v) in out[lo..hi].iter_mut().zip(taps) {
                    *o = o.max(v);
                }
            }
        }
    }
}

/// The pooled output and, per output, the offset of its window's maximum in its input plane:
/// the first largest value in row-major order, or the last NaN (which always wins, so a
/// diverged batch shows).
///
/// # Shapes
/// - `xs`: `[n, c, h, w]` → (`[n, c, h', w']`, `[n, c, h', w']` offsets into each `[h, w]`
///   plane)
///
/// # Panics
/// If the window does not [fit](PoolWindow::fits) the planes.
pub fn max_pool_with_indices(
    xs: &[f32],
    [n, c, h, w]: [usize; 4],
    window: PoolWindow,
) -> (Vec<f32>, Vec<u32>) {
    assert!(window.fits([h, w]), "{window:?} over {h}×{w} planes");
    assert_eq!(xs.len(), n * c * h * w, "a [{n}, {c}, {h}, {w}] input");
    let [oh, ow] = window.output([h, w]);
    let mut out = vec![0f32; n * c * oh * ow];
    let mut argmax = vec![0u32; n * c * oh * ow];
    if oh * ow > 0 && h * w > 0 {
        out.par_chunks_mut(oh * ow)
            .zip(argmax.par_chunks_mut(oh * ow))
            .zip(xs.par_chunks(h * w))
            // One row split by column phase, per thread (see `pool_row`).
            .for_each_init(
                || vec![0f32; w.next_multiple_of(window.stride[1])],
                |phases, ((out, argmax), plane)| {
                    let rows = out.chunks_mut(ow).zip(argmax.chunks_mut(ow));
                    for (oy, (out, argmax)) in rows.enumerate() {
                        pool_row(plane, [h, w], window, oy, (out, argmax), phases);
                    }
                },
            );
    }
    (out, argmax)
}

/// The input gradient of [`max_pool_with_indices`]: each output's gradient `dy` added at the
/// offset `argmax` recorded for it, in its plane of an input of shape `dims`.
///
/// # Shapes
/// - `dy`, `argmax`: `[n, c, h', w']` → `dims` (`[n, c, h, w]`)
pub fn max_pool_backward(dy: &[f32], argmax: &[u32], dims: [usize; 4]) -> Vec<f32> {
    assert_eq!(dy.len(), argmax.len(), "an offset per output");
    let [_, _, h, w] = dims;
    let plane_out = dy.len() / (dims[0] * dims[1]).max(1);
    par_chunks_zeroed(dims.iter().product(), h * w, |plane, dx: &mut [f32]| {
        let at = plane * plane_out;
        let (dy, at) = (&dy[at..at + plane_out], &argmax[at..at + plane_out]);
        for (&g, &i) in dy.iter().zip(at) {
            dx[i as usize] += g;
        }
    })
}

/// Whether `v` replaces `best` as a window's maximum: larger, or NaN (without a branch, so
/// loops over columns vectorise).
#[inline(always)]
fn wins(v: f32, best: f32) -> bool {
    (v > best) | v.is_nan()
}

/// Output row `oy` of one plane (its values and argmax): the columns whose windows lie inside
/// the plane tap by tap over all of them (a loop over columns that the compiler vectorises), the
/// few at the edges window by window. `phases` holds `w` rounded up to the column stride.
fn pool_row(
    plane: &[f32],
    [h, w]: [usize; 2],
    window: PoolWindow,
    oy: usize,
    (out, argmax): (&mut [f32], &mut [u32]),
    phases: &mut [f32],
) {
    let ([k, s, p], ow) = (
        [window.kernel[1], window.stride[1], window.pad[1]],
        out.len(),
    );
    let rows = window.span(oy, 0, h);
    // Columns `lo..hi` have all `k` taps inside the plane: `ox·s ≥ p` and `ox·s − p + k ≤ w`.
    let lo = p.div_ceil(s).min(ow);
    let hi = (w + p)
        .checked_sub(k)
        .map_or(lo, |d| d / s + 1)
        .clamp(lo, ow);
    for ox in (0..lo).chain(hi..ow) {
        let (mut best, mut at) = (f32::NEG_INFINITY, None::<usize>);
        for iy in rows.clone() {
            for ix in window.span(ox, 1, w) {
                let i = iy * w + ix;
                if at.is_none() || wins(plane[i], best) {
                    (best, at) = (plane[i], Some(i));
                }
            }
        }
        // `PoolWindow::fits` keeps every window non-empty.
        out[ox] = best;
        argmax[ox] = at.unwrap_or(0) as u32;
    }
    let (out, argmax) = (&mut out[lo..hi], &mut argmax[lo..hi]);
    if out.is_empty() {
        return;
    }
    // Each input row split by column phase (`phases[r·m + q]` is column `q·s + r`, with `m`
    // columns per phase), so a tap of consecutive output columns is a contiguous run.
    let m = w.div_ceil(s);
    let mut first = true;
    for iy in rows {
        let row = &plane[iy * w..(iy + 1) * w];
        // The engine's split (stride 2, the ResNet stem's pool, by vector shuffles): a one-row
        // plane's phases are `[s][m]`.
        split_plane(row, phases, [1, w], s);
        for kx in 0..k {
            // Tap kx of column `lo + j` is column `t + j·s` of the row.
            let t = lo * s + kx - p;
            let taps = &phases[(t % s) * m + t / s..][..out.len()];
            let start = (iy * w + t) as u32;
            let (len, step) = (out.len(), s as u32);
            let (outs, ats) = (&mut out[..len], &mut argmax[..len]);
            let mut at = start;
            if first {
                for j in 0..len {
                    (outs[j], ats[j]) = (taps[j], at);
                    at = at.wrapping_add(step);
                }
                first = false;
            } else {
                for j in 0..len {
                    let (v, o) = (taps[j], outs[j]);
                    // All ones where `v` wins: a blend of bits, not a branch, so it vectorises.
                    let take = (wins(v, o) as u32).wrapping_neg();
                    outs[j] = f32::from_bits((v.to_bits() & take) | (o.to_bits() & !take));
                    ats[j] = (at & take) | (ats[j] & !take);
                    at = at.wrapping_add(step);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::values;

    /// Each output's maximum over its window (padding −∞) and the first offset that holds it in
    /// row-major order.
    fn reference(x: &[f32], [n, c, h, w]: [usize; 4], window: PoolWindow) -> (Vec<f32>, Vec<u32>) {
        let [oh, ow] = window.output([h, w]);
        let (mut out, mut at) = (Vec::new(), Vec::new());
        for plane in x.chunks(h * w).take(n * c) {
            for oy in 0..oh {
                for ox in 0..ow {
                    let (mut best, mut arg) = (f32::NEG_INFINITY, 0);
                    for iy in window.span(oy, 0, h) {
                        for ix in window.span(ox, 1, w) {
                            if plane[iy * w + ix] > best {
                                (best, arg) = (plane[iy * w + ix], iy * w + ix);
                            }
                        }
                    }
                    out.push(best);
                    at.push(arg as u32);
                }
            }
        }
        (out, at)
    }

    /// The engine's pool and the training pool equal the reference, and the backward pass puts
    /// each output's gradient at its argmax: ResNet's stem pool on even and odd sizes, and
    /// windows whose taps fall in other column phases.
    #[test]
    fn pools_equal_the_reference() {
        for (i, (k, s, p, h, w)) in [
            (3, 2, 1, 11, 8),
            (3, 2, 1, 8, 11),
            (3, 2, 1, 112, 112),
            (2, 2, 0, 7, 9),
            (3, 1, 1, 5, 6),
            (3, 3, 1, 10, 13),
            (5, 2, 2, 9, 12),
            (3, 2, 1, 4, 1),
            (3, 3, 1, 5, 2),
            (5, 1, 2, 3, 3),
        ]
        .into_iter()
        .enumerate()
        {
            let window = PoolWindow::new([k, k], [s, s], [p, p]);
            assert!(window.fits([h, w]));
            let dims = [2, 3, h, w];
            let x = values(2 * 3 * h * w, 30 + i as u32);
            let (want, want_at) = reference(&x, dims, window);
            let (got, at) = max_pool_with_indices(&x, dims, window);
            assert_eq!((&got, &at), (&want, &want_at), "{k} {s} {p} {h}×{w}");
            let image = Image {
                c: 3,
                h,
                w,
                data: x[..3 * h * w].to_vec(),
            };
            let engine = MaxPool::new(window).forward(&image, &mut Workspace::default());
            assert_eq!(
                engine.data,
                want[..want.len() / 2],
                "engine {k} {s} {p} {h}×{w}"
            );
            let dy: Vec<f32> = (0..got.len()).map(|j| j as f32 + 1.0).collect();
            let dx = max_pool_backward(&dy, &at, dims);
            let [oh, ow] = window.output([h, w]);
            let mut expected = vec![0f32; x.len()];
            for (j, (&g, &a)) in dy.iter().zip(&at).enumerate() {
                expected[j / (oh * ow) * h * w + a as usize] += g;
            }
            assert_eq!(dx, expected, "backward {k} {s} {p} {h}×{w}");
        }
    }

    #[test]
    fn a_nan_wins_its_window_in_training() {
        let window = PoolWindow::new([2, 2], [2, 2], [0, 0]);
        let x = [1.0, f32::NAN, 3.0, 2.0];
        let (out, at) = max_pool_with_indices(&x, [1, 1, 2, 2], window);
        assert!(out[0].is_nan());
        assert_eq!(at, [1]);
    }
}
