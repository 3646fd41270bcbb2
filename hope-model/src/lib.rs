#![doc = include_str!("../README.md")]

//! HOPE-Net (Doosti et al., CVPR 2020) in Burn 0.22.
//!
//! - [`graph_conv`]: adaptive graph convolution with the official normalisation (column sums,
//!   no added identity, ε = 1e-5).
//! - [`node_pool`], [`gpool`]: trainable/fixed pooling over the node dimension, and Gao & Ji's
//!   gPool for the ablation.
//! - [`graph_unet`], [`graph_net`], [`mlp`], [`lifter`]: the 2D → 3D networks of Tables 1–3.
//! - [`resnet`], [`hopenet`]: the image encoders and the full cascade.
//! - [`conv_train`], [`batch_norm_train`], [`max_pool_train`]: the encoder's training operations
//!   with their own backward on flex; [`fused_adam`]: Burn's Adam in one pass per parameter.
//! - [`checkpoint`]: official PyTorch state_dicts in, Burnpack (+ config) out and in.
//! - [`memory`]: keep the allocator's freed memory for the next training step.
//! - [`generator`]: the lock around Burn's process-wide random generator.
//!
//! Every network is built from a `…Config` (JSON-serialisable) with `init(&device)`; the default
//! device is Burn's pure-Rust `flex` CPU backend.

pub mod adjacency;
pub mod batch_norm_train;
pub mod checkpoint;
pub mod conv_train;
pub mod error;
pub mod fused_adam;
pub mod generator;
pub mod gpool;
pub mod graph_conv;
pub mod graph_net;
pub mod graph_unet;
pub mod hopenet;
pub mod inference;
pub mod lifter;
pub mod max_pool_train;
pub mod memory;
pub mod mlp;
pub mod node_pool;
pub mod resnet;

pub use burn;
pub use error::ModelError;

/// `bench/pytorch_hopenet.py`: PyTorch eager timings of the official HOPE-Net (imported from a
/// HOPE checkout given to it) on the shapes of this crate's benches, printed as JSON.
pub const PYTORCH_BENCH_SCRIPT: &str = include_str!("../bench/pytorch_hopenet.py");
