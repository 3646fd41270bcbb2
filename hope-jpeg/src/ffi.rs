//! The two C functions of `csrc/hope_jpeg.c`, declared as that file defines them, and its
//! return codes.

use std::ffi::{c_char, c_int, c_uint};

/// Decoded (or sized) without error.
pub(crate) const OK: c_int = 0;
/// libjpeg refused the data; the message says why.
pub(crate) const CORRUPT: c_int = 1;
/// The data ended before the image did.
pub(crate) const TRUNCATED: c_int = 2;
/// A CMYK or YCCK JPEG (libjpeg gives no RGB for those).
pub(crate) const COLORSPACE: c_int = 3;

unsafe extern "C" {
    /// The output size of the JPEG `data[..len]` decoded at 1/`denom` (1, 2, 4 or 8), into
    /// `*width` and `*height`; on failure a message in `message` (NUL-terminated, at most
    /// `message_cap` bytes). Returns one of the codes above.
    pub(crate) fn hope_jpeg_size(
        data: *const u8,
        len: usize,
        denom: c_int,
        width: *mut c_uint,
        height: *mut c_uint,
        message: *mut c_char,
        message_cap: usize,
    ) -> c_int;

    /// Decodes `data[..len]` at 1/`denom` into `rgb`, which holds exactly `cap` bytes (the
    /// size `hope_jpeg_size` gives, times 3; anything else is refused). Returns a code above.
    pub(crate) fn hope_jpeg_decode(
        data: *const u8,
        len: usize,
        denom: c_int,
        rgb: *mut u8,
        cap: usize,
        message: *mut c_char,
        message_cap: usize,
    ) -> c_int;
}
