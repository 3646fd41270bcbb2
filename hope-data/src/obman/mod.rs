//! ObMan (Hasson et al., CVPR 2019), the synthetic set HOPE-Net pre-trains on:
//! `obman/{train,val,test}/{rgb,meta}/%08d.{jpg,pkl}` with sparse ids, meta pickles (protocol 3)
//! holding `coords_3d` (21×3, metres, world, HOPE order already), `affine_transform` (model →
//! world, scale included) and `obj_path` (an absolute ShapeNet path on the authors' cluster).
//!
//! Per frame: the 21 joints and the 8 corners of the object model's box (computed once per model
//! in its rest frame, [`ObbMethod`]) mapped through `affine_transform`, then into the camera
//! (`diag(1, −1, −1)`) and projected with the fixed K. The model comes from a local ShapeNet root:
//! the `obj_path` prefix up to `ShapeNetCore.v2/` is replaced. A missing model is reported per
//! frame and skipped (an error with `strict`).

pub mod annotate;
pub mod check;
pub mod index;
pub mod meta;
pub mod prepare;
pub mod synth;

pub use self::annotate::annotate;
pub use self::check::{check, CheckReport};
pub use self::index::{Frame, Index};
pub use self::meta::{local_model_path, Meta};
pub use self::prepare::{prepare, prepare_tree, PartData, PrepareOptions, Prepared};
pub use self::synth::{write_tree, SynthConfig, SynthReport};

/// The folder of the ShapeNet release inside `obj_path`.
pub const SHAPENET_MARKER: &str = "ShapeNetCore.v2/";

/// A ShapeNet model's file inside its `<class_id>/<sample_id>/` folder.
pub const SHAPENET_MODEL_FILE: &str = "models/model_normalized.obj";

/// ObMan's render size (px).
pub const OBMAN_IMAGE_SIZE: (u32, u32) = (256, 256);
