//! Adaptive graph convolution: `Y = σ(L X W + b)` with a learned adjacency.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use crate::layers::{values, DenseLayer, GraphLayer};

/// Added to the degree before the inverse square root, as in the official code.
pub const DEGREE_EPSILON: f64 = 1e-5;

/// Normalised adjacency of the official `laplacian_batch`, for one `[N, N]` matrix.
///
/// `L_ij = d_i · A_ij · d_j` with `d_j = (Σ_i A_ij + ε)^-½`: the degree is the **column** sum
/// (`torch.sum(A_hat, 1)` on a `[B, N, N]` batch), no identity is added (the paper's `A + I` is
/// not in the code; `A` starts as `I` instead), and ε = [`DEGREE_EPSILON`]. A learned `A` is not
/// symmetric, so row sums would give different numbers.
///
/// # Shapes
/// - `a`: `[N, N]` → `[N, N]`
pub fn normalize_adjacency(a: Tensor<2>) -> Tensor<2> {
    let d = a
        .clone()
        .sum_dim(0)
        .add_scalar(DEGREE_EPSILON)
        .powf_scalar(-0.5); // [1, N]
    d.clone().transpose() * a * d
}

/// [`normalize_adjacency`] for a batch of matrices (the gPool variant, whose adjacency depends on
/// the sample).
///
/// # Shapes
/// - `a`: `[B, N, N]` → `[B, N, N]`
pub fn normalize_adjacency_batch(a: Tensor<3>) -> Tensor<3> {
    let d = a
        .clone()
        .sum_dim(1)
        .add_scalar(DEGREE_EPSILON)
        .powf_scalar(-0.5); // [B, 1, N]
    d.clone().swap_dims(1, 2) * a * d
}

/// Configuration of a [`GraphConv`].
#[derive(Config, Debug)]
pub struct GraphConvConfig {
    /// Features per node in.
    pub in_features: usize,
    /// Features per node out.
    pub out_features: usize,
    /// ReLU after the linear map (`false` on a network's output layer).
    #[config(default = true)]
    pub activation: bool,
}

impl GraphConvConfig {
    /// A layer with PyTorch's default `nn.Linear` initialisation.
    pub fn init(&self, device: &Device) -> GraphConv {
        GraphConv {
            fc: LinearConfig::new(self.in_features, self.out_features).init(device),
            activation: self.activation,
        }
    }
}

/// One adaptive graph convolution (official `GraphConv`). The adjacency is not owned by the
/// layer: the network holds one parameter per graph level and passes it in, so encoder and
/// decoder can share it.
#[derive(Module, Debug)]
pub struct GraphConv {
    /// The weights `W`, `b` (PyTorch key `fc`).
    pub fc: Linear,
    /// Whether ReLU follows.
    #[module(skip)]
    pub activation: bool,
}

impl GraphConv {
    /// The convolution as a [`GraphLayer::GraphConv`] over `normalized` (`[N, N]`, the
    /// [`normalize_adjacency`] of the level's parameter).
    pub fn layer(&self, normalized: Tensor<2>) -> GraphLayer {
        let nodes = normalized.dims()[0];
        GraphLayer::GraphConv {
            laplacian: values(normalized),
            nodes,
            fc: DenseLayer::from_linear(&self.fc),
            relu: self.activation,
        }
    }
}

impl GraphConv {
    /// Convolve with the raw adjacency `a` (normalised here).
    ///
    /// # Shapes
    /// - `x`: `[B, N, in_features]`, `a`: `[N, N]` → `[B, N, out_features]`
    pub fn forward(&self, x: Tensor<3>, a: Tensor<2>) -> Tensor<3> {
        self.forward_normalized(x, normalize_adjacency(a))
    }

    /// Convolve with an already normalised adjacency `l` (see [`normalize_adjacency`]); lets a
    /// network normalise each level's matrix once per forward pass.
    ///
    /// # Shapes
    /// - `x`: `[B, N, in_features]`, `l`: `[N, N]` → `[B, N, out_features]`
    pub fn forward_normalized(&self, x: Tensor<3>, l: Tensor<2>) -> Tensor<3> {
        let [b, n, f] = x.dims();
        // L X for every sample at once: (L [N,N]) · (X as [N, B·F]) is one GEMM.
        let xs = x.swap_dims(0, 1).reshape([n, b * f]);
        let lx = l.matmul(xs).reshape([n, b, f]).swap_dims(0, 1);
        self.activate(self.fc.forward(lx))
    }

    /// [`forward_normalized`](Self::forward_normalized) when every node's input ends with the
    /// same `shared` features (HOPE-Net's GraphNet: each keypoint's (x, y), then the image
    /// feature): with `s = L·1`, `L [P, 1 shareᵀ] W = (L P) W_P + s (shareᵀ W_shared)`, so the
    /// shared part is multiplied once per sample instead of once per node (HOPE-Net-ResNet10's
    /// first layer: 512 of its 514 inputs), and the repeated input is never built. The same
    /// parameters and the same result as on the concatenated input, up to rounding.
    ///
    /// # Shapes
    /// - `own`: `[B, N, p]`, `shared`: `[B, in_features − p]`, `l`: `[N, N]` →
    ///   `[B, N, out_features]`
    pub fn forward_shared(&self, own: Tensor<3>, shared: Tensor<2>, l: Tensor<2>) -> Tensor<3> {
        let [b, n, p] = own.dims();
        let [_, f] = shared.dims();
        let w = self.fc.weight.val();
        let out = w.dims()[1];
        let (w_own, w_shared) = (w.clone().slice([0..p, 0..out]), w.slice([p..p + f, 0..out]));
        // L P for every sample at once, as in `forward_normalized`.
        let lp = l
            .clone()
            .matmul(own.swap_dims(0, 1).reshape([n, b * p]))
            .reshape([n, b, p])
            .swap_dims(0, 1);
        let y = lp.reshape([b * n, p]).matmul(w_own).reshape([b, n, out]);
        let s = l.sum_dim(1).reshape([1, n, 1]);
        let y = y + s * shared.matmul(w_shared).reshape([b, 1, out]);
        let y = match &self.fc.bias {
            Some(bias) => y + bias.val().reshape([1, 1, out]),
            None => y,
        };
        self.activate(y)
    }

    /// [`forward_normalized`](Self::forward_normalized) on node-major activations, the layout
    /// [`GraphUNet`](crate::graph_unet::GraphUNet) keeps between its layers: `L X` and the
    /// Linear are then one GEMM each, with no transposed copy.
    ///
    /// # Shapes
    /// - `h`: `[N, B, in_features]`, `l`: `[N, N]` → `[N, B, out_features]`
    pub fn forward_node_major(&self, h: Tensor<3>, l: Tensor<2>) -> Tensor<3> {
        let [n, b, f] = h.dims();
        let lh = l.matmul(h.reshape([n, b * f])).reshape([n * b, f]);
        let y = self.fc.forward(lh);
        let out = y.dims()[1];
        let y = y.reshape([n, b, out]);
        self.activate(y)
    }

    /// Convolve with a batch of normalised adjacencies.
    ///
    /// # Shapes
    /// - `x`: `[B, N, in_features]`, `l`: `[B, N, N]` → `[B, N, out_features]`
    pub fn forward_batched(&self, x: Tensor<3>, l: Tensor<3>) -> Tensor<3> {
        self.activate(self.fc.forward(l.matmul(x)))
    }

    fn activate(&self, y: Tensor<3>) -> Tensor<3> {
        if self.activation {
            relu(y)
        } else {
            y
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation_uses_column_sums() {
        let dev = Device::flex();
        // Column sums 1 and 3, row sums 2 and 2.
        let a = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 1.0, 0.0, 2.0], [2, 2]), &dev);
        let l = normalize_adjacency(a.clone())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let d = [(1.0f64 + 1e-5).powf(-0.5), (3.0f64 + 1e-5).powf(-0.5)];
        let expect = [d[0] * d[0], d[0] * d[1], 0.0, 2.0 * d[1] * d[1]];
        for (got, want) in l.iter().zip(expect) {
            assert!((*got as f64 - want).abs() < 1e-6, "{l:?} vs {expect:?}");
        }
        let lb = normalize_adjacency_batch(a.unsqueeze::<3>())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!(l, lb);
    }

    /// The shared-feature form gives the output and the gradients of the layer on the
    /// concatenated input.
    #[test]
    fn shared_features_equal_the_concatenated_input() {
        let dev = Device::flex().autodiff();
        dev.seed(5);
        let (b, n, p, f) = (3, 7, 2, 9);
        let conv = GraphConvConfig::new(p + f, 4).init(&dev);
        let own = Tensor::<3>::random([b, n, p], burn::tensor::Distribution::Default, &dev);
        let shared = Tensor::<2>::random([b, f], burn::tensor::Distribution::Default, &dev);
        // Not symmetric, rows of different sums.
        let a = Tensor::<2>::random([n, n], burn::tensor::Distribution::Default, &dev);
        let l = normalize_adjacency(a);
        let repeated = shared.clone().reshape([b, 1, f]).repeat_dim(1, n);
        let x = Tensor::cat(vec![own.clone(), repeated], 2);
        let reference = conv.forward_normalized(x, l.clone());
        let y = conv.forward_shared(own, shared, l);
        let err = |a: Tensor<3>, b: Tensor<3>| {
            let scale = b.clone().abs().max().into_scalar::<f32>();
            (a - b).abs().max().into_scalar::<f32>() / scale
        };
        assert!(err(y.clone(), reference.clone()) < 1e-5);
        let (g, g_ref) = (y.sum().backward(), reference.sum().backward());
        let dw = conv.fc.weight.val().grad(&g).expect("a weight gradient");
        let dw_ref = conv
            .fc
            .weight
            .val()
            .grad(&g_ref)
            .expect("a weight gradient");
        let scale = dw_ref.clone().abs().max().into_scalar::<f32>();
        let e = (dw - dw_ref).abs().max().into_scalar::<f32>() / scale;
        assert!(e < 1e-5, "weight gradient: {e}");
    }

    #[test]
    fn shared_gemm_equals_batched_matmul() {
        let dev = Device::flex();
        dev.seed(7);
        let conv = GraphConvConfig::new(3, 5).init(&dev);
        let x = Tensor::<3>::random([4, 6, 3], burn::tensor::Distribution::Default, &dev);
        let a = Tensor::<2>::random([6, 6], burn::tensor::Distribution::Default, &dev);
        let l = normalize_adjacency(a);
        let y1 = conv.forward_normalized(x.clone(), l.clone());
        let y2 = conv.forward_batched(x, l.unsqueeze::<3>().repeat_dim(0, 4));
        assert_eq!(y1.dims(), [4, 6, 5]);
        let diff = (y1 - y2).abs().max().into_scalar::<f32>();
        assert!(diff < 1e-5, "{diff}");
    }
}
