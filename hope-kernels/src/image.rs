//! The channels-first [`Image`] of the inference engine and the column-phase split that makes
//! a strided im2col row one contiguous copy.

/// One image, channels first: `data[(c · h + y) · w + x]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Channels.
    pub c: usize,
    /// Rows.
    pub h: usize,
    /// Columns.
    pub w: usize,
    /// `c · h · w` values.
    pub data: Vec<f32>,
}

impl Image {
    /// Channel `c`'s `[h, w]` plane.
    pub fn plane(&self, c: usize) -> &[f32] {
        &self.data[c * self.h * self.w..(c + 1) * self.h * self.w]
    }
}

/// An image's (`[c, h, w]`) columns split by phase for a column stride `s`, laid out
/// `[c][q][h][⌈w / s⌉]`: phase `q` of a row holds its columns `q, q + s, q + 2s, …`, zero past
/// the row's end. A strided im2col row segment is then one contiguous copy ([`Self::segment`]).
pub struct ColumnPhases {
    data: Vec<f32>,
    h: usize,
    s: usize,
    wq: usize,
}

impl ColumnPhases {
    /// Values the phases of a `[c, h, w]` image take.
    pub fn buffer_len([c, h, w]: [usize; 3], s: usize) -> usize {
        c * s * h * w.div_ceil(s)
    }

    /// Splits `image` into `buffer` (any old contents; every value is written). With
    /// `parallel`, its planes on all threads when the image has at least
    /// `PARALLEL_PHASE_VALUES` (64 Ki) values (the engine's batch-1 forward, which split its stem's
    /// and strided layers' inputs on the calling thread alone); without, on this thread (the
    /// training step's im2col, already one group of images per thread).
    pub fn new(
        image: &[f32],
        [c, h, w]: [usize; 3],
        s: usize,
        mut buffer: Vec<f32>,
        parallel: bool,
    ) -> Self {
        assert!(s > 0, "a column stride of 0");
        let wq = w.div_ceil(s);
        assert_eq!(image.len(), c * h * w, "a [{c}, {h}, {w}] image");
        buffer.resize(Self::buffer_len([c, h, w], s), 0.0);
        let plane_len = (h * w).max(1);
        let phases_len = (s * h * wq).max(1);
        let split = |(plane, phases): (&[f32], &mut [f32])| split_plane(plane, phases, [h, w], s);
        if parallel && image.len() >= PARALLEL_PHASE_VALUES {
            use rayon::prelude::*;
            image
                .par_chunks(plane_len)
                .zip(buffer.par_chunks_mut(phases_len))
                .for_each(split);
        } else {
            image
                .chunks(plane_len)
                .zip(buffer.chunks_mut(phases_len))
                .for_each(split);
        }
        Self {
            data: buffer,
            h,
            s,
            wq,
        }
    }

    /// Input columns `first, first + s, …` (`len` of them) of row `iy` of channel `c`.
    pub fn segment(&self, c: usize, iy: usize, first: usize, len: usize) -> &[f32] {
        let row = ((c * self.s + first % self.s) * self.h + iy) * self.wq + first / self.s;
        &self.data[row..row + len]
    }

    /// The buffer, for reuse.
    pub fn into_buffer(self) -> Vec<f32> {
        self.data
    }
}

/// Images with at least this many values are split by [`ColumnPhases::new`] on all threads.
const PARALLEL_PHASE_VALUES: usize = 1 << 16;

/// One `[h, w]` plane's rows split by column phase into `phases` (`[s][h][⌈w / s⌉]`). Stride 2
/// (every strided layer of ResNet) is [`deinterleave`], pairs of values at a time, which the
/// compiler turns into vector shuffles; the gather by `step_by` it replaced was ~3 % of a
/// batch-1 forward and of a training step.
pub fn split_plane(plane: &[f32], phases: &mut [f32], [h, w]: [usize; 2], s: usize) {
    let wq = w.div_ceil(s);
    for (iy, src) in plane.chunks_exact(w.max(1)).enumerate() {
        if s == 2 {
            let (even, odd) = phases.split_at_mut(h * wq);
            deinterleave(src, &mut even[iy * wq..][..wq], &mut odd[iy * wq..][..wq]);
        } else {
            for q in 0..s {
                let dst = &mut phases[(q * h + iy) * wq..][..wq];
                let taken = src.iter().skip(q).step_by(s);
                let n = taken.len();
                dst.iter_mut().zip(taken).for_each(|(d, &v)| *d = v);
                dst[n..].fill(0.0);
            }
        }
    }
}

/// A row's columns `2t` into `at_even[t]` and `2t + 1` into `at_odd[t]`, each zero past the
/// row's end.
pub fn deinterleave(src: &[f32], at_even: &mut [f32], at_odd: &mut [f32]) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_phases_hold_every_column_of_every_phase() {
        // Strides 1–3, widths even and odd, a 1-column plane, and images on both sides of
        // the parallel threshold; the old buffer's contents must not show through.
        for (c, h, w, s) in [
            (2, 3, 5, 2),
            (1, 4, 6, 2),
            (3, 2, 7, 3),
            (2, 2, 4, 1),
            (1, 3, 1, 2),
            (2, 2, 2, 3),
            (1, 3, 9, 4),
            (4, 130, 129, 2),
            (3, 130, 129, 2),
        ] {
            let image: Vec<f32> = (0..c * h * w).map(|i| i as f32 + 1.0).collect();
            let stale = vec![f32::NAN; ColumnPhases::buffer_len([c, h, w], s) + 3];
            let phases = ColumnPhases::new(&image, [c, h, w], s, stale, c > 2);
            let wq = w.div_ceil(s);
            for ci in 0..c {
                for iy in 0..h {
                    for first in 0..s {
                        let got = phases.segment(ci, iy, first, wq);
                        for (j, &v) in got.iter().enumerate() {
                            let x = first + j * s;
                            let want = if x < w {
                                image[(ci * h + iy) * w + x]
                            } else {
                                0.0
                            };
                            assert_eq!(v, want, "{c}×{h}×{w}, s {s}: {ci},{iy},{x}");
                        }
                    }
                }
            }
        }
    }
}
