//! The image path's speed beside PyTorch's, in one run: HOPE-Net forward passes in the
//! inference engine, one training step as hope-train's end-to-end stage runs it, and the input
//! pipeline (1920×1080 JPEG → 224² network input), each with its baseline in this project (Burn's
//! own ops) and, when given an official HOPE checkout and a Python with torch and torchvision,
//! PyTorch eager on the same shapes ([`hope_model::PYTORCH_BENCH_SCRIPT`], which imports the
//! official modules; none of their code is copied).
//!
//! Timings are medians of repeated runs after a warm-up (milliseconds), pipeline rates the best
//! pass (frames/s), on rayon's global pool (all cores) and PyTorch with as many threads. Only
//! ratios measured in the same run mean anything on a noisy machine. The criterion benches
//! (`hope-model/benches/model.rs`, `hope-train/benches/pipeline.rs`) time the same rows.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use hope_model::burn::prelude::*;
use hope_model::burn::tensor::Distribution;
use hope_model::hopenet::{HopeNet, HopeNetConfig};
use hope_model::inference::HopeNetInference;
use hope_model::resnet::ResNetDepth;

use crate::pipeline::ImageSource;
use crate::step::EndToEndStep;
use crate::{Result, TrainError};

mod frames;

pub use frames::{copied_jpegs, textured_jpegs, PIPELINE_FRAMES};
use frames::{generated_jpegs, given_jpegs};

/// Side of the network input in every row (the paper's).
pub const IMAGE_SIDE: usize = 224;
// Issue #13's targets, as speed-ups over PyTorch eager.
/// HOPE-Net-ResNet10's forward, batch 1 and 16.
const TARGET_RESNET10_FORWARD: f64 = 1.5;
/// HOPE-Net-ResNet50's forward (the official model), batch 1.
const TARGET_RESNET50_FORWARD: f64 = 1.0;
/// One training step, batch 8.
const TARGET_TRAIN_STEP: f64 = 1.0;
/// The input pipeline (against PIL + torchvision).
const TARGET_PIPELINE: f64 = 2.0;

/// What [`side_by_side`] runs.
#[derive(Debug, Clone)]
pub struct SpeedOptions {
    /// A checkout of the official HOPE code (`models/hopenet.py`, …) for the PyTorch column;
    /// `None`: our columns only.
    pub hope: Option<PathBuf>,
    /// The Python that runs the PyTorch column (needs torch and torchvision).
    pub python: PathBuf,
    /// Working folder (the pipeline rows' JPEGs, the script).
    pub work: PathBuf,
    /// JPEGs for the pipeline rows: the first [`PIPELINE_FRAMES`] `.jpg`/`.jpeg` files under
    /// this folder (searched recursively, in path order; an FPHA tree's `Video_files` will do),
    /// copied into `WORK/frames` so that both sides read the same files. `None`: textured
    /// 1920×1080 frames generated anew ([`textured_jpegs`]), whose noise-like content makes
    /// them ~2.3 MB each, a worst case for Huffman decoding.
    pub frames: Option<PathBuf>,
    /// Fewer repetitions (3 instead of 10), for a smoke run.
    pub quick: bool,
    /// Rounds of (our rows, then PyTorch's); each number in the table is the median over the
    /// rounds. One round times our side and PyTorch's minutes apart, and on a shared machine a
    /// neighbour's load can come and go in between (one such run read 0.51× where the runs
    /// before and after read 1.30×); alternating sides and taking medians lets one disturbed
    /// round pass. At least 1.
    pub rounds: usize,
}

/// Rounds [`side_by_side`] runs unless told otherwise.
pub const DEFAULT_ROUNDS: usize = 3;

/// A row's unit, which also says which way is faster.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Unit {
    /// Median milliseconds per call: lower is faster.
    Ms,
    /// Frames per second: higher is faster.
    FramesPerSecond,
}

impl Unit {
    fn suffix(self) -> &'static str {
        match self {
            Unit::Ms => "ms",
            Unit::FramesPerSecond => "frames/s",
        }
    }

    /// How many times faster `a` is than `b`.
    pub fn speedup(self, a: f64, b: f64) -> f64 {
        match self {
            Unit::Ms => b / a,
            Unit::FramesPerSecond => a / b,
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SpeedRow {
    /// The criterion id (`hopenet_resnet10/inference_engine_b1`, …).
    pub id: String,
    /// The PyTorch script's id for the same work.
    pub pytorch_id: String,
    /// What it times, in words.
    pub what: String,
    /// The unit of the numbers (ms, or frames per second).
    pub unit: Unit,
    /// Our number.
    pub ours: f64,
    /// The same work on this project's baseline path, and what that is.
    pub baseline: Option<(String, f64)>,
    /// PyTorch's number, when it ran.
    pub pytorch: Option<f64>,
    /// The target speed-up over PyTorch (issue #13).
    pub target: f64,
}

impl SpeedRow {
    /// How many times faster than PyTorch we are.
    pub fn ratio(&self) -> Option<f64> {
        self.pytorch.map(|p| self.unit.speedup(self.ours, p))
    }
}

/// [`side_by_side`]'s result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SpeedTable {
    /// Threads on our side (rayon's global pool) and given to PyTorch.
    pub threads: usize,
    /// torch and torchvision versions, when PyTorch ran.
    pub pytorch_versions: Option<String>,
    /// Rounds each number is the median of ([`SpeedOptions::rounds`]).
    pub rounds: usize,
    /// The rows, in the order they were timed.
    pub rows: Vec<SpeedRow>,
}

impl SpeedTable {
    /// The table as Markdown, a ratio column and whether each target is met.
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| row | ours | baseline | PyTorch | ours / PyTorch | target |\n|---|---:|---:|---:|---:|---:|\n",
        );
        for r in &self.rows {
            let u = r.unit.suffix();
            let baseline = r
                .baseline
                .as_ref()
                .map_or("–".into(), |(what, v)| format!("{v:.1} {u} ({what})"));
            let pytorch = r.pytorch.map_or("–".into(), |v| format!("{v:.1} {u}"));
            let ratio = r.ratio().map_or("–".into(), |q| {
                let met = if q >= r.target { "met" } else { "not met" };
                format!("**{q:.2}×** ({met})")
            });
            s += &format!(
                "| `{}` ({}) | {:.1} {u} | {baseline} | {pytorch} | {ratio} | ≥ {:.1}× |\n",
                r.id, r.what, r.ours, r.target
            );
        }
        s
    }
}

/// Times every row on our side, then (with [`SpeedOptions::hope`]) PyTorch's, for
/// [`SpeedOptions::rounds`] rounds, and returns the table of medians. `progress` hears which
/// row is running.
pub fn side_by_side(options: &SpeedOptions, mut progress: impl FnMut(&str)) -> Result<SpeedTable> {
    if options.rounds == 0 {
        return Err(TrainError::Config(
            "speed: rounds must be at least 1".into(),
        ));
    }
    let reps = if options.quick { 3 } else { 10 };
    std::fs::create_dir_all(&options.work).map_err(TrainError::io(&options.work))?;
    let frames = options.work.join("frames");
    let (paths, frames_what) = match &options.frames {
        Some(dir) => given_jpegs(dir, &frames)?,
        None => generated_jpegs(&frames)?,
    };
    let threads = rayon::current_num_threads();
    let mut rounds: Vec<Vec<SpeedRow>> = Vec::new();
    let mut pytorch_versions = None;
    for round in 1..=options.rounds {
        let mut say = |row: &str| progress(&format!("round {round}/{}: {row}", options.rounds));
        let mut rows = model_rows(reps, &mut say);
        rows.extend(pipeline_rows(&paths, &frames_what, reps, &mut say)?);
        if let Some(hope) = &options.hope {
            say("PyTorch eager (the official modules)");
            let json = run_pytorch(options, hope, &frames, threads)?;
            for row in &mut rows {
                row.pytorch = json[row.pytorch_id.as_str()].as_f64();
            }
            pytorch_versions = Some(format!(
                "torch {}, torchvision {}",
                json["torch"].as_str().unwrap_or("?"),
                json["torchvision"].as_str().unwrap_or("?")
            ));
        }
        rounds.push(rows);
    }
    Ok(SpeedTable {
        threads,
        pytorch_versions,
        rounds: rounds.len(),
        rows: median_rows(rounds),
    })
}

/// Row by row, the median over rounds of our number, the baseline's and PyTorch's (the upper
/// median for an even count; PyTorch's over the rounds where it gave the row).
fn median_rows(rounds: Vec<Vec<SpeedRow>>) -> Vec<SpeedRow> {
    let Some(first) = rounds.first() else {
        return Vec::new();
    };
    (0..first.len())
        .map(|i| {
            let all: Vec<&SpeedRow> = rounds.iter().filter_map(|r| r.get(i)).collect();
            let mut row = all[0].clone();
            row.ours = median(all.iter().map(|r| r.ours).collect()).unwrap_or(row.ours);
            if let Some((what, _)) = &row.baseline {
                let values = all.iter().filter_map(|r| r.baseline.as_ref().map(|b| b.1));
                row.baseline = median(values.collect()).map(|v| (what.clone(), v));
            }
            row.pytorch = median(all.iter().filter_map(|r| r.pytorch).collect());
            row
        })
        .collect()
}

/// The median of `values` (the upper one for an even count); `None` when there are none.
fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied()
}

/// The median of `reps` timed calls of `f` (ms), after one untimed call.
fn median_ms(reps: usize, mut f: impl FnMut()) -> f64 {
    f();
    let times: Vec<f64> = (0..reps)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    median(times).expect("at least one timed call")
}

fn images(batch: usize, device: &Device) -> Tensor<4> {
    Tensor::random(
        [batch, 3, IMAGE_SIDE, IMAGE_SIDE],
        Distribution::Default,
        device,
    )
}

/// The forward rows (engine against Burn's model) and the training step.
fn model_rows(reps: usize, progress: &mut impl FnMut(&str)) -> Vec<SpeedRow> {
    let device = Device::flex();
    device.seed(2);
    let mut rows = Vec::new();
    for (depth, batch, target) in [
        (ResNetDepth::ResNet10, 1, TARGET_RESNET10_FORWARD),
        (ResNetDepth::ResNet10, 16, TARGET_RESNET10_FORWARD),
        (ResNetDepth::ResNet50, 1, TARGET_RESNET50_FORWARD),
    ] {
        let net: HopeNet = HopeNetConfig::with_depth(depth).init(&device);
        let x = images(batch, &device);
        let name = format!("hopenet_{}", depth.name());
        progress(&format!("{name} forward, batch {batch}"));
        let engine = HopeNetInference::new(&net).expect("a trainable-pooling Graph U-Net");
        let pixels = x
            .clone()
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32 images");
        let ours = median_ms(reps, || {
            std::hint::black_box(engine.forward(&pixels, IMAGE_SIDE, IMAGE_SIDE));
        });
        let burn = median_ms(reps.min(5), || {
            std::hint::black_box(net.forward(x.clone()).points3d.into_data());
        });
        rows.push(SpeedRow {
            id: format!("{name}/inference_engine_b{batch}"),
            pytorch_id: format!("{name}/forward_b{batch}"),
            what: format!("forward, batch {batch}, {IMAGE_SIDE}²"),
            unit: Unit::Ms,
            ours,
            baseline: Some((format!("Burn model, `{name}/forward_b{batch}`"), burn)),
            pytorch: None,
            target,
        });
    }
    progress("hopenet_resnet10 training step, batch 8");
    let mut step = EndToEndStep::new(ResNetDepth::ResNet10, 8, IMAGE_SIDE);
    let ours = median_ms(reps, || {
        step.run();
    });
    hope_model::ops::set_own_kernels(false);
    let burn = median_ms(reps.min(5), || {
        step.run();
    });
    hope_model::ops::set_own_kernels(true);
    rows.push(SpeedRow {
        id: "hopenet_resnet10/train_step_b8".into(),
        pytorch_id: "hopenet_resnet10/train_step_b8".into(),
        what: format!("forward + three-part loss + backward + Adam, batch 8, {IMAGE_SIDE}²"),
        unit: Unit::Ms,
        ours,
        baseline: Some((
            "Burn's conv2d/BatchNorm, `train_step_b8_burn_conv`".into(),
            burn,
        )),
        pytorch: None,
        target: TARGET_TRAIN_STEP,
    });
    rows
}

/// The input pipeline on all threads and on one.
fn pipeline_rows(
    paths: &[PathBuf],
    frames_what: &str,
    reps: usize,
    progress: &mut impl FnMut(&str),
) -> Result<Vec<SpeedRow>> {
    progress("input pipeline");
    let source = ImageSource::new(paths.to_vec(), IMAGE_SIDE as u32, None);
    let all: Vec<usize> = (0..paths.len()).collect();
    let fps = |reps: usize| -> Result<f64> {
        let mut best = f64::INFINITY;
        for _ in 0..=reps {
            let start = Instant::now();
            std::hint::black_box(source.batch(&all)?);
            best = best.min(start.elapsed().as_secs_f64());
        }
        Ok(paths.len() as f64 / best)
    };
    let threads = rayon::current_num_threads();
    let many = fps(reps)?;
    let one_pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| TrainError::Config(format!("a one-thread pool: {e}")))?;
    let one = one_pool.install(|| fps(reps))?;
    let row = |n: usize, ours: f64| {
        let (threads, processes) = if n == 1 {
            ("1 thread".to_string(), "1 process".to_string())
        } else {
            (format!("{n} threads"), format!("{n} processes"))
        };
        let id = format!("pipeline/jpeg1080_to_224_fps_{}", threads.replace(' ', ""));
        SpeedRow {
            pytorch_id: id.clone(),
            id,
            what: format!(
                "{frames_what} → {IMAGE_SIDE}² input, {threads}; PyTorch: PIL + Resize + ToTensor, {processes}"
            ),
            unit: Unit::FramesPerSecond,
            ours,
            baseline: None,
            pytorch: None,
            target: TARGET_PIPELINE,
        }
    };
    Ok(vec![row(threads, many), row(1, one)])
}

/// Runs the PyTorch script and parses its JSON.
fn run_pytorch(
    options: &SpeedOptions,
    hope: &Path,
    frames: &Path,
    threads: usize,
) -> Result<serde_json::Value> {
    let script = options.work.join("pytorch_hopenet.py");
    std::fs::write(&script, hope_model::PYTORCH_BENCH_SCRIPT).map_err(TrainError::io(&script))?;
    let mut cmd = Command::new(&options.python);
    cmd.arg(&script)
        .arg("--hope")
        .arg(hope)
        .arg("--threads")
        .arg(threads.to_string())
        .arg("--frames")
        .arg(frames);
    if options.quick {
        cmd.arg("--quick");
    }
    let out = cmd.output().map_err(TrainError::io(&options.python))?;
    let failed = |message: String| TrainError::Io {
        path: options.python.clone(),
        message,
    };
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = stderr.lines().rev().take(5).collect();
        return Err(failed(format!(
            "{} failed ({}): {}",
            script.display(),
            out.status,
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        )));
    }
    serde_json::from_slice(&out.stdout)
        .map_err(|e| failed(format!("{}'s output is not JSON: {e}", script.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speedups_follow_the_unit() {
        assert_eq!(Unit::Ms.speedup(10.0, 20.0), 2.0);
        assert_eq!(Unit::FramesPerSecond.speedup(10.0, 20.0), 0.5);
    }

    #[test]
    fn each_number_is_the_median_over_rounds() {
        let row = |ours, baseline, pytorch| SpeedRow {
            id: "a/b".into(),
            pytorch_id: "a/b".into(),
            what: "x".into(),
            unit: Unit::Ms,
            ours,
            baseline: Some(("burn".into(), baseline)),
            pytorch,
            target: 1.5,
        };
        // The second round was disturbed on our side, the third on PyTorch's.
        let rows = median_rows(vec![
            vec![row(10.0, 30.0, Some(15.0))],
            vec![row(25.0, 60.0, Some(16.0))],
            vec![row(11.0, 31.0, Some(40.0))],
        ]);
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0].ours, 11.0);
        assert_eq!(rows[0].baseline, Some(("burn".into(), 31.0)));
        assert_eq!(rows[0].pytorch, Some(16.0));
        // A row PyTorch gave in no round has no PyTorch number.
        let rows = median_rows(vec![vec![row(1.0, 2.0, None)], vec![row(3.0, 4.0, None)]]);
        assert_eq!(rows[0].pytorch, None);
        assert_eq!(rows[0].ours, 3.0);
        assert!(median_rows(Vec::new()).is_empty());
    }

    #[test]
    fn no_rounds_is_refused() {
        let options = SpeedOptions {
            hope: None,
            python: PathBuf::from("python3"),
            work: std::env::temp_dir(),
            quick: true,
            rounds: 0,
            frames: None,
        };
        let err = side_by_side(&options, |_| {}).unwrap_err().to_string();
        assert!(err.contains("rounds must be at least 1"), "{err}");
    }

    #[test]
    fn the_table_marks_each_target() {
        let row = |ours, pytorch| SpeedRow {
            id: "a/b".into(),
            pytorch_id: "a/b".into(),
            what: "x".into(),
            unit: Unit::Ms,
            ours,
            baseline: None,
            pytorch,
            target: 1.5,
        };
        let table = SpeedTable {
            threads: 2,
            pytorch_versions: None,
            rounds: 1,
            rows: vec![
                row(10.0, Some(20.0)),
                row(10.0, Some(12.0)),
                row(10.0, None),
            ],
        };
        let md = table.markdown();
        assert!(md.contains("**2.00×** (met)"), "{md}");
        assert!(md.contains("**1.20×** (not met)"), "{md}");
        assert_eq!(md.lines().count(), 5, "{md}");
    }

    #[test]
    fn a_python_that_fails_is_reported_with_its_stderr() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-speed");
        let options = SpeedOptions {
            hope: Some(dir.clone()),
            python: PathBuf::from("sh"),
            work: dir.clone(),
            quick: true,
            rounds: 1,
            frames: None,
        };
        std::fs::create_dir_all(&dir).unwrap();
        // `sh` runs the Python script as a shell script, which fails on its first line.
        let err = run_pytorch(&options, &dir, &dir, 2)
            .unwrap_err()
            .to_string();
        assert!(err.contains("pytorch_hopenet.py failed"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
