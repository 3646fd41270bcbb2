//! Evaluation of hand-object pose predictions — pure functions over `[N, K, D]` keypoints with an
//! optional `[N, K]` mask, matching the official FreiHAND / HO-3D evaluators (checked to 1e-6
//! against golden values they produced) and HOPE-Net's PCP curves.
//!
//! - [`pck`]: PCK per keypoint, AUC, EPE mean/median, a streaming [`pck::Accumulator`].
//! - [`pcp`]: PCP per pose (HOPE-Net / H+O), comparison and normalisation as parameters.
//! - [`distance`]: per-keypoint errors, MPJPE.
//! - [`align`]: none, root-relative, Procrustes with scale, scale + translation.
//! - [`fscore`]: F-score between point sets.
//! - [`breakdown`]: per joint type, per finger, hand vs object.
//! - [`protocol`]: the datasets' own evaluators (DexYCB's HPE protocol and its results file).
//! - `report` (feature `report`, default): `metrics.json`, `per_joint.csv`, `curves.csv`,
//!   `report.md`.
//! - `plots` (feature `plots`, default): PCK/PCP curves, bar charts, adjacency heat maps, 2D
//!   overlays and two-view 3D drawings, as PNG and SVG. `default-features = false` leaves the pure
//!   metrics (hope-geom, nalgebra, thiserror only).
//!
//! Units: errors are in the keypoints' units — pixels for 2D, mm for 3D by convention (the
//! default PCK range, 0–50 mm in 100 steps, assumes mm). Keypoints in HOPE order unless said.
#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod align;
pub mod breakdown;
pub mod distance;
pub mod error;
pub mod fscore;
pub mod keypoints;
pub mod pck;
pub mod pcp;
#[cfg(feature = "plots")]
pub mod plots;
pub mod protocol;
#[cfg(feature = "report")]
pub mod report;
pub mod stats;

pub use crate::align::{align, Alignment, JointOrder};
pub use crate::error::{EvalError, Result};
pub use crate::keypoints::{Keypoints, Mask};
pub use crate::pck::{evaluate, Accumulator, Measures, PckRange};
