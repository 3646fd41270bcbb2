//! Atomic output: write to a temporary file beside the target, then rename into place, so an
//! interrupted run never leaves a half-written file under the final name.

use std::path::Path;

use anyhow::Context;

/// Writes `bytes` to `path` atomically, creating parent folders.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    let name = path
        .file_name()
        .context("output path has no file name")?
        .to_string_lossy();
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming into {}", path.display()))?;
    Ok(())
}

/// Writes `summary.json` (pretty-printed) into `dir`, atomically.
pub fn write_summary(dir: &Path, summary: &serde_json::Value) -> anyhow::Result<()> {
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(summary)?.as_bytes(),
    )
}

/// A progress bar over `n` frames, drawn only for long runs.
pub fn frames_bar(n: usize) -> anyhow::Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new(n as u64);
    bar.set_style(indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} frames {per_sec} {eta}",
    )?);
    if n < 5000 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    Ok(bar)
}

/// Skipped frames as JSON rows `{image, reason}`.
pub fn skipped_json(skipped: &[hope_data::fpha::Skipped]) -> serde_json::Value {
    skipped
        .iter()
        .map(|s| serde_json::json!({"image": s.image.display().to_string(), "reason": s.reason}))
        .collect()
}

/// Skip reasons printed by `prepare` (all of them are in `summary.json`).
pub const SKIPS_PRINTED: usize = 5;

/// What every `prepare` prints about skipped frames: the count, the first [`SKIPS_PRINTED`]
/// reasons; and an error when frames were refused and none was kept.
pub fn report_skipped(
    skipped: &[hope_data::fpha::Skipped],
    kept: usize,
    extra: &str,
) -> anyhow::Result<()> {
    println!(
        "skipped {} frames{extra} (all reasons in summary.json)",
        skipped.len()
    );
    for s in skipped.iter().take(SKIPS_PRINTED) {
        println!("  {}: {}", s.image.display(), s.reason);
    }
    if skipped.len() > SKIPS_PRINTED {
        println!("  … and {} more", skipped.len() - SKIPS_PRINTED);
    }
    if kept == 0 && !skipped.is_empty() {
        anyhow::bail!(
            "every frame was refused ({} skipped, none kept); the first reason: {}",
            skipped.len(),
            skipped[0].reason
        );
    }
    Ok(())
}

/// Prints the first errors of a check and fails if there is any; prints OK otherwise.
pub fn finish_check(errors: &[String], what: &str) -> anyhow::Result<()> {
    for e in errors.iter().take(20) {
        println!("error: {e}");
    }
    if !errors.is_empty() {
        anyhow::bail!("{} {what}", errors.len());
    }
    println!("OK");
    Ok(())
}

/// A deterministic xorshift64 stream seeded by `seed` (any non-zero value).
pub fn xorshift(seed: u64) -> impl FnMut() -> u64 {
    let mut state = seed.max(1);
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    }
}

/// A deterministic standard-normal generator: Box–Muller on a [`xorshift`] stream.
pub fn gaussian(seed: u64) -> impl FnMut() -> f64 {
    let mut next = xorshift(seed);
    move || {
        let mut u = || ((next() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}
