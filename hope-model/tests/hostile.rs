//! Hostile checkpoints (written by `fixtures/hostile/gen_hostile.py`, plus Burnpack files
//! patched here) are refused from their metadata, with an error that says what is wrong, and
//! nothing in them runs.

use std::path::PathBuf;

use burn::prelude::*;
use hope_model::checkpoint::{load_checkpoint, save_burnpack, Model, ModelConfig};
use hope_model::graph_unet::GraphUNetConfig;
use hope_model::lifter::Lifter;
use hope_model::ModelError;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/hostile")
        .join(name)
}

/// The error of loading `path` into the official GraphUNet.
fn refusal(path: &std::path::Path) -> String {
    let dev = Device::flex();
    match load_checkpoint(path, &ModelConfig::graph_unet(), &dev) {
        Ok(_) => panic!("{} was loaded", path.display()),
        Err(e) => e.to_string(),
    }
}

fn assert_refused(name: &str, fragments: &[&str]) {
    let text = refusal(&fixture(name));
    assert!(text.contains(name), "names the file: {text}");
    for f in fragments {
        assert!(text.contains(f), "{name}: expected `{f}` in: {text}");
    }
}

#[test]
fn a_huge_stride_zero_view_is_refused_by_its_shape() {
    assert_refused(
        "stride0_view.pt",
        &["a_0: shape [40000, 40000] in the checkpoint, [29, 29] in the model"],
    );
}

#[test]
fn a_view_beyond_its_storage_is_refused() {
    assert_refused(
        "short_storage.pt",
        &["A_0", "needs more than the 10 elements of storage 0"],
    );
}

#[test]
fn an_unexpected_400_mb_deflated_storage_is_refused_unread() {
    assert_refused("deflate_bomb.pt", &["not in the model: bomb"]);
}

#[test]
fn an_entry_inflating_beyond_its_declared_size_is_refused() {
    assert_refused(
        "deflate_lying_size.pt",
        &["data/0", "larger than its declared uncompressed size"],
    );
}

#[test]
fn an_unexpected_key_declaring_a_gigabyte_is_refused_unread() {
    assert_refused("unexpected_1gb.pt", &["not in the model: extra"]);
}

#[test]
fn a_legacy_storage_larger_than_the_file_is_refused() {
    assert_refused(
        "legacy_huge_storage.pt",
        &[
            "legacy torch file",
            "declares 4398046511104 bytes",
            "remain",
        ],
    );
}

#[test]
fn a_deeply_nested_pickle_is_refused() {
    assert_refused("deep_pickle.pt", &["data.pkl", "nesting deeper than"]);
}

#[test]
fn a_pickle_calling_os_system_is_refused_and_runs_nothing() {
    let marker = PathBuf::from("hope_hostile_ran.txt");
    assert_refused("os_system.pt", &["refusing to call posix.system"]);
    assert!(!marker.exists(), "the shell command ran");
}

/// A Burnpack GraphUNet checkpoint of this run, for patching, in a temporary folder removed with
/// the guard.
fn burnpack(name: &str) -> (tempfile::TempDir, PathBuf, Vec<u8>) {
    let dev = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    let net = GraphUNetConfig::new().init(&dev);
    save_burnpack(
        &Model::Lifter(Lifter::GraphUNet(net)),
        &ModelConfig::graph_unet(),
        &path,
    )
    .unwrap();
    let bytes = std::fs::read(&path).unwrap();
    (dir, path, bytes)
}

#[test]
fn a_burnpack_header_declaring_more_metadata_than_the_file_is_refused() {
    let (_tmp, path, mut bytes) = burnpack("lying_header.bpk");
    // magic (4) · version (2) · metadata size (4, little-endian)
    bytes[6..10].copy_from_slice(&u32::MAX.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let text = refusal(&path);
    assert!(
        text.contains("declares 4294967295 bytes of metadata"),
        "{text}"
    );
}

#[test]
fn a_burnpack_tensor_whose_shape_disagrees_with_its_bytes_is_refused() {
    let (_tmp, path, mut bytes) = burnpack("lying_shape.bpk");
    // a_0's shape [29, 29] in the CBOR metadata: array(2), uint8 29, uint8 29.
    let shape = [0x82, 0x18, 29, 0x18, 29];
    let at = bytes
        .windows(shape.len())
        .position(|w| w == shape)
        .expect("a [29, 29] shape");
    bytes[at + 2] = 0xff;
    bytes[at + 4] = 0xff;
    std::fs::write(&path, &bytes).unwrap();
    let dev = Device::flex();
    let err = load_checkpoint(&path, &ModelConfig::graph_unet(), &dev).expect_err("refused");
    assert!(
        matches!(err, ModelError::Read { .. } | ModelError::Mismatch { .. }),
        "{err}"
    );
    std::fs::remove_file(&path).unwrap();
}
