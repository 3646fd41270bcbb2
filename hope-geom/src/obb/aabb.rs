//! Axis-aligned box in the frame the points are given in.

use nalgebra::{Matrix3, Point3};

use super::{check_points, fit_to_axes, Obb};
use crate::error::Result;

/// The axis-aligned bounding box of the points (`rotation` = identity), so corner `i` of
/// [`Obb::corners`] is `(x, y, z)` with `x = max` iff bit 2 of `i` is set, and so on — HO-3D's
/// order. Computed on a model in its rest frame, this is the "axis-aligned model box" some FPHA
/// re-implementations use; list it with [`super::CornerOrder::BottomTop`] for theirs.
///
/// Needs at least one point; all must be finite. A flat or single-point set gives a flat box.
///
/// ```
/// use hope_geom::nalgebra::Point3;
/// let b = hope_geom::obb::aabb(&[Point3::new(0.0, 0.0, 0.0), Point3::new(2.0, 4.0, 6.0)]).unwrap();
/// assert_eq!(b.corners()[1], Point3::new(0.0, 0.0, 6.0));
/// assert_eq!(b.volume(), 48.0);
/// ```
pub fn aabb(points: &[Point3<f64>]) -> Result<Obb> {
    check_points(points, 1)?;
    Ok(fit_to_axes(points, Matrix3::identity()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_and_nan_are_errors() {
        assert!(aabb(&[]).is_err());
        let err = aabb(&[Point3::new(0.0, f64::NAN, 0.0)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("not finite"), "{err}");
    }

    #[test]
    fn single_point_is_a_flat_box() {
        let b = aabb(&[Point3::new(1.0, 2.0, 3.0)]).unwrap();
        assert_eq!(b.volume(), 0.0);
        assert!(b.corners().iter().all(|c| *c == Point3::new(1.0, 2.0, 3.0)));
    }
}
