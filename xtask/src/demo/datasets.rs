//! The demo's step 6: HO-3D, ObMan and DexYCB trees written, checked and prepared (hope-data).

use std::path::Path;

use anyhow::ensure;
use hope_data::{dexycb, ho3d, obman, Export};
use hope_geom::ObbMethod;

/// Frames per sequence (HO-3D) and per split (ObMan): the demo's, the quick demo's.
const FRAMES: [usize; 2] = [40, 4];

/// What a `prepare` prints last: the skipped frames' first reasons (all in `summary.json`),
/// where it wrote, and an error if a split lost every frame.
fn finish(prepared: &impl Export, out: &Path) -> anyhow::Result<()> {
    print!("{}", prepared.skip_report());
    println!("wrote {}", out.display());
    Ok(prepared.check_refusals()?)
}

/// Step 6.
pub fn run(quick: bool, out: &Path) -> anyhow::Result<()> {
    println!("\n== 6. HO-3D, ObMan and DexYCB");
    let frames = FRAMES[usize::from(quick)];
    let root = out.join("ho3d");
    let _ = std::fs::remove_dir_all(&root);
    let config = ho3d::SynthConfig {
        frames: frames as u32,
        quirks: true,
        render: true,
        ..ho3d::SynthConfig::tiny()
    };
    let r = ho3d::write_tree(&root, &config)?;
    println!(
        "wrote {} training and {} evaluation HO-3D frames to {}",
        r.train_frames,
        r.evaluation_frames,
        root.display()
    );
    let report = ho3d::check(&root, Some(&root.join("models")))?;
    print!("{report}");
    ensure!(
        report.errors.is_empty(),
        "malformed metas in {}",
        root.display()
    );
    let npy = out.join("ho3d-npy");
    let options = ho3d::PrepareOptions { strict: false };
    let prepared = ho3d::prepare_tree(&root, &npy, &options, |_, _| {})?;
    for (part, d) in &prepared.parts {
        println!("{:<5} {:>7} frames", part.name(), d.images.len());
    }
    finish(&prepared, &npy)?;

    let root = out.join("obman");
    let shapenet = out.join("ShapeNetCore.v2");
    let _ = std::fs::remove_dir_all(&root);
    let config = obman::SynthConfig {
        shapenet: shapenet.clone(),
        frames,
        quirks: true,
        render: true,
    };
    let n = obman::write_tree(&root, &config)?.frames;
    println!("wrote {n} ObMan frames to {}", root.display());
    let report = obman::check(&root, Some(&shapenet))?;
    print!("{report}");
    ensure!(
        report.errors.is_empty(),
        "malformed metas in {}",
        root.display()
    );
    let npy = out.join("obman-npy");
    let options = obman::PrepareOptions {
        obb: ObbMethod::Pca,
        strict: false,
    };
    let prepared = obman::prepare_tree(&root, &shapenet, &npy, &options, |_, _| {})?;
    for (part, d) in &prepared.parts {
        println!("{:<5} {:>7} frames", part.name(), d.images.len());
    }
    finish(&prepared, &npy)?;
    dexycb_steps(out)
}

/// DexYCB: all ten subjects (the toolkit's s0 needs them), one frame per camera and sequence,
/// with the quirks; checked (the truncated archive must be the one error) and prepared with
/// left hands mirrored.
fn dexycb_steps(out: &Path) -> anyhow::Result<()> {
    let root = out.join("dexycb");
    let _ = std::fs::remove_dir_all(&root);
    let config = dexycb::SynthConfig {
        quirks: true,
        ..dexycb::SynthConfig::tiny()
    };
    let r = dexycb::write_tree(&root, &config)?;
    println!(
        "wrote {} DexYCB frames ({} sequences, {} unlabelled) to {}",
        r.frames,
        r.sequences,
        r.unlabelled,
        root.display()
    );
    let report = dexycb::check(&root, dexycb::Setup::S0)?;
    print!("{report}");
    let truncated = r.truncated.expect("a quirky tree has a truncated archive");
    ensure!(
        report.problems() == 1 && report.errors[0].contains(&*truncated.to_string_lossy()),
        "check dexycb should report the truncated archive alone: {:?}",
        report.errors
    );
    let npy = out.join("dexycb-npy");
    let options = dexycb::PrepareOptions {
        mirror_left: true,
        ..dexycb::PrepareOptions::default()
    };
    let prepared = dexycb::prepare_tree(&root, &npy, &options, |_, _| {})?;
    for (part, d) in &prepared.parts {
        println!(
            "{:<5} {:>7} frames ({} unlabelled left out, {} left hands mirrored)",
            part.name(),
            d.kept.images.len(),
            d.unlabelled,
            d.left.iter().filter(|&&l| l).count()
        );
    }
    finish(&prepared, &npy)
}
