//! `cargo xtask eval`: runs a checkpoint over a HOPE `.npy` split and writes the report folder;
//! `--noise` adds the paper's robustness experiment (the 2D → 3D network on ground-truth 2D plus
//! Gaussian noise of each σ, in pixels).

use std::path::PathBuf;

use anyhow::bail;
use hope_data::HopeSplit;
use hope_eval::pcp::{pcp, PcpConfig};
use hope_eval::report::{method_json, write_report, MethodResult, ReportInfo};
use hope_eval::{align, evaluate, Alignment, JointOrder, Keypoints, PckRange};

use crate::predict::{image_paths_of, model_config, EncoderArg, ModelArg, Runner};
use crate::score::Units;

/// Keypoints per frame in a HOPE dataset.
const NODES: usize = 29;

/// The flags of `eval`.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// PyTorch state_dict or hope-rs Burnpack file (see `predict`).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Directory with `images-`, `points2d-`, `points3d-{split}.npy` (what `prepare` writes).
    #[arg(long)]
    pub data: PathBuf,
    /// Which split.
    #[arg(long, default_value = "test")]
    pub split: String,
    /// Which network a PyTorch checkpoint holds.
    #[arg(long, value_enum, default_value = "hopenet")]
    pub model: ModelArg,
    /// HOPE-Net's encoder in a PyTorch checkpoint.
    #[arg(long, value_enum, default_value = "resnet50")]
    pub encoder: EncoderArg,
    /// Report folder.
    #[arg(long)]
    pub report: PathBuf,
    /// Comma-separated σ values (px): also evaluate the 2D → 3D network on ground-truth 2D plus
    /// N(0, σ²) noise per coordinate.
    #[arg(long, value_delimiter = ',')]
    pub noise: Vec<f64>,
    /// Seed of the noise.
    #[arg(long, default_value_t = 2020)]
    pub seed: u64,
    /// none | root | procrustes | scale-trans.
    #[arg(long, default_value = "none")]
    pub align: Alignment,
    /// Units of the 3D labels (and so of the predictions).
    #[arg(long, value_enum, default_value = "mm")]
    pub units: Units,
    /// Directory that relative image paths are relative to.
    #[arg(long)]
    pub image_root: Option<PathBuf>,
    /// Frames per forward pass.
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
}

/// EPE in pixels of a predicted `N×29×2` array against the ground truth.
fn epe_px(pred: &[f32], gt: &Keypoints) -> anyhow::Result<f64> {
    let pred = Keypoints::new(pred.iter().map(|&v| f64::from(v)).collect(), gt.shape())?;
    Ok(hope_eval::distance::mpjpe(&pred, gt, None)?)
}

/// Runs `eval` and prints the JSON summary.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    println!(
        "{}",
        serde_json::to_string_pretty(&evaluate_checkpoint(args)?)?
    );
    Ok(())
}

/// Evaluates, writes the report folder and returns the JSON summary.
pub fn evaluate_checkpoint(args: &EvalArgs) -> anyhow::Result<serde_json::Value> {
    let split = HopeSplit::load(&args.data, &args.split)?;
    if split.is_empty() {
        bail!(
            "{}: split '{}' has no frame",
            args.data.display(),
            args.split
        );
    }
    if split.keypoints != NODES {
        bail!(
            "{}: expected {NODES} keypoints per frame, got {}",
            args.data.display(),
            split.keypoints
        );
    }
    let n = split.len();
    let scale = if args.units == Units::M { 1000.0 } else { 1.0 };
    let to_mm = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| x * scale).collect() };
    let gt = Keypoints::new(to_mm(&split.points3d), [n, NODES, 3])?;

    let runner = Runner::load(
        &args.checkpoint,
        &model_config(args.model, args.encoder),
        args.batch,
    )?;
    let name = runner.config.describe();
    let mut json = serde_json::json!({
        "model": name,
        "checkpoint": args.checkpoint.display().to_string(),
        "split": args.split,
        "frames": n,
        "alignment": args.align.name(),
    });

    // (method name, N×29×3 prediction in the labels' units)
    let mut predictions: Vec<(String, Vec<f32>)> = Vec::new();
    if runner.is_hopenet() {
        let paths = image_paths_of(&split.images, args.image_root.as_deref());
        let out = runner.images(&paths)?;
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
    for &sigma in &args.noise {
        let mut gauss = crate::fsutil::gaussian(args.seed ^ sigma.to_bits());
        let noisy: Vec<f64> = split.points2d.iter().map(|v| v + sigma * gauss()).collect();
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
        let aligned = align(&pred, &gt, args.align, JointOrder::Hope)?;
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

    let info = ReportInfo {
        fields: vec![
            ("checkpoint".into(), args.checkpoint.display().to_string()),
            ("model".into(), name.clone()),
            (
                "data".into(),
                format!("{} (split {})", args.data.display(), args.split),
            ),
            ("frames × keypoints".into(), format!("{n} × {NODES}")),
            ("alignment".into(), args.align.name().into()),
            ("units".into(), "mm".into()),
            (
                "noise".into(),
                if args.noise.is_empty() {
                    "none".into()
                } else {
                    format!(
                        "σ = {:?} px on ground-truth 2D (seed {})",
                        args.noise, args.seed
                    )
                },
            ),
        ],
    };
    let mut files = write_report(&args.report, &info, &results)?;
    let aligned = first_aligned.expect("at least one method");
    files.extend(crate::score::plots(&args.report, &results, &aligned, &gt)?);
    eprintln!("eval: {} files in {}", files.len(), args.report.display());
    Ok(json)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hope_data::npy::{f64_array_bytes, unicode_array_bytes, write_atomic};
    use std::path::Path;

    fn fixture(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../hope-model/tests/fixtures/parity")
            .join(name)
    }

    fn npy_f32(name: &str) -> Vec<f64> {
        let bytes = std::fs::read(fixture(name)).unwrap();
        let arr = npyz::NpyFile::new(&bytes[..]).unwrap();
        arr.into_vec::<f32>()
            .unwrap()
            .into_iter()
            .map(f64::from)
            .collect()
    }

    fn write_split(dir: &Path, images: &[String], p2: &[f64], p3: &[f64]) {
        std::fs::create_dir_all(dir).unwrap();
        let n = images.len();
        write_atomic(&dir.join("images-test.npy"), &unicode_array_bytes(images)).unwrap();
        write_atomic(
            &dir.join("points2d-test.npy"),
            &f64_array_bytes(&[n, 29, 2], p2),
        )
        .unwrap();
        write_atomic(
            &dir.join("points3d-test.npy"),
            &f64_array_bytes(&[n, 29, 3], p3),
        )
        .unwrap();
    }

    fn args(dir: &Path, checkpoint: &str, model: ModelArg, noise: Vec<f64>) -> EvalArgs {
        EvalArgs {
            checkpoint: fixture(checkpoint),
            data: dir.to_path_buf(),
            split: "test".into(),
            model,
            encoder: EncoderArg::Resnet10,
            report: dir.join("report"),
            noise,
            seed: 1,
            align: Alignment::None,
            units: Units::Mm,
            image_root: Some(dir.to_path_buf()),
            batch: 3,
        }
    }

    #[test]
    fn graph_unet_eval_scores_its_own_pytorch_outputs_as_exact() {
        let dir = std::env::temp_dir().join(format!("hope-eval-gu-{}", std::process::id()));
        let p2 = npy_f32("graphunet_in.npy");
        let p3 = npy_f32("graphunet_out.npy");
        let images: Vec<String> = (0..4).map(|i| format!("f{i}.png")).collect();
        write_split(&dir, &images, &p2, &p3);
        let json =
            evaluate_checkpoint(&args(&dir, "graphunet.pt", ModelArg::Graphunet, vec![50.0]))
                .unwrap();
        let methods = json["methods"].as_array().unwrap();
        assert_eq!(methods.len(), 2);
        let clean = methods[0]["mpjpe_mm"].as_f64().unwrap();
        let noisy = methods[1]["mpjpe_mm"].as_f64().unwrap();
        assert!(
            clean < 1e-3,
            "the official outputs are the ground truth: {clean}"
        );
        assert!(noisy > 10.0 * clean.max(1e-6), "noise must hurt: {noisy}");
        for f in [
            "metrics.json",
            "report.md",
            "per_joint.csv",
            "pck.png",
            "pcp.svg",
        ] {
            assert!(dir.join("report").join(f).is_file(), "{f}");
        }
        // A checkpoint that does not fit the chosen model names the keys.
        let err = evaluate_checkpoint(&args(&dir, "graphunet.pt", ModelArg::Graphnet, vec![]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("a_hat"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn hopenet_eval_reads_images_and_reports_2d_errors() {
        let dir = std::env::temp_dir().join(format!("hope-eval-hn-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let images: Vec<String> = (0..2).map(|i| format!("f{i}.png")).collect();
        for (i, name) in images.iter().enumerate() {
            image::RgbImage::from_fn(300, 200, |x, y| {
                image::Rgb([(x + 40 * i as u32) as u8, y as u8, 128])
            })
            .save(dir.join(name))
            .unwrap();
        }
        let p2 = vec![0.0; 2 * 29 * 2];
        let p3 = vec![0.0; 2 * 29 * 3];
        write_split(&dir, &images, &p2, &p3);
        let json = evaluate_checkpoint(&args(&dir, "hopenet10.pt", ModelArg::Hopenet, vec![20.0]))
            .unwrap();
        assert!(json["points2d_epe_px"].as_f64().unwrap() > 0.0);
        assert_eq!(json["methods"].as_array().unwrap().len(), 2);
        // A missing image is an error naming it.
        std::fs::remove_file(dir.join("f1.png")).unwrap();
        let err = evaluate_checkpoint(&args(&dir, "hopenet10.pt", ModelArg::Hopenet, vec![]))
            .unwrap_err();
        assert!(format!("{err:#}").contains("f1.png"), "{err:#}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
