//! `cargo xtask <task>`: the hope-rs pipelines. One file per task; [`cli`] holds the flags and
//! this file only dispatches.
#![forbid(unsafe_code)]

mod ablate;
mod bench;
mod cli;
mod corners;
mod demo;
mod dexycb;
mod eval;
mod export;
mod fpha;
mod fsutil;
mod fuzz;
mod h2o;
mod ho3d;
mod npy;
mod obman;
mod predict;
mod score;
mod tidy;
mod train;

use clap::Parser;
use cli::{BenchTarget, Cli, Dataset, ExportTarget, FphaOnly, FuzzTarget, Task};

fn main() -> anyhow::Result<()> {
    // Before any thread starts: freed training buffers stay in the heap for the next step.
    hope_train::memory::reuse_freed_memory();
    match Cli::parse().task {
        Task::Demo { quick, out } => demo::run(quick, &out),
        Task::Synth(Dataset::Fpha(a)) => fpha::run_synth(&a),
        Task::Synth(Dataset::Ho3d(a)) => ho3d::run_synth(&a),
        Task::Synth(Dataset::Obman(a)) => obman::run_synth(&a),
        Task::Synth(Dataset::Dexycb(a)) => dexycb::run_synth(&a),
        Task::Synth(Dataset::H2o(a)) => h2o::run_synth(&a),
        Task::Prepare(Dataset::Fpha(a)) => fpha::run_prepare(&a).map(|_| ()),
        Task::Prepare(Dataset::Ho3d(a)) => ho3d::run_prepare(&a).map(|_| ()),
        Task::Prepare(Dataset::Obman(a)) => obman::run_prepare(&a).map(|_| ()),
        Task::Prepare(Dataset::Dexycb(a)) => dexycb::run_prepare(&a).map(|_| ()),
        Task::Prepare(Dataset::H2o(a)) => h2o::run_prepare(&a).map(|_| ()),
        Task::Check(Dataset::Fpha(a)) => fpha::run_check(&a.root),
        Task::Check(Dataset::Ho3d(a)) => ho3d::run_check(&a),
        Task::Check(Dataset::Obman(a)) => obman::run_check(&a),
        Task::Check(Dataset::Dexycb(a)) => dexycb::run_check(&a),
        Task::Check(Dataset::H2o(a)) => h2o::run_check(&a),
        Task::Overlay(FphaOnly::Fpha(a)) => {
            fpha::run_overlay(&a.root, &a.frame, a.obb, &a.out).map(|_| ())
        }
        Task::Corners { mesh, scale, obb } => corners::run(&mesh, scale, obb),
        Task::Score(a) => score::run(&a),
        Task::Export(ExportTarget::Dexycb(a)) => export::run_dexycb(&a).map(|_| ()),
        Task::Predict(a) => predict::run(&a),
        Task::Eval(a) => eval::run(&a),
        Task::Train(a) => train::run(&a),
        Task::Ablate(a) => ablate::run(&a),
        Task::Fuzz(FuzzTarget::Pickle(a)) => fuzz::run(&fuzz::PICKLE, &a),
        Task::Fuzz(FuzzTarget::Checkpoint(a)) => fuzz::run(&fuzz::CHECKPOINT, &a),
        Task::Bench(BenchTarget::Fpha(a)) => bench::run(&a),
        Task::Bench(BenchTarget::Dexycb(a)) => bench::run_dexycb(&a),
        Task::Bench(BenchTarget::Pickle(a)) => bench::run_pickle(&a),
        Task::Bench(BenchTarget::Model(a)) => bench::run_model(&a),
    }
}
