//! Geometry for hand-object pose estimation — the part of hope-rs that turns 6D object poses
//! into the 8-corner box annotations of HOPE-Net (Doosti et al., CVPR 2020).
//!
//! - [`transform`]: rigid transforms from the layouts datasets use (FPHA column-major 4×4, HO-3D
//!   axis-angle), composition, inversion, batch application.
//! - [`mesh`]: a triangle mesh type and PLY/OBJ loaders with a unit scale.
//! - [`obb`]: oriented bounding boxes (PCA, minimum-volume as trimesh, axis-aligned) with a
//!   documented corner order.
//! - [`camera`]: pinhole projection, the dataset cameras, the OpenGL↔OpenCV flip.
//! - [`hull`]: the 3D convex hull the minimum-volume box is built on.
//! - [`io`]: the workspace's one atomic file write.
//! - [`skeleton`]: the 29-node HOPE graph: joint names and orders, bones, finger/joint groups.
//!
//! All computation is in f64; f32 conversions sit at the edges ([`transform::points_from_f32`]).
//! `nalgebra` is re-exported so users need not pin it themselves.
#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod camera;
pub mod error;
pub mod hull;
pub mod io;
pub mod mesh;
pub mod obb;
pub mod skeleton;
pub mod transform;

pub use nalgebra;

pub use crate::camera::{Camera, PinholeIntrinsics};
pub use crate::error::{GeomError, Result};
pub use crate::mesh::Mesh;
pub use crate::obb::{CornerOrder, Obb, ObbMethod};
pub use crate::transform::RigidTransform;
