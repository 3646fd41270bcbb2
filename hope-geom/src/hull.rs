//! 3D convex hull by Quickhull (Barber, Dobkin & Huhdanpaa 1996), in f64.
//!
//! Used by the minimum-volume bounding box, which needs the hull's faces (their normals are the
//! candidate box axes) and its vertices. Points within `eps` of a face count as inside, with
//! `eps = 64·ε·(max|x| + max|y| + max|z|)`, the usual scale-aware tolerance: the hull may miss
//! points by at most that distance.

use std::collections::HashMap;

use nalgebra::{Point3, Vector3};

/// A convex hull: triangles with outward normals, as indices into the input points.
#[derive(Debug, Clone)]
pub struct ConvexHull {
    /// Triangles, counter-clockwise seen from outside.
    pub faces: Vec<[usize; 3]>,
    /// Unit outward normal of each face.
    pub normals: Vec<Vector3<f64>>,
    /// Indices of the input points on the hull, ascending.
    pub vertices: Vec<usize>,
    /// The tolerance used (same units as the points).
    pub eps: f64,
}

/// Why a point set has no 3D hull.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Flat {
    /// Fewer than 4 points.
    TooFew,
    /// All points coincide (within `eps`).
    Coincident,
    /// All points lie on one line.
    Collinear,
    /// All points lie in one plane, with this unit normal.
    Coplanar(Vector3<f64>),
}

/// The tolerance `convex_hull` uses for these points.
pub fn hull_tolerance(points: &[Point3<f64>]) -> f64 {
    let mut max_abs = Vector3::<f64>::zeros();
    for p in points {
        max_abs = max_abs.sup(&p.coords.abs());
    }
    64.0 * f64::EPSILON * max_abs.sum()
}

struct Face {
    v: [usize; 3],
    normal: Vector3<f64>,
    offset: f64,
    outside: Vec<usize>,
    alive: bool,
}

impl Face {
    fn new(points: &[Point3<f64>], v: [usize; 3]) -> Face {
        let [a, b, c] = v.map(|i| points[i]);
        let n = (b - a).cross(&(c - a));
        let norm = n.norm();
        let normal = if norm > 0.0 {
            n / norm
        } else {
            Vector3::zeros()
        };
        Face {
            v,
            normal,
            offset: normal.dot(&a.coords),
            outside: Vec::new(),
            alive: true,
        }
    }

    #[inline]
    fn distance(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) - self.offset
    }
}

/// Computes the convex hull of the points, or says how they are flat. Points must be finite.
///
/// Over 100 lines: the incremental hull's loop (farthest conflict point, horizon, new faces,
/// conflicts reassigned) shares the face, edge and conflict tables; split, every piece would
/// take all of them.
pub fn convex_hull(points: &[Point3<f64>]) -> Result<ConvexHull, Flat> {
    if points.len() < 4 {
        return Err(Flat::TooFew);
    }
    let eps = hull_tolerance(points);
    let simplex = initial_simplex(points, eps)?;

    let mut faces: Vec<Face> = Vec::new();
    let mut edges: HashMap<(usize, usize), usize> = HashMap::new();
    let centroid = Point3::from(
        simplex
            .iter()
            .map(|&i| points[i].coords)
            .sum::<Vector3<f64>>()
            / 4.0,
    );
    for skip in 0..4 {
        let mut tri: Vec<usize> = (0..4).filter(|&k| k != skip).map(|k| simplex[k]).collect();
        let mut face = Face::new(points, [tri[0], tri[1], tri[2]]);
        if face.distance(&centroid) > 0.0 {
            tri.swap(1, 2);
            face = Face::new(points, [tri[0], tri[1], tri[2]]);
        }
        add_face(&mut faces, &mut edges, face);
    }
    for (i, p) in points.iter().enumerate() {
        if simplex.contains(&i) {
            continue;
        }
        if let Some(f) = faces.iter_mut().find(|f| f.distance(p) > eps) {
            f.outside.push(i);
        }
    }

    let mut pending: Vec<usize> = (0..faces.len()).collect();
    while let Some(fid) = pending.pop() {
        if !faces[fid].alive || faces[fid].outside.is_empty() {
            continue;
        }
        let eye = *faces[fid]
            .outside
            .iter()
            .max_by(|&&a, &&b| {
                faces[fid]
                    .distance(&points[a])
                    .total_cmp(&faces[fid].distance(&points[b]))
            })
            .expect("non-empty outside set");
        let eye_p = points[eye];

        // Visible region by flood fill from `fid`; horizon = edges towards invisible faces.
        let mut visible = vec![fid];
        let mut state: HashMap<usize, bool> = HashMap::from([(fid, true)]);
        let mut horizon: Vec<(usize, usize)> = Vec::new();
        let mut k = 0;
        while k < visible.len() {
            let v = faces[visible[k]].v;
            k += 1;
            for e in 0..3 {
                let (a, b) = (v[e], v[(e + 1) % 3]);
                let Some(&g) = edges.get(&(b, a)) else {
                    continue;
                };
                let is_visible = *state
                    .entry(g)
                    .or_insert_with(|| faces[g].distance(&eye_p) > eps);
                if is_visible {
                    if !visible.contains(&g) {
                        visible.push(g);
                    }
                } else {
                    horizon.push((a, b));
                }
            }
        }

        let mut orphans = Vec::new();
        for &f in &visible {
            let face = &mut faces[f];
            face.alive = false;
            orphans.append(&mut face.outside);
            let v = face.v;
            for e in 0..3 {
                edges.remove(&(v[e], v[(e + 1) % 3]));
            }
        }
        let first_new = faces.len();
        for (a, b) in horizon {
            add_face(&mut faces, &mut edges, Face::new(points, [a, b, eye]));
        }
        for i in orphans {
            if i == eye {
                continue;
            }
            let p = &points[i];
            if let Some(f) = faces[first_new..].iter_mut().find(|f| f.distance(p) > eps) {
                f.outside.push(i);
            }
        }
        pending.extend(first_new..faces.len());
    }

    let live: Vec<&Face> = faces.iter().filter(|f| f.alive).collect();
    let mut vertices: Vec<usize> = live.iter().flat_map(|f| f.v).collect();
    vertices.sort_unstable();
    vertices.dedup();
    Ok(ConvexHull {
        faces: live.iter().map(|f| f.v).collect(),
        normals: live.iter().map(|f| f.normal).collect(),
        vertices,
        eps,
    })
}

fn add_face(faces: &mut Vec<Face>, edges: &mut HashMap<(usize, usize), usize>, face: Face) {
    let id = faces.len();
    for e in 0..3 {
        edges.insert((face.v[e], face.v[(e + 1) % 3]), id);
    }
    faces.push(face);
}

/// Four affinely independent points, or how the set is flat.
fn initial_simplex(points: &[Point3<f64>], eps: f64) -> Result<[usize; 4], Flat> {
    // Extremes along each axis; the farthest pair among them starts the simplex.
    let mut extremes = Vec::with_capacity(6);
    for k in 0..3 {
        let by = |a: &&Point3<f64>, b: &&Point3<f64>| a[k].total_cmp(&b[k]);
        let (lo, _) = points
            .iter()
            .enumerate()
            .min_by(|a, b| by(&a.1, &b.1))
            .expect("non-empty");
        let (hi, _) = points
            .iter()
            .enumerate()
            .max_by(|a, b| by(&a.1, &b.1))
            .expect("non-empty");
        extremes.push(lo);
        extremes.push(hi);
    }
    let (mut i0, mut i1, mut best) = (0, 0, -1.0);
    for &a in &extremes {
        for &b in &extremes {
            let d = (points[a] - points[b]).norm();
            if d > best {
                (i0, i1, best) = (a, b, d);
            }
        }
    }
    if best <= eps {
        return Err(Flat::Coincident);
    }
    let dir = (points[i1] - points[i0]) / best;
    let (i2, d2) = argmax(points, |p| {
        let v = p - points[i0];
        (v - dir * v.dot(&dir)).norm()
    });
    if d2 <= eps {
        return Err(Flat::Collinear);
    }
    let normal = (points[i1] - points[i0])
        .cross(&(points[i2] - points[i0]))
        .normalize();
    let (i3, d3) = argmax(points, |p| normal.dot(&(p - points[i0])).abs());
    if d3 <= eps {
        return Err(Flat::Coplanar(normal));
    }
    Ok([i0, i1, i2, i3])
}

fn argmax(points: &[Point3<f64>], f: impl Fn(&Point3<f64>) -> f64) -> (usize, f64) {
    points
        .iter()
        .enumerate()
        .map(|(i, p)| (i, f(p)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("non-empty")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> Vec<Point3<f64>> {
        (0..8)
            .map(|i| Point3::new((i >> 2 & 1) as f64, (i >> 1 & 1) as f64, (i & 1) as f64))
            .collect()
    }

    fn check_hull(points: &[Point3<f64>], hull: &ConvexHull) {
        for (f, n) in hull.faces.iter().zip(&hull.normals) {
            let offset = n.dot(&points[f[0]].coords);
            for p in points {
                assert!(
                    n.dot(&p.coords) - offset <= 1e-9,
                    "point outside face {f:?}"
                );
            }
        }
        // A closed triangulated surface: every directed edge has its reverse.
        let mut directed = std::collections::HashSet::new();
        for f in &hull.faces {
            for e in 0..3 {
                assert!(directed.insert((f[e], f[(e + 1) % 3])), "edge used twice");
            }
        }
        for &(a, b) in &directed {
            assert!(directed.contains(&(b, a)), "open edge {a}-{b}");
        }
        // Euler: V − E + F = 2.
        let v = hull.vertices.len() as i64;
        let e = directed.len() as i64 / 2;
        assert_eq!(v - e + hull.faces.len() as i64, 2);
    }

    #[test]
    fn cube_with_interior_points() {
        let mut pts = cube();
        pts.push(Point3::new(0.5, 0.5, 0.5));
        pts.push(Point3::new(0.2, 0.7, 0.1));
        let hull = convex_hull(&pts).unwrap();
        assert_eq!(hull.vertices, (0..8).collect::<Vec<_>>());
        assert_eq!(hull.faces.len(), 12);
        check_hull(&pts, &hull);
    }

    #[test]
    fn random_sphere_points_all_on_hull() {
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let pts: Vec<Point3<f64>> = (0..500)
            .map(|_| Point3::from(Vector3::new(rnd(), rnd(), rnd()).normalize() * 3.0))
            .collect();
        let hull = convex_hull(&pts).unwrap();
        assert_eq!(hull.vertices.len(), 500);
        check_hull(&pts, &hull);
    }

    #[test]
    fn flat_inputs_are_classified() {
        let p = Point3::new(1.0, 2.0, 3.0);
        assert_eq!(convex_hull(&[p; 3]).unwrap_err(), Flat::TooFew);
        assert_eq!(convex_hull(&[p; 5]).unwrap_err(), Flat::Coincident);
        let line: Vec<_> = (0..5).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        assert_eq!(convex_hull(&line).unwrap_err(), Flat::Collinear);
        let plane: Vec<_> = (0..9)
            .map(|i| Point3::new((i % 3) as f64, (i / 3) as f64, 7.0))
            .collect();
        match convex_hull(&plane).unwrap_err() {
            Flat::Coplanar(n) => assert!((n.z.abs() - 1.0).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
    }
}
