//! Validation during training: 2D EPE in pixels and 3D MPJPE in millimetres, through hope-eval.

use hope_eval::Keypoints;
use hope_model::burn::prelude::*;
use hope_model::checkpoint::Model;

use hope_model::adjacency::NUM_NODES;

use crate::batcher::{images_tensor, values, SplitData};
use crate::eval::mean_error;
use crate::stage::Stage;
use crate::Result;

/// Frames per validation forward pass.
pub const VAL_BATCH: usize = 32;

/// What a validation pass measured (`None`: the stage does not produce it).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Validation {
    /// EPE of the encoder's initial 2D, px.
    pub init2d_px: Option<f64>,
    /// EPE of the refined 2D, px.
    pub refined2d_px: Option<f64>,
    /// MPJPE of the 3D output, mm.
    pub mpjpe_mm: Option<f64>,
    /// Whether the MPJPE is the model's own input path (images for HOPE-Net, ground-truth 2D
    /// for a lifter); `best.bpk` compares MPJPEs of one path only.
    pub full_path: bool,
}

/// Mean error of `pred` against `gt` (`N × 29 × dim`, the split's units) times `scale`
/// (distances are homogeneous, so this is the error in the scaled units).
fn epe(pred: Vec<f32>, gt: &[f32], dim: usize, scale: f64) -> Result<f64> {
    let n = gt.len() / (NUM_NODES * dim);
    let gt = Keypoints::new(
        gt.iter().map(|&v| f64::from(v)).collect(),
        [n, NUM_NODES, dim],
    )?;
    Ok(mean_error(&pred, &gt)? * scale)
}

/// Validates `model` (evaluation mode: BatchNorm on running statistics, no autodiff) on `split`
/// as `stage` trains it: the encoder stage measures the initial 2D; the Graph U-Net stage lifts
/// ground-truth 2D; the others run the cascade from the images. Distances in the split's units
/// are multiplied by `px_per_unit` (2D) and `mm_per_unit` (3D).
pub fn validate(
    model: &Model,
    split: &SplitData,
    stage: Stage,
    image_size: usize,
    px_per_unit: f64,
    mm_per_unit: f64,
) -> Result<Validation> {
    let model = model.clone().valid();
    let rows: Vec<usize> = (0..split.frames).collect();
    let mut init2d = Vec::new();
    let mut refined2d = Vec::new();
    let mut points3d = Vec::new();
    for chunk in rows.chunks(VAL_BATCH) {
        match (&model, stage) {
            (Model::Lifter(m), _) => {
                let device = m.devices()[0].clone();
                points3d.extend(values(m.forward(split.tensor(chunk, 2, &device).inner())));
            }
            (Model::HopeNet(m), Stage::GraphUNet) => {
                let device = m.graphunet.devices()[0].clone();
                points3d.extend(values(
                    m.graphunet.forward(split.tensor(chunk, 2, &device).inner()),
                ));
            }
            (Model::HopeNet(m), _) => {
                let device = m.resnet.devices()[0].clone();
                let pixels = split
                    .images
                    .as_ref()
                    .expect("a stage with images loads them")
                    .batch(chunk)?;
                let images = images_tensor(pixels, image_size, &device).inner();
                if stage == Stage::Encoder {
                    init2d.extend(values(m.resnet.forward(images).0));
                } else {
                    let out = m.forward(images);
                    init2d.extend(values(out.points2d_init));
                    refined2d.extend(values(out.points2d));
                    points3d.extend(values(out.points3d));
                }
            }
        }
    }
    let measure = |pred: Vec<f32>, gt: &[f32], dim: usize, scale: f64| -> Result<Option<f64>> {
        if pred.is_empty() {
            Ok(None)
        } else {
            epe(pred, gt, dim, scale).map(Some)
        }
    };
    Ok(Validation {
        init2d_px: measure(init2d, &split.points2d, 2, px_per_unit)?,
        refined2d_px: measure(refined2d, &split.points2d, 2, px_per_unit)?,
        mpjpe_mm: measure(points3d, &split.points3d, 3, mm_per_unit)?,
        full_path: matches!(model, Model::Lifter(_))
            || matches!(stage, Stage::GraphNet | Stage::EndToEnd),
    })
}
