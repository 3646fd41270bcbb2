//! HO-3D v2/v3 (Hampali et al., CVPR 2020): index, meta pickles, export as the official
//! `datasets/ho/make_data.py` does (train/MC6 = val, evaluation/ = test), validation, synthetic
//! trees. Layout: `{train,evaluation}/SEQ/{rgb,meta}/NNNN.{png|jpg,pkl}`, optional
//! `train.txt` / `evaluation.txt` listing `SEQ/NNNN`.

pub mod annotate;
pub mod check;
pub mod index;
pub mod meta;
pub mod prepare;
pub mod synth;

/// Training frames.
pub const TRAIN_DIR: &str = "train";
/// Evaluation frames (wrist-only hands).
pub const EVAL_DIR: &str = "evaluation";
/// HOPE-Net's validation sequence.
pub const VAL_SEQUENCE: &str = "MC6";
/// RGB extensions, v2 first.
pub const RGB_EXTENSIONS: [&str; 2] = ["png", "jpg"];

/// Which half of the release.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Subset {
    /// `train/`.
    Train,
    /// `evaluation/`.
    Evaluation,
}

impl Subset {
    /// Folder name.
    pub fn dir(self) -> &'static str {
        match self {
            Subset::Train => TRAIN_DIR,
            Subset::Evaluation => EVAL_DIR,
        }
    }
}

pub use self::check::{check, CheckReport};
pub use self::index::{Frame, Index};
pub use self::prepare::{prepare, prepare_tree, PrepareOptions, Prepared};
pub use self::synth::{write_tree, SynthConfig, SynthReport};
