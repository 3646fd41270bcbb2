//! HOPE-Net for inference: the three engines in a row.

use burn::prelude::*;
use rayon::prelude::*;

use super::graph_net::GraphNetInference;
use super::graph_unet::GraphUNetInference;
use super::resnet::ResNetInference;
use crate::hopenet::HopeNet;
use crate::ModelError;

/// HOPE-Net's three outputs for a batch, row-major like [`crate::hopenet::HopeNetOutput`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HopeNetPrediction {
    /// `[B, 29, 2]`, pixels.
    pub points2d_init: Vec<f32>,
    /// `[B, 29, 2]`.
    pub points2d: Vec<f32>,
    /// `[B, 29, 3]`.
    pub points3d: Vec<f32>,
}

/// [`HopeNet::forward`] for inference (BatchNorm folded, running statistics), computing the same
/// function to float rounding. Each convolution runs on all rayon threads, and the images of a
/// batch run side by side (a batch of 16 at 224² took 278.7 ms one image at a time on this
/// 2-core machine; `cargo xtask bench model`).
#[derive(Debug, Clone)]
pub struct HopeNetInference {
    resnet: ResNetInference,
    graphnet: GraphNetInference,
    graphunet: GraphUNetInference,
}

impl HopeNetInference {
    /// Copies `net`'s weights; fails for a gPool Graph U-Net.
    pub fn new(net: &HopeNet) -> Result<Self, ModelError> {
        Ok(Self {
            resnet: ResNetInference::new(&net.resnet)?,
            graphnet: GraphNetInference::new(&net.graphnet)?,
            graphunet: GraphUNetInference::new(&net.graphunet)?,
        })
    }

    /// # Shapes
    /// - `images`: `[B, 3, h, w]` row-major, RGB in `[0, 1]` → [`HopeNetPrediction`]
    pub fn forward(&self, images: &[f32], h: usize, w: usize) -> HopeNetPrediction {
        let per_image: Vec<_> = images
            .par_chunks(3 * h * w)
            .map(|image| {
                let (init, features) = self.resnet.forward_one(image, h, w);
                // Each node's (x, y) followed by the image feature.
                let refined = self.graphnet.forward_shared(&init, &features);
                let points3d = self.graphunet.forward_one(&refined);
                (init, refined, points3d)
            })
            .collect();
        let mut out = HopeNetPrediction::default();
        for (init, refined, points3d) in per_image {
            out.points2d_init.extend(init);
            out.points2d.extend(refined);
            out.points3d.extend(points3d);
        }
        out
    }

    /// [`forward`](Self::forward) on a tensor.
    ///
    /// # Shapes
    /// - `images`: `[B, 3, H, W]` → [`HopeNetPrediction`]
    pub fn forward_tensor(&self, images: Tensor<4>) -> HopeNetPrediction {
        let [_, _, h, w] = images.dims();
        self.forward(&crate::layers::values(images), h, w)
    }
}
