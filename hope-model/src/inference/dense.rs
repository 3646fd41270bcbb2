//! Dense layers, graph convolutions and node pooling as loops over flat `f32` arrays.

use burn::prelude::*;

use crate::graph_conv::GraphConv;
use crate::node_pool::NodeLinear;
use crate::ModelError;

pub(crate) fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32 after convert")
}

/// `y = x W + b` over `rows` rows, `W` stored `[input, output]` (Burn's layout).
#[derive(Debug, Clone)]
pub(crate) struct Dense {
    pub(crate) w: Vec<f32>,
    pub(crate) b: Vec<f32>,
    pub(crate) input: usize,
    pub(crate) output: usize,
}

impl Dense {
    pub(crate) fn from_linear(fc: &burn::nn::Linear) -> Self {
        let [input, output] = fc.weight.dims();
        Self {
            w: values(fc.weight.val()),
            b: fc
                .bias
                .as_ref()
                .map_or_else(|| vec![0.0; output], |b| values(b.val())),
            input,
            output,
        }
    }

    pub(crate) fn apply(&self, x: &[f32], rows: usize, relu: bool) -> Vec<f32> {
        let (i_n, o_n) = (self.input, self.output);
        let mut y = Vec::with_capacity(rows * o_n);
        for r in 0..rows {
            let mut acc = self.b.clone();
            for (i, &xv) in x[r * i_n..(r + 1) * i_n].iter().enumerate() {
                for (a, &w) in acc.iter_mut().zip(&self.w[i * o_n..(i + 1) * o_n]) {
                    *a += xv * w;
                }
            }
            if relu {
                acc.iter_mut().for_each(|v| *v = v.max(0.0));
            }
            y.extend_from_slice(&acc);
        }
        y
    }
}

/// A graph convolution with its level's normalised adjacency.
#[derive(Debug, Clone)]
pub(crate) struct GraphConvOp {
    pub(crate) fc: Dense,
    pub(crate) relu: bool,
}

impl GraphConvOp {
    pub(crate) fn new(c: &GraphConv) -> Self {
        Self {
            fc: Dense::from_linear(&c.fc),
            relu: c.activation,
        }
    }

    /// `relu((L X) W + b)` for one sample, `x`: `[n, input]`.
    pub(crate) fn apply(&self, l: &[f32], n: usize, x: &[f32]) -> Vec<f32> {
        self.fc.apply(&propagate(l, n, x), n, self.relu)
    }
}

/// `L X` for an `n×n` matrix `l` and `x`: `[n, f]` (`f = x.len() / n`), both row-major.
pub(crate) fn propagate(l: &[f32], n: usize, x: &[f32]) -> Vec<f32> {
    let f = x.len() / n;
    let mut lx = vec![0.0f32; n * f];
    for i in 0..n {
        let row = &mut lx[i * f..(i + 1) * f];
        for j in 0..n {
            let lij = l[i * n + j];
            if lij != 0.0 {
                for (r, &xv) in row.iter_mut().zip(&x[j * f..(j + 1) * f]) {
                    *r += lij * xv;
                }
            }
        }
    }
    lx
}

/// Pooling/unpooling over nodes: `Y[o, :] = Σ_i W[i, o] X[i, :] + b[o]`.
#[derive(Debug, Clone)]
pub(crate) struct NodeMap(Dense);

impl NodeMap {
    pub(crate) fn new(p: &Option<NodeLinear>) -> Result<Self, ModelError> {
        p.as_ref()
            .map(|p| Self(Dense::from_linear(&p.fc)))
            .ok_or_else(|| ModelError::Config("the plain-Rust engine has no gPool".into()))
    }

    pub(crate) fn apply(&self, x: &[f32], features: usize) -> Vec<f32> {
        let d = &self.0;
        let mut y = Vec::with_capacity(d.output * features);
        for o in 0..d.output {
            let mut acc = vec![d.b[o]; features];
            for i in 0..d.input {
                let w = d.w[i * d.output + o];
                for (a, &xv) in acc.iter_mut().zip(&x[i * features..(i + 1) * features]) {
                    *a += w * xv;
                }
            }
            y.extend_from_slice(&acc);
        }
        y
    }
}
