//! What decoding refuses.

/// Why a JPEG was not decoded.
#[derive(Debug, thiserror::Error)]
pub enum JpegError {
    /// libjpeg refused the data (not a JPEG, a broken marker, an unsupported mode); its
    /// message says which.
    #[error("not a decodable JPEG: {0}")]
    Corrupt(String),
    /// The data ends before the image does (Pillow: "image file is truncated").
    #[error("truncated JPEG: {0}")]
    Truncated(String),
    /// A CMYK or YCCK JPEG: libjpeg gives no RGB for those (decode them another way).
    #[error("a CMYK/YCCK JPEG (no RGB output from libjpeg)")]
    ColorSpace,
    /// The header declares more pixels than [`crate::MAX_PIXELS`].
    #[error("the header declares {width}×{height} pixels, over the {max} a frame may have")]
    TooLarge {
        /// Declared width at the requested scale, pixels.
        width: u32,
        /// Declared height at the requested scale, pixels.
        height: u32,
        /// [`crate::MAX_PIXELS`].
        max: u64,
    },
}
