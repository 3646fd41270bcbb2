//! The command line of `cargo xtask`: one subcommand per task.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::{
    ablate, bench, dexycb, eval, export, fpha, fuzz, h2o, ho3d, obman, predict, score, train,
};
use hope_geom::ObbMethod;

#[derive(Parser)]
#[command(name = "cargo xtask", about = "hope-rs tasks")]
pub struct Cli {
    #[command(subcommand)]
    pub task: Task,
}

#[derive(Subcommand)]
pub enum Task {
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
    Synth(
        Dataset<
            fpha::SynthArgs,
            ho3d::SynthArgs,
            obman::SynthArgs,
            dexycb::SynthArgs,
            h2o::SynthArgs,
        >,
    ),
    /// Turns a dataset tree into HOPE `.npy` files and `summary.json`.
    #[command(subcommand)]
    Prepare(
        Dataset<
            fpha::PrepareArgs,
            ho3d::PrepareArgs,
            obman::PrepareArgs,
            dexycb::PrepareArgs,
            h2o::PrepareArgs,
        >,
    ),
    /// Validates a dataset tree without writing anything.
    #[command(subcommand)]
    Check(Dataset<RootArg, ho3d::CheckArgs, obman::CheckArgs, dexycb::CheckArgs, h2o::CheckArgs>),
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
    /// Scores predicted 3D keypoints against ground truth (N×K×3 .npy, K = 21 or 29), or a
    /// dataset's own results file as its evaluator does (`--protocol dexycb`).
    Score(score::ScoreArgs),
    /// Writes predictions as a dataset's submission file.
    #[command(subcommand)]
    Export(ExportTarget),
    /// Runs a HOPE-Net / Graph U-Net / GraphNet checkpoint over images or 2D keypoints.
    Predict(predict::PredictArgs),
    /// Runs a checkpoint over a HOPE `.npy` split and writes the report (optionally with the
    /// 2D-noise robustness experiment).
    Eval(eval::EvalArgs),
    /// Trains HOPE-Net or a 2D → 3D network (the official or the paper's recipe), resumable.
    Train(Box<train::TrainArgs>),
    /// The paper's ablations (Tables 1–3, robustness) on a HOPE `.npy` folder.
    Ablate(ablate::AblateArgs),
}

/// The dataset a task applies to.
#[derive(Subcommand)]
pub enum Dataset<F: clap::Args, H: clap::Args, O: clap::Args, D: clap::Args, T: clap::Args> {
    /// First-Person Hand Action benchmark.
    Fpha(F),
    /// HO-3D v2 / v3.
    Ho3d(H),
    /// ObMan (synthetic; needs a local ShapeNetCore.v2).
    Obman(O),
    /// DexYCB (the toolkit's s0–s3 splits).
    Dexycb(D),
    /// H2O (two hands; the release's pose lists).
    H2o(T),
}

/// What to benchmark.
#[derive(Subcommand)]
pub enum BenchTarget {
    /// FPHA annotation export against the official script.
    Fpha(bench::BenchArgs),
    /// DexYCB export against a Python loop on the toolkit's reading path.
    Dexycb(bench::DexycbBenchArgs),
    /// Decoding HO-3D meta pickles against CPython.
    Pickle(bench::PickleBenchArgs),
    /// HOPE-Net's image path (forward, training step, input pipeline) against PyTorch eager.
    Model(bench::ModelBenchArgs),
}

/// Which submission file to write.
#[derive(Subcommand)]
pub enum ExportTarget {
    /// DexYCB's HPE results file (`id,x1,y1,z1,…` in mm).
    Dexycb(export::DexycbArgs),
}

/// What to fuzz.
#[derive(Subcommand)]
pub enum FuzzTarget {
    /// The pickle reader.
    Pickle(fuzz::FuzzArgs),
    /// PyTorch checkpoint loading (zip and legacy).
    Checkpoint(fuzz::FuzzArgs),
}

/// Tasks implemented for FPHA.
#[derive(Subcommand)]
pub enum FphaOnly<F: clap::Args> {
    /// First-Person Hand Action benchmark.
    Fpha(F),
}

#[derive(clap::Args)]
pub struct RootArg {
    /// The dataset root.
    #[arg(long)]
    pub root: PathBuf,
}

#[derive(clap::Args)]
pub struct OverlayArgs {
    /// The dataset root.
    #[arg(long)]
    pub root: PathBuf,
    /// Subject_N/<action>/<seq>/<frame>.
    #[arg(long)]
    pub frame: String,
    /// Output image (PNG; an SVG is written beside it).
    #[arg(long)]
    pub out: PathBuf,
    /// Box method for the corners.
    #[arg(long, default_value = "pca")]
    pub obb: ObbMethod,
}
