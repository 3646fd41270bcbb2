//! H2O (Kwon et al., ICCV 2021): two hands manipulating objects, four fixed cameras and a
//! head-mounted one. Index from the release's pose lists, the per-frame text files parsed with
//! exact counts, the 8 object corners read from `obj_pose` (no box fitting), one or both hands,
//! validation, export and synthetic trees. Facts from the release (github taeinkwon/h2odataset:
//! its README, `pose_lists/`, `obj_point_order.jpg`).
//!
//! Layout: `<root>/subject{1..4}/<scene>/<seq>/cam{0..4}/{rgb/%06d.png, hand_pose/%06d.txt,
//! obj_pose/%06d.txt, cam_pose/…, hand_pose_mano/…, obj_pose_rt/…, cam_intrinsics.txt}` and
//! `<root>/pose_lists/pose_{train,val,test}.txt` (the release's lists, one
//! `subjectN/scene/seq/cam4/rgb/%06d.png` a line). Units: metres, that camera's frame; pixels of
//! the 1280×720 colour frame.

pub mod annotate;
pub mod check;
pub mod index;
pub mod parse;
pub mod prepare;
pub mod synth;

/// The head-mounted (egocentric) camera, the default.
pub const EGO_CAMERA: u8 = 4;
/// Cameras `cam0` … `cam4`.
pub const CAMERAS: u8 = 5;
/// Colour frame width, px.
pub const IMAGE_WIDTH: u32 = 1280;
/// Colour frame height, px.
pub const IMAGE_HEIGHT: u32 = 720;
/// The folder of the release's split lists, under the root.
pub const POSE_LISTS_DIR: &str = "pose_lists";
/// Each camera's intrinsics file: `fx fy cx cy width height`.
pub const INTRINSICS_FILE: &str = "cam_intrinsics.txt";

/// The object classes by `obj_pose`'s first number (0 is background: no object).
pub const OBJECT_CLASSES: [&str; 9] = [
    "background",
    "book",
    "espresso",
    "lotion",
    "spray",
    "milk",
    "cocoa",
    "chips",
    "cappuccino",
];

/// `pose_lists/pose_{part}.txt`, relative to the root.
pub fn pose_list(part: crate::Part) -> std::path::PathBuf {
    std::path::Path::new(POSE_LISTS_DIR).join(format!("pose_{}.txt", part.name()))
}

pub use self::check::{check, CheckReport};
pub use self::index::{Frame, Index};
pub use self::parse::{HandPose, Intrinsics, ObjectPose};
pub use self::prepare::{prepare_tree, Hands, PrepareOptions, Prepared};
pub use self::synth::{write_tree, SynthConfig, SynthReport};
