//! Triangle meshes and their loaders (PLY, OBJ).
//!
//! Units are the file's, times the `scale` passed to the loader: FPHA's PLY models are in metres
//! while its annotations are in mm, so load them with [`METRES_TO_MM`].

mod obj;
mod ply;

use std::path::Path;

use nalgebra::Point3;

pub use self::obj::{load_obj, parse_obj, ObjObjects};
pub use self::ply::{load_ply, parse_ply};
use crate::error::{check_finite_points, GeomError, Result};
use crate::transform::RigidTransform;

/// Scale factor from metres to millimetres.
pub const METRES_TO_MM: f64 = 1000.0;

/// A triangle mesh. Polygons read from files are split into triangle fans
/// `(v0, v1, v2), (v0, v2, v3), …`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as indices into `vertices`.
    pub faces: Vec<[u32; 3]>,
}

impl Mesh {
    /// Builds a mesh, checking that all coordinates are finite and every index is in range.
    pub fn new(vertices: Vec<Point3<f64>>, faces: Vec<[u32; 3]>) -> Result<Self> {
        check_finite_points("mesh vertices", &vertices)?;
        let n = vertices.len();
        if let Some((face, idx)) = faces
            .iter()
            .enumerate()
            .find_map(|(i, f)| f.iter().find(|&&v| v as usize >= n).map(|&v| (i, v)))
        {
            return Err(GeomError::Shape {
                what: "mesh face",
                expected: "vertex indices below the vertex count",
                got: format!("face {face} uses index {idx} with {n} vertices"),
            });
        }
        Ok(Self { vertices, faces })
    }

    /// Multiplies every vertex by `factor` (e.g. [`METRES_TO_MM`]).
    pub fn scaled(mut self, factor: f64) -> Self {
        for v in &mut self.vertices {
            v.coords *= factor;
        }
        self
    }

    /// The axis-aligned bounds `(min, max)` of the vertices, per axis, in the mesh's units
    /// (`(+∞, −∞)` on every axis for a mesh without vertices).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for v in &self.vertices {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        (lo, hi)
    }

    /// The mesh posed by a rigid transform (model frame → world frame).
    pub fn transformed(&self, pose: &RigidTransform) -> Mesh {
        Mesh {
            vertices: pose.apply_points(&self.vertices),
            faces: self.faces.clone(),
        }
    }

    /// Loads a `.ply` or `.obj` file by extension (case-insensitive), scaling vertices by `scale`.
    /// OBJ files with several objects are merged (see [`ObjObjects::Merged`]).
    pub fn load(path: impl AsRef<Path>, scale: f64) -> Result<Mesh> {
        let path = path.as_ref();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("ply") => load_ply(path, scale),
            Some("obj") => load_obj(path, ObjObjects::Merged, scale),
            _ => Err(GeomError::Mesh {
                path: path.to_path_buf(),
                message: "unknown mesh format: expected a .ply or .obj extension".into(),
            }),
        }
    }

    /// Writes the mesh as an ASCII PLY (`float` coordinates printed with full f64 precision,
    /// `uchar`-counted `int` face lists). Used to make test fixtures and demo data.
    pub fn to_ascii_ply(&self) -> String {
        let mut s = format!(
            "ply\nformat ascii 1.0\nelement vertex {}\nproperty double x\nproperty double y\n\
             property double z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
            self.vertices.len(),
            self.faces.len()
        );
        for v in &self.vertices {
            s += &format!("{} {} {}\n", v.x, v.y, v.z);
        }
        for f in &self.faces {
            s += &format!("3 {} {} {}\n", f[0], f[1], f[2]);
        }
        s
    }

    /// Writes the mesh as a binary PLY (`double` coordinates, `uchar`-counted `uint` faces),
    /// little- or big-endian.
    pub fn to_binary_ply(&self, big_endian: bool) -> Vec<u8> {
        let format = if big_endian {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut out = format!(
            "ply\nformat {format} 1.0\nelement vertex {}\nproperty double x\nproperty double y\n\
             property double z\nelement face {}\nproperty list uchar uint vertex_indices\nend_header\n",
            self.vertices.len(),
            self.faces.len()
        )
        .into_bytes();
        let f64_bytes = |v: f64| {
            if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let u32_bytes = |v: u32| {
            if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        for v in &self.vertices {
            out.extend(v.coords.iter().flat_map(|&c| f64_bytes(c)));
        }
        for f in &self.faces {
            out.push(3);
            out.extend(f.iter().flat_map(|&i| u32_bytes(i)));
        }
        out
    }
}

/// Splits a polygon into a triangle fan. Polygons with fewer than 3 vertices give no triangle.
pub(crate) fn fan_triangulate(polygon: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..polygon.len().saturating_sub(1) {
        out.push([polygon[0], polygon[k], polygon[k + 1]]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_the_vertices_extremes_per_axis() {
        let v = vec![Point3::new(1.0, -2.0, 3.0), Point3::new(-1.0, 5.0, 0.5)];
        let m = Mesh::new(v, vec![]).unwrap();
        assert_eq!(m.bounds(), ([-1.0, -2.0, 0.5], [1.0, 5.0, 3.0]));
        let (lo, hi) = Mesh::default().bounds();
        assert!(
            lo.iter().all(|v| *v == f64::INFINITY) && hi.iter().all(|v| *v == f64::NEG_INFINITY)
        );
    }

    #[test]
    fn rejects_out_of_range_indices_and_nan() {
        let v = vec![Point3::origin(); 3];
        let err = Mesh::new(v.clone(), vec![[0, 1, 3]]).unwrap_err();
        assert!(err.to_string().contains("index 3 with 3 vertices"), "{err}");
        let mut bad = v;
        bad[1].y = f64::NAN;
        assert!(matches!(
            Mesh::new(bad, vec![]),
            Err(GeomError::NonFinite { index: 1, .. })
        ));
    }

    #[test]
    fn fan_triangulation() {
        let mut out = Vec::new();
        fan_triangulate(&[4, 5, 6, 7], &mut out);
        assert_eq!(out, vec![[4, 5, 6], [4, 6, 7]]);
        fan_triangulate(&[1, 2], &mut out);
        assert_eq!(out.len(), 2);
    }

    #[test]
    fn scale_and_pose() {
        let m = Mesh::new(vec![Point3::new(0.001, 0.0, 0.0)], vec![])
            .unwrap()
            .scaled(METRES_TO_MM);
        assert!((m.vertices[0].x - 1.0).abs() < 1e-12);
        let pose = RigidTransform::from_translation(nalgebra::Vector3::new(0.0, 5.0, 0.0));
        assert_eq!(m.transformed(&pose).vertices[0].y, 5.0);
    }

    #[test]
    fn binary_writer_round_trips() {
        let m = Mesh::new(
            vec![
                Point3::new(0.5, -1.25, 3.0),
                Point3::new(1.0, 2.0, 3.0),
                Point3::new(0.0, 0.0, 1e-3),
            ],
            vec![[0, 1, 2]],
        )
        .unwrap();
        for big in [false, true] {
            let back = parse_ply(&m.to_binary_ply(big), Path::new("b.ply"), 1.0).unwrap();
            assert_eq!(back, m);
        }
    }

    #[test]
    fn unknown_extension_is_an_error() {
        let err = Mesh::load("model.stl", 1.0).unwrap_err();
        assert!(err.to_string().contains("model.stl"), "{err}");
    }
}
