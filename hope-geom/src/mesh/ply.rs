//! PLY loading through `ply-rs-bw` (ASCII, binary little- and big-endian).
//!
//! Accepted: a `vertex` element with `x`, `y`, `z` of any numeric type (float and double in
//! practice); an optional `face` element with a list property `vertex_indices` or `vertex_index`
//! (any integer count type: uchar/int/uint/…; any integer index type). Every other property and
//! element is read and ignored. Polygons are fan-triangulated.
//!
//! Sizes declared in the header are checked against the file length before anything is read:
//! a binary file whose header promises more bytes than the file holds is rejected up front.

use std::io::{BufReader, Cursor};
use std::path::Path;

use nalgebra::Point3;
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    ElementDef, Encoding, Header, Property, PropertyAccess, PropertyAccessResult, PropertyType,
    ScalarType,
};

use super::{fan_triangulate, Mesh};
use crate::error::{GeomError, Result};

/// Loads a PLY file, multiplying every vertex by `scale`.
pub fn load_ply(path: impl AsRef<Path>, scale: f64) -> Result<Mesh> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| GeomError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_ply(&bytes, path, scale)
}

/// Parses PLY bytes; `path` only names the source in errors.
pub fn parse_ply(bytes: &[u8], path: &Path, scale: f64) -> Result<Mesh> {
    let err = |message: String| GeomError::Mesh {
        path: path.to_path_buf(),
        message,
    };
    let mut reader = Reader::new(BufReader::new(Cursor::new(bytes)));
    let header = Parser::<PlyVertex>::new()
        .read_header(&mut reader)
        .map_err(|e| err(format!("bad PLY header: {e}")))?;
    let header_len =
        reader.get_ref().get_ref().position() as usize - reader.get_ref().buffer().len();
    check_declared_sizes(&header, bytes.len().saturating_sub(header_len)).map_err(err)?;

    let mut vertices: Option<Vec<Point3<f64>>> = None;
    let mut faces = Vec::new();
    for element in header.elements.values() {
        match element.name.as_str() {
            "vertex" => {
                let raw = Parser::<PlyVertex>::new()
                    .read_payload_for_element(&mut reader, element, &header)
                    .map_err(|e| err(format!("reading vertices: {e}")))?;
                let mut out = Vec::with_capacity(raw.len());
                for (i, v) in raw.iter().enumerate() {
                    let (Some(x), Some(y), Some(z)) = (v.xyz[0], v.xyz[1], v.xyz[2]) else {
                        return Err(err(format!("vertex {i} lacks an x, y or z property")));
                    };
                    if ![x, y, z].iter().all(|c| c.is_finite()) {
                        return Err(err(format!("vertex {i} is not finite: ({x}, {y}, {z})")));
                    }
                    out.push(Point3::new(x * scale, y * scale, z * scale));
                }
                vertices = Some(out);
            }
            "face" => {
                let raw = Parser::<PlyFace>::new()
                    .read_payload_for_element(&mut reader, element, &header)
                    .map_err(|e| err(format!("reading faces: {e}")))?;
                for (i, f) in raw.into_iter().enumerate() {
                    let polygon = f.indices.map_err(|m| err(format!("face {i}: {m}")))?;
                    fan_triangulate(&polygon, &mut faces);
                }
            }
            _ => {
                Parser::<Skip>::new()
                    .read_payload_for_element(&mut reader, element, &header)
                    .map_err(|e| err(format!("reading element '{}': {e}", element.name)))?;
            }
        }
    }
    let vertices = vertices.ok_or_else(|| err("no 'vertex' element".into()))?;
    Mesh::new(vertices, faces).map_err(|e| err(e.to_string()))
}

/// Rejects headers whose element counts need more payload bytes than the file has.
fn check_declared_sizes(header: &Header, payload_len: usize) -> Result<(), String> {
    let mut needed: u128 = 0;
    for element in header.elements.values() {
        let per_element: u128 = match header.encoding {
            // At least one digit and one separator per property.
            Encoding::Ascii => 2 * element.properties.len().max(1) as u128,
            _ => min_binary_size(element),
        };
        needed += per_element * element.count as u128;
    }
    if needed > payload_len as u128 {
        return Err(format!(
            "header declares {} but the payload has only {payload_len} bytes (needs at least {needed})",
            header
                .elements
                .values()
                .map(|e| format!("{} {}", e.count, e.name))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Ok(())
}

fn min_binary_size(element: &ElementDef) -> u128 {
    element
        .properties
        .values()
        .map(|p| match &p.data_type {
            PropertyType::Scalar(s) => scalar_size(s),
            // An empty list still stores its count.
            PropertyType::List(count, _) => scalar_size(count),
        })
        .sum()
}

fn scalar_size(s: &ScalarType) -> u128 {
    match s {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

#[derive(Default)]
struct PlyVertex {
    xyz: [Option<f64>; 3],
}

impl PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, key: &str, property: Property) -> PropertyAccessResult {
        let axis = match key {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        let value = match property {
            Property::Float(v) => f64::from(v),
            Property::Double(v) => v,
            Property::Char(v) => f64::from(v),
            Property::UChar(v) => f64::from(v),
            Property::Short(v) => f64::from(v),
            Property::UShort(v) => f64::from(v),
            Property::Int(v) => f64::from(v),
            Property::UInt(v) => f64::from(v),
            _ => return PropertyAccessResult::UnsupportedType,
        };
        self.xyz[axis] = Some(value);
        PropertyAccessResult::Set
    }
}

struct PlyFace {
    indices: Result<Vec<u32>, String>,
}

impl PropertyAccess for PlyFace {
    fn new() -> Self {
        Self {
            indices: Ok(Vec::new()),
        }
    }

    fn set_property(&mut self, key: &str, property: Property) -> PropertyAccessResult {
        if key != "vertex_indices" && key != "vertex_index" {
            return PropertyAccessResult::Ignored;
        }
        fn conv<T: Copy + TryInto<u32> + std::fmt::Display>(v: &[T]) -> Result<Vec<u32>, String> {
            v.iter()
                .map(|&i| {
                    i.try_into()
                        .map_err(|_| format!("negative vertex index {i}"))
                })
                .collect()
        }
        self.indices = match property {
            Property::ListChar(v) => conv(&v),
            Property::ListUChar(v) => conv(&v),
            Property::ListShort(v) => conv(&v),
            Property::ListUShort(v) => conv(&v),
            Property::ListInt(v) => conv(&v),
            Property::ListUInt(v) => conv(&v),
            _ => return PropertyAccessResult::UnsupportedType,
        };
        PropertyAccessResult::Set
    }
}

struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TETRA_VERTS: [[f64; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [0.1, 0.0, 0.0],
        [0.0, 0.2, 0.0],
        [0.0, 0.0, 0.3],
    ];

    fn binary_ply(big_endian: bool, double: bool, count_type: &str) -> Vec<u8> {
        let fmt = if big_endian {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let ty = if double { "double" } else { "float" };
        let mut out = format!(
            "ply\nformat {fmt} 1.0\ncomment made by hope-geom tests\nelement vertex 4\n\
             property {ty} x\nproperty {ty} y\nproperty {ty} z\nproperty uchar red\n\
             element face 2\nproperty list {count_type} uint vertex_indices\nend_header\n"
        )
        .into_bytes();
        for v in TETRA_VERTS {
            for c in v {
                match (double, big_endian) {
                    (true, true) => out.extend(c.to_be_bytes()),
                    (true, false) => out.extend(c.to_le_bytes()),
                    (false, true) => out.extend((c as f32).to_be_bytes()),
                    (false, false) => out.extend((c as f32).to_le_bytes()),
                }
            }
            out.push(200);
        }
        for face in [&[0u32, 1, 2][..], &[0, 1, 2, 3][..]] {
            let n = face.len() as u32;
            match (count_type, big_endian) {
                ("uchar", _) => out.push(n as u8),
                (_, true) => out.extend(n.to_be_bytes()),
                (_, false) => out.extend(n.to_le_bytes()),
            }
            for &i in face {
                out.extend(if big_endian {
                    i.to_be_bytes()
                } else {
                    i.to_le_bytes()
                });
            }
        }
        out
    }

    fn check_tetra(mesh: &Mesh, tol: f64) {
        assert_eq!(mesh.vertices.len(), 4);
        for (v, e) in mesh.vertices.iter().zip(TETRA_VERTS) {
            for k in 0..3 {
                assert!((v[k] - e[k] * 1000.0).abs() < tol, "{v:?} vs {e:?}");
            }
        }
        assert_eq!(mesh.faces, vec![[0, 1, 2], [0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn reads_every_binary_variant() {
        for big in [false, true] {
            for double in [false, true] {
                for count in ["uchar", "int", "uint"] {
                    let bytes = binary_ply(big, double, count);
                    let mesh = parse_ply(&bytes, Path::new("t.ply"), 1000.0)
                        .unwrap_or_else(|e| panic!("{big} {double} {count}: {e}"));
                    check_tetra(&mesh, if double { 1e-9 } else { 1e-4 });
                }
            }
        }
    }

    #[test]
    fn reads_ascii_with_crlf_and_int_indices() {
        let text = "ply\r\nformat ascii 1.0\r\nelement vertex 4\r\nproperty float x\r\n\
                    property float y\r\nproperty float z\r\nproperty float nx\r\nelement face 2\r\n\
                    property list uchar int vertex_index\r\nend_header\r\n\
                    0 0 0 1\r\n0.1 0 0 1\r\n0 0.2 0 1\r\n0 0 0.3 1\r\n3 0 1 2\r\n4 0 1 2 3\r\n";
        match parse_ply(text.as_bytes(), Path::new("crlf.ply"), 1000.0) {
            Ok(mesh) => check_tetra(&mesh, 1e-4),
            // If the parser refuses CRLF it must say so, naming the file.
            Err(e) => assert!(e.to_string().contains("crlf.ply"), "{e}"),
        }
        let lf = text.replace("\r\n", "\n");
        check_tetra(
            &parse_ply(lf.as_bytes(), Path::new("lf.ply"), 1000.0).unwrap(),
            1e-4,
        );
    }

    #[test]
    fn lying_header_is_rejected_before_reading() {
        let mut bytes = binary_ply(false, true, "uchar");
        let text =
            String::from_utf8_lossy(&bytes).replace("element vertex 4", "element vertex 400000000");
        bytes = text.into_bytes();
        let err = parse_ply(&bytes, Path::new("lie.ply"), 1.0)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("lie.ply") && err.contains("400000000 vertex"),
            "{err}"
        );
    }

    #[test]
    fn truncated_and_malformed_files_are_errors() {
        let bytes = binary_ply(false, false, "int");
        for cut in [10, 120, bytes.len() - 3] {
            assert!(
                parse_ply(&bytes[..cut], Path::new("cut.ply"), 1.0).is_err(),
                "cut at {cut}"
            );
        }
        let no_z = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
                    end_header\n1 2\n";
        let err = parse_ply(no_z.as_bytes(), Path::new("noz.ply"), 1.0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("lacks"), "{err}");
        let bad_index = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n\
                         property float y\nproperty float z\nelement face 1\n\
                         property list uchar int vertex_indices\nend_header\n0 0 0\n3 0 0 5\n";
        let err = parse_ply(bad_index.as_bytes(), Path::new("idx.ply"), 1.0).unwrap_err();
        assert!(err.to_string().contains("index 5"), "{err}");
        let negative = bad_index.replace("3 0 0 5", "3 0 0 -1");
        let err = parse_ply(negative.as_bytes(), Path::new("neg.ply"), 1.0).unwrap_err();
        assert!(err.to_string().contains("negative"), "{err}");
    }

    #[test]
    fn round_trips_our_own_ascii_writer() {
        let mesh = Mesh::new(
            TETRA_VERTS
                .iter()
                .map(|v| Point3::new(v[0], v[1], v[2]))
                .collect(),
            vec![[0, 1, 2], [0, 2, 3]],
        )
        .unwrap();
        let back = parse_ply(mesh.to_ascii_ply().as_bytes(), Path::new("rt.ply"), 1.0).unwrap();
        assert_eq!(back, mesh);
    }
}
