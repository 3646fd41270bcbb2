//! `cargo xtask {synth,prepare,check} h2o …`.

use std::path::PathBuf;

use hope_data::h2o::{prepare_tree, write_tree, Hands, PrepareOptions, Prepared, SynthConfig};
use hope_data::{Export, Part};

use crate::fsutil::{finish_check, finish_prepare, FramesBar};

/// Flags of `prepare h2o`.
#[derive(clap::Args, Debug, Clone)]
pub struct PrepareArgs {
    /// The H2O root (subject1/ … subject4/ and the release's pose_lists/).
    #[arg(long)]
    pub root: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// The camera: 4 (egocentric, default) or a fixed one, 0–3.
    #[arg(long, default_value_t = hope_data::h2o::EGO_CAMERA)]
    pub cam: u8,
    /// right | left | both (both: the right hand's 29-node files and 50-node `-both-` files).
    #[arg(long, default_value = "right")]
    pub hand: Hands,
    /// The parts to write, comma-separated.
    #[arg(long, default_value = "train,val,test", value_delimiter = ',', value_parser = crate::fsutil::parse_part)]
    pub parts: Vec<Part>,
    /// A skipped frame is an error instead.
    #[arg(long)]
    pub strict: bool,
}

pub fn run_prepare(a: &PrepareArgs) -> anyhow::Result<Prepared> {
    let options = PrepareOptions {
        camera: a.cam,
        hands: a.hand,
        parts: a.parts.clone(),
        strict: a.strict,
    };
    let bar = FramesBar::new()?;
    let p = prepare_tree(&a.root, &a.out, &options, |n, total| bar.advance(n, total))?;
    bar.finish();
    println!("cam{} --hand {}", a.cam, a.hand.name());
    for (part, d) in &p.parts {
        println!(
            "{:<5} {:>7} frames of {:>7} listed (left hand unannotated {}, right {}, no object {}){}",
            part.name(),
            p.kept(*part),
            d.listed,
            d.left_unannotated,
            d.right_unannotated,
            d.no_object,
            d.both
                .as_ref()
                .map_or(String::new(), |b| format!("; both hands: {}", b.images.len()))
        );
    }
    finish_prepare(&p, &a.out)?;
    Ok(p)
}

/// Flags of `check h2o`.
#[derive(clap::Args, Debug, Clone)]
pub struct CheckArgs {
    /// The H2O root.
    #[arg(long)]
    pub root: PathBuf,
    /// The camera whose files are checked.
    #[arg(long, default_value_t = hope_data::h2o::EGO_CAMERA)]
    pub cam: u8,
}

/// `check h2o --root DIR [--cam 4]`: prints the report; fails on any problem.
pub fn run_check(a: &CheckArgs) -> anyhow::Result<()> {
    let report = hope_data::h2o::check(&a.root, a.cam)?;
    finish_check(
        &report,
        report.problems(),
        "problem(s): malformed or missing files",
        &a.root,
    )
}

/// Flags of `synth h2o`.
#[derive(clap::Args, Debug, Clone)]
pub struct SynthArgs {
    /// Where to write the tree.
    #[arg(long)]
    pub out: PathBuf,
    /// Sequences per scene (4 subjects × 6 scenes).
    #[arg(long, default_value_t = 1)]
    pub sequences: u32,
    /// Frames per sequence (5 cameras each).
    #[arg(long, default_value_t = 3)]
    pub frames: u32,
    /// Add quirks (unannotated hands, a background object, a 127-number hand_pose).
    #[arg(long)]
    pub quirks: bool,
}

pub fn run_synth(a: &SynthArgs) -> anyhow::Result<()> {
    let config = SynthConfig {
        sequences: a.sequences,
        frames: a.frames,
        quirks: a.quirks,
        ..SynthConfig::tiny()
    };
    let r = write_tree(&a.out, &config)?;
    println!(
        "wrote {} frames × 5 cameras (listed: {} train, {} val, {} test) to {}",
        r.frames,
        r.listed[0],
        r.listed[1],
        r.listed[2],
        a.out.display()
    );
    Ok(())
}
