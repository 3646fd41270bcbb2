//! Dense layers, graph propagation and node maps as loops over flat `f32` arrays: the graph
//! networks of HOPE-Net (~99 kFLOP per sample, where a tensor framework spends far more time
//! dispatching its ~200 small operations than computing them) one sample at a time.

/// `y = x W + b` over rows of `x`, `W` stored `[input, output]` row-major (Burn's `Linear`
/// layout).
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    /// `[input, output]`.
    pub w: Vec<f32>,
    /// `[output]`.
    pub b: Vec<f32>,
    /// Input width.
    pub input: usize,
    /// Output width.
    pub output: usize,
}

impl Dense {
    /// A layer of `w` (`[input, output]`) and `b` (`[output]`; `None`: zero).
    ///
    /// # Panics
    /// If a length does not match.
    pub fn new(w: Vec<f32>, b: Option<Vec<f32>>, [input, output]: [usize; 2]) -> Self {
        assert_eq!(w.len(), input * output, "an [{input}, {output}] weight");
        let b = b.unwrap_or_else(|| vec![0.0; output]);
        assert_eq!(b.len(), output, "a bias per output");
        Self {
            w,
            b,
            input,
            output,
        }
    }

    /// `relu?(x W + b)` for `rows` rows of `x` (`[rows, input]`) → `[rows, output]`.
    pub fn apply(&self, x: &[f32], rows: usize, relu: bool) -> Vec<f32> {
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

/// A graph convolution `relu?((L X) W + b)` with its level's normalised adjacency `L` given at
/// each call.
#[derive(Debug, Clone, PartialEq)]
pub struct GraphConvLayer {
    /// `W` and `b`.
    pub fc: Dense,
    /// Whether a ReLU follows.
    pub relu: bool,
}

impl GraphConvLayer {
    /// `relu?((L X) W + b)` for one sample: `l` is `[n, n]`, `x` `[n, input]`.
    pub fn apply(&self, l: &[f32], n: usize, x: &[f32]) -> Vec<f32> {
        self.fc.apply(&propagate(l, n, x), n, self.relu)
    }
}

/// `L X` for an `n×n` matrix `l` and `x`: `[n, f]` (`f = x.len() / n`), both row-major.
pub fn propagate(l: &[f32], n: usize, x: &[f32]) -> Vec<f32> {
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

/// Pooling or unpooling over nodes: `Y[o, :] = Σ_i W[i, o] X[i, :] + b[o]`, `W` `[nodes in,
/// nodes out]`.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeMap(pub Dense);

impl NodeMap {
    /// `x` (`[nodes in, features]`) → `[nodes out, features]`.
    pub fn apply(&self, x: &[f32], features: usize) -> Vec<f32> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_layers_propagation_and_node_maps_compute_their_formulas() {
        // x = [[1, 2], [3, -4]], W = [[1, 0, 2], [0, 1, -1]], b = [0.5, 0, 0].
        let d = Dense::new(
            vec![1., 0., 2., 0., 1., -1.],
            Some(vec![0.5, 0., 0.]),
            [2, 3],
        );
        let x = [1., 2., 3., -4.];
        assert_eq!(d.apply(&x, 2, false), vec![1.5, 2., 0., 3.5, -4., 10.]);
        assert_eq!(d.apply(&x, 2, true), vec![1.5, 2., 0., 3.5, 0., 10.]);
        // L = [[0, 1], [1, 1]]: L x = [[3, -4], [4, -2]].
        assert_eq!(propagate(&[0., 1., 1., 1.], 2, &x), vec![3., -4., 4., -2.]);
        let g = GraphConvLayer {
            fc: d.clone(),
            relu: false,
        };
        assert_eq!(
            g.apply(&[0., 1., 1., 1.], 2, &x),
            d.apply(&[3., -4., 4., -2.], 2, false)
        );
        // Two nodes to one: y = 2·x0 − x1 + 1.
        let pool = NodeMap(Dense::new(vec![2., -1.], Some(vec![1.]), [2, 1]));
        assert_eq!(pool.apply(&x, 2), vec![0., 9.]);
    }
}
