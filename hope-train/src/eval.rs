//! Evaluating a checkpoint on a HOPE `.npy` split: the report folder of hope-eval, plus the
//! paper's robustness experiment (the 2D → 3D network on ground-truth 2D with Gaussian noise).

use std::path::PathBuf;

use hope_data::image_roots::ImageRoots;
use hope_data::HopeSplit;
use hope_eval::pcp::{pcp, PcpConfig};
use hope_eval::report::{method_json, write_report, MethodResult, ReportInfo};
use hope_eval::{align, evaluate, Alignment, JointOrder, Keypoints, PckRange};
use hope_model::checkpoint::ModelConfig;
use serde::Serialize;

use hope_model::adjacency::NUM_NODES;

use crate::device::DeviceKind;
use crate::predict::Runner;
use crate::rng::Purpose;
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
    /// Also score the mean pose of this split (e.g. `train`): every frame predicted as the
    /// split's mean 2D and 3D, the baseline a network must beat.
    pub baseline: Option<String>,
    /// `(width, height)` of the image the 2D labels are in (FPHA: 1920×1080, whatever size the
    /// frames are stored at), for drawing them on a frame; `None`: the frame's own size.
    pub label_size: Option<(u32, u32)>,
}

/// The frame of the split drawn in a HOPE-Net report's overlay (`overlay-SPLIT.png`).
pub const OVERLAY_FRAME: usize = 0;

/// Per-node mean of `values` (`N × 29 × dim`).
fn mean_pose(values: &[f64], dim: usize) -> Vec<f64> {
    let per = NUM_NODES * dim;
    let n = (values.len() / per).max(1) as f64;
    let mut mean = vec![0.0; per];
    for frame in values.chunks_exact(per) {
        for (m, v) in mean.iter_mut().zip(frame) {
            *m += v / n;
        }
    }
    mean
}

/// A mean error over all nodes, the 21 hand joints and the 8 corners (hope-eval's breakdown).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpeParts {
    /// All 29 nodes.
    pub all: f64,
    /// The hand joints 0–20.
    pub hand: Option<f64>,
    /// The box corners 21–28.
    pub object: Option<f64>,
}

/// EPE (px) over all nodes, the 21 hand joints, and the 8 corners.
fn epe_parts(pred: &[f32], gt: &Keypoints) -> Result<EpeParts> {
    let pred = Keypoints::new(pred.iter().map(|&v| f64::from(v)).collect(), gt.shape())?;
    let measures = evaluate(&pred, gt, None, &PckRange::default_3d_mm())?;
    let parts = hope_eval::breakdown::breakdown(&measures);
    Ok(EpeParts {
        all: measures.epe_mean,
        hand: parts.hand,
        object: parts.object,
    })
}

/// HOPE-Net's 2D errors on images (px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Points2dErrors {
    /// The encoder's initial 2D.
    pub init: EpeParts,
    /// GraphNet's refined 2D.
    pub refined: EpeParts,
}

/// The mean pose of a split, scored as a method.
#[derive(Debug, Clone, PartialEq)]
pub struct Baseline {
    /// The split whose mean pose it is.
    pub split: String,
    /// Its 2D error on the scored split (px).
    pub points2d: EpeParts,
}

/// What [`evaluate_checkpoint`] measured; [`EvalReport::to_json`] is what `cargo xtask eval`
/// prints.
#[derive(Debug, Clone)]
pub struct EvalReport {
    /// The network, as its config describes it.
    pub model: String,
    /// The checkpoint evaluated.
    pub checkpoint: PathBuf,
    /// The split scored.
    pub split: String,
    /// Its frames.
    pub frames: usize,
    /// The alignment before scoring.
    pub alignment: Alignment,
    /// HOPE-Net on images: its 2D errors.
    pub points2d: Option<Points2dErrors>,
    /// HOPE-Net on images: the overlay of frame [`OVERLAY_FRAME`] (PNG).
    pub overlay: Option<PathBuf>,
    /// The mean pose of [`EvalOptions::baseline`], when asked for.
    pub baseline: Option<Baseline>,
    /// Every method scored in 3D, in mm: the network first, then the baseline, then the noisy
    /// inputs of the robustness experiment.
    pub methods: Vec<MethodResult>,
    /// Files written to the report folder.
    pub report_files: usize,
}

impl EvalReport {
    /// The first method's (the network's) 3D MPJPE, mm.
    pub fn mpjpe_mm(&self) -> f64 {
        self.methods[0].measures.epe_mean
    }

    /// The baseline's 3D MPJPE (mm), when there is one.
    pub fn baseline_mpjpe_mm(&self) -> Option<f64> {
        let i = self
            .methods
            .iter()
            .position(|m| m.name.starts_with("mean pose"))?;
        Some(self.methods[i].measures.epe_mean)
    }

    /// The method named `name`.
    pub fn method(&self, name: &str) -> Option<&MethodResult> {
        self.methods.iter().find(|m| m.name == name)
    }

    /// The summary as JSON: `model`, `checkpoint`, `split`, `frames`, `alignment`, for HOPE-Net
    /// `points2d_init_px` / `points2d_px` (`all`, `hand`, `object`; and `…_epe_px`, their `all`)
    /// and `overlay`, `baseline` (`split`, `points2d_px`), `methods` (hope-eval's
    /// `method_json` of each) and `report_files`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut json = serde_json::json!({
            "model": self.model,
            "checkpoint": self.checkpoint.display().to_string(),
            "split": self.split,
            "frames": self.frames,
            "alignment": self.alignment.name(),
        });
        if let Some(p) = &self.points2d {
            json["points2d_init_px"] = serde_json::json!(p.init);
            json["points2d_px"] = serde_json::json!(p.refined);
            json["points2d_init_epe_px"] = p.init.all.into();
            json["points2d_epe_px"] = p.refined.all.into();
        }
        if let Some(o) = &self.overlay {
            json["overlay"] = o.display().to_string().into();
        }
        if let Some(b) = &self.baseline {
            json["baseline"] = serde_json::json!({
                "split": b.split,
                "points2d_px": b.points2d,
            });
        }
        json["methods"] = self.methods.iter().map(method_json).collect();
        json["report_files"] = self.report_files.into();
        json
    }
}

/// Mean error (EPE / MPJPE, in the labels' units) of a predicted `N×29×dim` array against the
/// ground truth.
pub(crate) fn mean_error(pred: &[f32], gt: &Keypoints) -> Result<f64> {
    let pred = Keypoints::new(pred.iter().map(|&v| f64::from(v)).collect(), gt.shape())?;
    Ok(hope_eval::distance::mpjpe(&pred, gt, None)?)
}

/// `points` plus N(0, σ²) per coordinate, from the stream of `(seed, σ)`.
pub fn add_noise(points: &[f64], sigma: f64, seed: u64) -> Vec<f64> {
    let mut s = Purpose::Eval.stream(seed, &[sigma.to_bits()]);
    points.iter().map(|v| v + sigma * s.normal()).collect()
}

/// The split `o` scores, checked: frames of 29 keypoints.
fn load_split(o: &EvalOptions) -> Result<HopeSplit> {
    let split = HopeSplit::load(&o.data, &o.split)?;
    if split.is_empty() {
        return Err(TrainError::Config(format!(
            "{}: split '{}' has no frame",
            o.data.display(),
            o.split
        )));
    }
    if split.keypoints != NUM_NODES {
        return Err(TrainError::Config(format!(
            "{}: expected {NUM_NODES} keypoints per frame, got {}",
            o.data.display(),
            split.keypoints
        )));
    }
    Ok(split)
}

/// Every method's 3D prediction of `split` (`N×29×3` in the labels' units, with its name): the
/// network (on images for HOPE-Net, filling `report`'s 2D errors and overlay; else on
/// ground-truth 2D), the baseline's mean pose, and the network's 2D → 3D part on noisy
/// ground-truth 2D.
fn predictions(
    o: &EvalOptions,
    runner: &Runner,
    split: &HopeSplit,
    report: &mut EvalReport,
) -> Result<Vec<(String, Vec<f32>)>> {
    let (n, name) = (split.len(), report.model.clone());
    let mut predictions: Vec<(String, Vec<f32>)> = Vec::new();
    let gt2d = Keypoints::new(split.points2d.clone(), [n, NUM_NODES, 2])?;
    if runner.is_hopenet() {
        let roots = ImageRoots::for_folder(&o.data, o.image_root.as_deref());
        let paths = roots.resolve(&split.images, true)?;
        let out = runner.images(&paths, |_| {})?;
        report.points2d = Some(Points2dErrors {
            init: epe_parts(&out.points2d_init, &gt2d)?,
            refined: epe_parts(&out.points2d, &gt2d)?,
        });
        #[cfg(feature = "plots")]
        if let Some(path) = paths.get(OVERLAY_FRAME) {
            report.overlay = Some(draw_overlay(o, path, &split.points2d, &out.points2d)?.into());
        }
        predictions.push((format!("{name} from images"), out.points3d));
    } else {
        predictions.push((
            format!("{name} on ground-truth 2D"),
            runner.lift(&split.points2d)?,
        ));
    }
    if let Some(base) = &o.baseline {
        let b = HopeSplit::load(&o.data, base)?;
        if b.is_empty() || b.keypoints != NUM_NODES {
            return Err(TrainError::Config(format!(
                "{}: the baseline split '{base}' has no frame of {NUM_NODES} keypoints",
                o.data.display()
            )));
        }
        let (m2, m3) = (mean_pose(&b.points2d, 2), mean_pose(&b.points3d, 3));
        let tile = |m: &[f64]| -> Vec<f32> {
            (0..n)
                .flat_map(|_| m.iter().map(|&v| v as f32))
                .collect::<Vec<f32>>()
        };
        report.baseline = Some(Baseline {
            split: base.clone(),
            points2d: epe_parts(&tile(&m2), &gt2d)?,
        });
        predictions.push((format!("mean pose of the {base} split"), tile(&m3)));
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
    Ok(predictions)
}

/// Evaluates and writes the report folder; returns what it measured (every method's metrics;
/// for HOPE-Net also the initial and refined 2D EPE in px).
pub fn evaluate_checkpoint(o: &EvalOptions) -> Result<EvalReport> {
    let split = load_split(o)?;
    let n = split.len();
    let scale = o.mm_per_unit;
    let gt = Keypoints::new(
        split.points3d.iter().map(|x| x * scale).collect(),
        [n, NUM_NODES, 3],
    )?;
    let mut runner = Runner::load(&o.checkpoint, &o.model, o.batch, o.device)?;
    if let Some(size) = o.image_size {
        runner = runner.with_image_size(size);
    }
    let mut report = EvalReport {
        model: runner.config.describe(),
        checkpoint: o.checkpoint.clone(),
        split: o.split.clone(),
        frames: n,
        alignment: o.align,
        points2d: None,
        overlay: None,
        baseline: None,
        methods: Vec::new(),
        report_files: 0,
    };
    let predictions = predictions(o, &runner, &split, &mut report)?;
    let range = PckRange::default_3d_mm();
    let mut results = Vec::with_capacity(predictions.len());
    let mut first_aligned = None;
    for (method, values) in predictions {
        let values: Vec<f64> = values.iter().map(|&v| f64::from(v) * scale).collect();
        let pred = Keypoints::new(values, [n, NUM_NODES, 3])?;
        let aligned = align(&pred, &gt, o.align, JointOrder::Hope)?;
        let measures = evaluate(&aligned, &gt, None, &range)?;
        let pcp_curve = pcp(&aligned, &gt, None, &PcpConfig::new(range))?;
        first_aligned.get_or_insert(aligned);
        results.push(MethodResult {
            name: method,
            measures,
            pcp: Some(pcp_curve),
        });
    }
    let aligned = first_aligned.expect("at least one method");
    report.report_files = write_eval_report(o, &report.model, &results, &aligned, &gt)?;
    report.methods = results;
    Ok(report)
}

/// The report folder of an evaluation: metrics, tables and (with `plots`) the figures of the
/// first method's aligned prediction; returns the files written.
fn write_eval_report(
    o: &EvalOptions,
    name: &str,
    results: &[MethodResult],
    aligned: &Keypoints,
    gt: &Keypoints,
) -> Result<usize> {
    let noise = if o.noise.is_empty() {
        "none".into()
    } else {
        format!("σ = {:?} px on ground-truth 2D (seed {})", o.noise, o.seed)
    };
    let info = ReportInfo {
        fields: vec![
            ("checkpoint".into(), o.checkpoint.display().to_string()),
            ("model".into(), name.to_string()),
            (
                "data".into(),
                format!("{} (split {})", o.data.display(), o.split),
            ),
            (
                "frames × keypoints".into(),
                format!("{} × {NUM_NODES}", gt.n()),
            ),
            ("alignment".into(), o.align.name().into()),
            ("units".into(), "mm".into()),
            ("noise".into(), noise),
        ],
    };
    #[allow(unused_mut)]
    let mut files = write_report(&o.report, &info, results)?;
    #[cfg(feature = "plots")]
    files.extend(hope_eval::report::figures(&o.report, results, aligned, gt)?);
    #[cfg(not(feature = "plots"))]
    let _ = aligned;
    Ok(files.len())
}

/// Draws the refined 2D prediction (and the ground truth) of frame [`OVERLAY_FRAME`] on its image
/// (`REPORT/overlay-SPLIT.{png,svg}`, named after the split scored); returns the PNG's path.
#[cfg(feature = "plots")]
fn draw_overlay(
    o: &EvalOptions,
    image: &std::path::Path,
    gt: &[f64],
    pred: &[f32],
) -> Result<String> {
    let img = image::open(image)
        .map_err(|e| TrainError::Config(format!("{}: {e}", image.display())))?
        .to_rgb8();
    use hope_geom::camera::rescale_pixel;
    let size = img.dimensions();
    let labels = o.label_size.unwrap_or(size);
    let frame = OVERLAY_FRAME * NUM_NODES * 2;
    let points = |v: Vec<f64>| -> Vec<[f64; 2]> {
        v.chunks_exact(2)
            .map(|p| rescale_pixel([p[0], p[1]], labels, size))
            .collect()
    };
    let overlay = hope_eval::plots::Overlay2d {
        size,
        gt: points(gt[frame..frame + NUM_NODES * 2].to_vec()),
        pred: points(
            pred[frame..frame + NUM_NODES * 2]
                .iter()
                .map(|&v| f64::from(v))
                .collect(),
        ),
    };
    let files = hope_eval::plots::overlay_2d(
        Some(&img),
        &overlay,
        &o.report.join(format!("overlay-{}", o.split)),
    )?;
    Ok(files
        .first()
        .map(|p| p.display().to_string())
        .unwrap_or_default())
}
