//! The minimum-volume box as the official HOPE-Net preprocessing gets it from trimesh's
//! `mesh.bounding_box_oriented` (read in trimesh 5.2.4: `bounds.oriented_bounds`,
//! `ordered=True`), re-implemented from its documented behaviour.
//!
//! Algorithm: convex hull; each distinct hull face normal is a candidate box axis; for each
//! candidate the hull is projected on the face plane and the minimum-area rectangle of the
//! projection is found by rotating calipers; the candidate with the least `area × height` wins.
//! Candidates are tried in trimesh's order (0.1-rad grid cells of their spherical angles), the
//! first winning ties (volumes equal to 1e-10): a box is reached from each of its face
//! directions that lies on a hull face, and this fixes which one labels the corners.
//!
//! What follows trimesh exactly: candidate normals are flipped into the upper hemisphere
//! (z > 0, else y > 0, else x > 0); the in-plane first axis is the rectangle's long side, the
//! second is the normal × the first; extents are then sorted ascending and, when that
//! permutation is odd, all three axes negated (`ordered=True`, which keeps the frame
//! right-handed); corners come in trimesh's `Box` vertex order ([`super::CornerOrder::Binary`]).
//!
//! What differs, and why:
//! - trimesh groups the candidate normals on a 0.1-rad grid of spherical angles and tries one
//!   face per cell, scoring it with an approximate silhouette area; which face stands for a cell
//!   depends on qhull's internal facet order. We try every distinct normal with the exact area,
//!   so the box is never larger than trimesh's and is the same box whenever trimesh's pick is
//!   the optimum (the usual case for the flat-sided FPHA objects).
//! - Corner labels of the same box can differ from trimesh's: a box is reached from each of its
//!   face directions lying on a hull face, and trimesh picks one by its approximate score; the
//!   sign of the in-plane axes comes from the vertex order of one qhull 2D edge (we walk the 2D
//!   hull counter-clockwise about the normal). For trimesh's labels use
//!   [`super::trimesh_oriented`].
//! - trimesh versions differ among themselves (3.x, which the 2020 official files were made
//!   with, scores and signs candidates differently), so no choice matches every official file.

use std::collections::{HashMap, HashSet};

use nalgebra::{Matrix3, Point2, Point3, Vector2, Vector3};

use super::frames::{grid_key, hemisphere, hull_2d, ordered, spherical, spherical_frame};
use super::{check_points, fit_to_axes, pca, Obb};
use crate::error::{GeomError, Result};
use crate::hull::{convex_hull, ConvexHull, Flat};

/// A face counts as turned towards a candidate normal when their dot product exceeds this.
const SILHOUETTE_TOL: f64 = 1e-12;

/// Candidates whose volumes differ by less than this relative amount are a tie (the first wins):
/// equal boxes reached from different faces differ only by round-off.
const TIE_TOLERANCE: f64 = 1e-10;

/// Normals closer than this (per component) are the same candidate.
const NORMAL_DEDUP: f64 = 1e-12;

/// The minimum-volume box of the points among boxes with a face parallel to a hull face — the
/// box trimesh's `bounding_box_oriented` looks for. See the module docs for the conventions.
///
/// Guarantees: contains every point; proper rotation; extents ascending (axis 0 shortest);
/// never larger than [`pca`] or the axis-aligned box of the input (if one of those is smaller
/// than every hull-face candidate, which a face-normal search can miss, it is returned in the
/// same axis convention).
///
/// Errors: fewer than 4 points, non-finite coordinates, all points on one line or in one point.
/// Coplanar points give a flat box: the minimum-area rectangle in their plane, zero thickness.
///
/// ```
/// use hope_geom::nalgebra::{Point3, Vector3};
/// // A 4 × 2 × 1 block: the box is the block itself, axes sorted by extent.
/// let pts: Vec<_> = (0..8)
///     .map(|i| Point3::new((i >> 2 & 1) as f64 * 4.0, (i >> 1 & 1) as f64 * 2.0, (i & 1) as f64))
///     .collect();
/// let b = hope_geom::obb::min_volume(&pts).unwrap();
/// assert!((b.volume() - 8.0).abs() < 1e-12);
/// assert!((b.extents() - Vector3::new(1.0, 2.0, 4.0)).norm() < 1e-12);
/// ```
pub fn min_volume(points: &[Point3<f64>]) -> Result<Obb> {
    check_points(points, 4)?;
    let frame = match convex_hull(points) {
        Ok(hull) => HullSearch::new(points, &hull).run(),
        Err(Flat::Coplanar(normal)) => face_frame(points, hemisphere(normal)),
        Err(Flat::Coincident) => {
            return Err(GeomError::Degenerate(
                "all points coincide: no oriented box".into(),
            ))
        }
        Err(Flat::Collinear) | Err(Flat::TooFew) => {
            return Err(GeomError::Degenerate(
                "the points lie on a line: no oriented box".into(),
            ))
        }
    };
    let mut best = frame;
    // Safety net: never return more than the PCA or axis-aligned box.
    let pca_axes = pca(points).map(|b| b.rotation).ok();
    for axes in pca_axes.into_iter().chain([Matrix3::identity()]) {
        let other = fit_to_axes(points, axes);
        if other.volume() < best.volume * (1.0 - 1e-12) {
            best = Frame {
                axes,
                extents: other.extents(),
                volume: other.volume(),
            };
        }
    }
    Ok(fit_to_axes(points, ordered(best.axes, best.extents)))
}

/// Box axes (columns, right-handed) with their full extents, before sorting.
#[derive(Clone, Copy)]
struct Frame {
    axes: Matrix3<f64>,
    extents: Vector3<f64>,
    volume: f64,
}

/// The search over hull face normals. For each candidate only the silhouette of the hull (edges
/// between a face turned towards the normal and one that is not) is projected: its vertices
/// include every vertex of the projection's 2D hull.
struct HullSearch {
    /// Hull vertex positions.
    points: Vec<Point3<f64>>,
    /// Distinct face normals flipped into the upper hemisphere, in face order.
    candidates: Vec<Vector3<f64>>,
    /// Outward normal of each hull face.
    face_normals: Vec<Vector3<f64>>,
    /// Undirected hull edges: endpoints (into `points`) and their two faces.
    edges: Vec<([usize; 2], [usize; 2])>,
}

impl HullSearch {
    fn new(input: &[Point3<f64>], hull: &ConvexHull) -> Self {
        let local: HashMap<usize, usize> = hull
            .vertices
            .iter()
            .enumerate()
            .map(|(k, &i)| (i, k))
            .collect();
        let points = hull.vertices.iter().map(|&i| input[i]).collect();
        let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
        for (f, tri) in hull.faces.iter().enumerate() {
            for e in 0..3 {
                directed.insert((local[&tri[e]], local[&tri[(e + 1) % 3]]), f);
            }
        }
        let mut edges: Vec<([usize; 2], [usize; 2])> = directed
            .iter()
            .filter(|(&(a, b), _)| a < b)
            .filter_map(|(&(a, b), &f)| directed.get(&(b, a)).map(|&g| ([a, b], [f, g])))
            .collect();
        edges.sort_unstable();
        let mut seen = HashSet::new();
        let mut candidates: Vec<Vector3<f64>> = hull
            .normals
            .iter()
            .filter(|n| n.norm_squared() > 0.5)
            .map(|n| hemisphere(*n))
            .filter(|n| seen.insert(n.map(|c| (c / NORMAL_DEDUP).round() as i64).data.0))
            .collect();
        // Try them in trimesh's grid-cell order (polar cell, then azimuth cell; stable): the order
        // decides which face direction labels a box reached from several.
        candidates.sort_by_cached_key(|n| {
            let (theta, phi) = spherical(n);
            (grid_key(phi), grid_key(theta))
        });
        HullSearch {
            points,
            candidates,
            face_normals: hull.normals.clone(),
            edges,
        }
    }

    fn run(&self) -> Frame {
        let mut best: Option<Frame> = None;
        let mut front = vec![false; self.face_normals.len()];
        let mut stamp = vec![usize::MAX; self.points.len()];
        let mut outline: Vec<Point3<f64>> = Vec::new();
        for (c, n) in self.candidates.iter().enumerate() {
            for (flag, face_normal) in front.iter_mut().zip(&self.face_normals) {
                *flag = face_normal.dot(n) > SILHOUETTE_TOL;
            }
            outline.clear();
            for &([a, b], [f, g]) in &self.edges {
                if front[f] != front[g] {
                    for v in [a, b] {
                        if stamp[v] != c {
                            stamp[v] = c;
                            outline.push(self.points[v]);
                        }
                    }
                }
            }
            let (lo, hi) = height_range(&self.points, n);
            let source = if outline.len() >= 3 {
                &outline[..]
            } else {
                &self.points[..]
            };
            let frame = face_frame_with_height(source, *n, hi - lo);
            if best.is_none_or(|b| frame.volume < b.volume * (1.0 - TIE_TOLERANCE)) {
                best = Some(frame);
            }
        }
        best.expect("a 3D hull has faces")
    }
}

/// The best box with one axis along `normal` (unit, upper hemisphere): minimum-area rectangle of
/// the projection, then the height along the normal.
fn face_frame(points: &[Point3<f64>], normal: Vector3<f64>) -> Frame {
    let (lo, hi) = height_range(points, &normal);
    face_frame_with_height(points, normal, hi - lo)
}

/// As [`face_frame`] with the height along the normal already known; `points` need only contain
/// the vertices of the projection's 2D hull.
fn face_frame_with_height(points: &[Point3<f64>], normal: Vector3<f64>, height: f64) -> Frame {
    let (e1, e2) = plane_basis(&normal);
    let projected: Vec<Point2<f64>> = points
        .iter()
        .map(|p| Point2::new(e1.dot(&p.coords), e2.dot(&p.coords)))
        .collect();
    frame_from_rectangle(&projected, e1, e2, normal, height)
}

/// Least and greatest `normal · p`.
fn height_range(points: &[Point3<f64>], normal: &Vector3<f64>) -> (f64, f64) {
    points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let h = normal.dot(&p.coords);
            (lo.min(h), hi.max(h))
        })
}

fn frame_from_rectangle(
    projected: &[Point2<f64>],
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    normal: Vector3<f64>,
    height: f64,
) -> Frame {
    let hull = hull_2d(projected);
    let rect = min_area_rectangle(&hull);
    // trimesh: the in-plane x axis is the long side (when the second extent is larger, turn by
    // +90°: the first axis becomes the edge's left normal, the second minus the edge).
    let (dir, long, short) = if rect.extents.y > rect.extents.x {
        (rect.perp(), rect.extents.y, rect.extents.x)
    } else {
        (rect.dir, rect.extents.x, rect.extents.y)
    };
    let a = (e1 * dir.x + e2 * dir.y).normalize();
    let b = normal.cross(&a);
    Frame {
        axes: Matrix3::from_columns(&[a, b, normal]),
        extents: Vector3::new(long, short, height),
        volume: long * short * height,
    }
}

/// An orthonormal basis `(e1, e2)` of the plane ⊥ `n` with `e1 × e2 = n` — trimesh's
/// spherical-angle frame `Rz(θ)·Ry(φ)`, with the grid-free `n` itself as third axis.
fn plane_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let (theta, phi) = spherical(n);
    let e1 = spherical_frame(theta, phi).row(0).transpose();
    // Project out the (round-off) difference between the frame's third row and `n`.
    let e1 = (e1 - n * n.dot(&e1)).normalize();
    (e1, n.cross(&e1))
}

/// A rectangle: unit direction of its first side and the extents along it and its perpendicular.
struct Rectangle {
    dir: Vector2<f64>,
    extents: Vector2<f64>,
}

impl Rectangle {
    /// The first side rotated by +90°.
    fn perp(&self) -> Vector2<f64> {
        Vector2::new(-self.dir.y, self.dir.x)
    }
}

/// Minimum-area enclosing rectangle of a convex polygon (counter-clockwise), with one side on a
/// polygon edge, by rotating calipers. The first edge of least area wins.
fn min_area_rectangle(hull: &[Point2<f64>]) -> Rectangle {
    let n = hull.len();
    if n < 3 {
        // A segment or a point: a zero-width rectangle along it.
        let (dir, len) = match hull {
            [a, b] => {
                let d = b - a;
                (d / d.norm(), d.norm())
            }
            _ => (Vector2::new(1.0, 0.0), 0.0),
        };
        return Rectangle {
            dir,
            extents: Vector2::new(len, 0.0),
        };
    }
    let proj = |i: usize, d: &Vector2<f64>| hull[i % n].coords.dot(d);
    let mut best = Rectangle {
        dir: Vector2::new(1.0, 0.0),
        extents: Vector2::repeat(f64::INFINITY),
    };
    let mut best_area = f64::INFINITY;
    // Caliper indices: farthest along u (right), farthest along w (top), least along u (left).
    let (mut right, mut top, mut left) = (1usize, 1usize, 1usize);
    for i in 0..n {
        let edge = hull[(i + 1) % n] - hull[i];
        let len = edge.norm();
        if len <= 0.0 {
            continue;
        }
        let u = edge / len;
        let w = Vector2::new(-u.y, u.x);
        if i == 0 {
            right = (0..n)
                .max_by(|&a, &b| proj(a, &u).total_cmp(&proj(b, &u)))
                .unwrap_or(0);
            top = (0..n)
                .max_by(|&a, &b| proj(a, &w).total_cmp(&proj(b, &w)))
                .unwrap_or(0);
            left = (0..n)
                .min_by(|&a, &b| proj(a, &u).total_cmp(&proj(b, &u)))
                .unwrap_or(0);
        }
        while proj(right + 1, &u) >= proj(right, &u) && (right + 1) % n != i {
            right = (right + 1) % n;
        }
        while proj(top + 1, &w) >= proj(top, &w) && (top + 1) % n != i {
            top = (top + 1) % n;
        }
        while proj(left + 1, &u) <= proj(left, &u) && (left + 1) % n != (i + 1) % n {
            left = (left + 1) % n;
        }
        let width = proj(right, &u) - proj(left, &u);
        let height = proj(top, &w) - proj(i, &w);
        let area = width * height;
        if area < best_area {
            best_area = area;
            best = Rectangle {
                dir: u,
                extents: Vector2::new(width, height),
            };
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force_rectangle(hull: &[Point2<f64>]) -> f64 {
        let n = hull.len();
        (0..n)
            .map(|i| {
                let u = (hull[(i + 1) % n] - hull[i]).normalize();
                let w = Vector2::new(-u.y, u.x);
                let range = |d: &Vector2<f64>| {
                    let v: Vec<f64> = hull.iter().map(|p| p.coords.dot(d)).collect();
                    v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                        - v.iter().cloned().fold(f64::INFINITY, f64::min)
                };
                range(&u) * range(&w)
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn calipers_match_brute_force() {
        let mut state = 7u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for trial in 0..50 {
            let pts: Vec<Point2<f64>> = (0..(5 + trial * 3))
                .map(|_| Point2::new(3.0 * rnd(), rnd()))
                .collect();
            let hull = hull_2d(&pts);
            let r = min_area_rectangle(&hull);
            let area = r.extents.x * r.extents.y;
            let brute = brute_force_rectangle(&hull);
            assert!(
                (area - brute).abs() <= 1e-12 * brute.max(1.0),
                "trial {trial}: {area} vs {brute}"
            );
        }
    }

    #[test]
    fn coplanar_points_give_a_flat_box_and_lines_an_error() {
        let square: Vec<Point3<f64>> = (0..9)
            .map(|i| Point3::new((i % 3) as f64, (i / 3) as f64 * 2.0, 1.0))
            .collect();
        let b = min_volume(&square).unwrap();
        assert_eq!(b.volume(), 0.0);
        assert!(
            (b.extents() - Vector3::new(0.0, 2.0, 4.0)).norm() < 1e-12,
            "{}",
            b.extents()
        );
        assert!(square.iter().all(|p| b.contains(p, 1e-12)));
        let line: Vec<_> = (0..5).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        assert!(matches!(min_volume(&line), Err(GeomError::Degenerate(_))));
        assert!(matches!(
            min_volume(&[Point3::origin(); 6]),
            Err(GeomError::Degenerate(_))
        ));
        assert!(min_volume(&square[..3]).is_err());
    }

    #[test]
    fn finds_a_rotated_block_exactly() {
        let pose = crate::RigidTransform::from_axis_angle(
            &[0.3, 1.2, -0.4],
            &[3],
            Vector3::new(5., 6., 7.),
        )
        .unwrap();
        let mut pts: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                Point3::new(
                    (i >> 2 & 1) as f64 * 0.2,
                    (i >> 1 & 1) as f64 * 0.07,
                    (i & 1) as f64 * 0.05,
                )
            })
            .collect();
        pts.push(Point3::new(0.1, 0.03, 0.02)); // interior
        let pts = pose.apply_points(&pts);
        let b = min_volume(&pts).unwrap();
        assert!(
            (b.volume() - 0.2 * 0.07 * 0.05).abs() < 1e-15,
            "{}",
            b.volume()
        );
        assert!((b.extents() - Vector3::new(0.05, 0.07, 0.2)).norm() < 1e-12);
    }
}
