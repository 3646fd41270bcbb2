//! `hope_rs.geom`: boxes, projection and rigid transforms (hope-geom).

use hope_geom::camera::PinholeIntrinsics;
use hope_geom::mesh::Mesh;
use hope_geom::obb::ObbMethod;
use hope_geom::transform::RigidTransform;
use nalgebra::{Matrix3, Point3, Vector3};
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays::{floats, parsed, to_numpy, value_err};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(obb, m)?)?;
    m.add_function(wrap_pyfunction!(corners, m)?)?;
    m.add_function(wrap_pyfunction!(project, m)?)?;
    m.add_function(wrap_pyfunction!(transform, m)?)?;
    Ok(())
}

fn points3(values: &[f64]) -> Vec<Point3<f64>> {
    values
        .chunks_exact(3)
        .map(|p| Point3::new(p[0], p[1], p[2]))
        .collect()
}

fn corner_array<'py>(
    py: Python<'py>,
    c: [Point3<f64>; 8],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let v: Vec<f64> = c.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    to_numpy(py, v, &[8, 3])
}

/// obb(points, method="pca") -> (8, 3)
///
/// The 8 corners of the oriented box of `points` (N×3, any units; returned in the same units):
/// "pca" (the paper), "min-volume" (trimesh's `bounding_box_oriented`, as the official scripts),
/// "min-volume-exact" or "aabb". Corner i has signs (bit 2, bit 1, bit 0) of i on the box axes
/// (HOPE's and HO-3D's binary order: i = 4·[axis0 max] + 2·[axis1 max] + [axis2 max]).
#[pyfunction]
#[pyo3(signature = (points, method = "pca"))]
fn obb<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    method: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let m: ObbMethod = parsed("method", method)?;
    let (values, _) = floats(points, "points", &[None, Some(3)])?;
    let pts = points3(&values);
    let b = py.detach(|| m.compute(&pts)).map_err(value_err)?;
    corner_array(py, b.corners())
}

/// corners(mesh_path, scale=1.0, method="pca") -> (8, 3)
///
/// The 8 box corners (as `obb`) of a PLY or OBJ model's vertices, each multiplied by `scale`
/// (e.g. 1000 for an FPHA model in metres → mm, as the official annotation does).
#[pyfunction]
#[pyo3(signature = (mesh_path, scale = 1.0, method = "pca"))]
fn corners<'py>(
    py: Python<'py>,
    mesh_path: std::path::PathBuf,
    scale: f64,
    method: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let m: ObbMethod = parsed("method", method)?;
    let b = py
        .detach(|| {
            let mesh = Mesh::load(&mesh_path, scale)?;
            m.compute(&mesh.vertices)
        })
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", mesh_path.display())))?;
    corner_array(py, b.corners())
}

/// project(points, K) -> (N, 2)
///
/// Pinhole projection of camera-frame points (N×3, OpenCV convention: z forward, > 0) with
/// the 3×3 intrinsic matrix K: u = fx·x/z + cx, v = fy·y/z + cy. A point at z ≤ 0 raises.
#[pyfunction]
#[allow(non_snake_case)]
fn project<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    K: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let (k, _) = floats(K, "K", &[Some(3), Some(3)])?;
    let cam = PinholeIntrinsics::from_matrix(&Matrix3::from_row_slice(&k)).map_err(value_err)?;
    let (values, dims) = floats(points, "points", &[None, Some(3)])?;
    let uv = cam.project_points(&points3(&values)).map_err(value_err)?;
    to_numpy(
        py,
        uv.iter().flat_map(|p| [p.x, p.y]).collect(),
        &[dims[0], 2],
    )
}

/// transform(points, R, t) -> (N, 3)
///
/// R·p + t for each point (N×3); R must be a rotation (orthonormal, det +1), t has 3 values in
/// the points' units.
#[pyfunction]
#[allow(non_snake_case)]
fn transform<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    t: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let (r, _) = floats(R, "R", &[Some(3), Some(3)])?;
    let (t, _) = floats(t, "t", &[Some(3)])?;
    let pose = RigidTransform::from_rt(Matrix3::from_row_slice(&r), Vector3::new(t[0], t[1], t[2]))
        .map_err(value_err)?;
    let (values, dims) = floats(points, "points", &[None, Some(3)])?;
    let out = pose.apply_points(&points3(&values));
    to_numpy(
        py,
        out.iter().flat_map(|p| [p.x, p.y, p.z]).collect(),
        &dims,
    )
}
