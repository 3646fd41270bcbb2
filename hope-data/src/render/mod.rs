//! A small, fast, deterministic renderer of hands holding objects, for the synthetic trees (the
//! licensed datasets cannot be downloaded): no GPU, no system library.
//!
//! - [`grasp`]: hands sampled from the real FPHA statistics ([`hand_stats`]), objects in the grasp.
//! - [`hand`], [`mesh`]: the hand as capsules and a palm slab; mesh primitives.
//! - [`raster`]: a z-buffered triangle rasteriser with flat Lambert shading.
//! - [`background`], [`world`], [`scene`]: textured backgrounds, per-subject and per-sequence
//!   looks, one frame's scene, JPEG encoding; [`label`]: the printed label that makes an
//!   object's roll visible.
//! - [`camera`]: a dataset camera's intrinsics scaled to the rendered size.
//!
//! Units and frames: camera frame in OpenCV axes (x right, y down, z forward), mm; pixels with
//! centres at integer coordinates, as hope-geom's `project`.

pub mod background;
pub mod camera;
pub mod grasp;
pub mod hand;
pub mod hand_stats;
pub mod label;
pub mod mesh;
pub mod raster;
pub mod scene;
pub mod world;

pub use self::camera::RenderCamera;
pub use self::grasp::{bone_lengths, hand_joints, object_in_hand, GraspPose, HandJoints};
pub use self::raster::{Canvas, Shading};
pub use self::scene::{encode_jpeg, Scene};
pub use self::world::{frame_scene, object_color, PosedObject, SequenceLook, SubjectLook};
