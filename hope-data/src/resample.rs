//! Pillow's bilinear resampling of 8-bit images, exactly: what torchvision's
//! `Resize((h, w))` does to a PIL image (the official HOPE-Net transform).
//!
//! Pillow (`libImaging/Resample.c`) filters separably — horizontally into an 8-bit
//! intermediate image, then vertically — with a triangle kernel whose support widens with the
//! downscaling factor (antialiasing), coefficients normalised per output pixel and rounded to
//! fixed point with [`PRECISION_BITS`] fractional bits, and sums rounded and clipped to `0..=255`.
//! This module follows those steps integer for integer, so its output equals
//! `Image.resize((w, h), Image.BILINEAR)` byte for byte (`tests/resample_pil.rs`).

/// Fractional bits of the fixed-point coefficients (Pillow: `32 - 8 - 2`).
pub const PRECISION_BITS: u32 = 22;

/// What every fixed-point sum starts from: one half, so that the final shift rounds.
const HALF: i32 = 1 << (PRECISION_BITS - 1);

/// The bilinear (triangle) kernel's support at scale 1, in source pixels.
const BILINEAR_SUPPORT: f64 = 1.0;

fn bilinear(x: f64) -> f64 {
    let x = x.abs();
    if x < 1.0 {
        1.0 - x
    } else {
        0.0
    }
}

/// For each output pixel along one axis: the first source pixel and the fixed-point weights of
/// the source pixels from there on.
struct Coefficients {
    first: Vec<usize>,
    /// `out_size × taps`, row-major, zero-padded.
    weights: Vec<i32>,
    taps: usize,
}

/// Pillow's `precompute_coeffs` + `normalize_coeffs_8bpc` for resizing `in_size` to `out_size`.
fn coefficients(in_size: usize, out_size: usize) -> Coefficients {
    let scale = in_size as f64 / out_size as f64;
    let filterscale = scale.max(1.0);
    let support = BILINEAR_SUPPORT * filterscale;
    let taps = support.ceil() as usize * 2 + 1;
    let mut first = Vec::with_capacity(out_size);
    let mut weights = vec![0i32; out_size * taps];
    let mut k = vec![0.0f64; taps];
    for xx in 0..out_size {
        let center = (xx as f64 + 0.5) * scale;
        let ss = 1.0 / filterscale;
        // C casts truncate towards zero; both bounds are clamped into the image.
        let xmin = ((center - support + 0.5) as i64).max(0) as usize;
        let xmax = ((center + support + 0.5) as i64).min(in_size as i64) as usize;
        let n = xmax.saturating_sub(xmin).min(taps);
        let mut ww = 0.0;
        for (x, kx) in k.iter_mut().enumerate().take(n) {
            let w = bilinear((x as f64 + xmin as f64 - center + 0.5) * ss);
            *kx = w;
            ww += w;
        }
        let row = &mut weights[xx * taps..(xx + 1) * taps];
        for (x, w) in row.iter_mut().enumerate().take(n) {
            let kx = if ww != 0.0 { k[x] / ww } else { k[x] };
            let fixed = kx * f64::from(1u32 << PRECISION_BITS);
            *w = if kx < 0.0 { fixed - 0.5 } else { fixed + 0.5 } as i32;
        }
        first.push(xmin);
    }
    Coefficients {
        first,
        weights,
        taps,
    }
}

/// A fixed-point sum back to a byte (Pillow's `clip8`).
#[inline]
fn clip8(sum: i32) -> u8 {
    (sum >> PRECISION_BITS).clamp(0, 255) as u8
}

/// Rows the AVX2 horizontal pass filters together: two 8-lane vectors.
#[cfg(target_arch = "x86_64")]
const ROW_LANES: usize = 16;

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::__m128i;

/// Pillow's horizontal pass (`ImagingResampleHorizontal_8bpc`) from `src` (rows of `w` RGB
/// pixels) into `out` (rows of `out_w`): vectorised across rows where the CPU has AVX2
/// ([`horizontal_rows`]), else pixel by pixel ([`horizontal_pixels`]). Both give Pillow's sums,
/// integer for integer.
fn horizontal_pass(src: &[u8], w: usize, c: &Coefficients, out_w: usize, out: &mut [u8]) {
    #[cfg(target_arch = "x86_64")]
    if let Some(simd) = pulp::x86::V3::try_new() {
        pulp::Simd::vectorize(
            simd,
            HorizontalRows {
                simd,
                src,
                w,
                c,
                out_w,
                out,
            },
        );
        return;
    }
    horizontal_pixels(src, w, c, out_w, out);
}

/// One output pixel at a time, the three channels side by side, as Pillow loops.
fn horizontal_pixels(src: &[u8], w: usize, c: &Coefficients, out_w: usize, out: &mut [u8]) {
    for (src_row, out_row) in src.chunks_exact(w * 3).zip(out.chunks_exact_mut(out_w * 3)) {
        for xx in 0..out_w {
            let k = &c.weights[xx * c.taps..(xx + 1) * c.taps];
            let start = c.first[xx];
            let n = c.taps.min(w - start);
            let mut s = [HALF; 3];
            // The sums cannot overflow (bytes times weights that sum to 2^22 < 2^31 / 255):
            // wrapping arithmetic states that and keeps overflow checks out of the hot loop
            // in debug builds (what `cargo xtask` runs).
            let px = &src_row[start * 3..(start + n) * 3];
            for (p, &kx) in px.chunks_exact(3).zip(k) {
                s[0] = s[0].wrapping_add(i32::from(p[0]).wrapping_mul(kx));
                s[1] = s[1].wrapping_add(i32::from(p[1]).wrapping_mul(kx));
                s[2] = s[2].wrapping_add(i32::from(p[2]).wrapping_mul(kx));
            }
            out_row[xx * 3..xx * 3 + 3].copy_from_slice(&s.map(clip8));
        }
    }
}

/// [`horizontal_rows`]'s arguments, for [`pulp::Simd::vectorize`] to compile it with AVX2.
#[cfg(target_arch = "x86_64")]
struct HorizontalRows<'a> {
    simd: pulp::x86::V3,
    src: &'a [u8],
    w: usize,
    c: &'a Coefficients,
    out_w: usize,
    out: &'a mut [u8],
}

#[cfg(target_arch = "x86_64")]
impl pulp::WithSimd for HorizontalRows<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        horizontal_rows(self);
    }
}

/// The horizontal pass [`ROW_LANES`] rows at a time (the whole 1920×1080 → 224² resize took
/// 8.3–10.3 ms with [`horizontal_pixels`] and 4.6–6.5 ms with this, alternating runs of
/// `cargo bench -p hope-data --bench resample`): each block of rows is
/// transposed so that one byte position of all its rows is contiguous, and every tap is then one
/// weight times a vector of rows. The same integer sums as Pillow's; only which rows share an
/// instruction changes.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn horizontal_rows(pass: HorizontalRows<'_>) {
    let HorizontalRows {
        simd,
        src,
        w,
        c,
        out_w,
        out,
    } = pass;
    let (stride, out_stride) = (w * 3, out_w * 3);
    // `columns[j][r]`: byte `j` of the block's row `r` (stale in lanes past a short last block;
    // those lanes are never written out).
    let mut columns = vec![[0u8; ROW_LANES]; stride];
    for (block, out_block) in src
        .chunks(ROW_LANES * stride)
        .zip(out.chunks_mut(ROW_LANES * out_stride))
    {
        let rows = block.len() / stride;
        let whole = if rows == ROW_LANES {
            stride / 16 * 16
        } else {
            0
        };
        for j in (0..whole).step_by(16) {
            let mut a = [simd.sse2._mm_setzero_si128(); ROW_LANES];
            for (a, row) in a.iter_mut().zip(block.chunks_exact(stride)) {
                let mut bytes = [0u8; 16];
                bytes.copy_from_slice(&row[j..j + 16]);
                *a = pulp::cast(bytes);
            }
            let t = transpose_16x16(simd, a);
            for (column, t) in columns[j..j + 16].iter_mut().zip(t) {
                *column = pulp::cast(t);
            }
        }
        for (r, row) in block.chunks_exact(stride).enumerate() {
            for (column, &b) in columns[whole..].iter_mut().zip(&row[whole..]) {
                column[r] = b;
            }
        }
        let zero = simd.splat_i32x8(HALF);
        for xx in 0..out_w {
            let start = c.first[xx];
            let n = c.taps.min(w - start);
            let k = &c.weights[xx * c.taps..][..n];
            // Per channel, two halves of the block's rows (named, so they stay in registers).
            let (mut r0, mut g0, mut b0, mut r1, mut g1, mut b1) =
                (zero, zero, zero, zero, zero, zero);
            for (pixel, &kx) in columns[start * 3..(start + n) * 3].chunks_exact(3).zip(k) {
                // Wrapping, as in `horizontal_pixels`: the sums cannot overflow.
                let kv = simd.splat_i32x8(kx);
                let mac = |s: pulp::i32x8, bytes: __m128i| {
                    let p: pulp::i32x8 = pulp::cast(simd.avx2._mm256_cvtepu8_epi32(bytes));
                    simd.wrapping_add_i32x8(s, simd.wrapping_mul_i32x8(p, kv))
                };
                let high = |bytes: __m128i| simd.sse2._mm_unpackhi_epi64(bytes, bytes);
                let (r, g, b): (__m128i, __m128i, __m128i) = (
                    pulp::cast(pixel[0]),
                    pulp::cast(pixel[1]),
                    pulp::cast(pixel[2]),
                );
                (r0, g0, b0) = (mac(r0, r), mac(g0, g), mac(b0, b));
                (r1, g1, b1) = (mac(r1, high(r)), mac(g1, high(g)), mac(b1, high(b)));
            }
            let sums = [r0, r1, g0, g1, b0, b1];
            let sums: [[i32; ROW_LANES]; 3] = pulp::cast(sums);
            for (ch, sums) in sums.iter().enumerate() {
                for (r, &s) in sums.iter().enumerate().take(rows) {
                    out_block[r * out_stride + xx * 3 + ch] = clip8(s);
                }
            }
        }
    }
}

/// Transposes 16 rows of 16 bytes: byte `c` of row `r` becomes byte `r` of row `c` (four rounds
/// of interleaving: bytes, pairs, quads, halves).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn transpose_16x16(simd: pulp::x86::V3, a: [__m128i; 16]) -> [__m128i; 16] {
    let sse2 = simd.sse2;
    // Rows 2i and 2i + 1 interleaved: columns 0–7, then 8–15.
    let t: [__m128i; 16] = std::array::from_fn(|i| {
        let (x, y) = (a[i & !1], a[i | 1]);
        if i % 2 == 0 {
            sse2._mm_unpacklo_epi8(x, y)
        } else {
            sse2._mm_unpackhi_epi8(x, y)
        }
    });
    // Rows 4g … 4g + 3: columns 0–3, 4–7, 8–11, 12–15.
    let u: [__m128i; 16] = std::array::from_fn(|i| {
        let (g, q) = (i / 4, i % 4);
        let (x, y) = (t[4 * g + q / 2], t[4 * g + 2 + q / 2]);
        if q % 2 == 0 {
            sse2._mm_unpacklo_epi16(x, y)
        } else {
            sse2._mm_unpackhi_epi16(x, y)
        }
    });
    // Rows 8h … 8h + 7: column pairs (0, 1), (2, 3), …
    let v: [__m128i; 16] = std::array::from_fn(|i| {
        let (h, p) = (i / 8, i % 8);
        let (x, y) = (u[8 * h + p / 2], u[8 * h + 4 + p / 2]);
        if p % 2 == 0 {
            sse2._mm_unpacklo_epi32(x, y)
        } else {
            sse2._mm_unpackhi_epi32(x, y)
        }
    });
    // All 16 rows of column c.
    std::array::from_fn(|c| {
        let (x, y) = (v[c / 2], v[8 + c / 2]);
        if c % 2 == 0 {
            sse2._mm_unpacklo_epi64(x, y)
        } else {
            sse2._mm_unpackhi_epi64(x, y)
        }
    })
}

/// Resizes interleaved RGB bytes (`w × h × 3`, row-major) to `out_w × out_h`, as Pillow's
/// `Image.resize((out_w, out_h), Image.BILINEAR)`. A pass whose size does not change is skipped,
/// as Pillow skips it.
///
/// # Panics
/// If `rgb` does not hold `w · h · 3` bytes or a size is zero.
pub fn resize_bilinear(rgb: &[u8], w: usize, h: usize, out_w: usize, out_h: usize) -> Vec<u8> {
    assert_eq!(rgb.len(), w * h * 3, "RGB bytes of a {w}×{h} image");
    assert!(w > 0 && h > 0 && out_w > 0 && out_h > 0, "empty image");
    let horizontal = |src: &[u8], rows: usize| -> Vec<u8> {
        let c = coefficients(w, out_w);
        let mut out = vec![0u8; rows * out_w * 3];
        horizontal_pass(src, w, &c, out_w, &mut out);
        out
    };
    let vertical = |src: &[u8], width: usize| -> Vec<u8> {
        let c = coefficients(h, out_h);
        let stride = width * 3;
        let mut out = vec![0u8; out_h * stride];
        let mut sums = vec![0i32; stride];
        for (yy, out_row) in out.chunks_exact_mut(stride).enumerate() {
            let k = &c.weights[yy * c.taps..(yy + 1) * c.taps];
            let start = c.first[yy];
            let n = c.taps.min(h - start);
            sums.fill(HALF);
            for (y, &ky) in k.iter().enumerate().take(n) {
                let row = &src[(start + y) * stride..(start + y + 1) * stride];
                for (s, &p) in sums.iter_mut().zip(row) {
                    *s = s.wrapping_add(i32::from(p).wrapping_mul(ky));
                }
            }
            for (o, &s) in out_row.iter_mut().zip(&sums) {
                *o = clip8(s);
            }
        }
        out
    };
    match (out_w != w, out_h != h) {
        (false, false) => rgb.to_vec(),
        (true, false) => horizontal(rgb, h),
        (false, true) => vertical(rgb, w),
        (true, true) => vertical(&horizontal(rgb, h), out_w),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes that look random, from a seed.
    fn noise(n: usize, seed: u64) -> Vec<u8> {
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            })
            .collect()
    }

    #[test]
    fn vectorised_horizontal_pass_equals_pixel_by_pixel() {
        // Row counts around the 16-row blocks, row lengths with and without a tail past the
        // 16-byte columns, down- and upscaling.
        for (case, &(w, h, out_w)) in [
            (1920, 1080, 224),
            (37, 15, 5),
            (64, 16, 13),
            (50, 33, 224),
            (7, 17, 3),
            (1, 40, 2),
        ]
        .iter()
        .enumerate()
        {
            let src = noise(w * h * 3, case as u64);
            let c = coefficients(w, out_w);
            let mut expected = vec![0u8; h * out_w * 3];
            horizontal_pixels(&src, w, &c, out_w, &mut expected);
            let mut got = vec![0u8; h * out_w * 3];
            horizontal_pass(&src, w, &c, out_w, &mut got);
            assert_eq!(got, expected, "{w}×{h} → {out_w}");
        }
    }

    #[test]
    fn flat_images_stay_flat_and_weights_sum_to_one() {
        let rgb: Vec<u8> = [51u8, 102, 204].repeat(640 * 480);
        let out = resize_bilinear(&rgb, 640, 480, 224, 224);
        assert!(out.chunks_exact(3).all(|p| p == [51, 102, 204]));
        for (i, o) in [(1920, 224), (224, 224), (50, 224), (7, 3)] {
            let c = coefficients(i, o);
            for row in c.weights.chunks_exact(c.taps) {
                let sum: i32 = row.iter().sum();
                assert!(
                    (sum - (1 << PRECISION_BITS)).abs() <= c.taps as i32,
                    "{i}→{o}"
                );
            }
        }
        // A vertical-only resize keeps each column's values.
        let stripes: Vec<u8> = (0..8 * 4).flat_map(|i| [(i % 8) as u8 * 30; 3]).collect();
        let out = resize_bilinear(&stripes, 8, 4, 8, 2);
        assert_eq!(&out[..24], &stripes[..24]);
    }
}
