//! The three-part loss `α·L_init2D + β·L_2D + λ·L_3D`, each term an MSE (PyTorch's
//! `nn.MSELoss()`: the mean over every coordinate of the batch).

use hope_model::burn::nn::loss::{MseLoss, Reduction};
use hope_model::burn::prelude::*;
use hope_model::hopenet::HopeNetOutput;

use crate::config::LossWeights;

/// The terms a stage produces (`None` for those it does not).
#[derive(Debug, Clone, Default)]
pub struct Terms {
    /// MSE of the encoder's initial 2D, px².
    pub init2d: Option<Tensor<1>>,
    /// MSE of GraphNet's refined 2D, px².
    pub refined2d: Option<Tensor<1>>,
    /// MSE of the 3D output, label units².
    pub points3d: Option<Tensor<1>>,
}

/// The values of a step's terms.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TermValues {
    /// The weighted total.
    pub total: f32,
    /// See [`Terms::init2d`].
    pub init2d: Option<f32>,
    /// See [`Terms::refined2d`].
    pub refined2d: Option<f32>,
    /// See [`Terms::points3d`].
    pub points3d: Option<f32>,
}

impl TermValues {
    /// The first non-finite value, with its name.
    pub fn non_finite(&self) -> Option<(&'static str, f32)> {
        [
            ("initial 2D", self.init2d),
            ("refined 2D", self.refined2d),
            ("3D", self.points3d),
            ("weighted total", Some(self.total)),
        ]
        .into_iter()
        .find_map(|(name, v)| v.filter(|v| !v.is_finite()).map(|v| (name, v)))
    }
}

/// `MSE(pred, target)` over every coordinate.
pub fn mse(pred: Tensor<3>, target: Tensor<3>) -> Tensor<1> {
    MseLoss::new().forward(pred, target, Reduction::Mean)
}

impl Terms {
    /// All three terms of HOPE-Net's output against the ground truth (the end-to-end stage).
    ///
    /// # Shapes
    /// - `gt2d`: `[B, 29, 2]`, `gt3d`: `[B, 29, 3]`, as `out`'s outputs
    pub fn end_to_end(out: HopeNetOutput, gt2d: Tensor<3>, gt3d: Tensor<3>) -> Self {
        Self {
            init2d: Some(mse(out.points2d_init, gt2d.clone())),
            refined2d: Some(mse(out.points2d, gt2d)),
            points3d: Some(mse(out.points3d, gt3d)),
        }
    }

    /// The weighted sum of the terms present, and every value.
    pub fn weighted(&self, w: &LossWeights) -> (Tensor<1>, TermValues) {
        let parts = [
            (&self.init2d, w.init2d),
            (&self.refined2d, w.refined2d),
            (&self.points3d, w.points3d),
        ];
        let total = parts
            .iter()
            .filter_map(|(t, weight)| t.as_ref().map(|t| t.clone().mul_scalar(*weight)))
            .reduce(|a, b| a + b)
            .expect("a stage produces at least one loss term");
        let value = |t: &Option<Tensor<1>>| t.as_ref().map(|t| t.clone().into_scalar::<f32>());
        let values = TermValues {
            total: total.clone().into_scalar::<f32>(),
            init2d: value(&self.init2d),
            refined2d: value(&self.refined2d),
            points3d: value(&self.points3d),
        };
        (total, values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weighted_sum_of_present_terms() {
        let dev = Device::flex();
        let t = |v: f32| Tensor::<1>::from_data(TensorData::new(vec![v], [1]), &dev);
        let terms = Terms {
            init2d: Some(t(100.0)),
            refined2d: None,
            points3d: Some(t(2.0)),
        };
        let (total, values) = terms.weighted(&LossWeights::new(0.01, 0.01, 1.0));
        assert!((total.into_scalar::<f32>() - 3.0).abs() < 1e-6);
        assert_eq!(values.refined2d, None);
        assert_eq!(values.non_finite(), None);
        let nan = TermValues {
            points3d: Some(f32::NAN),
            ..values
        };
        assert_eq!(nan.non_finite().map(|x| x.0), Some("3D"));
        let p = Tensor::<3>::zeros([1, 2, 2], &dev);
        let q = Tensor::<3>::ones([1, 2, 2], &dev).mul_scalar(3.0);
        assert_eq!(mse(p, q).into_scalar::<f32>(), 9.0);
    }
}
