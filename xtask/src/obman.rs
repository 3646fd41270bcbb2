//! `cargo xtask {synth,prepare,check} obman …`.

use std::path::PathBuf;

use hope_data::obman::{check, prepare_tree, write_tree, PrepareOptions, Prepared, SynthConfig};
use hope_data::Part;
use hope_geom::ObbMethod;

use crate::fsutil::{finish_check, finish_prepare, FramesBar};

/// Flags of `prepare obman`.
#[derive(clap::Args, Debug, Clone)]
pub struct PrepareArgs {
    /// The ObMan root (holding train/, val/, test/).
    #[arg(long)]
    pub root: PathBuf,
    /// The local ShapeNetCore.v2 folder.
    #[arg(long)]
    pub shapenet: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Box of the object model (in its rest frame).
    #[arg(long, default_value = "pca")]
    pub obb: ObbMethod,
    /// A missing model or unreadable meta is an error instead of a reported skip.
    #[arg(long)]
    pub strict: bool,
}

pub fn run_prepare(a: &PrepareArgs) -> anyhow::Result<Prepared> {
    let options = PrepareOptions {
        obb: a.obb,
        strict: a.strict,
    };
    let bar = FramesBar::new()?;
    let p = prepare_tree(&a.root, &a.shapenet, &a.out, &options, |n, total| {
        bar.advance(n, total)
    })?;
    bar.finish();
    for part in Part::ALL {
        println!(
            "{:<5} {:>7} frames",
            part.name(),
            p.parts[&part].images.len()
        );
    }
    println!("{} models", p.models.len());
    finish_prepare(&p, &a.out)?;
    Ok(p)
}

/// Flags of `check obman`.
#[derive(clap::Args, Debug, Clone)]
pub struct CheckArgs {
    /// The ObMan root.
    #[arg(long)]
    pub root: PathBuf,
    /// The local ShapeNetCore.v2 folder, to check that every model is there.
    #[arg(long)]
    pub shapenet: Option<PathBuf>,
}

/// `check obman --root DIR [--shapenet DIR]`: prints the report; fails when a meta is malformed.
pub fn run_check(a: &CheckArgs) -> anyhow::Result<()> {
    let report = check(&a.root, a.shapenet.as_deref())?;
    finish_check(
        &report,
        report.errors.len(),
        "unreadable or malformed meta file(s)",
        &a.root,
    )
}

/// Flags of `synth obman`.
#[derive(clap::Args, Debug, Clone)]
pub struct SynthArgs {
    /// Where to write the ObMan tree.
    #[arg(long)]
    pub out: PathBuf,
    /// Where to write the ShapeNet models.
    #[arg(long)]
    pub shapenet: PathBuf,
    /// Frames per split.
    #[arg(long, default_value_t = 5)]
    pub frames: usize,
    /// Make one frame point at a missing model.
    #[arg(long)]
    pub quirks: bool,
    /// `placeholder` (no rgb files) or `render` (the hand holding the model, 256×256 JPEG).
    #[arg(
        long,
        default_value = "placeholder",
        value_parser = crate::ho3d::parse_render_flag,
        action = clap::ArgAction::Set
    )]
    pub images: bool,
}

pub fn run_synth(a: &SynthArgs) -> anyhow::Result<()> {
    let config = SynthConfig {
        shapenet: a.shapenet.clone(),
        frames: a.frames,
        quirks: a.quirks,
        render: a.images,
    };
    let n = write_tree(&a.out, &config)?.frames;
    println!(
        "wrote {n} ObMan frames to {} (models in {})",
        a.out.display(),
        a.shapenet.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prepare_fails_when_every_frame_is_refused_and_prints_the_reasons() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-xtask-obman");
        let (root, shapenet) = (dir.join("obman"), dir.join("ShapeNetCore.v2"));
        write_tree(&root, &SynthConfig::tiny(&shapenet)).unwrap();
        let args = PrepareArgs {
            root,
            shapenet: shapenet.clone(),
            out: dir.join("npy"),
            obb: ObbMethod::Pca,
            strict: false,
        };
        assert!(run_prepare(&args).is_ok());
        std::fs::remove_dir_all(&shapenet).unwrap();
        let e = run_prepare(&args).unwrap_err().to_string();
        assert!(
            e.contains("every frame of the train split was refused") && e.contains("not found"),
            "{e}"
        );
        // The reasons are in the summary.
        let summary = std::fs::read_to_string(dir.join("npy/summary.json")).unwrap();
        assert!(summary.contains("not found"));
        let _ = std::fs::remove_dir_all(dir);
    }
}
