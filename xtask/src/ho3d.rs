//! `cargo xtask {synth,prepare,check} ho3d …`.

use std::path::PathBuf;

use hope_data::ho3d::{prepare_tree, write_tree, PrepareOptions, Prepared, SynthConfig};
use hope_data::Part;

use crate::fsutil::{finish_check, finish_prepare, FramesBar};

/// Flags of `prepare ho3d`.
#[derive(clap::Args, Debug, Clone)]
pub struct PrepareArgs {
    /// The HO-3D root (holding train/ and evaluation/).
    #[arg(long)]
    pub root: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// A frame whose meta is unreadable or unannotated is an error instead of a reported skip.
    #[arg(long)]
    pub strict: bool,
}

pub fn run_prepare(a: &PrepareArgs) -> anyhow::Result<Prepared> {
    let options = PrepareOptions { strict: a.strict };
    let bar = FramesBar::new()?;
    let p = prepare_tree(&a.root, &a.out, &options, |n, total| bar.advance(n, total))?;
    bar.finish();
    for part in Part::ALL {
        let d = &p.parts[&part];
        println!(
            "{:<5} {:>7} frames ({})",
            part.name(),
            d.images.len(),
            if d.single { "float32" } else { "float64" }
        );
    }
    println!("frames with None values: {}", p.frames_with_none.len());
    if let Some(m) = p.corner_check_max_m {
        println!(
            "objCorners3D vs Rest·R(objRot)ᵀ + objTrans: max difference {:.2e} m",
            m
        );
    }
    finish_prepare(&p, &a.out)?;
    Ok(p)
}

/// Flags of `check ho3d`.
#[derive(clap::Args, Debug, Clone)]
pub struct CheckArgs {
    /// The HO-3D root.
    #[arg(long)]
    pub root: PathBuf,
    /// The YCB models folder (`<objName>/textured_simple.obj`): checks objCorners3DRest against
    /// each model's axis-aligned box.
    #[arg(long)]
    pub models: Option<PathBuf>,
}

/// `check ho3d --root DIR [--models DIR]`: prints the report; fails when a meta is malformed.
pub fn run_check(a: &CheckArgs) -> anyhow::Result<()> {
    let report = hope_data::ho3d::check(&a.root, a.models.as_deref())?;
    finish_check(
        &report,
        report.errors.len(),
        "unreadable or malformed meta file(s)",
        &a.root,
    )
}

/// Flags of `synth ho3d`.
#[derive(clap::Args, Debug, Clone)]
pub struct SynthArgs {
    /// Where to write the tree.
    #[arg(long)]
    pub out: PathBuf,
    /// Frames per sequence.
    #[arg(long, default_value_t = 5)]
    pub frames: u32,
    /// Add quirks (a frame with None labels, objRot of shape (3,), float64 joints).
    #[arg(long)]
    pub quirks: bool,
    /// `placeholder` (empty rgb files) or `render` (the hand and the box rendered, 640×480 PNG).
    #[arg(long, default_value = "placeholder", value_parser = parse_render_flag, action = clap::ArgAction::Set)]
    pub images: bool,
}

/// `--images` of `synth ho3d|obman`: `placeholder` → false, `render` → true.
pub fn parse_render_flag(s: &str) -> Result<bool, String> {
    match s {
        "placeholder" => Ok(false),
        "render" => Ok(true),
        _ => Err(format!("expected placeholder or render, got '{s}'")),
    }
}

pub fn run_synth(a: &SynthArgs) -> anyhow::Result<()> {
    let config = SynthConfig {
        frames: a.frames,
        quirks: a.quirks,
        render: a.images,
        ..SynthConfig::tiny()
    };
    let r = write_tree(&a.out, &config)?;
    println!(
        "wrote {} training and {} evaluation frames to {}",
        r.train_frames,
        r.evaluation_frames,
        a.out.display()
    );
    Ok(())
}
