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

/// Resizes interleaved RGB bytes (`w × h × 3`, row-major) to `out_w × out_h`, as Pillow's
/// `Image.resize((out_w, out_h), Image.BILINEAR)`. A pass whose size does not change is skipped,
/// as Pillow skips it.
///
/// # Panics
/// If `rgb` does not hold `w · h · 3` bytes or a size is zero.
pub fn resize_bilinear(rgb: &[u8], w: usize, h: usize, out_w: usize, out_h: usize) -> Vec<u8> {
    assert_eq!(rgb.len(), w * h * 3, "RGB bytes of a {w}×{h} image");
    assert!(w > 0 && h > 0 && out_w > 0 && out_h > 0, "empty image");
    let half = 1i32 << (PRECISION_BITS - 1);
    let horizontal = |src: &[u8], rows: usize| -> Vec<u8> {
        let c = coefficients(w, out_w);
        let mut out = vec![0u8; rows * out_w * 3];
        for (src_row, out_row) in src.chunks_exact(w * 3).zip(out.chunks_exact_mut(out_w * 3)) {
            for xx in 0..out_w {
                let k = &c.weights[xx * c.taps..(xx + 1) * c.taps];
                let start = c.first[xx];
                let n = c.taps.min(w - start);
                let mut s = [half; 3];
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
            sums.fill(half);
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
