//! `cargo xtask fuzz pickle|checkpoint [--seconds N | --runs N]`: runs a libFuzzer target with
//! cargo-fuzz on the stable toolchain (`RUSTC_BOOTSTRAP=1`), seeded with committed fixtures.
//! - `pickle`: hope-data's pickle reader and HO-3D meta parsing (`hope-data/fuzz`).
//! - `checkpoint`: PyTorch checkpoint loading, zip and legacy (`hope-pickle/fuzz`), seeded with
//!   the parity and hostile checkpoints of hope-model; any single allocation over
//!   [`Target::malloc_limit_mb`] counts as a crash.
//!
//! Crashes land in `<crate>/fuzz/artifacts/<target>/`; copy them to the target's regression
//! folder so the tests keep them.

use std::path::Path;
use std::process::Command;

use anyhow::{bail, Context};

/// Flags of `fuzz pickle` and `fuzz checkpoint`.
#[derive(clap::Args, Debug, Clone)]
pub struct FuzzArgs {
    /// How long to fuzz.
    #[arg(long, default_value_t = 60)]
    pub seconds: u64,
    /// Stop after this many executions instead (libFuzzer's `-runs`).
    #[arg(long)]
    pub runs: Option<u64>,
}

/// A fuzz target and its seeds.
pub struct Target {
    name: &'static str,
    /// The cargo-fuzz crate.
    fuzz_dir: &'static str,
    /// Seed folders and the file extensions taken from them.
    seeds: &'static [(&'static str, &'static [&'static str])],
    /// Where its regressions are kept (replayed by the crate's tests).
    regressions: &'static str,
    max_len: usize,
    malloc_limit_mb: usize,
}

/// The pickle reader.
pub const PICKLE: Target = Target {
    name: "pickle",
    fuzz_dir: "hope-data/fuzz",
    seeds: &[
        ("hope-data/tests/fixtures/pickle", &["pkl"]),
        ("hope-data/tests/fixtures/fuzz_regressions", &["pkl", "bin"]),
    ],
    regressions: "hope-data/tests/fixtures/fuzz_regressions",
    max_len: 65536,
    malloc_limit_mb: 2048,
};

/// PyTorch checkpoint loading.
pub const CHECKPOINT: Target = Target {
    name: "checkpoint",
    fuzz_dir: "hope-pickle/fuzz",
    seeds: &[
        ("hope-model/tests/fixtures/parity", &["pt"]),
        ("hope-model/tests/fixtures/hostile", &["pt"]),
        (
            "hope-pickle/tests/fixtures/fuzz_regressions",
            &["pt", "bin"],
        ),
    ],
    regressions: "hope-pickle/tests/fixtures/fuzz_regressions",
    max_len: 131072,
    malloc_limit_mb: 64,
};

/// Seeds larger than this are not copied into the corpus.
const MAX_SEED_BYTES: u64 = 256 << 10;

pub fn run(target: &Target, a: &FuzzArgs) -> anyhow::Result<()> {
    let has_fuzz = Command::new("cargo")
        .args(["fuzz", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_fuzz {
        bail!("cargo-fuzz is not installed: run `cargo install cargo-fuzz` (from crates.io) first");
    }
    let fuzz_dir = Path::new(target.fuzz_dir);
    let corpus_rel = format!("corpus/{}", target.name);
    let corpus = fuzz_dir.join(&corpus_rel);
    std::fs::create_dir_all(&corpus)?;
    for (dir, exts) in target.seeds {
        let Ok(entries) = std::fs::read_dir(dir) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let small = e.metadata().is_ok_and(|m| m.len() <= MAX_SEED_BYTES);
            let wanted = p
                .extension()
                .is_some_and(|x| exts.iter().any(|ext| x == *ext));
            if small && wanted {
                std::fs::copy(&p, corpus.join(p.file_name().expect("a file name")))?;
            }
        }
    }
    let mut flags = vec![
        format!("-max_len={}", target.max_len),
        format!("-malloc_limit_mb={}", target.malloc_limit_mb),
        "-rss_limit_mb=2048".to_string(),
    ];
    flags.push(match a.runs {
        Some(n) => format!("-runs={n}"),
        None => format!("-max_total_time={}", a.seconds),
    });
    let status = Command::new("cargo")
        .current_dir(fuzz_dir)
        .env("RUSTC_BOOTSTRAP", "1")
        .args(["fuzz", "run", "--release", target.name, &corpus_rel, "--"])
        .args(&flags)
        .status()
        .context("running cargo fuzz")?;
    if !status.success() {
        bail!(
            "the fuzzer found a crash (see {}/artifacts/{}/); add it to {}/",
            target.fuzz_dir,
            target.name,
            target.regressions
        );
    }
    match a.runs {
        Some(n) => println!("no crash in {n} runs"),
        None => println!("no crash in {} s", a.seconds),
    }
    Ok(())
}
