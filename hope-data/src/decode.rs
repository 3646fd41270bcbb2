//! Image files (JPEG, PNG) decoded to RGB bytes, the way the official loader's Pillow does.
//!
//! JPEGs go through libjpeg-turbo (feature `libjpeg-turbo`, on by default: [`hope_jpeg`]),
//! Pillow's own decoder, so the bytes equal `PIL.Image.open(path).convert("RGB")`'s. Without
//! the feature, and for CMYK JPEGs (which libjpeg gives no RGB for) and every other format,
//! the `image` crate decodes: the pure-Rust JPEG decoder's bytes differ from Pillow's by a
//! unit here and there (its IDCT and upsampling round differently).

use std::path::Path;

use crate::{DataError, Result};

/// How a JPEG is decoded for an input of a given size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum JpegDecode {
    /// In full, Pillow's bytes: what the official preprocessing (`Resize` after a full
    /// decode) starts from.
    #[default]
    Exact,
    /// Downscaled in the DCT domain first (1/2, 1/4 or 1/8, the smallest still at least the
    /// input size: Pillow's `draft`), then resized as usual. Several times faster on large
    /// frames, and **not** the official preprocessing: the pixels differ. Needs the
    /// `libjpeg-turbo` feature (without it, the same as `Exact`).
    Draft,
}

/// A decoded image: `width × height` pixels, interleaved RGB bytes, row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width · height · 3` bytes.
    pub rgb: Vec<u8>,
}

/// JPEG files start with the SOI marker and another marker.
#[cfg(feature = "libjpeg-turbo")]
fn is_jpeg(data: &[u8]) -> bool {
    data.starts_with(&[0xFF, 0xD8, 0xFF])
}

/// Decodes the image file `path` (JPEG or PNG, told apart by content) to RGB, as Pillow does
/// ([module docs](self)). With [`JpegDecode::Draft`] and `target` (`(width, height)`), a JPEG
/// comes out at the DCT-domain scale Pillow's `draft` would pick for `target`.
///
/// # Errors
/// [`DataError::Io`] when the file cannot be read, [`DataError::Invalid`] naming it when it
/// does not decode (truncated, corrupt, or a declared size over the decoder's limit).
pub fn decode_rgb(path: &Path, decode: JpegDecode, target: (u32, u32)) -> Result<RgbFrame> {
    let data = std::fs::read(path).map_err(DataError::io(path))?;
    let invalid = |e: String| DataError::invalid(path, format!("cannot decode image: {e}"));
    #[cfg(feature = "libjpeg-turbo")]
    if is_jpeg(&data) {
        let scale = match decode {
            JpegDecode::Exact => hope_jpeg::Scale::Full,
            JpegDecode::Draft => {
                let full = hope_jpeg::output_size(&data, hope_jpeg::Scale::Full)
                    .map_err(|e| invalid(e.to_string()))?;
                hope_jpeg::Scale::draft(full, target)
            }
        };
        match hope_jpeg::decode_rgb(&data, scale) {
            Ok(img) => {
                return Ok(RgbFrame {
                    width: img.width,
                    height: img.height,
                    rgb: img.rgb,
                })
            }
            // CMYK: the image crate below converts it.
            Err(hope_jpeg::JpegError::ColorSpace) => {}
            Err(e) => return Err(invalid(e.to_string())),
        }
    }
    // Without libjpeg-turbo there is no DCT-domain scaling: every JPEG decodes in full.
    #[cfg(not(feature = "libjpeg-turbo"))]
    let _ = (decode, target);
    let img = image::load_from_memory(&data)
        .map_err(|e| invalid(e.to_string()))?
        // A colour image decodes to RGB already: no copy then.
        .into_rgb8();
    let (width, height) = img.dimensions();
    Ok(RgbFrame {
        width,
        height,
        rgb: img.into_raw(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A JPEG, a PNG and a file that is neither: the first two decode to their pixels, the
    /// third is an error naming it; a truncated JPEG is refused as Pillow refuses it.
    #[test]
    fn jpeg_png_and_bad_files() {
        let tmp = tempfile::tempdir().unwrap();
        let rgb: Vec<u8> = (0..64 * 48 * 3).map(|i| (i % 251) as u8).collect();
        let png = tmp.path().join("a.png");
        image::RgbImage::from_raw(64, 48, rgb.clone())
            .unwrap()
            .save(&png)
            .unwrap();
        let got = decode_rgb(&png, JpegDecode::Exact, (32, 32)).unwrap();
        assert_eq!((got.width, got.height, &got.rgb), (64, 48, &rgb));

        let flat = image::RgbImage::from_pixel(64, 48, image::Rgb([40, 120, 200]));
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
            .encode_image(&flat)
            .unwrap();
        let path = tmp.path().join("b.jpg");
        std::fs::write(&path, &jpeg).unwrap();
        let got = decode_rgb(&path, JpegDecode::Exact, (16, 16)).unwrap();
        assert_eq!((got.width, got.height), (64, 48));
        assert!(got.rgb.chunks(3).all(|p| p
            .iter()
            .zip([40, 120, 200])
            .all(|(&a, b)| a.abs_diff(b) <= 2)));
        let draft = decode_rgb(&path, JpegDecode::Draft, (16, 16)).unwrap();
        // min(64 / 16, 48 / 16) = 3: Pillow's draft takes 1/2.
        let expected = if cfg!(feature = "libjpeg-turbo") {
            (32, 24)
        } else {
            (64, 48)
        };
        assert_eq!((draft.width, draft.height), expected);

        let cut = tmp.path().join("cut.jpg");
        std::fs::write(&cut, &jpeg[..jpeg.len() / 2]).unwrap();
        let err = decode_rgb(&cut, JpegDecode::Exact, (16, 16))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("cut.jpg") && err.contains("cannot decode"),
            "{err}"
        );

        let bad = tmp.path().join("c.jpg");
        std::fs::write(&bad, b"nothing").unwrap();
        let err = decode_rgb(&bad, JpegDecode::Exact, (16, 16))
            .unwrap_err()
            .to_string();
        assert!(err.contains("c.jpg"), "{err}");
    }
}
