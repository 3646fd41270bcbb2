//! `[N, K, D]` keypoint arrays and `[N, K]` visibility masks.

use crate::error::{EvalError, Result};

/// `N` poses of `K` keypoints in `D` dimensions (2 for pixels, 3 for camera coordinates),
/// row-major: value `(i, j, c)` is at `data[(i·K + j)·D + c]`. Units are the caller's (px, mm, m).
#[derive(Debug, Clone, PartialEq)]
pub struct Keypoints {
    data: Vec<f64>,
    shape: [usize; 3],
}

impl Keypoints {
    /// Wraps row-major data of the given shape; every value must be finite.
    pub fn new(data: Vec<f64>, shape: [usize; 3]) -> Result<Self> {
        KeypointsView::new(&data, shape)?;
        Ok(Self { data, shape })
    }

    /// A borrowed view of the same values.
    pub fn view(&self) -> KeypointsView<'_> {
        KeypointsView {
            data: &self.data,
            shape: self.shape,
        }
    }

    /// From poses of 3D points.
    pub fn from_poses3(poses: &[Vec<[f64; 3]>]) -> Result<Self> {
        let k = poses.first().map_or(0, Vec::len);
        if let Some((i, p)) = poses.iter().enumerate().find(|(_, p)| p.len() != k) {
            return Err(EvalError::Shape(format!(
                "pose {i} has {} keypoints, pose 0 has {k}",
                p.len()
            )));
        }
        Self::new(
            poses.iter().flatten().flatten().copied().collect(),
            [poses.len(), k, 3],
        )
    }

    /// `[N, K, D]`.
    pub fn shape(&self) -> [usize; 3] {
        self.shape
    }

    /// Number of poses `N`.
    pub fn n(&self) -> usize {
        self.view().n()
    }

    /// Keypoints per pose `K`.
    pub fn k(&self) -> usize {
        self.view().k()
    }

    /// Dimension `D`.
    pub fn d(&self) -> usize {
        self.view().d()
    }

    /// All values, row-major.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// Pose `i` as `K·D` values.
    pub fn pose(&self, i: usize) -> &[f64] {
        self.view().pose(i)
    }

    /// Keypoint `j` of pose `i`.
    pub fn point(&self, i: usize, j: usize) -> &[f64] {
        let d = self.d();
        let start = (i * self.k() + j) * d;
        &self.data[start..start + d]
    }

    /// Every value multiplied by `factor` (e.g. 1000 for metres → mm).
    pub fn scaled(&self, factor: f64) -> Keypoints {
        Keypoints {
            data: self.data.iter().map(|v| v * factor).collect(),
            shape: self.shape,
        }
    }

    /// Keypoints reordered per pose: `out[j] = self[index[j]]` (e.g. HO-3D native → HOPE order).
    pub fn reordered(&self, index: &[usize]) -> Result<Keypoints> {
        if let Some(&bad) = index.iter().find(|&&j| j >= self.k()) {
            return Err(EvalError::Shape(format!(
                "index {bad} with {} keypoints",
                self.k()
            )));
        }
        let mut data = Vec::with_capacity(self.n() * index.len() * self.d());
        for i in 0..self.n() {
            for &j in index {
                data.extend_from_slice(self.point(i, j));
            }
        }
        Ok(Keypoints {
            data,
            shape: [self.n(), index.len(), self.d()],
        })
    }

    /// Checks that `other` has the same shape.
    pub fn check_same_shape(&self, other: &Keypoints) -> Result<()> {
        self.view().check_same_shape(&other.view())
    }
}

/// [`Keypoints`] borrowed: the same row-major `[N, K, D]` values, checked the same way, in memory
/// the caller owns (e.g. a numpy array). Every function that measures keypoints takes
/// `impl Into<KeypointsView>`, so a `&Keypoints` or a view both work, and a view is never copied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeypointsView<'a> {
    data: &'a [f64],
    shape: [usize; 3],
}

impl<'a> KeypointsView<'a> {
    /// Wraps row-major data of the given shape; every value must be finite.
    pub fn new(data: &'a [f64], shape: [usize; 3]) -> Result<Self> {
        let [n, k, d] = shape;
        if data.len() != n * k * d {
            return Err(EvalError::Shape(format!(
                "{} values cannot have shape [{n}, {k}, {d}]",
                data.len()
            )));
        }
        if d == 0 || k == 0 {
            return Err(EvalError::Shape(format!(
                "shape [{n}, {k}, {d}] has no coordinates"
            )));
        }
        // A branch-free pass first (it vectorises); the index only when something is wrong.
        if !data.iter().fold(true, |ok, v| ok & v.is_finite()) {
            let (index, &value) = data
                .iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite())
                .expect("a non-finite value");
            return Err(EvalError::NonFinite {
                what: "keypoints",
                index,
                value,
            });
        }
        Ok(Self { data, shape })
    }

    /// `[N, K, D]`.
    pub fn shape(&self) -> [usize; 3] {
        self.shape
    }

    /// Number of poses `N`.
    pub fn n(&self) -> usize {
        self.shape[0]
    }

    /// Keypoints per pose `K`.
    pub fn k(&self) -> usize {
        self.shape[1]
    }

    /// Dimension `D`.
    pub fn d(&self) -> usize {
        self.shape[2]
    }

    /// All values, row-major.
    pub fn as_slice(&self) -> &'a [f64] {
        self.data
    }

    /// Pose `i` as `K·D` values.
    pub fn pose(&self, i: usize) -> &'a [f64] {
        let len = self.k() * self.d();
        &self.data[i * len..(i + 1) * len]
    }

    /// The values copied into an owned [`Keypoints`].
    pub fn to_keypoints(&self) -> Keypoints {
        Keypoints {
            data: self.data.to_vec(),
            shape: self.shape,
        }
    }

    /// Checks that `other` has the same shape.
    pub fn check_same_shape(&self, other: &KeypointsView<'_>) -> Result<()> {
        if self.shape != other.shape {
            return Err(EvalError::Shape(format!(
                "prediction {:?} vs ground truth {:?}",
                self.shape, other.shape
            )));
        }
        Ok(())
    }
}

impl<'a> From<&'a Keypoints> for KeypointsView<'a> {
    fn from(kp: &'a Keypoints) -> Self {
        kp.view()
    }
}

/// Which keypoints count, per pose: `[N, K]` booleans.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    data: Vec<bool>,
    shape: [usize; 2],
}

impl Mask {
    /// Wraps row-major data of shape `[N, K]`.
    pub fn new(data: Vec<bool>, shape: [usize; 2]) -> Result<Self> {
        if data.len() != shape[0] * shape[1] {
            return Err(EvalError::Shape(format!(
                "{} flags cannot have shape {shape:?}",
                data.len()
            )));
        }
        Ok(Self { data, shape })
    }

    /// Only the keypoints in `joints` count, in every pose — e.g. `&[0]` for HO-3D evaluation
    /// frames, whose ground truth is the wrist alone.
    pub fn only(n: usize, k: usize, joints: &[usize]) -> Self {
        let data = (0..n * k).map(|f| joints.contains(&(f % k))).collect();
        Self {
            data,
            shape: [n, k],
        }
    }

    /// `[N, K]`.
    pub fn shape(&self) -> [usize; 2] {
        self.shape
    }

    /// Whether keypoint `j` of pose `i` counts.
    pub fn get(&self, i: usize, j: usize) -> bool {
        self.data[i * self.shape[1] + j]
    }

    /// Pose `i`'s flags.
    pub fn pose(&self, i: usize) -> &[bool] {
        &self.data[i * self.shape[1]..(i + 1) * self.shape[1]]
    }

    pub(crate) fn check_fits(&self, kp: &KeypointsView<'_>) -> Result<()> {
        if self.shape != [kp.n(), kp.k()] {
            return Err(EvalError::Shape(format!(
                "mask {:?} vs keypoints [{}, {}]",
                self.shape,
                kp.n(),
                kp.k()
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_checks() {
        assert!(Keypoints::new(vec![0.0; 5], [1, 2, 3]).is_err());
        let err = Keypoints::new(vec![0.0, f64::NAN, 0.0], [1, 1, 3]).unwrap_err();
        assert!(err.to_string().contains("index 1"), "{err}");
        let a = Keypoints::new((0..12).map(f64::from).collect(), [2, 2, 3]).unwrap();
        assert_eq!(a.point(1, 0), &[6.0, 7.0, 8.0]);
        assert_eq!(a.reordered(&[1, 0]).unwrap().point(0, 0), &[3.0, 4.0, 5.0]);
        assert!(a.reordered(&[2]).is_err());
        let v = KeypointsView::new(a.as_slice(), [2, 2, 3]).unwrap();
        assert_eq!(v.pose(1), a.pose(1));
        assert_eq!(v.to_keypoints(), a);
        let e = KeypointsView::new(&[0.0, 1.0, f64::INFINITY], [1, 1, 3]).unwrap_err();
        assert!(e.to_string().contains("index 2"), "{e}");
        let m = Mask::only(2, 3, &[0]);
        assert!(m.get(1, 0) && !m.get(1, 2));
    }
}
