//! Wavefront OBJ loading (YCB `textured_simple.obj`, ShapeNet `model_normalized.obj`): `v`
//! positions and `f` faces (`i`, `i/t`, `i//n`, `i/t/n`, negative indices relative to the end),
//! polygons split into triangle fans; texture coordinates, normals and materials are not read.
//!
//! An OBJ file has one global `v` list that its `o`/`g` groups index into, and ShapeNet's
//! groups share vertices. The mesh keeps each referenced `v` once, by its index in the file (in
//! the order faces first use them): a vertex shared by two groups is one vertex, so a box over
//! the mesh's vertices counts it once.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::Point3;

use super::Mesh;
use crate::error::{GeomError, Result};

/// Which objects (`o`/`g` groups) of an OBJ file make up the mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ObjObjects {
    /// Only the first object with faces.
    First,
    /// All objects merged into one mesh, in file order, shared vertices once. ShapeNet models
    /// are split into many groups, so this is the default.
    #[default]
    Merged,
}

/// Loads an OBJ file, multiplying every vertex by `scale`.
pub fn load_obj(path: impl AsRef<Path>, objects: ObjObjects, scale: f64) -> Result<Mesh> {
    let path = path.as_ref();
    let text = std::fs::read(path).map_err(|source| GeomError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_obj(&String::from_utf8_lossy(&text), objects, scale).map_err(|message| GeomError::Mesh {
        path: path.to_path_buf(),
        message,
    })
}

/// Parses OBJ text (see [`load_obj`]); errors name the line.
pub fn parse_obj(text: &str, objects: ObjObjects, scale: f64) -> std::result::Result<Mesh, String> {
    let mut positions: Vec<Point3<f64>> = Vec::new();
    // File `v` index → mesh vertex, for the vertices faces use.
    let mut used: HashMap<usize, u32> = HashMap::new();
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    let mut objects_with_faces = 0usize;
    let mut current_has_faces = false;
    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let mut words = raw.split_whitespace();
        match words.next() {
            Some("v") => {
                let mut c = [0.0; 3];
                for (i, c) in c.iter_mut().enumerate() {
                    let w = words
                        .next()
                        .ok_or_else(|| format!("line {line}: 'v' needs 3 coordinates"))?;
                    *c = w.parse::<f64>().map_err(|_| {
                        format!("line {line}: coordinate {} '{w}' is not a number", i + 1)
                    })?;
                }
                positions.push(Point3::new(c[0] * scale, c[1] * scale, c[2] * scale));
            }
            Some("o" | "g") if current_has_faces => {
                objects_with_faces += 1;
                current_has_faces = false;
            }
            Some("f") => {
                if objects == ObjObjects::First && objects_with_faces > 0 {
                    continue;
                }
                let mut corners = Vec::with_capacity(4);
                for w in words {
                    let index = w.split('/').next().unwrap_or("");
                    let i: i64 = index
                        .parse()
                        .map_err(|_| format!("line {line}: face vertex '{w}' is not an index"))?;
                    let count = positions.len() as i64;
                    let at = match i {
                        1.. if i <= count => i - 1,
                        ..=-1 if -i <= count => count + i,
                        _ => {
                            return Err(format!(
                                "line {line}: face vertex {i} with {count} vertices defined so far"
                            ))
                        }
                    } as usize;
                    let next = u32::try_from(vertices.len())
                        .map_err(|_| format!("line {line}: too many vertices"))?;
                    let v = *used.entry(at).or_insert_with(|| {
                        vertices.push(positions[at]);
                        next
                    });
                    corners.push(v);
                }
                if corners.len() < 3 {
                    return Err(format!(
                        "line {line}: a face needs 3 vertices, got {}",
                        corners.len()
                    ));
                }
                faces.extend(
                    (1..corners.len() - 1).map(|k| [corners[0], corners[k], corners[k + 1]]),
                );
                current_has_faces = true;
            }
            _ => {}
        }
    }
    if faces.is_empty() {
        return Err("no object with geometry (no faces)".into());
    }
    // The used vertices in file order, as trimesh's loader leaves them (the order its
    // `bounding_box_oriented` approximations depend on), faces renumbered to match.
    let mut by_file: Vec<(usize, u32)> = used.into_iter().collect();
    by_file.sort_unstable();
    let mut renumber = vec![0u32; vertices.len()];
    for (new, &(_, old)) in by_file.iter().enumerate() {
        renumber[old as usize] = new as u32;
    }
    let ordered = by_file
        .iter()
        .map(|&(_, old)| vertices[old as usize])
        .collect();
    for f in &mut faces {
        *f = f.map(|v| renumber[v as usize]);
    }
    Mesh::new(ordered, faces).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `text` as `name` in a temporary folder, removed with the guard.
    fn write(name: &str, text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        (dir, path)
    }

    const TWO_OBJECTS: &str = "mtllib missing.mtl\no first\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n\
                               f 1 2 3\nf 1 2 3 4\no second\nv 5 5 5\nv 6 5 5\nv 5 6 5\nf 5 6 7\n";

    #[test]
    fn vertices_keep_file_order_whatever_order_faces_use_them() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 9 9 9\nv 0 0 1\nf 5/1 3/2 2/3\nf 1 2 3\n";
        let m = parse_obj(text, ObjObjects::Merged, 1.0).unwrap();
        let xs: Vec<[f64; 3]> = m.vertices.iter().map(|p| [p.x, p.y, p.z]).collect();
        // Vertex 4 is used by no face and dropped; the rest are in file order.
        assert_eq!(
            xs,
            [
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0]
            ]
        );
        assert_eq!(m.faces, [[3, 2, 1], [0, 1, 2]]);
    }

    #[test]
    fn first_or_merged_objects() {
        let (_tmp, path) = write("two.obj", TWO_OBJECTS);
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
        let (_tmp, path) = write("broken.obj", "v 0 0 0\nf 1 2 3\n");
        assert!(load_obj(&path, ObjObjects::Merged, 1.0).is_err());
    }

    #[test]
    fn groups_that_share_vertices_keep_each_vertex_once() {
        // A lopsided cloud of 12 vertices in group "a"; group "b" reuses 4 of them (one side
        // only). Split per group, those 4 would enter the box twice and tilt its PCA frame.
        let mut text = String::from("g a\n");
        let pts = [
            [0.0, 0.0, 0.0],
            [4.0, 0.3, 0.0],
            [0.2, 1.0, 0.1],
            [4.1, 1.2, 0.0],
            [0.0, 0.1, 0.6],
            [3.9, 0.0, 0.7],
            [0.1, 1.1, 0.5],
            [4.0, 0.9, 0.8],
            [2.0, 0.5, 0.9],
            [1.0, 1.3, 0.2],
            [3.0, -0.2, 0.4],
            [2.5, 0.6, -0.1],
        ];
        for p in pts {
            text += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        }
        text += "f 1 2 3\nf 2 4 3\nf 5 6 7\nf 6 8 7\nf 9 10 11\nf 10 11 12\n";
        text += "g b\nf 2/1/1 4/2/2 6/3/3\nf -7//1 -5//2 -11//3\n";
        let merged = parse_obj(&text, ObjObjects::Merged, 1.0).unwrap();
        assert_eq!(merged.vertices.len(), 12, "each position once");
        assert_eq!(merged.faces.len(), 8);
        let first = parse_obj(&text, ObjObjects::First, 1.0).unwrap();
        assert_eq!(first.faces.len(), 6);
        // The box over the merged mesh is the box over the 12 positions.
        let unique: Vec<Point3<f64>> = pts.iter().map(|p| Point3::new(p[0], p[1], p[2])).collect();
        let boxed = |v: &[Point3<f64>]| crate::ObbMethod::Pca.compute(v).unwrap().corners();
        let (a, b) = (boxed(&merged.vertices), boxed(&unique));
        for (p, q) in a.iter().zip(&b) {
            assert!((p - q).norm() < 1e-12, "{p} vs {q}");
        }
    }

    #[test]
    fn bad_faces_name_their_line() {
        for (text, want) in [
            (
                "v 0 0 0\nv 1 0 0\nf 1 2\n",
                "line 3: a face needs 3 vertices",
            ),
            (
                "v 0 0 0\nf 1 2 -3\n",
                "line 2: face vertex 2 with 1 vertices",
            ),
            ("v 0 x 0\n", "line 1: coordinate 2 'x'"),
            ("v 0 0\n", "line 1: 'v' needs 3"),
            ("v 0 0 0\nf a b c\n", "line 2: face vertex 'a'"),
            ("v 0 0 0\n", "no faces"),
        ] {
            let e = parse_obj(text, ObjObjects::Merged, 1.0).unwrap_err();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }
}
