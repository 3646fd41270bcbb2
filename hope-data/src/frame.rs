//! Colour frames as network input: the official transform `Resize((224, 224))` + `ToTensor()`.

use std::path::Path;

use crate::decode::decode_rgb;
pub use crate::decode::JpegDecode;
use crate::resample::resize_bilinear;
use crate::Result;

/// Side of the square image HOPE-Net takes, in pixels.
pub const NETWORK_IMAGE_SIZE: u32 = 224;

/// Decodes `path` (JPEG or PNG) and returns it as `3 × size × size` floats, channel-major RGB in
/// `[0, 1]` — what torchvision's `Resize((size, size))` followed by `ToTensor()` gives. No
/// mean/std normalisation (the official code has none).
///
/// JPEGs are decoded by libjpeg-turbo, Pillow's decoder ([`crate::decode`]), and the resize is
/// Pillow's bilinear resampling, byte for byte ([`crate::resample`]): what
/// torchvision's `Resize` does to the PIL image the official loader opens (skipped when the
/// image already has the size).
pub fn network_input(path: &Path, size: u32) -> Result<Vec<f32>> {
    Ok(chw_from_rgb(&resized_rgb(path, size)?, size))
}

/// Decodes `path` (JPEG or PNG) and resizes it to `size × size` (as [`network_input`]),
/// returning interleaved RGB bytes, row-major (`size · size · 3`). What training pipelines
/// cache: [`chw_from_rgb`] turns it into the network input exactly.
pub fn resized_rgb(path: &Path, size: u32) -> Result<Vec<u8>> {
    resized_rgb_with(path, size, JpegDecode::Exact)
}

/// [`resized_rgb`] with JPEGs decoded as `decode` says: [`JpegDecode::Draft`] decodes them
/// downscaled in the DCT domain first (faster; not the official preprocessing).
pub fn resized_rgb_with(path: &Path, size: u32, decode: JpegDecode) -> Result<Vec<u8>> {
    let img = decode_rgb(path, decode, (size, size))?;
    let s = size as usize;
    Ok(resize_bilinear(
        &img.rgb,
        img.width as usize,
        img.height as usize,
        s,
        s,
    ))
}

/// An image already in memory (`width × height` interleaved RGB bytes, row-major) as the
/// network input of [`network_input`]: resized the same way (skipped at `size × size`), then
/// channel-major floats in `[0, 1]`.
///
/// # Panics
/// If `rgb` does not hold `width · height · 3` bytes.
pub fn network_input_from_rgb(rgb: &[u8], width: usize, height: usize, size: u32) -> Vec<f32> {
    assert_eq!(
        rgb.len(),
        width * height * 3,
        "RGB bytes of a {width}×{height} image"
    );
    let s = size as usize;
    chw_from_rgb(&resize_bilinear(rgb, width, height, s, s), size)
}

/// Interleaved RGB bytes of a `size × size` image (as [`resized_rgb`] returns) as channel-major
/// floats in `[0, 1]` (`ToTensor()`).
///
/// # Panics
/// If `rgb` does not hold `size · size · 3` bytes.
pub fn chw_from_rgb(rgb: &[u8], size: u32) -> Vec<f32> {
    let plane = (size as usize) * (size as usize);
    assert_eq!(rgb.len(), 3 * plane, "RGB bytes of a {size}² image");
    let mut chw = vec![0.0f32; 3 * plane];
    for (i, px) in rgb.chunks_exact(3).enumerate() {
        for (c, &v) in px.iter().enumerate() {
            chw[c * plane + i] = f32::from(v) / 255.0;
        }
    }
    chw
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_224_images_exact_and_resizes_others() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-frame");
        std::fs::create_dir_all(&dir).unwrap();
        let exact = dir.join("exact.png");
        image::RgbImage::from_fn(224, 224, |x, y| image::Rgb([x as u8, y as u8, 255]))
            .save(&exact)
            .unwrap();
        let v = network_input(&exact, NETWORK_IMAGE_SIZE).unwrap();
        assert_eq!(v.len(), 3 * 224 * 224);
        // Pixel (x = 3, y = 2): R = 3, G = 2, B = 255, channel-major.
        let i = 2 * 224 + 3;
        assert_eq!(
            [v[i], v[224 * 224 + i], v[2 * 224 * 224 + i]],
            [3.0 / 255.0, 2.0 / 255.0, 1.0]
        );

        let flat = dir.join("flat.png");
        image::RgbImage::from_pixel(640, 480, image::Rgb([51, 102, 204]))
            .save(&flat)
            .unwrap();
        let v = network_input(&flat, NETWORK_IMAGE_SIZE).unwrap();
        assert!(v[..224 * 224].iter().all(|&r| (r - 0.2).abs() < 1e-6));
        assert!(v[2 * 224 * 224..].iter().all(|&b| (b - 0.8).abs() < 1e-6));

        let bad = dir.join("bad.png");
        std::fs::write(&bad, b"not an image").unwrap();
        let err = network_input(&bad, NETWORK_IMAGE_SIZE)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("bad.png") && err.contains("cannot decode"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
