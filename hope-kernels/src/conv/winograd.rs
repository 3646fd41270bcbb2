//! [`super`]'s 3×3 stride-1 convolutions (padding 1) by Winograd's F(2×2, 3×3), batched: the
//! forward; the input gradient, which for these layers is the same convolution of `dY` with the
//! filters flipped and their channels swapped; and the weight gradient ([`weight_grad()`]). 16
//! multiplies per 2×2 outputs and channel pair instead of 36, and no im2col matrix to fill or
//! col2im to scatter.
//!
//! The transforms and the blocked convolution are [`crate::winograd`]'s, which the
//! inference engine runs too: with `d` a 4×4 input tile and `g` a 3×3 filter, the 2×2 output is
//! `Aᵀ [(G g Gᵀ) ⊙ (Bᵀ d B)] A`; summed over input channels, the products become 16 GEMMs
//! `M[ξ] (out × tiles) = U[ξ] (out × in) · V[ξ] (in × tiles)`, over blocks of whole tile rows of
//! the batch. This module adds when training takes that path ([`applies`]) and the weight
//! gradient.

pub(super) use crate::winograd::{conv3x3, filters};

mod weight_grad;
pub(super) use weight_grad::weight_grad;

/// Fewest pixels per image for which [`applies`] takes this path: 2×2 images are one tile.
/// (1×1 images would be one tile of which a single output is kept: im2col reads the centre tap
/// alone.) [`super::conv2d`] asks [`super::dense2x2`] first, which takes the 2×2 images.
const MIN_PIXELS: usize = 2 * 2;

/// Most input plus output channels (`c + co`) for which [`applies`] takes this path: ResNet's
/// widest layer, 512 → 512.
const MAX_CHANNELS: usize = 1024;

/// Whether a convolution is one this module computes (forward, input and weight gradient), and
/// one where it is faster than im2col + GEMM: a 3×3 kernel, stride 1, padding 1, on images of
/// at least [`MIN_PIXELS`] with at most [`MAX_CHANNELS`] input plus output channels (every
/// same-size 3×3 layer of ResNet10/18 at the demo's and the paper's sizes).
///
/// Measured per layer at batch 8 at 224² on this 2-core machine (best of 8–10, a host with
/// 60 % steal time, so only each line's pair compares):
/// - forward: 64 channels at 56² 9.8 ms against im2col's 13.5–16.1; 128 at 28² 9.8–10.2
///   against 12.0–12.2; 256 at 14² 8.9–9.6 against 11.0–12.1; 64 at 16² (the demo's 64² px)
///   1.1–1.6 against 1.1–1.7;
/// - weight gradient: 64 at 56² 15.8 against 23.8; 128 at 28² 16.2 against 22.4; 256 at 14²
///   16.3–18.9 against 24.5–28.8;
/// - layer 4 (512 channels at 7²) is a tie within the noise: forward 10.3 against 10.8–10.9 ms
///   (2 ms of it transforming 2.4 M weights, twice a step), weight gradient 45.6 against 47.1.
///
/// On the small images of the demo's 56² px input (layers 2–4 at 7², 4², 2², where im2col
/// multiplies padding zeros: at 2², 5 of every 9 taps) the whole HOPE-Net-ResNet10 training
/// step at batch 64 took 229–255 ms (medians of 20, four alternating rounds) against 246–279
/// with the old gate of 14² px and 512 channels (`cargo run -p hope-model --example
/// train_step`, on a 2-core AVX2 host). A gate of 4² px instead of 2² read 236–261 ms.
pub(super) fn applies([c, co, h, w]: [usize; 4], k: usize, stride: usize, padding: usize) -> bool {
    k == 3 && stride == 1 && padding == 1 && h * w >= MIN_PIXELS && c + co <= MAX_CHANNELS
}
