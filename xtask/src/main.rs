//! `cargo xtask <task>`: the hope-rs pipelines. One file per task; this file only parses flags.

mod bench;
mod corners;
mod demo;
mod eval;
mod fpha;
mod fsutil;
mod fuzz;
mod ho3d;
mod npy;
mod obman;
mod predict;
mod score;
mod tidy;

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use hope_geom::ObbMethod;

#[derive(Parser)]
#[command(name = "cargo xtask", about = "hope-rs tasks")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Runs the main job end to end on data the project generates itself.
    Demo {
        /// A few frames only (what CI runs).
        #[arg(long)]
        quick: bool,
        /// Where the generated data and results go.
        #[arg(long, default_value = "target/hope-demo")]
        out: PathBuf,
    },
    /// Writes a synthetic dataset tree.
    #[command(subcommand)]
    Synth(Dataset<fpha::SynthArgs, ho3d::SynthArgs, obman::SynthArgs>),
    /// Turns a dataset tree into HOPE `.npy` files and `summary.json`.
    #[command(subcommand)]
    Prepare(Dataset<fpha::PrepareArgs, ho3d::PrepareArgs, obman::PrepareArgs>),
    /// Validates a dataset tree without writing anything.
    #[command(subcommand)]
    Check(Dataset<RootArg, ho3d::CheckArgs, obman::CheckArgs>),
    /// Draws one frame's annotation on its colour image.
    #[command(subcommand)]
    Overlay(FphaOnly<OverlayArgs>),
    /// Prints the 8 box corners of a mesh (PLY or OBJ) as JSON, in the model frame.
    Corners {
        /// The mesh file.
        #[arg(long)]
        mesh: PathBuf,
        /// Multiplies vertices (1000 turns FPHA's metres into its annotations' mm).
        #[arg(long, default_value_t = 1.0)]
        scale: f64,
        /// pca | min-volume (official, trimesh) | min-volume-exact | aabb.
        #[arg(long, default_value = "pca")]
        obb: ObbMethod,
    },
    /// Times a pipeline on generated data against the official script.
    #[command(subcommand)]
    Bench(BenchTarget),
    /// Fuzzes a parser (needs cargo-fuzz).
    #[command(subcommand)]
    Fuzz(FuzzTarget),
    /// Scores predicted 3D keypoints against ground truth (N×K×3 .npy, K = 21 or 29).
    Score(score::ScoreArgs),
    /// Runs a HOPE-Net / Graph U-Net / GraphNet checkpoint over images or 2D keypoints.
    Predict(predict::PredictArgs),
    /// Runs a checkpoint over a HOPE `.npy` split and writes the report (optionally with the
    /// 2D-noise robustness experiment).
    Eval(eval::EvalArgs),
}

/// The dataset a task applies to.
#[derive(Subcommand)]
enum Dataset<F: clap::Args, H: clap::Args, O: clap::Args> {
    /// First-Person Hand Action benchmark.
    Fpha(F),
    /// HO-3D v2 / v3.
    Ho3d(H),
    /// ObMan (synthetic; needs a local ShapeNetCore.v2).
    Obman(O),
}

/// What to benchmark.
#[derive(Subcommand)]
enum BenchTarget {
    /// FPHA annotation export against the official script.
    Fpha(bench::BenchArgs),
    /// Decoding HO-3D meta pickles against CPython.
    Pickle(bench::PickleBenchArgs),
}

/// What to fuzz.
#[derive(Subcommand)]
enum FuzzTarget {
    /// The pickle reader.
    Pickle(fuzz::FuzzArgs),
}

/// Tasks implemented for FPHA.
#[derive(Subcommand)]
enum FphaOnly<F: clap::Args> {
    /// First-Person Hand Action benchmark.
    Fpha(F),
}

#[derive(clap::Args)]
struct RootArg {
    /// The dataset root.
    #[arg(long)]
    root: PathBuf,
}

#[derive(clap::Args)]
struct OverlayArgs {
    /// The dataset root.
    #[arg(long)]
    root: PathBuf,
    /// Subject_N/<action>/<seq>/<frame>.
    #[arg(long)]
    frame: String,
    /// Output image (PNG; an SVG is written beside it).
    #[arg(long)]
    out: PathBuf,
    /// Box method for the corners.
    #[arg(long, default_value = "pca")]
    obb: ObbMethod,
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().task {
        Task::Demo { quick, out } => demo::run(quick, &out),
        Task::Synth(Dataset::Fpha(a)) => fpha::run_synth(&a),
        Task::Synth(Dataset::Ho3d(a)) => ho3d::run_synth(&a),
        Task::Synth(Dataset::Obman(a)) => obman::run_synth(&a),
        Task::Prepare(Dataset::Fpha(a)) => fpha::run_prepare(&a).map(|_| ()),
        Task::Prepare(Dataset::Ho3d(a)) => ho3d::run_prepare(&a).map(|_| ()),
        Task::Prepare(Dataset::Obman(a)) => obman::run_prepare(&a).map(|_| ()),
        Task::Check(Dataset::Fpha(a)) => fpha::run_check(&a.root),
        Task::Check(Dataset::Ho3d(a)) => ho3d::run_check(&a),
        Task::Check(Dataset::Obman(a)) => obman::run_check(&a),
        Task::Overlay(FphaOnly::Fpha(a)) => fpha::run_overlay(&a.root, &a.frame, a.obb, &a.out),
        Task::Corners { mesh, scale, obb } => corners::run(&mesh, scale, obb),
        Task::Score(a) => score::run(&a),
        Task::Predict(a) => predict::run(&a),
        Task::Eval(a) => eval::run(&a),
        Task::Fuzz(FuzzTarget::Pickle(a)) => fuzz::run_pickle(&a),
        Task::Bench(BenchTarget::Fpha(a)) => bench::run(&a),
        Task::Bench(BenchTarget::Pickle(a)) => bench::run_pickle(&a),
    }
}
