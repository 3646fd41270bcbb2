//! The hand-written CPU kernels behind hope-model's HOPE-Net on Burn's flex backend: no Burn,
//! no tensors, only row-major `f32` slices and rayon's thread pool.
//!
//! - [`gemm`]: matrix products on strided operands (the `gemm` crate), into blocks of larger
//!   matrices, on one thread or all of them.
//! - [`conv`]: 2D convolution for training (forward, input and weight gradient) by the one
//!   algorithm [`conv::Conv2dPlan`] chooses per shape: im2col, Winograd, dense 2×2, by pixel.
//!   Winograd's F(2×2, 3×3) transforms and blocked convolution (a private module) serve both
//!   the training convolutions and [`folded`].
//! - [`folded`]: the inference engine's convolution with BatchNorm folded and a fused
//!   bias/residual/ReLU epilogue; [`pool`]: max pooling, the engine's and the training one's
//!   (with argmax); [`dense`]: dense layers, graph propagation and node maps as loops.
//! - [`batch_norm`]: BatchNorm in training mode, fused with the residual sum and ReLU.
//! - [`image`], [`epilogue`], [`scratch`], [`parallel`], [`alloc`]: the channels-first image
//!   and column phases, the epilogue, reused buffers, buffers filled in parallel pieces, and
//!   the allocator setting the training step's speed depends on.
//!
//! Every `unsafe` block of the model's path is in this crate, each with its `SAFETY` comment:
//! the `gemm` calls (raw pointers with checked extents), [`gemm::ColumnBlocks`]' disjoint
//! column ranges, [`parallel`]'s uninitialised buffers, and [`alloc`]'s `mallopt`.
//!
//! Conventions: images `[n, c, h, w]` (channels first), weights `[out, in, kh, kw]`, all
//! row-major. Results on a given thread count are the same on every run: parallel partial sums
//! are added in a fixed order.
#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod alloc;
pub mod batch_norm;
pub mod conv;
pub mod dense;
pub mod epilogue;
pub mod folded;
pub mod gemm;
pub mod image;
pub mod parallel;
pub mod pool;
pub mod scratch;
#[cfg(test)]
mod testing;
mod winograd;
