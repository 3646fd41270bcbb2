//! Label normalisation: the network learns `(p − mean) / scale` instead of raw pixels and
//! millimetres, one mean per axis and one scale per kind (2D, 3D), so distances just scale and
//! every loss term starts near 1.
//!
//! The official code regresses raw 1920×1080 pixels and millimetres (none of this); with Adam's
//! ~lr-sized steps a bias then needs thousands of steps to reach a pixel value of ~900, which is
//! why it trains for thousands of epochs. A short run (the demo, a quick experiment) learns
//! in minutes with normalised labels. The statistics come from the training split and are part
//! of the [`TrainingConfig`](crate::TrainingConfig), so a checkpoint carries them and
//! [`Runner`](crate::predict::Runner) maps its outputs back to pixels and millimetres.

use hope_model::burn::prelude::*;

/// The affine map from labels to what the network learns.
#[derive(Config, Debug, PartialEq)]
pub struct Normalization {
    /// Mean of u and of v over the training split (px).
    pub mean2d: [f64; 2],
    /// Root mean square deviation of the 2D coordinates from `mean2d` (px).
    pub scale2d: f64,
    /// Mean of x, y, z (label units).
    pub mean3d: [f64; 3],
    /// Root mean square deviation of the 3D coordinates from `mean3d` (label units).
    pub scale3d: f64,
}

fn fit_axes<const D: usize>(values: &[f32]) -> ([f64; D], f64) {
    let n = (values.len() / D).max(1) as f64;
    let mut mean = [0.0; D];
    for p in values.chunks_exact(D) {
        for k in 0..D {
            mean[k] += f64::from(p[k]) / n;
        }
    }
    let mut sq = 0.0;
    for p in values.chunks_exact(D) {
        for k in 0..D {
            sq += (f64::from(p[k]) - mean[k]).powi(2);
        }
    }
    let scale = (sq / (n * D as f64)).sqrt();
    (mean, if scale > 0.0 { scale } else { 1.0 })
}

impl Normalization {
    /// The statistics of a split's labels: its 2D points (`… × 2`, px) and 3D points
    /// (`… × 3`, label units). [`Normalization::fit_dir`] fits a HOPE `.npy` folder's training
    /// split.
    pub fn fit(points2d: &[f32], points3d: &[f32]) -> Self {
        let (mean2d, scale2d) = fit_axes::<2>(points2d);
        let (mean3d, scale3d) = fit_axes::<3>(points3d);
        Normalization {
            mean2d,
            scale2d,
            mean3d,
            scale3d,
        }
    }

    fn forward<const D: usize>(values: &mut [f32], mean: [f64; D], scale: f64) {
        for p in values.chunks_exact_mut(D) {
            for k in 0..D {
                p[k] = ((f64::from(p[k]) - mean[k]) / scale) as f32;
            }
        }
    }

    fn inverse<const D: usize>(values: &mut [f32], mean: [f64; D], scale: f64) {
        for p in values.chunks_exact_mut(D) {
            for k in 0..D {
                p[k] = (f64::from(p[k]) * scale + mean[k]) as f32;
            }
        }
    }

    /// Pixels → network units, in place (`… × 2`).
    pub fn normalize2d(&self, values: &mut [f32]) {
        Self::forward(values, self.mean2d, self.scale2d);
    }

    /// Label units → network units, in place (`… × 3`).
    pub fn normalize3d(&self, values: &mut [f32]) {
        Self::forward(values, self.mean3d, self.scale3d);
    }

    /// Network units → pixels, in place.
    pub fn denormalize2d(&self, values: &mut [f32]) {
        Self::inverse(values, self.mean2d, self.scale2d);
    }

    /// Network units → label units, in place.
    pub fn denormalize3d(&self, values: &mut [f32]) {
        Self::inverse(values, self.mean3d, self.scale3d);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fitted_labels_have_zero_mean_unit_scale_and_map_back() {
        let points2d: Vec<f32> = (0..29 * 2 * 3)
            .map(|i| (i * 37 % 101) as f32 * 9.0)
            .collect();
        let points3d: Vec<f32> = (0..29 * 3 * 3)
            .map(|i| 300.0 + (i * 13 % 47) as f32)
            .collect();
        let (mut p2, mut p3) = (points2d.clone(), points3d.clone());
        let n = Normalization::fit(&p2, &p3);
        n.normalize2d(&mut p2);
        n.normalize3d(&mut p3);
        let refit = Normalization::fit(&p2, &p3);
        for m in refit.mean2d.iter().chain(&refit.mean3d) {
            assert!(m.abs() < 1e-5, "{m}");
        }
        assert!((refit.scale2d - 1.0).abs() < 1e-5 && (refit.scale3d - 1.0).abs() < 1e-5);
        n.denormalize2d(&mut p2);
        n.denormalize3d(&mut p3);
        for (a, b) in p2.iter().zip(&points2d) {
            assert!((a - b).abs() < 1e-3);
        }
        for (a, b) in p3.iter().zip(&points3d) {
            assert!((a - b).abs() < 1e-3);
        }
    }
}
