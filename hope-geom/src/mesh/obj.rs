//! Wavefront OBJ loading through `tobj` (YCB `textured_simple.obj`, ShapeNet
//! `model_normalized.obj`). Materials are not loaded; faces are triangulated by `tobj`.

use std::path::Path;

use nalgebra::Point3;

use super::Mesh;
use crate::error::{GeomError, Result};

/// Which objects (`o`/`g` groups) of an OBJ file make up the mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ObjObjects {
    /// Only the first object in the file.
    First,
    /// All objects merged into one mesh, in file order, indices offset accordingly. ShapeNet
    /// models are split into many groups, so this is the default.
    #[default]
    Merged,
}

/// Loads an OBJ file, multiplying every vertex by `scale`.
pub fn load_obj(path: impl AsRef<Path>, objects: ObjObjects, scale: f64) -> Result<Mesh> {
    let path = path.as_ref();
    let err = |message: String| GeomError::Mesh {
        path: path.to_path_buf(),
        message,
    };
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let file = std::fs::File::open(path).map_err(|source| GeomError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = std::io::BufReader::new(file);
    // Materials are irrelevant to geometry: every material lookup "succeeds" empty.
    let (models, _) = tobj::load_obj_buf(&mut reader, &options, |_| {
        Ok((Vec::new(), Default::default()))
    })
    .map_err(|e| err(format!("bad OBJ: {e}")))?;
    if models.is_empty() {
        return Err(err("no object with geometry".into()));
    }
    let take = match objects {
        ObjObjects::First => 1,
        ObjObjects::Merged => models.len(),
    };
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for model in models.iter().take(take) {
        let m = &model.mesh;
        let offset = u32::try_from(vertices.len()).map_err(|_| err("too many vertices".into()))?;
        if m.positions.len() % 3 != 0 || m.indices.len() % 3 != 0 {
            return Err(err(format!(
                "object '{}' has a partial vertex or triangle",
                model.name
            )));
        }
        vertices.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Point3::new(p[0] * scale, p[1] * scale, p[2] * scale)),
        );
        faces.extend(
            m.indices
                .chunks_exact(3)
                .map(|f| [f[0] + offset, f[1] + offset, f[2] + offset]),
        );
    }
    Mesh::new(vertices, faces).map_err(|e| err(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("hope-geom-obj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    const TWO_OBJECTS: &str = "mtllib missing.mtl\no first\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n\
                               f 1 2 3\nf 1 2 3 4\no second\nv 5 5 5\nv 6 5 5\nv 5 6 5\nf 5 6 7\n";

    #[test]
    fn first_or_merged_objects() {
        let path = write("two.obj", TWO_OBJECTS);
        let first = load_obj(&path, ObjObjects::First, 2.0).unwrap();
        assert_eq!(first.faces.len(), 3);
        assert!(first.vertices.iter().all(|v| v.x <= 2.0));
        let merged = load_obj(&path, ObjObjects::Merged, 1.0).unwrap();
        assert_eq!(merged.faces.len(), 4);
        let last = merged.faces[3];
        assert_eq!(
            merged.vertices[last[0] as usize],
            Point3::new(5.0, 5.0, 5.0)
        );
    }

    #[test]
    fn missing_and_broken_files_are_errors() {
        let err = load_obj("/nonexistent/x.obj", ObjObjects::First, 1.0).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/x.obj"), "{err}");
        let path = write("broken.obj", "v 0 0 0\nf 1 2 3\n");
        assert!(load_obj(&path, ObjObjects::Merged, 1.0).is_err());
    }
}
