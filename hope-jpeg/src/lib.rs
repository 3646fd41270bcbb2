//! JPEG decoding with libjpeg-turbo, the decoder Pillow runs: the same RGB bytes as
//! `PIL.Image.open(path).convert("RGB")`, and the same DCT-domain downscaling as Pillow's
//! `draft` ([`Scale`]), at libjpeg-turbo's speed.
//!
//! The library is libjpeg-turbo's code as the `mozjpeg-sys` crate ships and builds it (mozjpeg
//! is a libjpeg-turbo fork; its decoder is libjpeg-turbo's), so no system library is needed,
//! only a C compiler, and `nasm` on x86 for the SIMD kernels (without it, the C kernels: slower,
//! same bytes). Two C functions cross the boundary (`csrc/hope_jpeg.c`), with plain arguments
//! and errors returned as codes by `setjmp`, so nothing unwinds through C.
//!
//! Untrusted files are data: the size a header declares is checked against [`MAX_PIXELS`]
//! before the output is allocated, and every refusal is a [`JpegError`].
#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

// The library itself: linked through mozjpeg-sys, whose symbols only the C shim uses.
use mozjpeg_sys as _;

mod decode;
mod error;
mod ffi;
mod scale;

pub use decode::{decode_rgb, output_size, RgbImage, MAX_PIXELS};
pub use error::JpegError;
pub use scale::Scale;
