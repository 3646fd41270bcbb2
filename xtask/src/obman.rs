//! `cargo xtask {synth,prepare,check} obman …`.

use std::path::PathBuf;

use hope_data::fpha::Part;
use hope_data::obman::{index, prepare, write_synthetic, ObmanMeta, ObmanPrepared};
use hope_data::pickle;
use hope_geom::ObbMethod;

use crate::fsutil::{finish_check, report_skipped, skipped_json, write_summary};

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

pub fn run_prepare(a: &PrepareArgs) -> anyhow::Result<ObmanPrepared> {
    let frames = index(&a.root)?;
    let p = prepare(&frames, &a.shapenet, a.obb, a.strict)?;
    p.write_npy(&a.out)?;
    let summary = serde_json::json!({
        "root": a.root.display().to_string(),
        "shapenet": a.shapenet.display().to_string(),
        "obb": a.obb.name(),
        "frames": Part::ALL.iter().map(|part| (part.name().to_string(), p.parts[part].0.len().into())).collect::<serde_json::Map<_, _>>(),
        "skipped_frames": p.skipped.len(),
        "skipped": skipped_json(&p.skipped),
        "models": p.models.len(),
        "projected_joints_vs_coords_2d_max_px": p.joints_2d_check_px,
    });
    write_summary(&a.out, &summary)?;
    for part in Part::ALL {
        println!("{:<5} {:>7} frames", part.name(), p.parts[&part].0.len());
    }
    let kept: usize = Part::ALL.iter().map(|part| p.parts[part].0.len()).sum();
    report_skipped(&p.skipped, kept, &format!("; {} models", p.models.len()))?;
    println!("wrote {}", a.out.display());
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

pub fn run_check(a: &CheckArgs) -> anyhow::Result<()> {
    let frames = index(&a.root)?;
    let (mut errors, mut missing_models) = (Vec::new(), 0usize);
    for f in &frames {
        match pickle::load(&f.meta)
            .map_err(|e| e.to_string())
            .and_then(|v| ObmanMeta::from_value(&v))
        {
            Err(e) => errors.push(format!("{}: {e}", f.meta.display())),
            Ok(m) => {
                if let Some(sn) = &a.shapenet {
                    if !m.model_path(sn).is_ok_and(|p| p.is_file()) {
                        missing_models += 1;
                    }
                }
            }
        }
    }
    for part in Part::ALL {
        println!(
            "{:<5} {:>7} frames",
            part.name(),
            frames.iter().filter(|f| f.part == part).count()
        );
    }
    if a.shapenet.is_some() {
        println!("frames whose ShapeNet model is missing: {missing_models}");
    }
    finish_check(&errors, "unreadable or malformed meta file(s)")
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
    let n = write_synthetic(&a.out, &a.shapenet, a.frames, a.quirks, a.images)?;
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
        let dir = std::env::temp_dir().join(format!("hope-xtask-obman-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (root, shapenet) = (dir.join("obman"), dir.join("ShapeNetCore.v2"));
        write_synthetic(&root, &shapenet, 2, false, false).unwrap();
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
            e.contains("every frame was refused") && e.contains("not found"),
            "{e}"
        );
        // The reasons are in the summary.
        let summary = std::fs::read_to_string(dir.join("npy/summary.json")).unwrap();
        assert!(summary.contains("not found"));
        let _ = std::fs::remove_dir_all(dir);
    }
}
