//! Normalised labels end to end (a lifter trained on them predicts millimetres), and the
//! ablation report on a tiny split.

mod common;

use hope_data::HopeSplit;
use hope_model::resnet::ResNetDepth;
use hope_train::ablate::{ablate, variants, AblateOptions};
use hope_train::predict::Runner;
use hope_train::{DeviceKind, ModelKind, Normalization, Preset, Stage, StageSelection};

/// `write_splits`' val split, also as the test split.
fn splits(dir: &std::path::Path) {
    common::write_splits(dir, [48, 16], false);
    for kind in ["images", "points2d", "points3d"] {
        std::fs::copy(
            dir.join(format!("{kind}-val.npy")),
            dir.join(format!("{kind}-test.npy")),
        )
        .unwrap();
    }
}

#[test]
fn a_lifter_trained_on_normalised_labels_predicts_in_label_units() {
    let (_tmp, dir) = common::temp_dir("normalized");
    splits(&dir);
    let mut config = Preset::Official
        .config(
            ModelKind::GraphUNet.config(ResNetDepth::ResNet10),
            StageSelection::One(Stage::GraphUNet),
        )
        .unwrap();
    config.stages[0].epochs = 30;
    config.stages[0].batch = 16;
    let n = Normalization::fit_dir(&dir).unwrap();
    // The labels sit ~400 mm in front of the camera; the network's own units are ~N(0, 1).
    assert!(n.mean3d[2] > 300.0 && n.scale3d > 10.0);
    config.normalization = Some(n);
    let run = dir.join("run");
    hope_train::train(
        &config,
        &hope_train::TrainOptions {
            data: dir.clone(),
            out: run.clone(),
            ..Default::default()
        },
    )
    .unwrap();
    let runner = Runner::load(
        &run.join(hope_train::state::LAST),
        &config.model,
        8,
        DeviceKind::Cpu,
    )
    .unwrap();
    let test = HopeSplit::load(&dir, "test").unwrap();
    let pred = runner.lift(&test.points2d).unwrap();
    let mean_z = |v: &mut dyn Iterator<Item = f64>| {
        let z: Vec<f64> = v.skip(2).step_by(3).collect();
        z.iter().sum::<f64>() / z.len() as f64
    };
    let (pz, gz) = (
        mean_z(&mut pred.iter().map(|&v| f64::from(v))),
        mean_z(&mut test.points3d.iter().copied()),
    );
    assert!(
        (pz - gz).abs() < 20.0,
        "mean depth {pz} mm predicted, {gz} mm labelled"
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn ablate_writes_every_table_with_the_papers_numbers() {
    let (_tmp, dir) = common::temp_dir("ablate");
    splits(&dir);
    let out = dir.join("ablation");
    let json = ablate(&AblateOptions {
        data: dir.clone(),
        out: out.clone(),
        seeds: 2,
        epochs: 1,
        batch: 16,
        noise: vec![20.0],
        mm_per_unit: 1.0,
        verbose: false,
    })
    .unwrap()
    .to_json();
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), variants().len());
    for r in rows {
        let per_seed = r["mpjpe_mm"].as_array().unwrap();
        assert_eq!(per_seed.len(), 2, "{r}");
        // A run that diverged is reported, not an error (NaN serialises as null).
        let diverged = r["diverged"].as_array().unwrap().len();
        assert!(
            diverged == 2 || r["mean_mm"].as_f64().is_some_and(f64::is_finite),
            "{r}"
        );
        assert!(r["paper_mm"].as_f64().unwrap() > 0.0);
        let noisy = r["noisy_mm"].as_array().unwrap();
        assert_eq!(noisy.len(), usize::from(r["table"] == 1), "{r}");
    }
    // The paper's best network stands in every table: trained once, the same numbers.
    let best: Vec<&serde_json::Value> = rows
        .iter()
        .filter(|r| r["paper_mm"].as_f64() == Some(6.81))
        .map(|r| &r["mpjpe_mm"])
        .collect();
    assert_eq!(best.len(), 3);
    assert!(best.windows(2).all(|w| w[0] == w[1]));
    assert_eq!(json["orderings"].as_array().unwrap().len(), 3);
    let md = std::fs::read_to_string(out.join("ablation.md")).unwrap();
    assert!(md.contains("Table 3") && md.contains("92805.02"));
    assert!(out.join("ablation.json").is_file());
    #[cfg(feature = "plots")]
    for f in [
        "ablation.png",
        "ablation.svg",
        "robustness.png",
        "robustness.svg",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let _ = std::fs::remove_dir_all(dir);
}
