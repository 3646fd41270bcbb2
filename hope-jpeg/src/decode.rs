//! A JPEG in memory decoded to interleaved RGB.

use std::ffi::{c_char, c_int, c_uint, CStr};

use crate::error::JpegError;
use crate::ffi;
use crate::scale::Scale;

/// The most pixels a decoded frame may have: Pillow's `Image.MAX_IMAGE_PIXELS` (its
/// decompression-bomb limit, 1024 · 1024 · 1024 / 4 / 3). A header declaring more is refused
/// before anything is allocated.
pub const MAX_PIXELS: u64 = 1024 * 1024 * 1024 / 4 / 3;

/// Room for libjpeg's message (`JMSG_LENGTH_MAX` is 200).
const MESSAGE_BYTES: usize = 256;

/// A decoded image: `width × height` pixels, RGB interleaved, row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width · height · 3` bytes.
    pub rgb: Vec<u8>,
}

fn failed(code: c_int, message: &[c_char]) -> JpegError {
    // SAFETY: the C side NUL-terminates `message` within its length, and it starts zeroed.
    let text = unsafe { CStr::from_ptr(message.as_ptr()) }
        .to_string_lossy()
        .into_owned();
    match code {
        ffi::TRUNCATED => JpegError::Truncated(text),
        ffi::COLORSPACE => JpegError::ColorSpace,
        ffi::CORRUPT if text.is_empty() => JpegError::Corrupt("no message".into()),
        _ => JpegError::Corrupt(text),
    }
}

/// The size `(width, height)` `data` decodes to at `scale`, from its header alone.
///
/// # Errors
/// As [`decode_rgb`], but for [`JpegError::TooLarge`] (the size is only reported).
pub fn output_size(data: &[u8], scale: Scale) -> Result<(u32, u32), JpegError> {
    let (mut w, mut h): (c_uint, c_uint) = (0, 0);
    let mut message = [0 as c_char; MESSAGE_BYTES];
    // SAFETY: `data` is readable for its length, `w`, `h` and `message` are writable for
    // theirs; the C side keeps no pointer after it returns.
    let code = unsafe {
        ffi::hope_jpeg_size(
            data.as_ptr(),
            data.len(),
            scale.denominator() as c_int,
            &mut w,
            &mut h,
            message.as_mut_ptr(),
            message.len(),
        )
    };
    if code != ffi::OK {
        return Err(failed(code, &message));
    }
    Ok((w, h))
}

/// `data` (a whole JPEG file) decoded to RGB at `scale`, as Pillow decodes it
/// (`Image.open(…).convert("RGB")`, with `draft` for a smaller scale): libjpeg's accurate
/// integer IDCT and fancy upsampling; grayscale JPEGs come out with R = G = B.
///
/// # Errors
/// [`JpegError::Corrupt`] for data libjpeg refuses, [`JpegError::Truncated`] when the data
/// ends before the image, [`JpegError::ColorSpace`] for CMYK/YCCK, [`JpegError::TooLarge`]
/// for a declared size over [`MAX_PIXELS`].
///
/// ```
/// let err = hope_jpeg::decode_rgb(b"not a jpeg", hope_jpeg::Scale::Full).unwrap_err();
/// assert!(err.to_string().contains("not a decodable JPEG"), "{err}");
/// ```
pub fn decode_rgb(data: &[u8], scale: Scale) -> Result<RgbImage, JpegError> {
    let (width, height) = output_size(data, scale)?;
    let pixels = u64::from(width) * u64::from(height);
    if pixels > MAX_PIXELS {
        return Err(JpegError::TooLarge {
            width,
            height,
            max: MAX_PIXELS,
        });
    }
    let mut rgb = vec![0u8; pixels as usize * 3];
    let mut message = [0 as c_char; MESSAGE_BYTES];
    // SAFETY: `data` is readable and `rgb` writable for their lengths (`rgb.len()` is passed
    // as `cap`: the C side writes whole rows only while they fit in it, and refuses a size
    // other than its own); `message` is writable for its length. No pointer is kept.
    let code = unsafe {
        ffi::hope_jpeg_decode(
            data.as_ptr(),
            data.len(),
            scale.denominator() as c_int,
            rgb.as_mut_ptr(),
            rgb.len(),
            message.as_mut_ptr(),
            message.len(),
        )
    };
    if code != ffi::OK {
        return Err(failed(code, &message));
    }
    Ok(RgbImage { width, height, rgb })
}
