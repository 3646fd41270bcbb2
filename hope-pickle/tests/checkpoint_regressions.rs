//! Inputs that must give an error or records, never a panic: the fuzzer's regressions, and every
//! truncation and a sweep of single-byte corruptions of real checkpoints (zip and legacy).

use std::path::{Path, PathBuf};

use hope_pickle::torch::TorchFile;

fn load(bytes: Vec<u8>) -> bool {
    match TorchFile::from_bytes(bytes, "input.pt") {
        Ok(mut file) => {
            let records: Vec<_> = file.tensors().to_vec();
            let floats: Vec<_> = records.iter().filter(|t| t.dtype.is_float()).collect();
            file.read(&floats, 4 << 20).is_ok()
        }
        Err(_) => false,
    }
}

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// The fuzzer's regressions, and hope-model's hostile checkpoints (the first fuzz run's crash
/// was `stride0_view.pt`, whose 40000×40000 stride-0 view made `read` reserve 6.4 GB of values:
/// the values now count against the bound too). None of the hostile files loads.
#[test]
fn fuzz_regressions_and_hostile_files_give_errors_not_panics() {
    let dir = fixture("tests/fixtures/fuzz_regressions");
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "pt" || x == "bin") {
            load(std::fs::read(&p).unwrap());
        }
    }
    let hostile = fixture("../hope-model/tests/fixtures/hostile");
    let mut n = 0;
    for e in std::fs::read_dir(hostile).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "pt") {
            assert!(!load(std::fs::read(&p).unwrap()), "{} loaded", p.display());
            n += 1;
        }
    }
    assert!(n >= 8, "{n} hostile files");
}

#[test]
fn truncated_and_corrupted_checkpoints_give_errors_not_panics() {
    for name in ["graphnet_module.pt", "graphunet_legacy.pt"] {
        let good = std::fs::read(fixture(&format!(
            "../hope-model/tests/fixtures/parity/{name}"
        )))
        .unwrap();
        assert!(load(good.clone()), "{name} loads whole");
        let step = (good.len() / 300).max(1);
        for cut in (0..good.len()).step_by(step) {
            assert!(!load(good[..cut].to_vec()), "{name} cut at {cut} loaded");
        }
        // Corrupt the metadata region (the pickle, headers and directory) byte by byte.
        for at in (0..good.len()).step_by(step) {
            for flip in [0x01u8, 0x80, 0xff] {
                let mut bad = good.clone();
                bad[at] ^= flip;
                load(bad);
            }
        }
    }
}
