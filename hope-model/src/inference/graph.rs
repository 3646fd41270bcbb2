//! The graph networks' engine: a [`GraphLayer`] list run as loops on one sample at a time
//! (hope-kernels' dense layers), the layers converted once.

use hope_kernels::dense::{Dense, GraphConvLayer, NodeMap};

use crate::layers::{DenseLayer, GraphLayer};
use crate::ModelError;

/// A step with its weights in hope-kernels' types.
#[derive(Debug, Clone)]
pub(super) enum Step {
    Conv {
        laplacian: Vec<f32>,
        nodes: usize,
        layer: GraphConvLayer,
    },
    Map(NodeMap),
    Save,
    Concat,
    Dense {
        fc: Dense,
        relu: bool,
    },
}

fn dense(d: &DenseLayer) -> Dense {
    Dense::new(d.weight.clone(), Some(d.bias.clone()), d.dims)
}

/// A graph network's layers, ready to run.
#[derive(Debug, Clone)]
pub(super) struct GraphEngine {
    pub(super) steps: Vec<Step>,
    /// Nodes of the input.
    pub(super) nodes: usize,
    /// Features per input node.
    pub(super) in_features: usize,
    /// Features per output node.
    pub(super) out_features: usize,
}

impl GraphEngine {
    /// The engine of `layers`, whose first layer is a graph convolution (it sets the input's
    /// node count and width) and whose last is one too.
    pub(super) fn new(layers: &[GraphLayer]) -> Result<Self, ModelError> {
        let conv_of = |l: Option<&GraphLayer>| match l {
            Some(GraphLayer::GraphConv { nodes, fc, .. }) => Ok((*nodes, fc.dims)),
            _ => Err(ModelError::Config(
                "a graph network starts and ends with a graph convolution".into(),
            )),
        };
        let (nodes, [in_features, _]) = conv_of(layers.first())?;
        let (_, [_, out_features]) = conv_of(layers.last())?;
        // Every layer's weights fit its sizes, and every concatenation has a saved activation
        // (right after a save none is made: the next step reads the saved one in place).
        let mut saved = 0usize;
        for (l, next) in layers
            .iter()
            .zip(layers.iter().skip(1).map(Some).chain([None]))
        {
            match l {
                GraphLayer::GraphConv {
                    laplacian, nodes, ..
                } if laplacian.len() != nodes * nodes => {
                    return Err(ModelError::Config(format!(
                        "a graph convolution over {nodes} nodes with a {}-value adjacency",
                        laplacian.len()
                    )))
                }
                GraphLayer::GraphConv { fc, .. } | GraphLayer::Dense { fc, .. } => fc.check()?,
                GraphLayer::NodeMap(m) => m.check()?,
                GraphLayer::Save if matches!(next, Some(GraphLayer::ConcatSaved)) => {
                    return Err(ModelError::Config(
                        "a concatenation right after its save".into(),
                    ))
                }
                GraphLayer::Save => saved += 1,
                GraphLayer::ConcatSaved => {
                    saved = saved.checked_sub(1).ok_or_else(|| {
                        ModelError::Config("a concatenation without a saved activation".into())
                    })?
                }
            }
        }
        let steps = layers
            .iter()
            .map(|l| match l {
                GraphLayer::GraphConv {
                    laplacian,
                    nodes,
                    fc,
                    relu,
                } => Step::Conv {
                    laplacian: laplacian.clone(),
                    nodes: *nodes,
                    layer: GraphConvLayer {
                        fc: dense(fc),
                        relu: *relu,
                    },
                },
                GraphLayer::NodeMap(m) => Step::Map(NodeMap(dense(m))),
                GraphLayer::Save => Step::Save,
                GraphLayer::ConcatSaved => Step::Concat,
                GraphLayer::Dense { fc, relu } => Step::Dense {
                    fc: dense(fc),
                    relu: *relu,
                },
            })
            .collect();
        Ok(Self {
            steps,
            nodes,
            in_features,
            out_features,
        })
    }

    /// One sample, `[nodes, in_features]` row-major → `[nodes, out_features]`.
    pub(super) fn forward_one(&self, x: &[f32]) -> Vec<f32> {
        self.forward_from(0, x.to_vec(), self.nodes)
    }

    /// The steps from `start` on, with `h` (`nodes` rows) as their input.
    pub(super) fn forward_from(&self, start: usize, mut h: Vec<f32>, mut nodes: usize) -> Vec<f32> {
        // Saved activations with their node counts; a step right after a save reads the saved
        // one in place (no copy).
        let mut saved: Vec<(Vec<f32>, usize)> = Vec::new();
        let mut from_saved = false;
        for step in &self.steps[start..] {
            match step {
                Step::Save => {
                    saved.push((std::mem::take(&mut h), nodes));
                    from_saved = true;
                    continue;
                }
                Step::Concat => {
                    let (skip, n) = saved.pop().expect("a saved activation per concatenation");
                    let (fs, f) = (skip.len() / n, h.len() / n);
                    let mut cat = Vec::with_capacity(n * (fs + f));
                    for i in 0..n {
                        cat.extend_from_slice(&skip[i * fs..(i + 1) * fs]);
                        cat.extend_from_slice(&h[i * f..(i + 1) * f]);
                    }
                    (h, nodes) = (cat, n);
                    continue;
                }
                _ => {}
            }
            let input: &[f32] = match (from_saved, saved.last()) {
                (true, Some((s, _))) => s,
                _ => &h,
            };
            let next = match step {
                Step::Conv {
                    laplacian,
                    nodes: n,
                    layer,
                } => {
                    nodes = *n;
                    layer.apply(laplacian, *n, input)
                }
                Step::Map(m) => {
                    let f = input.len() / m.0.input;
                    nodes = m.0.output;
                    m.apply(input, f)
                }
                Step::Dense { fc, relu } => fc.apply(input, 1, *relu),
                Step::Save | Step::Concat => unreachable!("handled above"),
            };
            from_saved = false;
            h = next;
        }
        h
    }
}
