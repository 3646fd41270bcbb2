//! Dataset toolkit of hope-rs: from hand-object dataset trees to the 29-node annotations
//! HOPE-Net trains on (21 hand joints + 8 object-box corners), and the `.npy` files of the
//! official PyTorch code. No deep-learning dependency.
//!
//! - [`fpha`]: FPHA — index, parsers, splits, validation, annotation, export, synthetic trees.
//! - [`npy`]: writing and reading the HOPE `.npy` files.
#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod error;
pub mod fpha;
pub mod npy;

pub use crate::error::{DataError, Result};
pub use crate::npy::HopeSplit;
