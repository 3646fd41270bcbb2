//! The ResNet encoder (with its HOPE head) as hope-kernels' folded convolutions, run from the
//! network's layer list ([`ResNet::layers`]).

use std::sync::Mutex;

use hope_kernels::dense::Dense;
use hope_kernels::folded::ConvLayer;
use hope_kernels::image::Image;
use hope_kernels::pool::{MaxPool, PoolWindow};
use hope_kernels::scratch::Workspace;

use crate::layers::{Conv2dLayer, EncoderLayer};
use crate::resnet::ResNet;
use crate::ModelError;

/// A step with its weights in hope-kernels' types.
#[derive(Debug, Clone)]
enum Op {
    Conv {
        conv: ConvLayer,
        relu: bool,
    },
    Pool(MaxPool),
    Residual {
        body: Vec<ConvLayer>,
        shortcut: Option<ConvLayer>,
    },
}

fn conv(c: &Conv2dLayer) -> ConvLayer {
    ConvLayer::new(c.weight.clone(), c.bias.clone(), c.dims, c.stride, c.pad)
}

/// A residual block: `relu(last(… first(x)) + shortcut(x))`, a ReLU after each convolution.
fn residual(
    body: &[ConvLayer],
    shortcut: Option<&ConvLayer>,
    x: Image,
    ws: &mut Workspace,
) -> Image {
    let identity = shortcut.map(|d| d.forward(&x, None, false, ws));
    let last = body.len() - 1;
    let mut h = body[0].forward(&x, None, true, ws);
    for conv in &body[1..last] {
        let next = conv.forward(&h, None, true, ws);
        ws.give(std::mem::replace(&mut h, next));
    }
    let out = body[last].forward(&h, Some(identity.as_ref().unwrap_or(&x)), true, ws);
    ws.give(h);
    ws.give(x);
    if let Some(i) = identity {
        ws.give(i);
    }
    out
}

/// [`ResNet::forward`] for inference: the same function (to float rounding) with BatchNorm
/// folded and each convolution one of hope-kernels' paths.
#[derive(Debug)]
pub struct ResNetInference {
    ops: Vec<Op>,
    fc: Dense,
    /// Buffers reused from call to call: one workspace per forward running at once.
    workspaces: Mutex<Vec<Workspace>>,
}

impl Clone for ResNetInference {
    fn clone(&self) -> Self {
        Self {
            ops: self.ops.clone(),
            fc: self.fc.clone(),
            workspaces: Mutex::default(),
        }
    }
}

impl ResNetInference {
    /// Copies `net`'s weights, folding its BatchNorms (running statistics) into the convolutions.
    pub fn new(net: &ResNet) -> Result<Self, ModelError> {
        Self::from_layers(&net.layers()?)
    }

    /// The engine of an encoder's layer list ([`ResNet::layers`]): convolutions, pools and
    /// residual blocks, then the global average pool and the head, last.
    pub fn from_layers(layers: &[EncoderLayer]) -> Result<Self, ModelError> {
        let (head, body) = match layers {
            [body @ .., EncoderLayer::GlobalAvgPool, EncoderLayer::Head(fc)] => (fc, body),
            _ => {
                return Err(ModelError::Config(
                    "an encoder's layers end with the global average pool and the head".into(),
                ))
            }
        };
        head.check()?;
        for layer in body {
            match layer {
                EncoderLayer::Conv { conv, .. } => conv.check()?,
                EncoderLayer::Residual { body, shortcut } => body
                    .iter()
                    .chain(shortcut)
                    .try_for_each(Conv2dLayer::check)?,
                _ => {}
            }
        }
        let ops = body
            .iter()
            .map(|layer| match layer {
                EncoderLayer::Conv { conv: c, relu } => Ok(Op::Conv {
                    conv: conv(c),
                    relu: *relu,
                }),
                EncoderLayer::MaxPool {
                    kernel,
                    stride,
                    pad,
                } => Ok(Op::Pool(MaxPool::new(PoolWindow::new(
                    *kernel, *stride, *pad,
                )))),
                EncoderLayer::Residual { body, shortcut } if !body.is_empty() => Ok(Op::Residual {
                    body: body.iter().map(conv).collect(),
                    shortcut: shortcut.as_ref().map(conv),
                }),
                other => Err(ModelError::Config(format!(
                    "the encoder engine cannot run {other:?} before the head"
                ))),
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            ops,
            fc: Dense::new(head.weight.clone(), Some(head.bias.clone()), head.dims),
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
        let mut x = Image {
            c: 3,
            h,
            w,
            data: image.to_vec(),
        };
        // The input is the caller's copy, not a workspace buffer: it is not given back.
        let mut owned = false;
        for op in &self.ops {
            let next = match op {
                Op::Conv { conv, relu } => conv.forward(&x, None, *relu, ws),
                Op::Pool(p) => p.forward(&x, ws),
                Op::Residual { body, shortcut } => {
                    x = residual(body, shortcut.as_ref(), x, ws);
                    owned = true;
                    continue;
                }
            };
            let done = std::mem::replace(&mut x, next);
            if owned {
                ws.give(done);
            }
            owned = true;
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
