//! HOPE-Net: image → initial 2D → refined 2D (GraphNet) → 3D (Graph U-Net), Figure 2 of the
//! paper and the official `HopeNet`.

use burn::prelude::*;

use crate::graph_net::{GraphNet, GraphNetConfig};
use crate::graph_unet::{GraphUNet, GraphUNetConfig};
use crate::resnet::{ResNet, ResNetConfig, ResNetDepth};

/// Configuration of a [`HopeNet`].
#[derive(Config, Debug)]
pub struct HopeNetConfig {
    /// The image encoder (the official model uses ResNet50; the paper reports ResNet10).
    #[config(default = "ResNetConfig::new()")]
    pub encoder: ResNetConfig,
    /// The 2D→3D stage.
    #[config(default = "GraphUNetConfig::new()")]
    pub graphunet: GraphUNetConfig,
}

impl HopeNetConfig {
    /// HOPE-Net with the given encoder and the default (official) graph stages.
    pub fn with_depth(depth: ResNetDepth) -> Self {
        Self::new().with_encoder(ResNetConfig::new().with_depth(depth))
    }

    /// The GraphNet that refines 2D: input = (x, y) + the image feature (514 for ResNet10/18,
    /// 2050 for ResNet50), output = 2.
    pub fn graphnet(&self) -> GraphNetConfig {
        GraphNetConfig::new(2 + self.encoder.depth.feature_dim(), 2)
    }

    /// Build the network.
    pub fn init(&self, device: &Device) -> HopeNet {
        HopeNet {
            resnet: self.encoder.init(device),
            graphnet: self.graphnet().init(device),
            graphunet: self.graphunet.init(device),
        }
    }
}

/// The three outputs of HOPE-Net, each trained with its own loss term.
#[derive(Debug, Clone)]
pub struct HopeNetOutput {
    /// The encoder head's 2D keypoints, `[B, 29, 2]` (pixels).
    pub points2d_init: Tensor<3>,
    /// GraphNet's refined 2D keypoints, `[B, 29, 2]`.
    pub points2d: Tensor<3>,
    /// The Graph U-Net's 3D keypoints, `[B, 29, 3]` (camera coordinates, units of the labels).
    pub points3d: Tensor<3>,
}

/// The full cascade. Field names are the official ones (`resnet`, `graphnet`, `graphunet`).
#[derive(Module, Debug)]
pub struct HopeNet {
    /// Image encoder with its 2D head.
    pub resnet: ResNet,
    /// 2D refinement.
    pub graphnet: GraphNet,
    /// 2D → 3D.
    pub graphunet: GraphUNet,
}

impl HopeNet {
    /// # Shapes
    /// - `images`: `[B, 3, 224, 224]`, RGB in `[0, 1]` → [`HopeNetOutput`]
    pub fn forward(&self, images: Tensor<4>) -> HopeNetOutput {
        let (points2d_init, features) = self.resnet.forward(images);
        // Each node's input is its 2D and the image feature (the official code repeats the
        // feature per node and concatenates; the shared form is the same network).
        let points2d = self
            .graphnet
            .forward_shared(points2d_init.clone(), features);
        let points3d = self.graphunet.forward(points2d.clone());
        HopeNetOutput {
            points2d_init,
            points2d,
            points3d,
        }
    }

    /// Fold the encoder's BatchNorms into its convolutions (inference only; see
    /// [`ResNet::fold_batch_norm`]).
    pub fn fold_batch_norm(self) -> Self {
        Self {
            resnet: self.resnet.fold_batch_norm(),
            ..self
        }
    }
}
