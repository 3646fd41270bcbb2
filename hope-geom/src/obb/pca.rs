//! The paper's box: principal axes of the vertex coordinates.

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

use super::{check_points, fit_to_axes, Obb};
use crate::error::{GeomError, Result};

/// Below this ratio of the third moment to σ³ a distribution counts as symmetric along an axis,
/// and the sign of that axis falls back to the largest-component rule.
pub const SKEW_TOLERANCE: f64 = 1e-6;

/// Eigenvalues below this fraction of the largest count as zero when checking for a line.
const RANK_TOLERANCE: f64 = 1e-12;

/// A tight box along the principal axes of the points ("simply PCA on vertex coordinates",
/// HOPE-Net §4.1). Not the smallest box: see [`super::min_volume`] for that.
///
/// Axes and signs, so that corner order is deterministic:
/// - axis 0, 1, 2 are the covariance eigenvectors by decreasing variance (vertex-weighted,
///   each vertex once);
/// - axes 0 and 1 point to where the vertex distribution is skewed: the third central moment of
///   the projections is positive. If it is negligible (|m₃| < [`SKEW_TOLERANCE`]·σ³, a symmetric
///   object), the axis' largest-magnitude component is made positive instead (first one on ties);
/// - axis 2 = axis 0 × axis 1, so the frame is right-handed.
///
/// The skew rule makes the box, corner order included, move with the object: the box of posed
/// vertices is the posed box of the model's vertices (for asymmetric objects).
///
/// Errors: fewer than 4 points, a non-finite coordinate, or points on one line (or one point).
/// Coplanar points give a flat box (zero third half extent).
///
/// ```
/// use hope_geom::nalgebra::Point3;
/// let pts: Vec<_> = (0..40)
///     .map(|i| { let t = i as f64; Point3::new((t * 0.7).sin() * 3.0, (t * 1.3).cos(), (t * 0.9).sin() * 0.2) })
///     .collect();
/// let b = hope_geom::obb::pca(&pts).unwrap();
/// assert!((b.rotation.determinant() - 1.0).abs() < 1e-12);
/// assert!(pts.iter().all(|p| b.contains(p, 1e-9)));
/// assert!(b.half_extents[0] >= b.half_extents[2]);
/// ```
pub fn pca(points: &[Point3<f64>]) -> Result<Obb> {
    check_points(points, 4)?;
    let n = points.len() as f64;
    let mean = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p.coords - mean;
        cov += d * d.transpose();
    }
    cov /= n;
    let eig = SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let largest = eig.eigenvalues[order[0]];
    if !(largest > 0.0) || eig.eigenvalues[order[1]] <= RANK_TOLERANCE * largest {
        return Err(GeomError::Degenerate(format!(
            "the {} points lie on a line or coincide: no oriented box",
            points.len()
        )));
    }
    let mut axes = order.map(|k| eig.eigenvectors.column(k).into_owned());
    for axis in axes.iter_mut().take(2) {
        orient(axis, points, &mean);
    }
    axes[2] = axes[0].cross(&axes[1]).normalize();
    Ok(fit_to_axes(points, Matrix3::from_columns(&axes)))
}

/// Flips `axis` by the skew rule, falling back to the largest-component rule.
fn orient(axis: &mut Vector3<f64>, points: &[Point3<f64>], mean: &Vector3<f64>) {
    let n = points.len() as f64;
    let (mut m2, mut m3) = (0.0, 0.0);
    for p in points {
        let s = axis.dot(&(p.coords - mean));
        m2 += s * s;
        m3 += s * s * s;
    }
    let (m2, m3) = (m2 / n, m3 / n);
    let flip = if m3.abs() >= SKEW_TOLERANCE * m2.powf(1.5) {
        m3 < 0.0
    } else {
        let k = axis.iamax();
        axis[k] < 0.0
    };
    if flip {
        *axis = -*axis;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_an_axis_aligned_box() {
        // A 6 × 4 × 2 box's corners plus an off-centre point to break the symmetry along x.
        let mut pts: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                Point3::new(
                    if i & 4 != 0 { 3.0 } else { -3.0 },
                    if i & 2 != 0 { 2.0 } else { -2.0 },
                    if i & 1 != 0 { 1.0 } else { -1.0 },
                )
            })
            .collect();
        pts.push(Point3::new(2.9, 0.0, 0.0));
        let b = pca(&pts).unwrap();
        assert!((b.half_extents - Vector3::new(3.0, 2.0, 1.0)).norm() < 1e-9);
        // The extra point pulls the mean to +x, so the skew is negative along +x: axis 0 = −x.
        assert!(
            (b.axis(0) - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-9,
            "{:?}",
            b.axis(0)
        );
        assert!((b.rotation.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn symmetric_input_uses_the_component_rule() {
        let pts: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                Point3::new(
                    if i & 4 != 0 { 3.0 } else { -3.0 },
                    if i & 2 != 0 { 2.0 } else { -2.0 },
                    if i & 1 != 0 { 1.0 } else { -1.0 },
                )
            })
            .collect();
        let b = pca(&pts).unwrap();
        assert!(
            (b.rotation - Matrix3::identity()).abs().max() < 1e-9,
            "{}",
            b.rotation
        );
    }

    #[test]
    fn degenerate_inputs() {
        let p = Point3::new(1.0, 1.0, 1.0);
        assert!(matches!(pca(&[p; 3]), Err(GeomError::Degenerate(_))));
        assert!(matches!(pca(&[p; 6]), Err(GeomError::Degenerate(_))));
        let line: Vec<_> = (0..6)
            .map(|i| Point3::new(i as f64, 2.0 * i as f64, 0.0))
            .collect();
        assert!(pca(&line).is_err());
        let plane: Vec<_> = (0..12)
            .map(|i| Point3::new((i % 4) as f64 * 2.0, (i / 4) as f64, 5.0))
            .collect();
        let flat = pca(&plane).unwrap();
        assert!(flat.half_extents[2].abs() < 1e-9);
        assert!(flat
            .corners()
            .iter()
            .all(|c| c.coords.iter().all(|v| v.is_finite())));
    }
}
