//! trimesh 5.2.4's `mesh.bounding_box_oriented`, step by step — the box behind the official
//! HOPE-Net FPHA annotations (`np.array(mesh.bounding_box_oriented.vertices) * 1000`).
//!
//! Unlike [`super::min_volume`] this reproduces trimesh's search with its approximations, so the
//! box is the one trimesh returns, not the smallest one:
//! 1. Hull face normals `(b − a) × (c − b)` (faces with `|·| ≤ 1e-13` dropped), flipped into the
//!    upper hemisphere, turned into spherical angles `θ = atan2(y, x)`, `φ = acos(z)` (components
//!    below 1e-8 zeroed) and grouped on a 0.1-rad grid (`round(10·angle − 1e-6)`, ties to even);
//!    each cell is represented by its lowest-index face; cells are tried by (φ cell, θ cell).
//! 2. A candidate `n` is scored on the hull's silhouette: faces with `N·n > −1e-10` are in front;
//!    the silhouette edges `(lo, hi)` (`lo < hi` in input order) separate front faces from the
//!    rest; the rectangle directions are the projected edges, the measured points only their
//!    `lo` ends. Score = least rectangle area × height along `n`; strictly smaller wins.
//! 3. In the winning plane the exact minimum-area rectangle of all projected hull vertices (first
//!    least edge), its long side the first axis; then `ordered=True` as in `min_volume`.
//!
//! Two inputs of trimesh come from qhull's internal order and cannot be derived from geometry:
//! the order of hull faces (which face stands for a grid cell) and the vertex order of each 2D hull
//! edge (the sign of the in-plane axes). [`trimesh_oriented`] takes both from the real qhull when
//! hope-geom is built with the `qhull` feature (the default; see [`super::qhull`]), and
//! otherwise from our hull (its face order, counter-clockwise 2D edges), which gives trimesh's
//! box only where qhull's order does not decide it. [`trimesh_oriented_with_hull`] takes a given hull, and then equals
//! trimesh exactly (tested on fixtures made with trimesh 5.2.4 and scipy's qhull 2020.2).
//! Older trimesh (3.x, 2020) scored and signed candidates differently.

use std::collections::{BTreeMap, HashMap};

use nalgebra::{Matrix3, Point2, Point3, Vector2, Vector3};

use super::frames::{grid_key, hemisphere, hull_2d, ordered, spherical, spherical_frame};
use super::{check_points, fit_to_axes, Obb};
use crate::error::{GeomError, Result};
use crate::hull::{convex_hull, Flat};

pub use super::frames::ANGLE_GRID_RAD;
pub use super::hull_order::{Edges2d, QhullOrder};

/// trimesh's `bounding_box_oriented` of the points (in input order, as `mesh.vertices`); corners
/// in trimesh's order by [`Obb::corners`]. With the `qhull` feature the hull is qhull's, as in
/// trimesh; without it, ours (see the module docs).
///
/// Errors as [`super::min_volume`]. Coplanar input gives a flat box with qhull (its joggled
/// retry, as in trimesh) and is refused by our hull.
pub fn trimesh_oriented(points: &[Point3<f64>]) -> Result<Obb> {
    #[cfg(feature = "qhull")]
    {
        // Checked before qhull sees the points (NaN, too few).
        check_points(points, 4)?;
        let hull = super::qhull::qhull_hull(points)?;
        trimesh_oriented_with_hull(points, &hull)
    }
    #[cfg(not(feature = "qhull"))]
    trimesh_oriented_own_hull(points)
}

/// [`trimesh_oriented`] on our own hull: its face order and counter-clockwise 2D edges.
///
/// Errors as [`super::min_volume`]; coplanar input (trimesh's joggled path) is refused.
pub fn trimesh_oriented_own_hull(points: &[Point3<f64>]) -> Result<Obb> {
    check_points(points, 4)?;
    let hull = convex_hull(points).map_err(|flat| {
        GeomError::Degenerate(match flat {
            Flat::Coplanar(_) => "coplanar points: trimesh's box needs a solid".into(),
            other => format!("no 3D hull: {other:?}"),
        })
    })?;
    let local: HashMap<usize, usize> = hull
        .vertices
        .iter()
        .enumerate()
        .map(|(k, &i)| (i, k))
        .collect();
    let order = QhullOrder {
        faces: hull.faces.iter().map(|f| f.map(|i| local[&i])).collect(),
        vertices: hull.vertices,
        edges_2d: Edges2d::CounterClockwise,
    };
    trimesh_oriented_with_hull(points, &order)
}

/// trimesh's `bounding_box_oriented` given qhull's hull (see [`QhullOrder`]), step by step as
/// trimesh runs it (so that the two read side by side where their boxes differ): the hull's
/// faces and the grid of their normals' directions ([`faces_and_cells`]), trimesh's approximate
/// volume per direction ([`best_direction`]), then the exact rectangle in the winning plane
/// ([`plane_rectangle`]).
pub fn trimesh_oriented_with_hull(points: &[Point3<f64>], hull: &QhullOrder) -> Result<Obb> {
    let hv = hull_vertices(points, hull)?;
    let faces = faces_and_cells(hull, &hv)?;
    let m = best_direction(&hv, &faces)?;
    let projected: Vec<Vector3<f64>> = hv.iter().map(|p| blas_mat_vec(&m, &p.coords)).collect();
    let height = projected
        .iter()
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max)
        - projected.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let (a, b, ext) = plane_rectangle(&projected, &hull.edges_2d)?;
    let (e1, e2, n) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let axes = Matrix3::from_columns(&[e1 * a.x + e2 * a.y, e1 * b.x + e2 * b.y, n]);
    let sorted = ordered(axes, Vector3::new(ext.x, ext.y, height));
    Ok(fit_to_axes(points, sorted))
}

/// The hull's vertices, with every index of `hull` checked against the points and the hull.
fn hull_vertices(points: &[Point3<f64>], hull: &QhullOrder) -> Result<Vec<Point3<f64>>> {
    check_points(points, 4)?;
    let bad = |m: String| GeomError::Shape {
        what: "qhull hull",
        expected: "valid indices",
        got: m,
    };
    if let Some(&i) = hull.vertices.iter().find(|&&i| i >= points.len()) {
        return Err(bad(format!(
            "vertex index {i} with {} points",
            points.len()
        )));
    }
    let hv: Vec<Point3<f64>> = hull.vertices.iter().map(|&i| points[i]).collect();
    let in_range = |f: &[usize]| f.iter().all(|&i| i < hv.len());
    let given_ok = match &hull.edges_2d {
        Edges2d::Given(edges) => edges.iter().all(|e| in_range(e)),
        _ => true,
    };
    if !hull.faces.iter().all(|f| in_range(f)) || !given_ok {
        return Err(bad("a face or edge index beyond the hull vertices".into()));
    }
    Ok(hv)
}

/// Step 1 of trimesh's search: the hull's faces of positive area with their unit normals, the
/// grid cells of the normals' directions (one direction per cell, the first), and the edges
/// shared by two faces.
struct HullFaces {
    normals: Vec<Vector3<f64>>,
    cells: BTreeMap<(i64, i64), (f64, f64)>,
    /// `((lo, hi), [face, face])`.
    shared: Vec<((usize, usize), [usize; 2])>,
}

fn faces_and_cells(hull: &QhullOrder, hv: &[Point3<f64>]) -> Result<HullFaces> {
    let mut faces: Vec<[usize; 3]> = Vec::new();
    let mut normals: Vec<Vector3<f64>> = Vec::new();
    for f in &hull.faces {
        let [a, b, c] = f.map(|i| hv[i]);
        let cr = (b - a).cross(&(c - b));
        let len = cr.norm();
        if len > 1e-13 {
            faces.push(*f);
            normals.push(cr * (1.0 / len));
        }
    }
    if faces.is_empty() {
        return Err(GeomError::Degenerate(
            "the hull has no face of positive area".into(),
        ));
    }
    let mut cells: BTreeMap<(i64, i64), (f64, f64)> = BTreeMap::new();
    for n in &normals {
        let (theta, phi) = spherical(&hemisphere(*n));
        cells
            .entry((grid_key(phi), grid_key(theta)))
            .or_insert((theta, phi));
    }
    // Shared edges (lo < hi) with their two faces.
    let mut by_edge: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (k, f) in faces.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            by_edge.entry((a.min(b), a.max(b))).or_default().push(k);
        }
    }
    let shared: Vec<((usize, usize), [usize; 2])> = by_edge
        .into_iter()
        .filter(|(_, fs)| fs.len() == 2)
        .map(|(e, fs)| (e, [fs[0], fs[1]]))
        .collect();
    Ok(HullFaces {
        normals,
        cells,
        shared,
    })
}

/// Step 2: trimesh's approximate score per cell (the silhouette's best rectangle area times the
/// depth range); the frame of the smallest.
fn best_direction(hv: &[Point3<f64>], faces: &HullFaces) -> Result<Matrix3<f64>> {
    let mut best: Option<(f64, Matrix3<f64>)> = None;
    for &(theta, phi) in faces.cells.values() {
        let m = spherical_frame(theta, phi);
        let n = m.row(2).transpose();
        let front: Vec<bool> = faces
            .normals
            .iter()
            .map(|fnorm| fnorm.dot(&n) > -1e-10)
            .collect();
        if !front.iter().any(|&f| f) {
            continue;
        }
        let projected: Vec<Vector3<f64>> = hv.iter().map(|p| blas_mat_vec(&m, &p.coords)).collect();
        let silhouette: Vec<(usize, usize)> = faces
            .shared
            .iter()
            .filter(|(_, [f, g])| front[*f] != front[*g])
            .map(|(e, _)| *e)
            .collect();
        let measured: Vec<Vector2<f64>> = silhouette
            .iter()
            .map(|&(lo, _)| projected[lo].xy())
            .collect();
        let mut area = f64::INFINITY;
        for &(lo, hi) in &silhouette {
            let d = projected[hi].xy() - projected[lo].xy();
            let len = d.norm();
            if len <= 1e-10 {
                continue;
            }
            let u = d / len;
            let w = Vector2::new(-u.y, u.x);
            area = area.min(range(&measured, &u) * range(&measured, &w));
        }
        if !area.is_finite() {
            continue;
        }
        let (lo, hi) = projected
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.z), hi.max(p.z))
            });
        let volume = area * (hi - lo);
        if best.is_none_or(|(v, _)| volume < v) {
            best = Some((volume, m));
        }
    }
    best.map(|(_, m)| m)
        .ok_or_else(|| GeomError::Degenerate("no candidate direction".into()))
}

/// Step 3: the smallest rectangle of the projected hull over its 2D hull edges (`edges_2d`):
/// its in-plane axes `(a, b)`, the longer first, and its extents.
fn plane_rectangle(
    projected: &[Vector3<f64>],
    edges_2d: &Edges2d,
) -> Result<(Vector2<f64>, Vector2<f64>, Vector2<f64>)> {
    let q: Vec<Vector2<f64>> = projected.iter().map(|p| p.xy()).collect();
    let edges: Vec<(Vector2<f64>, Vector2<f64>)> = match edges_2d {
        Edges2d::Given(edges) => edges.iter().map(|&[a, b]| (q[a], q[b])).collect(),
        Edges2d::CounterClockwise => {
            let pts: Vec<Point2<f64>> = q.iter().map(|v| Point2::from(*v)).collect();
            let h = hull_2d(&pts);
            (0..h.len())
                .map(|i| (h[i].coords, h[(i + 1) % h.len()].coords))
                .collect()
        }
        #[cfg(feature = "qhull")]
        Edges2d::Qhull => super::qhull::qhull_edges_2d(&q)?
            .into_iter()
            .map(|[a, b]| (q[a], q[b]))
            .collect(),
    };
    let mut rect: Option<(f64, Vector2<f64>, Vector2<f64>)> = None;
    for (s0, s1) in edges {
        let d = s1 - s0;
        let len = d.norm();
        if len <= 1e-10 {
            continue;
        }
        let u = d / len;
        let w = Vector2::new(-u.y, u.x);
        let ext = Vector2::new(range(&q, &u), range(&q, &w));
        if rect.is_none_or(|(area, _, _)| ext.x * ext.y < area) {
            rect = Some((ext.x * ext.y, u, ext));
        }
    }
    let (_, u, ext) = rect.ok_or_else(|| GeomError::Degenerate("flat projection".into()))?;
    let t = u.y.atan2(u.x);
    let (mut a, mut b) = (
        Vector2::new(t.cos(), t.sin()),
        Vector2::new(-t.sin(), t.cos()),
    );
    let mut ext = ext;
    if ext.y > ext.x {
        (a, b) = (b, -a);
        ext = Vector2::new(ext.y, ext.x);
    }
    Ok((a, b, ext))
}

/// `m · v` rounded as numpy's `np.dot` (OpenBLAS' AVX2/AVX-512 kernels) rounds it: each row a
/// chain of fused multiply-adds, `fma(m₂, v₂, fma(m₁, v₁, m₀·v₀))`. trimesh projects the hull this
/// way, and qhull's 2D order — hence the sign of the box's in-plane axes — can turn on the last
/// bit of a projected point (measured on the fixture's capsule: a plain `m · v` gives another 2D
/// edge order there, and the very same scipy qhull then returns other edges).
fn blas_mat_vec(m: &Matrix3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::from_fn(|r, _| m[(r, 2)].mul_add(v.z, m[(r, 1)].mul_add(v.y, m[(r, 0)] * v.x)))
}

/// `a · b` of 2-vectors rounded as `np.dot` rounds it: `fma(a₁, b₁, a₀·b₀)`.
fn blas_dot2(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.y.mul_add(b.y, a.x * b.x)
}

fn range(points: &[Vector2<f64>], d: &Vector2<f64>) -> f64 {
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let s = blas_dot2(d, p);
            (lo.min(s), hi.max(s))
        });
    hi - lo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_box_and_bad_hulls() {
        let pts: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                Point3::new(
                    (i >> 2 & 1) as f64 * 0.2,
                    (i >> 1 & 1) as f64 * 0.1,
                    (i & 1) as f64 * 0.05,
                )
            })
            .collect();
        let b = trimesh_oriented(&pts).unwrap();
        assert!((b.extents() - Vector3::new(0.05, 0.1, 0.2)).norm() < 1e-12);
        let bad = QhullOrder {
            vertices: vec![0, 1, 99],
            faces: vec![],
            edges_2d: Edges2d::CounterClockwise,
        };
        assert!(trimesh_oriented_with_hull(&pts, &bad).is_err());
        let flat: Vec<Point3<f64>> = (0..6)
            .map(|i| Point3::new(i as f64, (i % 2) as f64, 0.0))
            .collect();
        assert!(matches!(
            trimesh_oriented_own_hull(&flat),
            Err(GeomError::Degenerate(_))
        ));
        // qhull joggles flat input, as trimesh does, and the box is flat.
        #[cfg(feature = "qhull")]
        {
            let b = trimesh_oriented(&flat).unwrap();
            assert!(b.extents().x < 1e-9, "{:?}", b.extents());
            assert!((b.extents().z - 5.0).abs() < 1e-9, "{:?}", b.extents());
        }
        #[cfg(not(feature = "qhull"))]
        assert!(matches!(
            trimesh_oriented(&flat),
            Err(GeomError::Degenerate(_))
        ));
    }
}
