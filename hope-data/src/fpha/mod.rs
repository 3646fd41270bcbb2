//! FPHA — the First-Person Hand Action benchmark (Garcia-Hernando et al., CVPR 2018), the
//! dataset HOPE-Net reports on: parse, index, validate, annotate 8 corners, export `.npy`.
//!
//! Layout, units and quirks: `shared/docs/datasets.md`. Skeletons and object poses are in mm in
//! the depth camera's frame ("world"); models in metres; outputs in the colour camera (mm) and
//! colour image (px).

pub mod annotate;
pub mod check;
pub mod index;
pub mod overlay;
pub mod parse;
pub mod prepare;
pub mod split;
pub mod synth;

pub use self::annotate::{annotate_frame, Annotation, Arithmetic};
pub use self::check::{check, CheckReport};
pub use self::index::{FphaRoot, FrameRef, Index, Sequence, SequenceKey};
pub use self::prepare::{prepare, prepare_tree, PrepareOptions, Prepared};
pub use self::split::{Part, Split, SplitKind};
pub use crate::prepared::{Export, Skipped};
