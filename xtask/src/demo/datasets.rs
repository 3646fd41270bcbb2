//! The demo's step 6: HO-3D and ObMan trees written, checked and prepared (hope-data).

use std::path::Path;

use anyhow::ensure;
use hope_data::{ho3d, obman, Export};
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
    println!("\n== 6. HO-3D and ObMan");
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
    finish(&prepared, &npy)
}
