//! `cargo xtask corners --mesh FILE [--scale S] [--obb METHOD]`: one object's 8 box corners.

use std::path::Path;

use anyhow::Context;
use hope_geom::{Mesh, ObbMethod};

pub fn run(mesh: &Path, scale: f64, method: ObbMethod) -> anyhow::Result<()> {
    let model = Mesh::load(mesh, scale)?;
    let obb = method
        .compute(&model.vertices)
        .with_context(|| format!("bounding box of {}", mesh.display()))?;
    let corners: Vec<[f64; 3]> = obb.corners().iter().map(|c| [c.x, c.y, c.z]).collect();
    let out = serde_json::json!({
        "mesh": mesh.display().to_string(),
        "scale": scale,
        "method": method.name(),
        "corner_order": "binary: corner i = 4*[axis0 max] + 2*[axis1 max] + [axis2 max]",
        "center": [obb.center.x, obb.center.y, obb.center.z],
        "axes_columns": obb.rotation.as_slice().chunks(3).collect::<Vec<_>>(),
        "extents": [obb.extents().x, obb.extents().y, obb.extents().z],
        "volume": obb.volume(),
        "corners": corners,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
