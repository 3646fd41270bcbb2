//! Fuzzes PyTorch checkpoint loading as hope-model does it: any input (a zip archive, a legacy
//! file, or neither) must give tensor records or an error — never a panic, a hang or an
//! allocation beyond libFuzzer's `-malloc_limit_mb` — and reading its float tensors must stay
//! within the byte bound. Run with `cargo xtask fuzz checkpoint --runs N`.
#![no_main]

use hope_pickle::torch::TorchFile;
use libfuzzer_sys::fuzz_target;

/// The storage bytes one input may have read: the official GraphUNet's parameters plus
/// hope-model's 1 MiB margin, rounded up.
const MAX_BYTES: u64 = 2 << 20;

fuzz_target!(|data: &[u8]| {
    if let Ok(mut file) = TorchFile::from_bytes(data.to_vec(), "fuzz.pt") {
        let records: Vec<_> = file
            .tensors()
            .iter()
            .filter(|t| t.dtype.is_float())
            .cloned()
            .collect();
        let refs: Vec<_> = records.iter().collect();
        let _ = file.read(&refs, MAX_BYTES);
    }
});
