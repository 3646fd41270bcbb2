//! `cargo xtask {synth,prepare,check} dexycb …`.

use std::path::PathBuf;

use hope_data::dexycb::{prepare_tree, write_tree, PrepareOptions, Prepared, Setup, SynthConfig};
use hope_data::{Export, Part};
use hope_geom::ObbMethod;

use crate::fsutil::{finish_check, finish_prepare, FramesBar};

/// Flags of `prepare dexycb`.
#[derive(clap::Args, Debug, Clone)]
pub struct PrepareArgs {
    /// The DexYCB root (`DEX_YCB_DIR`: the subject folders, calibration/, models/).
    #[arg(long)]
    pub root: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// The toolkit's setup: s0 (default), s1 (unseen subjects), s2 (unseen views), s3 (unseen
    /// objects).
    #[arg(long, default_value = "s0")]
    pub split: Setup,
    /// The parts to write, comma-separated (a tree with some subjects can write the parts they
    /// make up).
    #[arg(long, default_value = "train,val,test", value_delimiter = ',', value_parser = crate::fsutil::parse_part)]
    pub parts: Vec<Part>,
    /// pca | min-volume (trimesh) | min-volume-exact | aabb: how the grasped models are boxed.
    #[arg(long, default_value = "pca")]
    pub obb: ObbMethod,
    /// Mirror left-hand frames to right hands (x negated, pixels mirrored about the principal
    /// point); `hands-{part}.npy` keeps the original side.
    #[arg(long)]
    pub mirror_left: bool,
    /// An unreadable label, a missing colour frame or model is an error instead of a skip.
    #[arg(long)]
    pub strict: bool,
}

impl PrepareArgs {
    /// The library options these flags ask for.
    pub fn options(&self) -> PrepareOptions {
        PrepareOptions {
            setup: self.split,
            parts: self.parts.clone(),
            obb: self.obb,
            mirror_left: self.mirror_left,
            strict: self.strict,
        }
    }
}

pub fn run_prepare(a: &PrepareArgs) -> anyhow::Result<Prepared> {
    let bar = FramesBar::new()?;
    let p = prepare_tree(&a.root, &a.out, &a.options(), |n, total| {
        bar.advance(n, total)
    })?;
    bar.finish();
    println!("setup {} (--obb {})", a.split, a.obb);
    for (part, d) in &p.parts {
        println!(
            "{:<5} {:>7} frames of {:>7} ({} unlabelled left out, {} left-hand{})",
            part.name(),
            p.kept(*part),
            d.split_frames,
            d.unlabelled,
            d.left.iter().filter(|&&l| l).count(),
            if a.mirror_left { ", mirrored" } else { "" }
        );
    }
    if let Some(px) = p.joints_2d_check_px {
        println!("joint_2d vs projected joint_3d: max difference {px:.2e} px");
    }
    if let Some(mb) = crate::fsutil::peak_memory_mb() {
        println!("peak memory: {mb:.0} MB");
    }
    finish_prepare(&p, &a.out)?;
    Ok(p)
}

/// Flags of `check dexycb`.
#[derive(clap::Args, Debug, Clone)]
pub struct CheckArgs {
    /// The DexYCB root.
    #[arg(long)]
    pub root: PathBuf,
    /// The setup whose parts are checked.
    #[arg(long, default_value = "s0")]
    pub split: Setup,
}

/// `check dexycb --root DIR [--split s0]`: prints the report; fails on any problem.
pub fn run_check(a: &CheckArgs) -> anyhow::Result<()> {
    let report = hope_data::dexycb::check(&a.root, a.split)?;
    finish_check(
        &report,
        report.problems(),
        "problem(s): unreadable or malformed files, missing frames or models",
        &a.root,
    )
}

/// Flags of `synth dexycb`.
#[derive(clap::Args, Debug, Clone)]
pub struct SynthArgs {
    /// Where to write the tree.
    #[arg(long)]
    pub out: PathBuf,
    /// Frames per sequence and camera (each subject has 100 sequences × 8 cameras).
    #[arg(long, default_value_t = 1)]
    pub frames: u32,
    /// Subjects to write, 1–10, comma-separated (default all ten).
    #[arg(long, value_delimiter = ',')]
    pub subjects: Vec<usize>,
    /// Add quirks (unlabelled frames, left hands, a truncated label archive).
    #[arg(long)]
    pub quirks: bool,
    /// `placeholder` (a grey JPEG per frame) or `render` (the hand and the grasped object
    /// rendered through each camera, 640×480).
    #[arg(long, default_value = "placeholder", value_parser = crate::ho3d::parse_render_flag, action = clap::ArgAction::Set)]
    pub images: bool,
}

pub fn run_synth(a: &SynthArgs) -> anyhow::Result<()> {
    let mut config = SynthConfig {
        frames: a.frames,
        quirks: a.quirks,
        render: a.images,
        ..SynthConfig::tiny()
    };
    if !a.subjects.is_empty() {
        if let Some(bad) = a.subjects.iter().find(|&&s| !(1..=10).contains(&s)) {
            anyhow::bail!("--subjects {bad}: subjects are numbered 1–10");
        }
        config.subjects = a.subjects.iter().map(|s| s - 1).collect();
    }
    let r = write_tree(&a.out, &config)?;
    println!(
        "wrote {} sequences, {} frames ({} unlabelled, {} left-hand sequences) to {}",
        r.sequences,
        r.frames,
        r.unlabelled,
        r.left_sequences,
        a.out.display()
    );
    if let Some(t) = r.truncated {
        println!("truncated: {}", t.display());
    }
    Ok(())
}
