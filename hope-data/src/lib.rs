//! Dataset toolkit of hope-rs: from hand-object dataset trees to the 29-node annotations
//! HOPE-Net trains on (21 hand joints + 8 object-box corners), and the `.npy` files of the
//! official PyTorch code. No deep-learning dependency.
//!
//! - [`fpha`]: FPHA — index, parsers, splits, validation, annotation, export, synthetic trees.
//! - [`ho3d`]: HO-3D v2/v3 — index, meta pickles, export as the official script, synthetic trees.
//! - [`dexycb`]: DexYCB — the toolkit's s0–s3 splits, label archives, YAML metas, corners of
//!   the grasped object, export, synthetic trees.
//! - [`h2o`]: H2O — pose lists, the text files with exact counts, corners read from `obj_pose`,
//!   one or both hands, any camera, export, synthetic trees.
//! - [`obman`]: ObMan — index, meta pickles, ShapeNet models, export, synthetic trees.
//! - [`npy`]: writing and reading the HOPE `.npy` files.
//! - [`pickle`]: a safe pickle reader (numpy arrays, never executes anything) and a writer.
//! - [`render`]: a CPU renderer of hands holding objects, for synthetic trees with real images.
//! - [`frame`], [`resample`]: colour frames as network input, resized exactly as Pillow does.
#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod decode;
pub mod dexycb;
pub mod error;
pub mod fpha;
pub mod frame;
pub mod h2o;
pub mod ho3d;
pub mod image_roots;
pub mod listing;
pub mod npy;
pub mod obman;
pub mod part;
pub mod pickle;
pub mod prepared;
pub mod render;
pub mod resample;
pub mod rng;
pub mod spool;

pub use crate::error::{DataError, Result};
pub use crate::npy::HopeSplit;
pub use crate::part::Part;
pub use crate::prepared::{Export, Skipped};
