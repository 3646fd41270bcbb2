//! Evaluating a checkpoint on a HOPE `.npy` split: the report folder of hope-eval, plus the
//! paper's robustness experiment (the 2D → 3D network on ground-truth 2D with Gaussian noise).

use std::path::PathBuf;

use hope_data::HopeSplit;
use hope_eval::pcp::{pcp, PcpConfig};
use hope_eval::report::{method_json, write_report, MethodResult, ReportInfo};
use hope_eval::{align, evaluate, Alignment, JointOrder, Keypoints, PckRange};
use hope_model::checkpoint::ModelConfig;

use crate::batcher::{resolve_images, NODES};
use crate::device::DeviceKind;
use crate::predict::Runner;
use crate::rng::{Purpose, Stream};
use crate::{Result, TrainError};

/// What [`evaluate_checkpoint`] evaluates, and how.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// A PyTorch state_dict, a Burnpack model, or a hope-train checkpoint (`RUN/best.bpk`).
    pub checkpoint: PathBuf,
    /// The network a PyTorch checkpoint holds (Burnpack files carry their own).
    pub model: ModelConfig,
    /// The HOPE `.npy` folder.
    pub data: PathBuf,
    /// The split.
    pub split: String,
    /// The report folder.
    pub report: PathBuf,
    /// σ values (px) of the robustness experiment.
    pub noise: Vec<f64>,
    /// Seed of its noise.
    pub seed: u64,
    /// Alignment before scoring.
    pub align: Alignment,
    /// Millimetres per unit of the 3D labels (1 for FPHA, 1000 for HO-3D/ObMan).
    pub mm_per_unit: f64,
    /// What relative image paths are relative to.
    pub image_root: Option<PathBuf>,
    /// Image side the network runs at (default: the size a hope-train checkpoint was trained at,
    /// else 224).
    pub image_size: Option<u32>,
    /// Frames per forward pass.
    pub batch: usize,
    /// Where the network runs.
    pub device: DeviceKind,
}

/// EPE in pixels of a predicted `N×29×2` array against the ground truth.
fn epe_px(pred: &[f32], gt: &Keypoints) -> Result<f64> {
    let pred = Keypoints::new(pred.iter().map(|&v| f64::from(v)).collect(), gt.shape())?;
    Ok(hope_eval::distance::mpjpe(&pred, gt, None)?)
}

/// `points` plus N(0, σ²) per coordinate, from the stream of `(seed, σ)`.
pub fn add_noise(points: &[f64], sigma: f64, seed: u64) -> Vec<f64> {
    let mut s = Stream::new(seed, Purpose::Eval, &[sigma.to_bits()]);
    points.iter().map(|v| v + sigma * s.normal()).collect()
}

/// Evaluates, writes the report folder and returns the JSON summary (every method's metrics;
/// for HOPE-Net also the initial and refined 2D EPE in px).
pub fn evaluate_checkpoint(o: &EvalOptions) -> Result<serde_json::Value> {
    let split = HopeSplit::load(&o.data, &o.split)?;
    if split.is_empty() {
        return Err(TrainError::Config(format!(
            "{}: split '{}' has no frame",
            o.data.display(),
            o.split
        )));
    }
    if split.keypoints != NODES {
        return Err(TrainError::Config(format!(
            "{}: expected {NODES} keypoints per frame, got {}",
            o.data.display(),
            split.keypoints
        )));
    }
    let n = split.len();
    let scale = o.mm_per_unit;
    let gt = Keypoints::new(
        split.points3d.iter().map(|x| x * scale).collect(),
        [n, NODES, 3],
    )?;
    let mut runner = Runner::load(&o.checkpoint, &o.model, o.batch, o.device)?;
    if let Some(size) = o.image_size {
        runner = runner.with_image_size(size);
    }
    let name = runner.config.describe();
    let mut json = serde_json::json!({
        "model": name,
        "checkpoint": o.checkpoint.display().to_string(),
        "split": o.split,
        "frames": n,
        "alignment": o.align.name(),
    });

    // (method name, N×29×3 prediction in the labels' units)
    let mut predictions: Vec<(String, Vec<f32>)> = Vec::new();
    if runner.is_hopenet() {
        let paths = resolve_images(&split.images, o.image_root.as_deref());
        let out = runner.images(&paths, |_| {})?;
        let gt2d = Keypoints::new(split.points2d.clone(), [n, NODES, 2])?;
        json["points2d_init_epe_px"] = epe_px(&out.points2d_init, &gt2d)?.into();
        json["points2d_epe_px"] = epe_px(&out.points2d, &gt2d)?.into();
        predictions.push((format!("{name} from images"), out.points3d));
    } else {
        predictions.push((
            format!("{name} on ground-truth 2D"),
            runner.lift(&split.points2d)?,
        ));
    }
    for &sigma in &o.noise {
        let noisy = add_noise(&split.points2d, sigma, o.seed);
        let stage = if runner.is_hopenet() {
            "hopenet's graph u-net"
        } else {
            &name
        };
        predictions.push((
            format!("{stage} on GT 2D + N(0, {sigma}²) px"),
            runner.lift(&noisy)?,
        ));
    }

    let range = PckRange::default_3d_mm();
    let mut results = Vec::with_capacity(predictions.len());
    let mut first_aligned = None;
    for (method, values) in predictions {
        let values: Vec<f64> = values.iter().map(|&v| f64::from(v) * scale).collect();
        let pred = Keypoints::new(values, [n, NODES, 3])?;
        let aligned = align(&pred, &gt, o.align, JointOrder::Hope)?;
        let measures = evaluate(&aligned, &gt, None, &range)?;
        let pcp_curve = pcp(&aligned, &gt, None, &PcpConfig::new(range.clone()))?;
        first_aligned.get_or_insert(aligned);
        results.push(MethodResult {
            name: method,
            measures,
            pcp: Some(pcp_curve),
        });
    }
    json["methods"] = results.iter().map(method_json).collect();

    let noise = if o.noise.is_empty() {
        "none".into()
    } else {
        format!("σ = {:?} px on ground-truth 2D (seed {})", o.noise, o.seed)
    };
    let info = ReportInfo {
        fields: vec![
            ("checkpoint".into(), o.checkpoint.display().to_string()),
            ("model".into(), name.clone()),
            (
                "data".into(),
                format!("{} (split {})", o.data.display(), o.split),
            ),
            ("frames × keypoints".into(), format!("{n} × {NODES}")),
            ("alignment".into(), o.align.name().into()),
            ("units".into(), "mm".into()),
            ("noise".into(), noise),
        ],
    };
    #[allow(unused_mut)]
    let mut files = write_report(&o.report, &info, &results)?;
    #[cfg(feature = "plots")]
    {
        let aligned = first_aligned.expect("at least one method");
        files.extend(hope_eval::report::figures(
            &o.report, &results, &aligned, &gt,
        )?);
    }
    #[cfg(not(feature = "plots"))]
    let _ = first_aligned;
    json["report_files"] = files.len().into();
    Ok(json)
}
