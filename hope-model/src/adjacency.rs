//! Initial values of the learned adjacency matrices (Table 3 of the paper).

use burn::prelude::*;
use burn::tensor::Distribution;

/// Number of graph nodes: 21 hand joints followed by 8 object-box corners (HOPE order).
pub const NUM_NODES: usize = 29;

/// Number of hand joints (nodes `0..21`); the box corners are nodes `21..29`.
pub const NUM_HAND_JOINTS: usize = 21;

/// Hand kinematic tree in HOPE joint order, `[parent, child]`, wrist = 0.
///
/// Equal to `hope_geom::skeleton::HAND_BONES` (checked by the workspace tidy tests; this crate
/// does not depend on hope-geom).
pub const HAND_EDGES: [[usize; 2]; 20] = [
    [0, 1],
    [1, 2],
    [2, 3],
    [3, 4],
    [0, 5],
    [5, 6],
    [6, 7],
    [7, 8],
    [0, 9],
    [9, 10],
    [10, 11],
    [11, 12],
    [0, 13],
    [13, 14],
    [14, 15],
    [15, 16],
    [0, 17],
    [17, 18],
    [18, 19],
    [19, 20],
];

/// The 12 edges of the object box over corners `0..8` in the binary corner order (corner `i` has
/// sign bits `(i>>2, i>>1, i) & 1` on its three axes): HO-3D's order and `hope_geom`'s
/// `BOX_EDGES_BINARY`. Add [`NUM_HAND_JOINTS`] to get node indices.
pub const BOX_EDGES: [[usize; 2]; 12] = [
    [0, 1],
    [1, 3],
    [3, 2],
    [2, 0],
    [4, 5],
    [5, 7],
    [7, 6],
    [6, 4],
    [0, 4],
    [1, 5],
    [2, 6],
    [3, 7],
];

/// How an adjacency parameter `A` (N×N) starts (the paper's Table 3; identity is the default and
/// what the official code does).
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum AdjacencyInit {
    /// `I`: every node connected to itself only (the official initialisation).
    Identity,
    /// `0`: the empty graph without self-loops.
    Zeros,
    /// `1`: the complete graph.
    Ones,
    /// Independent `U(0, 1)` weights (the device's random generator; seed it with
    /// `Device::seed`).
    Random,
    /// The hand kinematic tree plus the 12 box edges, symmetric, 0/1, no self-loops. Only the
    /// 29-node graph has a skeleton; the pooled levels of the Graph U-Net (15, 7, 4, 2, 1 nodes)
    /// start from the identity under this choice.
    Skeleton,
}

impl AdjacencyInit {
    /// The initial `n`×`n` matrix.
    pub fn init(&self, n: usize, device: &Device) -> Tensor<2> {
        match self {
            Self::Identity => Tensor::eye(n, device),
            Self::Zeros => Tensor::zeros([n, n], device),
            Self::Ones => Tensor::ones([n, n], device),
            Self::Random => Tensor::random([n, n], Distribution::Uniform(0.0, 1.0), device),
            Self::Skeleton if n == NUM_NODES => {
                Tensor::from_data(TensorData::new(skeleton_matrix(), [n, n]), device)
            }
            Self::Skeleton => Tensor::eye(n, device),
        }
    }
}

/// The 29×29 skeleton adjacency, row-major: 1 on each hand bone and box edge (both directions).
pub fn skeleton_matrix() -> Vec<f32> {
    let mut a = vec![0.0f32; NUM_NODES * NUM_NODES];
    let box_edges = BOX_EDGES.map(|[i, j]| [i + NUM_HAND_JOINTS, j + NUM_HAND_JOINTS]);
    for [i, j] in HAND_EDGES.into_iter().chain(box_edges) {
        a[i * NUM_NODES + j] = 1.0;
        a[j * NUM_NODES + i] = 1.0;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skeleton_is_symmetric_connected_and_loop_free() {
        let a = skeleton_matrix();
        let n = NUM_NODES;
        for i in 0..n {
            assert_eq!(a[i * n + i], 0.0);
            for j in 0..n {
                assert_eq!(a[i * n + j], a[j * n + i]);
            }
        }
        // 20 hand bones + 12 box edges, counted in both directions.
        assert_eq!(a.iter().filter(|&&v| v == 1.0).count(), 2 * 32);
        // Every box corner has exactly three neighbours.
        for c in NUM_HAND_JOINTS..n {
            assert_eq!(a[c * n..(c + 1) * n].iter().sum::<f32>(), 3.0, "corner {c}");
        }
    }

    #[test]
    fn inits_have_the_documented_values() {
        let dev = Device::flex();
        let sum = |t: Tensor<2>| t.sum().into_scalar::<f32>();
        assert_eq!(sum(AdjacencyInit::Identity.init(29, &dev)), 29.0);
        assert_eq!(sum(AdjacencyInit::Zeros.init(7, &dev)), 0.0);
        assert_eq!(sum(AdjacencyInit::Ones.init(4, &dev)), 16.0);
        assert_eq!(sum(AdjacencyInit::Skeleton.init(29, &dev)), 64.0);
        assert_eq!(sum(AdjacencyInit::Skeleton.init(15, &dev)), 15.0);
        let r = AdjacencyInit::Random.init(15, &dev).into_data();
        let r = r.try_to_vec::<f32>().unwrap();
        assert!(r.iter().all(|v| (0.0..1.0).contains(v)));
        assert!(r.iter().any(|&v| v != r[0]));
    }
}
