//! `cargo xtask demo`: the main job end to end on data generated here (the licensed datasets
//! cannot be downloaded).
//!
//! 1. Writes two FPHA-style object models in metres (a bottle as binary PLY, a carton as ASCII
//!    PLY) under `OUT/Object_models/<name>_model/<name>_model.ply`.
//! 2. Loads them in mm and builds each box (pca, min-volume, trimesh, aabb).
//! 3. Poses the corners along a synthetic 6D trajectory in the FPHA depth ("world") frame, moves
//!    them into the colour camera and projects them — the 8-corner annotation of each frame.
//! 4. Writes `OUT/corners.json` (atomically) and prints a summary.

use std::f64::consts::TAU;
use std::path::Path;

use anyhow::Context;
use hope_geom::camera::FPHA_COLOR_SIZE;
use hope_geom::mesh::METRES_TO_MM;
use hope_geom::nalgebra::{Point3, Vector3};
use hope_geom::{Camera, Mesh, ObbMethod, PinholeIntrinsics, RigidTransform};
use indicatif::{ProgressBar, ProgressStyle};

use crate::fsutil::write_atomic;

/// Frames of the synthetic trajectory.
const FRAMES_FULL: usize = 600;
const FRAMES_QUICK: usize = 24;

pub fn run(quick: bool, out: &Path) -> anyhow::Result<()> {
    let frames = if quick { FRAMES_QUICK } else { FRAMES_FULL };
    let models = [("juice_bottle", bottle(), false), ("milk", carton(), true)];
    println!(
        "hope-rs demo: {} objects, {frames} frames → {}",
        models.len(),
        out.display()
    );

    let camera = Camera::fpha_color();
    let mut objects = Vec::new();
    for (name, model_m, ascii) in &models {
        let path = out
            .join("Object_models")
            .join(format!("{name}_model"))
            .join(format!("{name}_model.ply"));
        let bytes = if *ascii {
            model_m.to_ascii_ply().into_bytes()
        } else {
            model_m.to_binary_ply(false)
        };
        write_atomic(&path, &bytes)?;
        let mesh = Mesh::load(&path, METRES_TO_MM)
            .with_context(|| format!("reloading {}", path.display()))?;
        println!(
            "\n{name}: {} vertices, {} faces ({})",
            mesh.vertices.len(),
            mesh.faces.len(),
            if *ascii { "ASCII PLY" } else { "binary PLY" }
        );
        println!(
            "  {:<11} {:>11} {:>26} {:>18}",
            "box", "volume cm³", "extents mm", "frames off-image"
        );

        let progress = ProgressBar::new((ObbMethod::ALL.len() * frames) as u64);
        progress.set_style(ProgressStyle::with_template(
            "  {bar:30} {pos}/{len} frames",
        )?);
        if quick {
            progress.set_draw_target(indicatif::ProgressDrawTarget::hidden());
        }
        let mut methods = Vec::new();
        for method in ObbMethod::ALL {
            let obb = method
                .compute(&mesh.vertices)
                .with_context(|| format!("{method} box of {name}"))?;
            let e = obb.extents();
            let mut outside = 0;
            let mut per_frame = Vec::with_capacity(frames);
            for k in 0..frames {
                let pose = trajectory(k, frames);
                let world = obb.transformed(&pose).corners();
                let cam = camera.to_camera(&world);
                let px = camera
                    .project_world(&world)
                    .with_context(|| format!("frame {k}"))?;
                outside += usize::from(
                    px.iter()
                        .any(|p| !PinholeIntrinsics::in_image(p, FPHA_COLOR_SIZE)),
                );
                per_frame.push(serde_json::json!({
                    "frame": k,
                    "points3d_mm": cam.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
                    "points2d_px": px.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
                }));
                progress.inc(1);
            }
            methods.push(serde_json::json!({
                "method": method.name(),
                "volume_mm3": obb.volume(),
                "extents_mm": [e.x, e.y, e.z],
                "frames_with_corner_outside_image": outside,
                "frames": per_frame,
            }));
            progress.suspend(|| {
                println!(
                    "  {:<11} {:>11.2} {:>8.1} {:>8.1} {:>8.1} {:>15}/{frames}",
                    method.name(),
                    obb.volume() / 1000.0,
                    e.x,
                    e.y,
                    e.z,
                    outside
                )
            });
        }
        progress.finish_and_clear();
        objects.push(serde_json::json!({ "object": name, "model": path.display().to_string(), "boxes": methods }));
    }
    let report = serde_json::json!({
        "camera": "FPHA colour (world = depth camera frame, mm)",
        "corner_order": "binary: corner i = 4*[axis0 max] + 2*[axis1 max] + [axis2 max]",
        "objects": objects,
    });
    let path = out.join("corners.json");
    write_atomic(&path, serde_json::to_string_pretty(&report)?.as_bytes())?;
    println!("\nwrote {}", path.display());
    Ok(())
}

/// A juice-bottle-like surface in metres: 40 rings × 48 segments with a neck and caps.
fn bottle() -> Mesh {
    let (rings, segments) = (40usize, 48usize);
    let mut vertices = Vec::new();
    for r in 0..rings {
        let h = r as f64 / (rings - 1) as f64;
        let radius = if h < 0.65 {
            0.034
        } else {
            0.034 - 0.02 * ((h - 0.65) / 0.35).sqrt()
        };
        for s in 0..segments {
            let a = s as f64 / segments as f64 * TAU;
            vertices.push(Point3::new(
                1.15 * radius * a.cos(),
                radius * a.sin(),
                0.21 * h - 0.1,
            ));
        }
    }
    let mut faces = Vec::new();
    let idx = |r: usize, s: usize| (r * segments + s % segments) as u32;
    for r in 0..rings - 1 {
        for s in 0..segments {
            faces.push([idx(r, s), idx(r, s + 1), idx(r + 1, s + 1)]);
            faces.push([idx(r, s), idx(r + 1, s + 1), idx(r + 1, s)]);
        }
    }
    let (bottom, top) = (vertices.len() as u32, vertices.len() as u32 + 1);
    vertices.push(Point3::new(0.0, 0.0, -0.1));
    vertices.push(Point3::new(0.0, 0.0, 0.11));
    for s in 0..segments {
        faces.push([bottom, idx(0, s + 1), idx(0, s)]);
        faces.push([top, idx(rings - 1, s), idx(rings - 1, s + 1)]);
    }
    Mesh::new(vertices, faces).expect("generated mesh is valid")
}

/// A milk-carton-like block with a gable top, in metres.
fn carton() -> Mesh {
    let (w, d, h) = (0.035, 0.035, 0.09);
    let mut vertices: Vec<Point3<f64>> = (0..8)
        .map(|i| {
            Point3::new(
                if i & 4 != 0 { w } else { -w },
                if i & 2 != 0 { d } else { -d },
                if i & 1 != 0 { h } else { -h },
            )
        })
        .collect();
    vertices.push(Point3::new(0.0, -d, h + 0.025));
    vertices.push(Point3::new(0.0, d, h + 0.025));
    let faces = vec![
        [0, 2, 6],
        [0, 6, 4],
        [0, 4, 5],
        [0, 5, 1],
        [4, 6, 7],
        [4, 7, 5],
        [2, 3, 7],
        [2, 7, 6],
        [0, 1, 3],
        [0, 3, 2],
        [1, 5, 8],
        [3, 9, 7],
        [1, 8, 9],
        [1, 9, 3],
        [5, 7, 9],
        [5, 9, 8],
    ];
    Mesh::new(vertices, faces).expect("generated mesh is valid")
}

/// A smooth synthetic object trajectory in the FPHA world frame (mm): the object circles around
/// a point a little behind and left of the typical hand position (≈ (60, 58, 355) mm) while turning.
fn trajectory(k: usize, frames: usize) -> RigidTransform {
    let t = k as f64 / frames as f64 * TAU;
    let rotvec = [0.6 * t.sin() + 1.2, 0.4 * (2.0 * t).cos() - 0.3, 0.5 * t];
    let translation = Vector3::new(
        40.0 + 30.0 * t.cos(),
        20.0 + 20.0 * t.sin(),
        430.0 + 40.0 * (0.5 * t).sin(),
    );
    RigidTransform::from_axis_angle(&rotvec, &[3], translation).expect("finite rotation vector")
}
