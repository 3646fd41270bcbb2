//! Parity with the official PyTorch modules: fixtures made once by
//! `tests/fixtures/parity/gen_parity.py` (random weights, non-symmetric adjacency, non-trivial
//! BatchNorm statistics). Outputs must match to 1e-4 relative.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::prelude::*;
use burn::store::ModuleSnapshot;
use hope_model::checkpoint::{load_checkpoint, load_pytorch, Model, ModelConfig};
use hope_model::graph_net::GraphNetConfig;
use hope_model::graph_unet::GraphUNetConfig;
use hope_model::hopenet::HopeNetConfig;
use hope_model::inference::{GraphUNetInference, HopeNetInference};
use hope_model::lifter::Lifter;
use hope_model::resnet::ResNetDepth;
use hope_model::ModelError;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/parity")
        .join(name)
}

fn npy(name: &str) -> (Vec<f32>, Vec<usize>) {
    let bytes = std::fs::read(fixture(name)).unwrap();
    let hope_pickle::npy::Npy::Array(a) = hope_pickle::npy::read_npy(&bytes).unwrap() else {
        panic!("{name}: not a numeric array")
    };
    let values = a.to_f64_c_order().into_iter().map(|v| v as f32).collect();
    (values, a.shape)
}

fn tensor<const D: usize>(name: &str, dev: &Device) -> Tensor<D> {
    let (v, shape) = npy(name);
    Tensor::from_data(TensorData::new(v, shape), dev)
}

/// `max |got − want| / max |want|`.
fn assert_close<const D: usize>(got: Tensor<D>, want_file: &str, what: &str) {
    let (_, shape) = npy(want_file);
    assert_eq!(got.dims().to_vec(), shape, "{what}: shape");
    assert_values_close(
        &got.into_data().try_to_vec::<f32>().unwrap(),
        want_file,
        what,
    );
}

fn assert_values_close(got: &[f32], want_file: &str, what: &str) {
    let (want, _) = npy(want_file);
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let err = got
        .iter()
        .zip(&want)
        .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        err <= 1e-4 * scale,
        "{what}: max error {err} vs scale {scale} (relative {})",
        err / scale
    );
}

#[test]
fn graph_unet_matches_pytorch_in_both_file_formats() {
    let dev = Device::flex();
    for file in ["graphunet.pt", "graphunet_legacy.pt"] {
        let mut net = GraphUNetConfig::new().init(&dev);
        let report = load_pytorch(&mut net, fixture(file), "graphunet").unwrap();
        assert_eq!(report.applied, 6 + 10 * 2 + 10 * 2 + 4, "{file}");
        let y = net.forward(tensor("graphunet_in.npy", &dev));
        assert_close(y, "graphunet_out.npy", file);
        let engine = GraphUNetInference::new(&net).unwrap();
        let y = engine.forward_tensor(tensor("graphunet_in.npy", &dev));
        assert_close(y, "graphunet_out.npy", "plain-Rust engine");
    }
}

#[test]
fn graph_net_loads_data_parallel_keys_and_matches() {
    let dev = Device::flex();
    let mut net = GraphNetConfig::new(2, 3).init(&dev);
    load_pytorch(&mut net, fixture("graphnet_module.pt"), "graphnet").unwrap();
    let y = net.forward(tensor("graphnet_in.npy", &dev));
    assert_close(y, "graphnet_out.npy", "graphnet");
}

#[test]
fn hopenet_resnet10_matches_pytorch_with_and_without_folded_batch_norm_and_in_the_engine() {
    let dev = Device::flex();
    let config = ModelConfig::HopeNet(HopeNetConfig::with_depth(ResNetDepth::ResNet10));
    let (model, _) = load_checkpoint(fixture("hopenet10.pt"), &config, &dev).unwrap();
    let Model::HopeNet(net) = model else {
        panic!("a HopeNet config builds a HopeNet")
    };
    let images = tensor::<4>("hopenet10_in.npy", &dev);
    let out = net.forward(images.clone());
    assert_close(
        out.points2d_init,
        "hopenet10_out_points2d_init.npy",
        "points2d_init",
    );
    assert_close(out.points2d, "hopenet10_out_points2d.npy", "points2d");
    assert_close(out.points3d, "hopenet10_out_points3d.npy", "points3d");
    let engine = HopeNetInference::new(&net).unwrap();
    let fast = engine.forward_tensor(images.clone());
    for (got, file) in [
        (&fast.points2d_init, "hopenet10_out_points2d_init.npy"),
        (&fast.points2d, "hopenet10_out_points2d.npy"),
        (&fast.points3d, "hopenet10_out_points3d.npy"),
    ] {
        assert_values_close(got, file, &format!("plain-Rust engine, {file}"));
    }
    let folded = net.fold_batch_norm().forward(images);
    assert_close(
        folded.points2d_init,
        "hopenet10_out_points2d_init.npy",
        "folded points2d_init",
    );
    assert_close(
        folded.points3d,
        "hopenet10_out_points3d.npy",
        "folded points3d",
    );
}

#[test]
fn resnet50_hopenet_has_the_official_keys_and_shapes() {
    let dev = Device::flex();
    let json = std::fs::read_to_string(fixture("hopenet50_keys.json")).unwrap();
    let official: BTreeMap<String, Vec<usize>> = serde_json::from_str(&json).unwrap();
    let net = HopeNetConfig::with_depth(ResNetDepth::ResNet50).init(&dev);
    let ours: BTreeMap<String, Vec<usize>> = net
        .collect(None, None, true)
        .into_iter()
        .map(|s| (s.name.clone(), s.shape.to_vec()))
        .collect();
    // Official key → our key and shape (Linear weights are stored transposed in Burn,
    // BatchNorm weight/bias are gamma/beta, `num_batches_tracked` has no counterpart).
    let mut expected = BTreeMap::new();
    for (key, mut shape) in official {
        if key.ends_with("num_batches_tracked") {
            continue;
        }
        let mut k = key
            .replace("downsample.0.", "downsample.conv.")
            .replace("downsample.1.", "downsample.bn.")
            .replace("A_hat", "a_hat");
        if let Some(i) = k.find(".A_") {
            k.replace_range(i + 1..i + 3, "a_");
        }
        let is_bn = k.contains(".bn") || k.contains("downsample.bn");
        if is_bn && k.ends_with(".weight") {
            k = k.trim_end_matches("weight").to_string() + "gamma";
        } else if is_bn && k.ends_with(".bias") {
            k = k.trim_end_matches("bias").to_string() + "beta";
        } else if shape.len() == 2 && k.ends_with(".weight") {
            shape.reverse();
        }
        expected.insert(k, shape);
    }
    assert_eq!(ours.len(), expected.len());
    for (k, s) in &expected {
        assert_eq!(ours.get(k), Some(s), "{k}");
    }
}

#[test]
fn wrong_model_lists_the_keys_that_do_not_fit() {
    let dev = Device::flex();
    let config = ModelConfig::graph_net();
    let err = load_checkpoint(fixture("graphunet.pt"), &config, &dev).unwrap_err();
    let ModelError::Mismatch { problems, .. } = &err else {
        panic!("expected a mismatch, got {err}")
    };
    let text = err.to_string();
    assert!(text.contains("graphunet.pt"), "{text}");
    assert!(text.contains("not in the model: pool1.fc.weight"), "{text}");
    assert!(
        text.contains("missing from the checkpoint: a_hat"),
        "{text}"
    );
    assert!(problems.len() > 10, "{text}");

    // Same keys, wrong shapes: a ResNet18 checkpoint does not exist here, so load the ResNet10
    // HopeNet as ResNet50.
    let config = ModelConfig::HopeNet(HopeNetConfig::with_depth(ResNetDepth::ResNet50));
    let err = load_checkpoint(fixture("hopenet10.pt"), &config, &dev).unwrap_err();
    assert!(
        err.to_string().contains("graphnet.gconv1.fc.weight"),
        "{err}"
    );
}

#[test]
fn burnpack_round_trip_keeps_weights_and_config() {
    let dev = Device::flex();
    let mut net = GraphUNetConfig::new().init(&dev);
    load_pytorch(&mut net, fixture("graphunet.pt"), "graphunet").unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("hope-model-bpk");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("graphunet.bpk");
    let config = ModelConfig::graph_unet();
    hope_model::checkpoint::save_burnpack(&Model::Lifter(Lifter::GraphUNet(net)), &config, &path)
        .unwrap();
    let (model, loaded) = load_checkpoint(&path, &ModelConfig::graph_net(), &dev).unwrap();
    assert_eq!(loaded.describe(), "graphunet");
    let Model::Lifter(Lifter::GraphUNet(net)) = model else {
        panic!("the stored config wins over the fallback")
    };
    assert_close(
        net.forward(tensor("graphunet_in.npy", &dev)),
        "graphunet_out.npy",
        "bpk",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
