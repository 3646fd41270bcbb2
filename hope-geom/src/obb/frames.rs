//! Frame helpers both minimum-volume boxes use (the exact search in `min_volume` and trimesh's
//! in `trimesh`): axis ordering, the hemisphere rule for normals, the 2D hull, spherical
//! coordinates of a normal and the frame they give.

use nalgebra::{Matrix3, Point2, Vector3};

/// trimesh's `angle_digits = 1`: normals are grouped on a grid of this many radians.
pub const ANGLE_GRID_RAD: f64 = 0.1;

/// Tolerance of trimesh's hemisphere rule.
const HEMISPHERE_TOL: f64 = 1e-13;

/// trimesh's `ordered=True`: axes sorted by ascending extent (stable), all negated when the
/// permutation is odd so the frame stays right-handed.
pub(crate) fn ordered(axes: Matrix3<f64>, extents: Vector3<f64>) -> Matrix3<f64> {
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| extents[i].total_cmp(&extents[j]));
    let odd = matches!(order, [0, 2, 1] | [1, 0, 2] | [2, 1, 0]);
    let sign = if odd { -1.0 } else { 1.0 };
    Matrix3::from_columns(&order.map(|k| axes.column(k) * sign))
}

/// trimesh's `vector_hemisphere`: flip so z > 0, or (z ≈ 0) y > 0, or (both ≈ 0) x > 0.
pub(crate) fn hemisphere(n: Vector3<f64>) -> Vector3<f64> {
    let t = HEMISPHERE_TOL;
    let flip =
        n.z < -t || (n.z.abs() <= t && n.y < -t) || (n.z.abs() <= t && n.y.abs() <= t && n.x < -t);
    if flip {
        -n
    } else {
        n
    }
}

/// Convex hull of 2D points, counter-clockwise, no collinear points (Andrew's monotone chain).
pub(crate) fn hull_2d(points: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut pts: Vec<Point2<f64>> = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut hull: Vec<Point2<f64>> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point2<f64>>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for p in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
    }
    hull
}

/// trimesh's grid index of an angle: `round(angle / 0.1 − 1e-6)`, ties to even.
pub(crate) fn grid_key(angle: f64) -> i64 {
    ((angle / ANGLE_GRID_RAD) - 1e-6).round_ties_even() as i64
}

/// Spherical angles of a unit vector as trimesh computes them.
pub(crate) fn spherical(n: &Vector3<f64>) -> (f64, f64) {
    let u = n * (1.0 / n.norm());
    let u = u.map(|c| if c.abs() < 1e-8 { 0.0 } else { c });
    (u.y.atan2(u.x), u.z.clamp(-1.0, 1.0).acos())
}

/// trimesh's projection `M` for angles (θ, φ): rows `e1, e2, n`, `M·n = +z`.
pub(crate) fn spherical_frame(theta: f64, phi: f64) -> Matrix3<f64> {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    Matrix3::new(cp * ct, cp * st, -sp, -st, ct, 0.0, sp * ct, sp * st, cp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_2d_is_ccw_without_collinear_points() {
        let pts: Vec<Point2<f64>> = [
            (0., 0.),
            (1., 0.),
            (2., 0.),
            (2., 2.),
            (0., 2.),
            (1., 1.),
            (0., 1.),
        ]
        .iter()
        .map(|&(x, y)| Point2::new(x, y))
        .collect();
        let h = hull_2d(&pts);
        assert_eq!(h.len(), 4);
        let area: f64 = (0..4)
            .map(|i| h[i].x * h[(i + 1) % 4].y - h[(i + 1) % 4].x * h[i].y)
            .sum();
        assert!(area > 0.0);
    }

    #[test]
    fn ordered_keeps_a_proper_rotation() {
        let axes = Matrix3::identity();
        for ext in [
            [3.0, 2.0, 1.0],
            [1.0, 3.0, 2.0],
            [2.0, 1.0, 3.0],
            [1.0, 2.0, 3.0],
        ] {
            let r = ordered(axes, Vector3::from(ext));
            assert!((r.determinant() - 1.0).abs() < 1e-12, "{ext:?}");
        }
        // (L, M, H) with H smallest → (−n, −b, −a), trimesh's typical case.
        let r = ordered(axes, Vector3::new(3.0, 2.0, 1.0));
        assert_eq!(r.column(0).into_owned(), -Vector3::z());
        assert_eq!(r.column(2).into_owned(), -Vector3::x());
    }

    #[test]
    fn hemisphere_rule() {
        assert_eq!(hemisphere(Vector3::new(0.0, 0.0, -1.0)), Vector3::z());
        assert_eq!(
            hemisphere(Vector3::new(0.3, -1.0, 0.0)),
            Vector3::new(-0.3, 1.0, 0.0)
        );
        assert_eq!(hemisphere(Vector3::new(-1.0, 0.0, 0.0)), Vector3::x());
        assert_eq!(
            hemisphere(Vector3::new(-1.0, -1.0, 0.1)),
            Vector3::new(-1.0, -1.0, 0.1)
        );
    }

    #[test]
    fn spherical_frame_maps_the_normal_to_z() {
        for (theta, phi) in [
            (0.3, 1.1),
            (-2.0, 0.2),
            (0.0, 0.0),
            (1.0, std::f64::consts::FRAC_PI_2),
        ] {
            let m = spherical_frame(theta, phi);
            let n = m.row(2).transpose();
            assert!((m * n - Vector3::z()).norm() < 1e-12);
            assert!((m.determinant() - 1.0).abs() < 1e-12);
            let (t2, p2) = spherical(&n);
            if phi > 0.0 {
                assert!((t2 - theta).abs() < 1e-9 && (p2 - phi).abs() < 1e-9);
            }
        }
    }
}
