//! `cargo xtask fuzz pickle --seconds N`: runs the libFuzzer target of the pickle reader with
//! cargo-fuzz on the stable toolchain (`RUSTC_BOOTSTRAP=1`), seeded with the committed pickle
//! fixtures. Crashes land in `hope-data/fuzz/artifacts/pickle/`; copy them to
//! `hope-data/tests/fixtures/fuzz_regressions/` so the tests keep them.

use std::path::Path;
use std::process::Command;

use anyhow::{bail, Context};

/// Flags of `fuzz pickle`.
#[derive(clap::Args, Debug, Clone)]
pub struct FuzzArgs {
    /// How long to fuzz.
    #[arg(long, default_value_t = 60)]
    pub seconds: u64,
}

pub fn run_pickle(a: &FuzzArgs) -> anyhow::Result<()> {
    let has_fuzz = Command::new("cargo")
        .args(["fuzz", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_fuzz {
        bail!("cargo-fuzz is not installed: run `cargo install cargo-fuzz` (from crates.io) first");
    }
    let fuzz_dir = Path::new("hope-data/fuzz");
    let corpus = fuzz_dir.join("corpus/pickle");
    std::fs::create_dir_all(&corpus)?;
    for seeds in [
        "hope-data/tests/fixtures/pickle",
        "hope-data/tests/fixtures/fuzz_regressions",
    ] {
        if let Ok(entries) = std::fs::read_dir(seeds) {
            for e in entries.flatten() {
                let p = e.path();
                if p.extension().is_some_and(|x| x == "pkl" || x == "bin") {
                    std::fs::copy(&p, corpus.join(p.file_name().expect("a file name")))?;
                }
            }
        }
    }
    let status = Command::new("cargo")
        .current_dir(fuzz_dir)
        .env("RUSTC_BOOTSTRAP", "1")
        .args([
            "fuzz",
            "run",
            "pickle",
            "corpus/pickle",
            "--",
            &format!("-max_total_time={}", a.seconds),
            "-max_len=65536",
            "-rss_limit_mb=2048",
        ])
        .status()
        .context("running cargo fuzz")?;
    if !status.success() {
        bail!("the fuzzer found a crash (see hope-data/fuzz/artifacts/pickle/); add it to hope-data/tests/fixtures/fuzz_regressions/");
    }
    println!("no crash in {} s", a.seconds);
    Ok(())
}
