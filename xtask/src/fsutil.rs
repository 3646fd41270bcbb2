//! Small pieces the commands share: progress bars, the end of every `prepare`, flag parsers.
//! (Atomic writes are hope-data's `npy::write_atomic`, random numbers its `rng`.)

use std::path::Path;

/// Runs over fewer frames than this draw no progress bar.
const BAR_MIN_FRAMES: usize = 5000;

/// A progress bar over `n` frames, drawn only for long runs.
pub fn frames_bar(n: usize) -> anyhow::Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new(n as u64);
    bar.set_style(indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} frames {per_sec} {eta}",
    )?);
    if n < BAR_MIN_FRAMES {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    Ok(bar)
}

/// A [`frames_bar`] for work that learns its frame count when it starts (a `prepare_tree`
/// reports `(frames done, frames in the tree)`).
pub struct FramesBar(indicatif::ProgressBar);

impl FramesBar {
    /// A hidden bar until the first [`FramesBar::advance`].
    pub fn new() -> anyhow::Result<Self> {
        Ok(Self(frames_bar(0)?))
    }

    /// `done` more frames of `total`.
    pub fn advance(&self, done: usize, total: usize) {
        if self.0.length() != Some(total as u64) {
            self.0.set_length(total as u64);
            if total >= BAR_MIN_FRAMES {
                self.0
                    .set_draw_target(indicatif::ProgressDrawTarget::stderr());
            }
        }
        self.0.inc(done as u64);
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.0.finish_and_clear();
    }
}

/// What `check ho3d|obman|dexycb` print: the report, then `OK`, or an error counting the
/// `errors` (which are `what`) of `root`.
pub fn finish_check(
    report: &impl std::fmt::Display,
    errors: usize,
    what: &str,
    root: &Path,
) -> anyhow::Result<()> {
    print!("{report}");
    if errors > 0 {
        anyhow::bail!("{errors} {what} in {}", root.display());
    }
    println!("OK");
    Ok(())
}

/// What every `prepare` prints after its table: the skipped frames (the first reasons; all of
/// them are in `summary.json`) and where it wrote; an error when every frame of a split was
/// refused (the files are written first, so the summary has every reason).
pub fn finish_prepare(prepared: &impl hope_data::Export, out: &Path) -> anyhow::Result<()> {
    print!("{}", prepared.skip_report());
    println!("wrote {}", out.display());
    prepared.check_refusals()?;
    Ok(())
}

/// This process's peak resident memory (`VmHWM` of `/proc/self/status`), MB; `None` where the
/// system has no such file.
pub fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .trim()
        .strip_suffix("kB")?
        .trim()
        .parse()
        .ok()?;
    Some(kb / 1024.0)
}

/// One of `--parts train,val,test` (`prepare dexycb|h2o`).
pub fn parse_part(s: &str) -> Result<hope_data::Part, String> {
    hope_data::Part::parse(s.trim())
        .ok_or_else(|| format!("expected train, val or test, got '{s}'"))
}
