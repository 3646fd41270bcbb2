//! Qhull 2020.2 (`libqhull_r`), compiled from its C sources by `cc`: no bindgen, no libclang,
//! nothing at build time but a C compiler.
//!
//! One function crosses into C, [`facets`]: a convex hull computed the way
//! `scipy.spatial.ConvexHull` computes it (`qh_new_qhull` with no output file), read back as
//! each facet's vertices — input point indices, in qhull's facet list order and vertex set
//! order. That order is what trimesh's oriented bounding box depends on (hope-geom's
//! `trimesh_oriented`), and no other hull reproduces it.
//!
//! Qhull's sources are in `qhull/` under Qhull's licence (`qhull/COPYING.txt`); the rest of the
//! crate is MIT or Apache-2.0.
#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod error;
mod facets;
mod ffi;

pub use error::QhullError;
pub use facets::{facets, QHULL_VERSION};
