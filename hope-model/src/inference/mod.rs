//! The plain-Rust inference engine: the networks' layer lists ([`crate::layers`], BatchNorm
//! folded) run on hope-kernels, computing the same functions as the Burn modules (to float
//! rounding; see the tests). It cannot be trained.
//!
//! - [`GraphUNetInference`], [`GraphNetInference`]: the graph networks as loops, samples in
//!   parallel (a tensor framework spends far more time dispatching their ~200 small operations
//!   than computing them).
//! - [`ResNetInference`], [`HopeNetInference`]: HOPE-Net with the ResNet's BatchNorms folded
//!   into its convolutions (3×3 stride-1 ones by Winograd's F(2×2, 3×3), the others im2col +
//!   GEMM), then GraphNet and the Graph U-Net, images side by side.

mod graph;
mod graph_net;
mod graph_unet;
mod hopenet;
mod resnet;

pub use graph_net::GraphNetInference;
pub use graph_unet::GraphUNetInference;
pub use hopenet::{HopeNetInference, HopeNetPrediction};
pub use resnet::ResNetInference;

/// `(max |a − b|, max |b|)`: the engines' tests compare against Burn with these.
#[cfg(test)]
pub(crate) fn max_error(a: &[f32], b: &[f32]) -> (f32, f32) {
    assert_eq!(a.len(), b.len(), "lengths");
    let err = a
        .iter()
        .zip(b)
        .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
    (err, b.iter().fold(0.0f32, |m, v| m.max(v.abs())))
}
