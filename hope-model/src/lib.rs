#![doc = include_str!("../README.md")]

//! HOPE-Net (Doosti et al., CVPR 2020) in Burn 0.22.
//!
//! - [`graph_conv`]: adaptive graph convolution with the official normalisation (column sums,
//!   no added identity, ε = 1e-5).
//! - [`node_pool`], [`gpool`]: trainable/fixed pooling over the node dimension, and Gao & Ji's
//!   gPool for the ablation.
//! - [`graph_unet`], [`graph_net`], [`mlp`], [`lifter`]: the 2D → 3D networks of Tables 1–3.
//! - [`resnet`], [`hopenet`]: the image encoders and the full cascade.
//! - [`ops`]: the encoder's convolutions, training-mode BatchNorm and max pool, on hope-kernels
//!   (with their own backward) on flex and on Burn's ops elsewhere: the one place that chooses,
//!   through Burn's backend extension ([`ops::HopeOps`]).
//! - [`checkpoint`]: official PyTorch state_dicts in, Burnpack (+ config) out and in.
//! - [`inference`]: the plain-Rust engine (BatchNorm folded), built from the networks' layer
//!   descriptions.
//! - [`generator`]: the lock around Burn's process-wide random generator.
//!
//! Every network is built from a `…Config` (JSON-serialisable) with `init(&device)`; the default
//! device is Burn's pure-Rust `flex` CPU backend.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod adjacency;
pub mod checkpoint;
pub mod error;
pub mod generator;
pub mod gpool;
pub mod graph_conv;
pub mod graph_net;
pub mod graph_unet;
pub mod hopenet;
pub mod inference;
pub mod layers;
pub mod lifter;
pub mod mlp;
pub mod node_pool;
pub mod ops;
pub mod resnet;

pub use burn;
pub use error::ModelError;

/// `bench/pytorch_hopenet.py`: PyTorch eager timings of the official HOPE-Net (imported from a
/// HOPE checkout given to it) on the shapes of this crate's benches, printed as JSON.
pub const PYTORCH_BENCH_SCRIPT: &str = include_str!("../bench/pytorch_hopenet.py");
