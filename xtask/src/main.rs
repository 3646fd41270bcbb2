//! `cargo xtask <task>`: the hope-rs pipelines. One file per task; this file only parses flags.

mod corners;
mod demo;
mod fsutil;
mod npy;
mod score;
mod tidy;

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use hope_eval::Alignment;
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
    /// Prints the 8 box corners of a mesh (PLY or OBJ) as JSON, in the model frame.
    Corners {
        /// The mesh file.
        #[arg(long)]
        mesh: PathBuf,
        /// Multiplies vertices (1000 turns FPHA's metres into its annotations' mm).
        #[arg(long, default_value_t = 1.0)]
        scale: f64,
        /// pca | min-volume | trimesh | aabb.
        #[arg(long, default_value = "pca")]
        obb: ObbMethod,
    },
    /// Scores predicted 3D keypoints against ground truth (N×K×3 .npy, K = 21 or 29).
    Score {
        /// Predictions.
        #[arg(long)]
        pred: PathBuf,
        /// Ground truth.
        #[arg(long)]
        gt: PathBuf,
        /// none | root | procrustes | scale-trans.
        #[arg(long, default_value = "none")]
        align: Alignment,
        /// Units of both arrays.
        #[arg(long, value_enum, default_value = "mm")]
        units: score::Units,
        /// Joint order of both arrays.
        #[arg(long, value_enum, default_value = "hope")]
        order: score::Order,
        /// Score the wrist only (HO-3D evaluation frames).
        #[arg(long)]
        wrist_only: bool,
        /// Also write a report folder (metrics, CSVs, report.md, plots).
        #[arg(long)]
        report: Option<PathBuf>,
    },
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().task {
        Task::Demo { quick, out } => demo::run(quick, &out),
        Task::Corners { mesh, scale, obb } => corners::run(&mesh, scale, obb),
        Task::Score {
            pred,
            gt,
            align,
            units,
            order,
            wrist_only,
            report,
        } => score::run(&score::ScoreArgs {
            pred,
            gt,
            align,
            units,
            order,
            wrist_only,
            report,
        }),
    }
}
