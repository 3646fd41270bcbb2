//! `cargo xtask {synth,prepare,check,overlay} fpha …`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use hope_data::fpha::index::COLOR_SIZE;
use hope_data::fpha::overlay::frame_points;
use hope_data::fpha::synth::{write_tree, SynthConfig, SynthImages};
use hope_data::fpha::{check, prepare_tree, Arithmetic, Part, PrepareOptions, Prepared, SplitKind};
use hope_eval::plots::{overlay_2d, Overlay2d};
use hope_geom::camera::rescale_pixel;
use hope_geom::ObbMethod;

use crate::fsutil::{finish_prepare, FramesBar};

/// Flags of `prepare fpha`.
#[derive(clap::Args, Debug, Clone)]
pub struct PrepareArgs {
    /// The FPHA root (holding Video_files, Hand_pose_annotation_v1, …).
    #[arg(long)]
    pub root: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// pca (the paper's) | min-volume (the official script's, trimesh) | min-volume-exact | aabb.
    #[arg(long, default_value = "pca")]
    pub obb: ObbMethod,
    /// hope | action | cross-subject.
    #[arg(long, default_value = "hope")]
    pub split: SplitKind,
    /// A frame without its skeleton or pose line is an error instead of a reported skip.
    #[arg(long)]
    pub strict: bool,
    /// f64 throughout instead of the official script's float32 rounding.
    #[arg(long)]
    pub exact: bool,
}

pub fn run_prepare(args: &PrepareArgs) -> anyhow::Result<Prepared> {
    let options = PrepareOptions {
        obb: args.obb,
        split: args.split,
        strict: args.strict,
        arithmetic: if args.exact {
            Arithmetic::Exact
        } else {
            Arithmetic::Official
        },
    };
    let bar = FramesBar::new()?;
    let prepared = prepare_tree(&args.root, &args.out, &options, |n, total| {
        bar.advance(n, total)
    })?;
    bar.finish();
    for part in Part::ALL {
        let d = &prepared.parts[&part];
        println!(
            "{:<5} {:>7} frames, {:>5.1}% with a keypoint outside the image",
            part.name(),
            d.images.len(),
            if d.images.is_empty() {
                0.0
            } else {
                100.0 * d.outside_image as f64 / d.images.len() as f64
            }
        );
    }
    finish_prepare(&prepared, &args.out)?;
    Ok(prepared)
}

/// `check fpha --root DIR`: prints the report; fails when a file is malformed.
pub fn run_check(root: &Path) -> anyhow::Result<()> {
    let report = check(root)?;
    print!("{}", report.to_text());
    if report.has_errors() {
        bail!(
            "{} malformed file(s) in {}",
            report.errors.len(),
            root.display()
        );
    }
    Ok(())
}

/// `overlay fpha --root DIR --frame Subject_1/put_salt/1/0 --out FILE.png`; returns why the
/// frame has no object box, if it has none (its hand is drawn alone).
pub fn run_overlay(
    root: &Path,
    frame: &str,
    obb: ObbMethod,
    out: &Path,
) -> anyhow::Result<Option<String>> {
    let points = frame_points(root, frame, obb)?;
    if let Some(why) = &points.no_box {
        println!("no object box: {why}; drawing the hand alone");
    }
    let img = image::open(&points.color)
        .with_context(|| format!("decoding {}", points.color.display()))?
        .to_rgb8();
    // Labels are in the 1920×1080 colour camera's pixels; a tree may store its frames smaller.
    let size = img.dimensions();
    let overlay = Overlay2d {
        size,
        gt: points
            .points2d
            .iter()
            .map(|&p| rescale_pixel(p, COLOR_SIZE, size))
            .collect(),
        pred: Vec::new(),
    };
    let stem = out.with_extension("");
    let files = overlay_2d(Some(&img), &overlay, &stem)?;
    println!(
        "wrote {}",
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(points.no_box)
}

/// Flags of `synth fpha`.
#[derive(clap::Args, Debug, Clone)]
pub struct SynthArgs {
    /// Where to write the tree.
    #[arg(long)]
    pub out: PathBuf,
    /// Subject numbers.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub subjects: Vec<u32>,
    /// Actions (those of juice_bottle, liquid_soap, milk, salt get object poses).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "open_juice_bottle,pour_liquid_soap,pour_milk,put_salt,charge_cell_phone"
    )]
    pub actions: Vec<String>,
    /// Sequences per subject and action.
    #[arg(long, default_value_t = 3)]
    pub sequences: u32,
    /// Frames per sequence.
    #[arg(long, default_value_t = 8)]
    pub frames: u32,
    /// Colour frames: `placeholder` (empty files), `jpeg` (one 1920×1080 image for every
    /// frame) or `render` (each frame rendered: hands sampled from the real FPHA statistics
    /// holding the tree's models).
    #[arg(long, default_value = "placeholder", value_parser = parse_images)]
    pub images: SynthImages,
    /// Size of rendered frames, `WIDTHxHEIGHT` (annotations stay in 1920×1080 pixels).
    #[arg(long, default_value = "1920x1080", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Seed of the tree.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Add the real release's quirks (empty file, CRLF, missing lines).
    #[arg(long)]
    pub quirks: bool,
}

pub fn run_synth(a: &SynthArgs) -> anyhow::Result<()> {
    let config = SynthConfig {
        subjects: a.subjects.clone(),
        actions: a.actions.clone(),
        sequences: a.sequences,
        frames: a.frames,
        images: a.images,
        size: a.size,
        quirks: a.quirks,
        seed: a.seed,
    };
    let r = write_tree(&a.out, &config)?;
    println!(
        "wrote {} frames ({} with object poses) to {}",
        r.frames,
        r.object_frames,
        a.out.display()
    );
    Ok(())
}

/// `placeholder`, `jpeg` or `render`.
pub fn parse_images(s: &str) -> Result<SynthImages, String> {
    match s {
        "placeholder" => Ok(SynthImages::Placeholder),
        "jpeg" => Ok(SynthImages::Jpeg),
        "render" => Ok(SynthImages::Render),
        _ => Err(format!("expected placeholder, jpeg or render, got '{s}'")),
    }
}

/// `WIDTHxHEIGHT`, both positive.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', '×'])
        .ok_or_else(|| format!("expected WIDTHxHEIGHT (e.g. 480x270), got '{s}'"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|&n| n > 0 && n <= 16384)
            .ok_or_else(|| format!("'{v}' in '{s}' is not a size between 1 and 16384 px"))
    };
    Ok((parse(w)?, parse(h)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_without_an_object_box_overlays_its_hand() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-xtask-overlay");
        let root = dir.join("fpha");
        write_tree(
            &root,
            &SynthConfig {
                images: SynthImages::Render,
                size: (96, 54),
                ..SynthConfig::tiny()
            },
        )
        .unwrap();
        // A hand-only action; a posed-object frame whose pose line is missing (the tiny tree's
        // quirk); a posed-object frame with its box.
        for (frame, name, why) in [
            (
                "Subject_1/charge_cell_phone/1/0",
                "hand-only",
                Some("no posed object"),
            ),
            (
                "Subject_1/open_juice_bottle/1/2",
                "no-pose-line",
                Some("object_pose.txt has no line for frame 2"),
            ),
            ("Subject_1/open_juice_bottle/2/0", "boxed", None),
        ] {
            let out = dir.join(format!("{name}.png"));
            let no_box = run_overlay(&root, frame, ObbMethod::Pca, &out).unwrap();
            match (why, no_box) {
                (Some(w), Some(got)) => assert!(got.contains(w), "{name}: {got}"),
                (None, None) => {}
                (w, got) => panic!("{name}: expected {w:?}, got {got:?}"),
            }
            let img = image::open(&out).unwrap();
            assert!(img.width() >= 640, "{name}: drawn enlarged");
        }
        let _ = std::fs::remove_dir_all(dir);
    }
}
