//! Running and evaluating checkpoints: the official PyTorch fixtures of hope-model, scored as
//! exact against their own outputs; errors that name the missing image or the keys.

use std::path::{Path, PathBuf};

use hope_data::npy::{f64_npy, strings_npy, write_atomic};
use hope_eval::Alignment;
use hope_model::resnet::ResNetDepth;
use hope_train::eval::{evaluate_checkpoint, EvalOptions};
use hope_train::predict::{predict, PredictInput, Runner, LIFT_BATCH};
use hope_train::{DeviceKind, ModelKind};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../hope-model/tests/fixtures/parity")
        .join(name)
}

fn npy_f32(name: &str) -> Vec<f64> {
    hope_data::npy::read_f64(&fixture(name)).unwrap().1
}

fn write_split(dir: &Path, images: &[String], p2: &[f64], p3: &[f64]) {
    std::fs::create_dir_all(dir).unwrap();
    let n = images.len();
    write_atomic(&dir.join("images-test.npy"), &strings_npy(images)).unwrap();
    write_atomic(&dir.join("points2d-test.npy"), &f64_npy(&[n, 29, 2], p2)).unwrap();
    write_atomic(&dir.join("points3d-test.npy"), &f64_npy(&[n, 29, 3], p3)).unwrap();
}

fn options(dir: &Path, checkpoint: &str, model: ModelKind, noise: Vec<f64>) -> EvalOptions {
    EvalOptions {
        checkpoint: fixture(checkpoint),
        model: model.config(ResNetDepth::ResNet10),
        data: dir.to_path_buf(),
        split: "test".into(),
        report: dir.join("report"),
        noise,
        seed: 1,
        align: Alignment::None,
        mm_per_unit: 1.0,
        image_root: Some(dir.to_path_buf()),
        image_size: None,
        batch: 3,
        device: DeviceKind::Cpu,
        baseline: None,
        label_size: None,
    }
}

#[test]
fn graph_unet_eval_scores_its_own_pytorch_outputs_as_exact() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("hope-train-eval-gu");
    let p2 = npy_f32("graphunet_in.npy");
    let p3 = npy_f32("graphunet_out.npy");
    let images: Vec<String> = (0..4).map(|i| format!("f{i}.png")).collect();
    write_split(&dir, &images, &p2, &p3);
    let report = evaluate_checkpoint(&options(
        &dir,
        "graphunet.pt",
        ModelKind::GraphUNet,
        vec![50.0],
    ))
    .unwrap();
    let json = report.to_json();
    let methods = json["methods"].as_array().unwrap();
    assert_eq!(methods.len(), 2);
    let clean = methods[0]["mpjpe_mm"].as_f64().unwrap();
    let noisy = methods[1]["mpjpe_mm"].as_f64().unwrap();
    assert_eq!(
        clean,
        report.mpjpe_mm(),
        "the typed report and its JSON agree"
    );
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
    let err = evaluate_checkpoint(&options(&dir, "graphunet.pt", ModelKind::GraphNet, vec![]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("a_hat"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn hopenet_eval_reads_images_and_reports_2d_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("hope-train-eval-hn");
    std::fs::create_dir_all(&dir).unwrap();
    let images: Vec<String> = (0..2).map(|i| format!("f{i}.png")).collect();
    for (i, name) in images.iter().enumerate() {
        image::RgbImage::from_fn(300, 200, |x, y| {
            image::Rgb([(x + 40 * i as u32) as u8, y as u8, 128])
        })
        .save(dir.join(name))
        .unwrap();
    }
    write_split(
        &dir,
        &images,
        &vec![0.0; 2 * 29 * 2],
        &vec![0.0; 2 * 29 * 3],
    );
    let json = evaluate_checkpoint(&options(
        &dir,
        "hopenet10.pt",
        ModelKind::HopeNet,
        vec![20.0],
    ))
    .unwrap()
    .to_json();
    assert!(json["points2d_epe_px"].as_f64().unwrap() > 0.0);
    assert_eq!(json["methods"].as_array().unwrap().len(), 2);
    // The overlay is named after the split it draws a frame of.
    assert!(dir.join("report/overlay-test.png").is_file());
    for kind in ["images", "points2d", "points3d"] {
        std::fs::copy(
            dir.join(format!("{kind}-test.npy")),
            dir.join(format!("{kind}-train.npy")),
        )
        .unwrap();
    }
    let mut train = options(&dir, "hopenet10.pt", ModelKind::HopeNet, vec![]);
    train.split = "train".into();
    let json = evaluate_checkpoint(&train).unwrap().to_json();
    let overlay = dir.join("report/overlay-train.png");
    assert_eq!(json["overlay"].as_str(), Some(overlay.to_str().unwrap()));
    assert!(overlay.is_file());
    // A missing image is an error naming it.
    std::fs::remove_file(dir.join("f1.png")).unwrap();
    let err = evaluate_checkpoint(&options(&dir, "hopenet10.pt", ModelKind::HopeNet, vec![]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("f1.png"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn lifting_gives_the_same_points_on_the_engine_and_on_burn() {
    let runner = Runner::load(
        &fixture("graphunet.pt"),
        &ModelKind::GraphUNet.config(ResNetDepth::ResNet10),
        16,
        DeviceKind::Cpu,
    )
    .unwrap();
    // Enough frames for the Burn path; the first few again on the engine.
    let frames = LIFT_BATCH + 37;
    let points: Vec<f64> = (0..frames * 29 * 2)
        .map(|i| ((i * 7919) % 2000) as f64 / 10.0 - 100.0)
        .collect();
    let burn = runner.lift(&points).unwrap();
    let few = 40;
    let engine = runner.lift(&points[..few * 29 * 2]).unwrap();
    assert_eq!(burn.len(), frames * 29 * 3);
    let scale = engine.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let err = engine
        .iter()
        .zip(&burn)
        .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(scale > 0.0 && err <= 1e-5 * scale, "{err} vs {scale}");
}

#[test]
fn a_hopenet_lifts_2d_keypoints_with_its_graph_unet_stage() {
    let tmp = tempfile::tempdir().unwrap();
    let runner = Runner::load(
        &fixture("hopenet10.pt"),
        &ModelKind::HopeNet.config(ResNetDepth::ResNet10),
        4,
        DeviceKind::Cpu,
    )
    .unwrap();
    let points: Vec<f64> = (0..3 * 29 * 2).map(|i| (i % 17) as f64 * 0.1).collect();
    let out = tmp.path().join("pred");
    // 2D files of an earlier run on images, which this 3D does not belong to.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("points2d.npy"), b"stale").unwrap();
    let p = predict(
        &runner,
        &PredictInput::Points2d(points.clone()),
        &out,
        |_| {},
    )
    .unwrap();
    assert_eq!(p.frames, 3);
    assert_eq!(p.points3d, runner.lift(&points).unwrap());
    assert!(p.points3d.iter().any(|v| *v != 0.0));
    assert!(out.join("points3d.npy").is_file());
    // No 2D came out of the network, so none is written, and the earlier run's is removed.
    assert!(!out.join("points2d.npy").exists());
    assert!(!out.join("points2d_init.npy").exists());
    assert_eq!(p.removed, vec![out.join("points2d.npy")]);
}
