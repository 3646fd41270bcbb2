//! The ResNet encoder (with its HOPE head) as im2col + GEMM convolutions on BatchNorm-folded
//! weights.

use std::sync::Mutex;

use super::conv2d::{ConvLayer, MaxPool};
use super::dense::Dense;
use super::kernels::{Image, Workspace};
use crate::resnet::{Block, ResNet};
use crate::ModelError;

/// A residual block: the convolutions in order, and the projection of the identity.
#[derive(Debug, Clone)]
struct BlockOps {
    /// BasicBlock: two convolutions; Bottleneck: three. ReLU after each but the last, which
    /// adds the identity first.
    convs: Vec<ConvLayer>,
    downsample: Option<ConvLayer>,
}

impl BlockOps {
    fn new(block: &Block) -> Result<Self, ModelError> {
        let (convs, downsample) = match block {
            Block::Basic(b) => (vec![&b.conv1, &b.conv2], &b.downsample),
            Block::Bottleneck(b) => (vec![&b.conv1, &b.conv2, &b.conv3], &b.downsample),
        };
        Ok(Self {
            convs: convs
                .into_iter()
                .map(ConvLayer::new)
                .collect::<Result<_, _>>()?,
            downsample: downsample
                .as_ref()
                .map(|d| ConvLayer::new(&d.conv))
                .transpose()?,
        })
    }

    fn forward(&self, x: Image, ws: &mut Workspace) -> Image {
        let identity = self
            .downsample
            .as_ref()
            .map(|d| d.forward(&x, None, false, ws));
        let last = self.convs.len() - 1;
        let mut h = self.convs[0].forward(&x, None, true, ws);
        for conv in &self.convs[1..last] {
            let next = conv.forward(&h, None, true, ws);
            ws.give(std::mem::replace(&mut h, next));
        }
        let out = self.convs[last].forward(&h, Some(identity.as_ref().unwrap_or(&x)), true, ws);
        ws.give(h);
        ws.give(x);
        if let Some(i) = identity {
            ws.give(i);
        }
        out
    }
}

/// [`ResNet::forward`] for inference: the same function (to float rounding) with BatchNorm
/// folded and each convolution one matrix product.
#[derive(Debug)]
pub struct ResNetInference {
    conv1: ConvLayer,
    maxpool: MaxPool,
    blocks: Vec<BlockOps>,
    fc: Dense,
    /// Buffers reused from call to call: one workspace per forward running at once.
    workspaces: Mutex<Vec<Workspace>>,
}

impl Clone for ResNetInference {
    fn clone(&self) -> Self {
        Self {
            conv1: self.conv1.clone(),
            maxpool: self.maxpool.clone(),
            blocks: self.blocks.clone(),
            fc: self.fc.clone(),
            workspaces: Mutex::default(),
        }
    }
}

impl ResNetInference {
    /// Copies `net`'s weights, folding its BatchNorms (running statistics) into the convolutions.
    pub fn new(net: &ResNet) -> Result<Self, ModelError> {
        let net = net.clone().fold_batch_norm();
        Ok(Self {
            conv1: ConvLayer::new(&net.conv1)?,
            maxpool: MaxPool::new(&net.maxpool)?,
            blocks: [&net.layer1, &net.layer2, &net.layer3, &net.layer4]
                .into_iter()
                .flatten()
                .map(BlockOps::new)
                .collect::<Result<_, _>>()?,
            fc: Dense::from_linear(&net.fc),
            workspaces: Mutex::default(),
        })
    }

    /// Width of the pooled feature vector.
    pub fn feature_dim(&self) -> usize {
        self.fc.input
    }

    /// One image.
    ///
    /// # Shapes
    /// - `image`: `[3, h, w]` row-major (RGB in `[0, 1]`) → (`points2d`: `[points · 2]` in
    ///   pixels, `features`: `[feature_dim]`)
    pub fn forward_one(&self, image: &[f32], h: usize, w: usize) -> (Vec<f32>, Vec<f32>) {
        assert_eq!(image.len(), 3 * h * w, "a [3, {h}, {w}] image");
        // A poisoned lock only means another forward panicked; the buffers are still usable.
        let pool = || self.workspaces.lock().unwrap_or_else(|e| e.into_inner());
        let mut workspace = pool().pop().unwrap_or_default();
        let ws = &mut workspace;
        let x = Image {
            c: 3,
            h,
            w,
            data: image.to_vec(),
        };
        let stem = self.conv1.forward(&x, None, true, ws);
        let mut x = self.maxpool.forward(&stem, ws);
        ws.give(stem);
        for block in &self.blocks {
            x = block.forward(x, ws);
        }
        let area = (x.h * x.w) as f32;
        let features: Vec<f32> = x
            .data
            .chunks(x.h * x.w)
            .map(|plane| plane.iter().sum::<f32>() / area)
            .collect();
        ws.give(x);
        pool().push(workspace);
        (self.fc.apply(&features, 1, false), features)
    }
}
