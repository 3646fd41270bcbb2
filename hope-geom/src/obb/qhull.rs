//! qhull's hulls as trimesh 5.2.4 receives them through `scipy.spatial.ConvexHull` (feature
//! `qhull`, on by default): the two inputs of [`super::trimesh_oriented`] that only qhull's
//! internal order decides.
//!
//! - 3D: `ConvexHull(mesh.vertices, qhull_options="QbB Pp Qt")` (trimesh's `QHULL_DEFAULT`),
//!   which scipy runs as `qhull i QbB Pp Qt`. Its `simplices` are qhull's facets in facet-list
//!   order, each facet's vertices in qhull's set order. trimesh's `convex.convex_hull` then keeps
//!   the hull vertices in input order, drops faces whose cross product has norm ≤ 1e-13 and
//!   reverses (`fliplr`) each face whose normal points towards the area-weighted centroid of the
//!   face centres.
//! - 2D (the in-plane step of `bounds.oriented_bounds_2D`): `ConvexHull(points, "QbB")`, run as
//!   `qhull i QbB Qt`; its edges in facet order and vertex order.
//!
//! The C library is hope-qhull's (Qhull 2020.2.r, `qhull_r 8.1-alpha3`, built from its sources by
//! `cc`), run the way scipy runs it (`qh_new_qhull`, no output file); scipy 1.17 ships
//! `qhull_r 8.0.2` of the same 2020.2 release.

use nalgebra::{Point3, Vector2, Vector3};

use super::hull_order::{Edges2d, QhullOrder};
use crate::error::{GeomError, Result};

/// trimesh's `util.TOL_ZERO` (100 × f64 resolution): faces with a shorter cross product are
/// dropped from the hull.
const TRIMESH_TOL_ZERO: f64 = 1e-13;

/// The options scipy passes to qhull for trimesh's 3D hull (`i` = convex hull mode, `Qt` is
/// scipy's required option).
const OPTIONS_3D: [&str; 4] = ["i", "QbB", "Pp", "Qt"];

/// The options of trimesh's retry when qhull refuses [`OPTIONS_3D`] (`QJ`: joggled input, so that
/// coplanar points get a hull), as scipy runs `ConvexHull(points, "QJ")`.
const OPTIONS_3D_JOGGLED: [&str; 3] = ["i", "QJ", "Qt"];

/// The options of trimesh's 2D hull in `oriented_bounds_2D`.
const OPTIONS_2D: [&str; 3] = ["i", "QbB", "Qt"];

/// Runs qhull on `coords` (`dim` values per point) and returns each facet's vertices as input
/// point indices, in qhull's facet and vertex order.
fn facets(coords: &[f64], dim: usize, options: &[&str]) -> Result<Vec<Vec<usize>>> {
    let facets = hope_qhull::facets(coords, dim, &options.join(" "))
        .map_err(|e| GeomError::Degenerate(e.to_string()))?;
    if let Some(f) = facets.iter().find(|f| f.len() != dim) {
        return Err(GeomError::Degenerate(format!(
            "qhull {}: a facet with {} vertices (triangulated {dim}D facets have {dim})",
            options.join(" "),
            f.len()
        )));
    }
    Ok(facets)
}

/// trimesh's convex hull of `points` (its `mesh.convex_hull`): qhull's facets, re-indexed to the
/// hull vertices and wound outward the way trimesh does it. Where qhull refuses the points (flat
/// input), trimesh retries with joggled input (`QJ`), and so does this: the hull of coplanar
/// points is then a flat one, its faces in the plane.
///
/// # Errors
/// [`GeomError::Degenerate`] when qhull refuses the input even joggled (fewer than 4 points).
pub fn qhull_hull(points: &[Point3<f64>]) -> Result<QhullOrder> {
    let coords: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let simplices =
        facets(&coords, 3, &OPTIONS_3D).or_else(|_| facets(&coords, 3, &OPTIONS_3D_JOGGLED))?;
    let mut vertices: Vec<usize> = simplices.iter().flatten().copied().collect();
    vertices.sort_unstable();
    vertices.dedup();
    let mut local = vec![usize::MAX; points.len()];
    for (k, &i) in vertices.iter().enumerate() {
        local[i] = k;
    }
    let v = |k: usize| points[vertices[k]].coords;
    // Faces with their cross products, zero-area faces dropped.
    let mut faces: Vec<([usize; 3], Vector3<f64>)> = Vec::with_capacity(simplices.len());
    for s in &simplices {
        let f = [local[s[0]], local[s[1]], local[s[2]]];
        let (a, b, c) = (v(f[0]), v(f[1]), v(f[2]));
        let cross = (b - a).cross(&(c - b));
        if cross.norm() > TRIMESH_TOL_ZERO {
            faces.push((f, cross));
        }
    }
    let centers: Vec<Vector3<f64>> = faces
        .iter()
        .map(|(f, _)| (v(f[0]) + v(f[1]) + v(f[2])) / 3.0)
        .collect();
    let areas: Vec<f64> = faces.iter().map(|(_, c)| c.norm() / 2.0).collect();
    let total: f64 = areas.iter().sum();
    let centroid = if total > 0.0 {
        centers
            .iter()
            .zip(&areas)
            .fold(Vector3::zeros(), |acc, (c, w)| acc + c * *w)
            / total
    } else {
        vertices
            .iter()
            .fold(Vector3::zeros(), |acc, &i| acc + points[i].coords)
            / vertices.len().max(1) as f64
    };
    let faces = faces
        .iter()
        .zip(&centers)
        .map(|((f, cross), center)| {
            let normal = cross / cross.norm();
            if normal.dot(&(center - centroid)) < 0.0 {
                [f[2], f[1], f[0]]
            } else {
                *f
            }
        })
        .collect();
    Ok(QhullOrder {
        vertices,
        faces,
        edges_2d: Edges2d::Qhull,
    })
}

/// qhull's 2D hull edges of `points` in its facet order and vertex order, as trimesh's
/// `oriented_bounds_2D` walks them.
///
/// # Errors
/// [`GeomError::Degenerate`] when qhull refuses the input (collinear points).
pub fn qhull_edges_2d(points: &[Vector2<f64>]) -> Result<Vec<[usize; 2]>> {
    let coords: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y]).collect();
    Ok(facets(&coords, 2, &OPTIONS_2D)?
        .into_iter()
        .map(|e| [e[0], e[1]])
        .collect())
}
