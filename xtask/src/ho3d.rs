//! `cargo xtask {synth,prepare,check} ho3d …`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use hope_data::fpha::Part;
use hope_data::ho3d::meta::{HandJoints, Meta};
use hope_data::ho3d::prepare::{
    corner_consistency, prepare, rest_corners_vs_model, ycb_model_path, Ho3dPrepared,
};
use hope_data::ho3d::synth::{write_tree, Ho3dSynthConfig};
use hope_data::ho3d::Ho3dIndex;
use hope_data::pickle;

use crate::fsutil::{finish_check, frames_bar, skipped_json, write_summary};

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

pub fn run_prepare(a: &PrepareArgs) -> anyhow::Result<Ho3dPrepared> {
    let index = Ho3dIndex::build(&a.root)?;
    let bar = frames_bar(index.frames.len())?;
    let p = prepare(&index, a.strict, |n| bar.inc(n as u64))?;
    bar.finish_and_clear();
    p.write_npy(&a.out)?;
    let summary = serde_json::json!({
        "root": a.root.display().to_string(),
        "frames": Part::ALL.iter().map(|part| (part.name().to_string(), p.parts[part].images.len().into())).collect::<serde_json::Map<_, _>>(),
        "dtype_points3d": Part::ALL.iter().map(|part| (part.name().to_string(), (if p.parts[part].single { "float32" } else { "float64" }).into())).collect::<serde_json::Map<_, _>>(),
        "wrist_only_frames": p.parts.values().map(|d| d.wrist_only.iter().filter(|&&w| w).count()).sum::<usize>(),
        "skipped_frames": p.skipped.len(),
        "skipped": skipped_json(&p.skipped),
        "frames_with_none_values": p.frames_with_none.iter().map(|(m, k)| serde_json::json!({"meta": m.display().to_string(), "keys": k})).collect::<Vec<_>>(),
        "corner_check_max_m": p.corner_check_max_m,
        "listed_rgb_missing": index.missing_rgb,
    });
    write_summary(&a.out, &summary)?;
    for part in Part::ALL {
        let d = &p.parts[&part];
        println!(
            "{:<5} {:>7} frames ({})",
            part.name(),
            d.images.len(),
            if d.single { "float32" } else { "float64" }
        );
    }
    println!(
        "skipped {} frames, {} with None values (see summary.json)",
        p.skipped.len(),
        p.frames_with_none.len()
    );
    if let Some(m) = p.corner_check_max_m {
        println!(
            "objCorners3D vs Rest·R(objRot)ᵀ + objTrans: max difference {:.2e} m",
            m
        );
    }
    println!("wrote {}", a.out.display());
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

/// `check ho3d --root DIR [--models DIR]`.
pub fn run_check(a: &CheckArgs) -> anyhow::Result<()> {
    let root = &a.root;
    let index = Ho3dIndex::build(root)?;
    let mut model_corners: BTreeMap<String, Option<[hope_geom::nalgebra::Point3<f64>; 8]>> =
        BTreeMap::new();
    let mut model_worst: Option<f64> = None;
    println!("HO-3D tree {}", root.display());
    if !index.absent.is_empty() {
        println!("absent: {}", index.absent.join(", "));
    }
    let mut per_seq: BTreeMap<(String, String), (usize, usize, usize)> = BTreeMap::new();
    let (mut errors, mut none_frames, mut worst) = (Vec::new(), 0usize, 0.0f64);
    for f in &index.frames {
        let e = per_seq
            .entry((f.subset.dir().to_string(), f.sequence.clone()))
            .or_default();
        e.0 += 1;
        match pickle::load(&f.meta).and_then(|v| {
            Meta::from_value(&v).map_err(|m| hope_data::DataError::Invalid {
                path: f.meta.clone(),
                message: m,
            })
        }) {
            Err(err) => errors.push(err.to_string()),
            Ok(m) => {
                if !m.none_keys.is_empty() {
                    none_frames += 1;
                    e.1 += 1;
                }
                if matches!(m.hand_joints, Some(HandJoints::WristOnly(_))) {
                    e.2 += 1;
                }
                if let Some(d) = corner_consistency(&m) {
                    worst = worst.max(d);
                }
                if let (Some(dir), Some(name)) = (&a.models, &m.obj_name) {
                    let corners = model_corners.entry(name.clone()).or_insert_with(|| {
                        let path = ycb_model_path(dir, name);
                        let mesh = hope_geom::mesh::load_obj(
                            &path,
                            hope_geom::mesh::ObjObjects::Merged,
                            1.0,
                        )
                        .ok()?;
                        hope_geom::obb::aabb(&mesh.vertices)
                            .ok()
                            .map(|b| b.corners())
                    });
                    if let Some(d) = corners.as_ref().and_then(|c| rest_corners_vs_model(&m, c)) {
                        model_worst = Some(model_worst.map_or(d, |w: f64| w.max(d)));
                    }
                }
            }
        }
    }
    println!(
        "\n{:<11} {:<10} {:>7} {:>10} {:>11}",
        "subset", "sequence", "frames", "with None", "wrist only"
    );
    for ((subset, seq), (n, none, wrist)) in &per_seq {
        println!("{subset:<11} {seq:<10} {n:>7} {none:>10} {wrist:>11}");
    }
    println!(
        "\nframes with None values: {none_frames}; listed frames without RGB: {}",
        index.missing_rgb.len()
    );
    println!("objCorners3D vs Rest·R(objRot)ᵀ + objTrans: max difference {worst:.2e} m");
    if a.models.is_some() {
        let missing: Vec<&String> = model_corners
            .iter()
            .filter(|(_, c)| c.is_none())
            .map(|(n, _)| n)
            .collect();
        if !missing.is_empty() {
            println!("YCB models not found or unreadable: {missing:?}");
        }
        match model_worst {
            Some(w) => println!(
                "objCorners3DRest vs the YCB models' axis-aligned boxes: max distance {w:.2e} m"
            ),
            None => println!("objCorners3DRest could not be compared with any YCB model"),
        }
    }
    finish_check(&errors, "unreadable or malformed meta file(s)")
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
}

pub fn run_synth(a: &SynthArgs) -> anyhow::Result<()> {
    let config = Ho3dSynthConfig {
        frames: a.frames,
        quirks: a.quirks,
        ..Ho3dSynthConfig::tiny()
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
