#![doc = include_str!("../README.md")]

//! HOPE-Net training (Doosti et al., CVPR 2020, Section 4) on Burn 0.22, and the application
//! layer where hope-data's datasets meet hope-model's networks.
//!
//! - [`config`], [`preset`]: [`TrainingConfig`] and the `official` and `paper` presets, each
//!   value cited.
//! - [`stage`]: encoder, Graph U-Net, graph part, end to end.
//! - [`loss`], [`schedule`]: the three-part MSE loss; PyTorch's StepLR stepped per epoch.
//! - [`batcher`], [`pipeline`]: splits in memory; images decoded ahead and cached.
//! - [`normalization`]: optional label normalisation (fitted on the training split).
//! - [`train`](mod@train), [`state`], [`metrics`], [`validate`]: the loop, bit-exact
//!   checkpoints and resume, `metrics.csv` and curves, validation in px and mm;
//!   [`run_options`]: what a run is given beside its config, and its splits loaded.
//! - [`ablate`]: the paper's Tables 1–3 on any `.npy` folder.
//! - [`predict`], [`eval`]: running a checkpoint over images or keypoints, and reports with the
//!   noise-robustness experiment.
//! - [`step`], [`fused_adam`]: the one optimizer step every stage takes, and Burn's Adam in one
//!   pass per parameter; [`memory`]: the allocator setting a training process starts with.
//! - [`speed`]: the image path's speed beside PyTorch's, in one run (`cargo xtask bench model`).

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod ablate;
pub mod batcher;
pub mod config;
pub mod demo;
pub mod device;
pub mod error;
pub mod eval;
pub mod fused_adam;
pub mod interrupt;
pub mod loss;
pub mod memory;
pub mod metrics;
pub mod normalization;
pub mod packed;
pub mod pipeline;
pub mod predict;
pub mod preset;
pub mod resolve;
pub mod rng;
pub mod run_options;
pub mod schedule;
pub mod speed;
pub mod stage;
pub mod stamp;
pub mod state;
pub mod step;
pub mod train;
pub mod validate;

pub use config::{ModelKind, Overrides, StageConfig, TrainingConfig};
pub use device::DeviceKind;
pub use error::{Result, TrainError};
pub use normalization::Normalization;
pub use preset::Preset;
pub use stage::{Stage, StageSelection};
pub use train::{train, TrainOptions, TrainSummary};
