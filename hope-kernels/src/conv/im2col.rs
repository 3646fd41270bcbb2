//! The geometry of [`super`]'s `im2col`: filling the column matrix of images, and its adjoint
//! (col2im).

use crate::image::ColumnPhases;
use crate::scratch::{give_scratch, take_scratch};

/// The geometry of one image's `im2col`: rows `(ci·k + kh)·k + kw`, columns the output pixels.
#[derive(Debug, Clone, Copy)]
pub(super) struct Im2col {
    pub(super) c: usize,
    pub(super) h: usize,
    pub(super) w: usize,
    pub(super) k: usize,
    stride: usize,
    pad: usize,
    /// Output rows and columns.
    pub(super) ho: usize,
    pub(super) wo: usize,
}

impl Im2col {
    pub(super) fn new([c, h, w]: [usize; 3], k: usize, stride: usize, pad: usize) -> Self {
        Self {
            c,
            h,
            w,
            k,
            stride,
            pad,
            ho: (h + 2 * pad - k) / stride + 1,
            wo: (w + 2 * pad - k) / stride + 1,
        }
    }

    /// Whether the layer keeps the image's size at stride 1 (`k = 2·pad + 1`: ResNet's 3×3 and
    /// 1×1 stride-1 convolutions). Then output pixel `(oy, ox)` reads input pixel
    /// `(oy + kh − pad, ox + kw − pad)`, and one im2col row is the input plane shifted by a
    /// constant offset, apart from its padding.
    fn same_size(&self) -> bool {
        self.stride == 1 && self.ho == self.h && self.wo == self.w
    }

    /// For a [`same_size`](Self::same_size) layer: the output rows `oy0..oy1` whose input row
    /// `oy + kh − pad` lies in `0..h`.
    fn rows_inside(&self, kh: usize) -> (usize, usize) {
        let oy0 = self.pad.saturating_sub(kh).min(self.ho);
        let oy1 = (self.h + self.pad).saturating_sub(kh).min(self.ho);
        (oy0, oy1.max(oy0))
    }

    /// [`Im2col::fill`] of a [`same_size`](Self::same_size) layer: each row's inside block is
    /// one copy of the shifted input plane, then the few padding columns of each output row are
    /// zeroed (row by row, the copies were ~10 % of a training step at 64² px, where layer 4's
    /// rows are 2 pixels long).
    fn fill_same_size(&self, image: &[f32], cols: &mut [f32], ld: usize, offset: usize) {
        let (p, w, wo, pad) = (self.ho * self.wo, self.w, self.wo, self.pad);
        for ci in 0..self.c {
            let plane = &image[ci * self.h * w..(ci + 1) * self.h * w];
            for kh in 0..self.k {
                let (oy0, oy1) = self.rows_inside(kh);
                for kw in 0..self.k {
                    let row = &mut cols[((ci * self.k + kh) * self.k + kw) * ld + offset..][..p];
                    let (lo, hi) = self.inside(kw);
                    row[..oy0 * wo].fill(0.0);
                    row[oy1 * wo..].fill(0.0);
                    if oy1 == oy0 || hi == lo {
                        row[oy0 * wo..oy1 * wo].fill(0.0);
                        continue;
                    }
                    let (start, end) = (oy0 * wo + lo, (oy1 - 1) * wo + hi);
                    let src = (oy0 + kh - pad) * w + lo + kw - pad;
                    row[start..end].copy_from_slice(&plane[src..src + end - start]);
                    if lo > 0 || hi < wo {
                        for out in row[oy0 * wo..oy1 * wo].chunks_exact_mut(wo) {
                            out[..lo].fill(0.0);
                            out[hi..].fill(0.0);
                        }
                    }
                }
            }
        }
    }

    /// [`Im2col::scatter_add`] of a [`same_size`](Self::same_size) layer: a row without
    /// padding columns (`kw = pad`) is added as one block.
    fn scatter_add_same_size(&self, cols: &[f32], ld: usize, offset: usize, image: &mut [f32]) {
        let (p, w, wo, pad) = (self.ho * self.wo, self.w, self.wo, self.pad);
        for ci in 0..self.c {
            let plane = &mut image[ci * self.h * w..(ci + 1) * self.h * w];
            for kh in 0..self.k {
                let (oy0, oy1) = self.rows_inside(kh);
                for kw in 0..self.k {
                    let row = &cols[((ci * self.k + kh) * self.k + kw) * ld + offset..][..p];
                    let (lo, hi) = self.inside(kw);
                    if oy1 == oy0 || hi == lo {
                        continue;
                    }
                    let add = |dst: &mut [f32], src: &[f32]| {
                        dst.iter_mut().zip(src).for_each(|(d, &v)| *d += v);
                    };
                    let first = (oy0 + kh - pad) * w + lo + kw - pad;
                    if lo == 0 && hi == wo {
                        let len = (oy1 - oy0) * wo;
                        add(&mut plane[first..first + len], &row[oy0 * wo..oy1 * wo]);
                    } else {
                        for (i, oy) in (oy0..oy1).enumerate() {
                            let d = first + i * w;
                            add(&mut plane[d..d + hi - lo], &row[oy * wo + lo..oy * wo + hi]);
                        }
                    }
                }
            }
        }
    }

    /// The output columns `lo..hi` whose input column `ox·stride + kw − pad` lies in `0..w`.
    fn inside(&self, kw: usize) -> (usize, usize) {
        let lo = self
            .pad
            .saturating_sub(kw)
            .div_ceil(self.stride)
            .min(self.wo);
        // ox·stride + kw − pad ≤ w − 1  ⇔  ox ≤ (w − 1 + pad − kw) / stride
        let hi = match (self.w + self.pad).checked_sub(kw + 1) {
            Some(m) => (m / self.stride + 1).min(self.wo),
            None => 0,
        };
        (lo, hi.max(lo))
    }

    /// The adjoint of [`Im2col::fill_images`] (`images` zeroed first by the caller).
    pub(super) fn scatter_add_images(&self, cols: &[f32], images: &mut [f32]) {
        let (chw, p) = (self.c * self.h * self.w, self.ho * self.wo);
        let ld = images.len() / chw * p;
        for (j, image) in images.chunks_exact_mut(chw).enumerate() {
            self.scatter_add(cols, ld, j * p, image);
        }
    }

    /// The adjoint of [`Im2col::fill`]: adds each column value back onto the input pixel it was
    /// read from (`image` is zeroed first by the caller).
    fn scatter_add(&self, cols: &[f32], ld: usize, offset: usize, image: &mut [f32]) {
        assert!(offset + self.ho * self.wo <= ld);
        if self.same_size() {
            return self.scatter_add_same_size(cols, ld, offset, image);
        }
        let p = self.ho * self.wo;
        for ci in 0..self.c {
            let plane = &mut image[ci * self.h * self.w..(ci + 1) * self.h * self.w];
            for kh in 0..self.k {
                for kw in 0..self.k {
                    let row = &cols[((ci * self.k + kh) * self.k + kw) * ld + offset..][..p];
                    let (lo, hi) = self.inside(kw);
                    if hi <= lo {
                        continue;
                    }
                    let first = lo * self.stride + kw - self.pad;
                    for oy in 0..self.ho {
                        let iy = (oy * self.stride + kh) as isize - self.pad as isize;
                        if iy < 0 || iy >= self.h as isize {
                            continue;
                        }
                        let src = &row[oy * self.wo + lo..oy * self.wo + hi];
                        let dst = &mut plane[iy as usize * self.w..(iy as usize + 1) * self.w];
                        if self.stride == 1 {
                            for (d, &v) in dst[first..first + hi - lo].iter_mut().zip(src) {
                                *d += v;
                            }
                        } else {
                            for (d, &v) in dst[first..].iter_mut().step_by(self.stride).zip(src) {
                                *d += v;
                            }
                        }
                    }
                }
            }
        }
    }

    /// The im2col matrices of the `[c, h, w]` images in `images`, side by side in the row-major
    /// `cols` (image `j` in columns `j·ho·wo..(j + 1)·ho·wo`).
    pub(super) fn fill_images(&self, images: &[f32], cols: &mut [f32]) {
        let (chw, p) = (self.c * self.h * self.w, self.ho * self.wo);
        let ld = images.len() / chw * p;
        for (j, image) in images.chunks_exact(chw).enumerate() {
            self.fill(image, cols, ld, j * p);
        }
    }

    /// The im2col matrix of one image, written into columns `offset..offset + ho·wo` of the
    /// row-major `cols` whose rows are `ld` values long. A strided layer reads its input split
    /// by column phase ([`ColumnPhases`]), one copy per row segment (gathering element by
    /// element, im2col was ~7 % of a training step).
    fn fill(&self, image: &[f32], cols: &mut [f32], ld: usize, offset: usize) {
        assert!(offset + self.ho * self.wo <= ld);
        if self.same_size() {
            return self.fill_same_size(image, cols, ld, offset);
        }
        let p = self.ho * self.wo;
        let phased = (self.stride > 1).then(|| {
            let (shape, s) = ([self.c, self.h, self.w], self.stride);
            ColumnPhases::new(
                image,
                shape,
                s,
                take_scratch(ColumnPhases::buffer_len(shape, s)),
                false,
            )
        });
        for ci in 0..self.c {
            let plane = &image[ci * self.h * self.w..(ci + 1) * self.h * self.w];
            for kh in 0..self.k {
                for kw in 0..self.k {
                    let row = &mut cols[((ci * self.k + kh) * self.k + kw) * ld + offset..][..p];
                    for oy in 0..self.ho {
                        let out = &mut row[oy * self.wo..(oy + 1) * self.wo];
                        let iy = (oy * self.stride + kh) as isize - self.pad as isize;
                        if iy < 0 || iy >= self.h as isize {
                            out.fill(0.0);
                            continue;
                        }
                        let src = &plane[iy as usize * self.w..(iy as usize + 1) * self.w];
                        // Output columns whose input column `ox·stride + kw − pad` is inside.
                        let (lo, hi) = self.inside(kw);
                        out[..lo].fill(0.0);
                        out[hi..].fill(0.0);
                        if hi > lo {
                            let first = lo * self.stride + kw - self.pad;
                            if let Some(phased) = &phased {
                                let segment = phased.segment(ci, iy as usize, first, hi - lo);
                                out[lo..hi].copy_from_slice(segment);
                            } else {
                                out[lo..hi].copy_from_slice(&src[first..first + hi - lo]);
                            }
                        }
                    }
                }
            }
        }
        if let Some(phased) = phased {
            give_scratch(phased.into_buffer());
        }
    }
}
