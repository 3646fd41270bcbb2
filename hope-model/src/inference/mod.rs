//! Plain-Rust inference engines: the same functions as the Burn modules (to float rounding; see
//! the tests), with the weights copied once into flat `f32` arrays. They cannot be trained.
//!
//! - [`GraphUNetInference`]: the Graph U-Net as loops, samples in parallel (a tensor framework
//!   spends far more time dispatching its ~200 small operations than computing them).
//! - [`HopeNetInference`]: HOPE-Net with the ResNet's BatchNorms folded into its convolutions,
//!   3×3 stride-1 convolutions by Winograd's F(2×2, 3×3), the others im2col + one matrix
//!   product (`gemm`), then GraphNet and the Graph U-Net as loops.

pub(crate) mod conv2d;
mod dense;
mod graph_net;
mod graph_unet;
mod hopenet;
pub(crate) mod kernels;
mod resnet;
pub(crate) mod winograd;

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
