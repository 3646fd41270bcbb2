//! Rigid transforms `x ↦ R·x + t` in f64.
//!
//! Datasets store poses in several layouts: FPHA's `object_pose.txt` lists a 4×4 matrix column by
//! column, HO-3D stores an axis-angle vector of shape (3,) or (3,1) plus a translation. All of them
//! end up as a [`RigidTransform`]. The rotation is kept exactly as given (no re-orthonormalisation),
//! so applying a transform equals the matrix product the official Python scripts compute.

use nalgebra::{Matrix3, Matrix4, Point3, Rotation3, Vector3};

use crate::error::{GeomError, Result};

/// Largest accepted deviation of `RᵀR` from the identity (max absolute entry) and of `det R` from 1.
///
/// Annotation files store rotations with a handful of decimals, so exact orthonormality cannot be
/// required; anything further off than this is not a rotation (a scale, a shear, a mirror).
pub const ROTATION_TOLERANCE: f64 = 1e-3;

/// A proper rigid motion `x ↦ R·x + t` (`det R = +1`). Units are those of the data (mm for FPHA,
/// metres for HO-3D and ObMan); the transform itself is unit-agnostic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform {
    rotation: Matrix3<f64>,
    translation: Vector3<f64>,
}

impl Default for RigidTransform {
    fn default() -> Self {
        Self::identity()
    }
}

impl RigidTransform {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// A pure translation.
    pub fn from_translation(translation: Vector3<f64>) -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation,
        }
    }

    /// From a rotation matrix and a translation. Fails when `R` is not a rotation within
    /// [`ROTATION_TOLERANCE`] or any value is not finite.
    pub fn from_rt(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Result<Self> {
        for (index, &value) in rotation.iter().chain(translation.iter()).enumerate() {
            if !value.is_finite() {
                return Err(GeomError::NonFinite {
                    what: "rigid transform",
                    index,
                    value,
                });
            }
        }
        let gram_error = (rotation.transpose() * rotation - Matrix3::identity())
            .abs()
            .max();
        if gram_error > ROTATION_TOLERANCE {
            return Err(GeomError::NotRigid(format!(
                "RᵀR differs from the identity by {gram_error:.3e} (tolerance {ROTATION_TOLERANCE:e})"
            )));
        }
        let det = rotation.determinant();
        if (det - 1.0).abs() > ROTATION_TOLERANCE {
            return Err(GeomError::NotRigid(format!(
                "det R = {det} (a mirror or scale, expected +1)"
            )));
        }
        Ok(Self {
            rotation,
            translation,
        })
    }

    /// From an exact rotation (always valid) and a translation.
    pub fn from_rotation(rotation: Rotation3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation: rotation.into_inner(),
            translation,
        }
    }

    /// From a homogeneous 4×4 matrix `[[R, t], [0, 0, 0, 1]]`.
    pub fn from_matrix(m: &Matrix4<f64>) -> Result<Self> {
        let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
        if bottom != [0.0, 0.0, 0.0, 1.0] {
            return Err(GeomError::NotRigid(format!(
                "bottom row is {bottom:?}, expected [0, 0, 0, 1]"
            )));
        }
        let rotation = m.fixed_view::<3, 3>(0, 0).into_owned();
        let translation = m.fixed_view::<3, 1>(0, 3).into_owned();
        Self::from_rt(rotation, translation)
    }

    /// From 16 values listing the 4×4 matrix row by row (`m[r][c] = values[4r + c]`).
    pub fn from_row_major(values: &[f64]) -> Result<Self> {
        let m = matrix4_from_slice(values)?;
        Self::from_matrix(&m.transpose())
    }

    /// From 16 values listing the 4×4 matrix column by column (`m[r][c] = values[4c + r]`), the
    /// layout of FPHA's `object_pose.txt`.
    pub fn from_column_major(values: &[f64]) -> Result<Self> {
        Self::from_matrix(&matrix4_from_slice(values)?)
    }

    /// From 16 f32 values in row-major order (numpy `float32` data).
    pub fn from_row_major_f32(values: &[f32]) -> Result<Self> {
        Self::from_row_major(&values.iter().map(|&v| f64::from(v)).collect::<Vec<_>>())
    }

    /// From an axis-angle (Rodrigues) vector — direction is the axis, norm the angle in radians —
    /// and a translation. `rotvec` may be given with shape `[3]`, `[3, 1]` or `[1, 3]`
    /// (HO-3D's `objRot` comes in both of the first two).
    pub fn from_axis_angle(
        rotvec: &[f64],
        shape: &[usize],
        translation: Vector3<f64>,
    ) -> Result<Self> {
        let v = axis_angle_vector(rotvec, shape)?;
        Ok(Self::from_rotation(Rotation3::new(v), translation))
    }

    /// The rotation matrix `R`.
    pub fn rotation(&self) -> &Matrix3<f64> {
        &self.rotation
    }

    /// The translation `t`.
    pub fn translation(&self) -> &Vector3<f64> {
        &self.translation
    }

    /// The homogeneous 4×4 matrix.
    pub fn to_matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// `self ∘ other`: the transform that applies `other` first, then `self`.
    pub fn compose(&self, other: &RigidTransform) -> RigidTransform {
        RigidTransform {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The inverse `x ↦ Rᵀ·(x − t)` (exact for an orthonormal `R`).
    pub fn inverse(&self) -> RigidTransform {
        let rt = self.rotation.transpose();
        RigidTransform {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Applies the transform to one point.
    #[inline]
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.rotation * p.coords + self.translation)
    }

    /// Rotates a direction (no translation).
    #[inline]
    pub fn apply_vector(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * v
    }

    /// Applies the transform to a batch of points.
    pub fn apply_points(&self, points: &[Point3<f64>]) -> Vec<Point3<f64>> {
        points.iter().map(|p| self.apply(p)).collect()
    }

    /// Applies the transform to a batch of points in place.
    pub fn apply_points_in_place(&self, points: &mut [Point3<f64>]) {
        for p in points {
            *p = self.apply(p);
        }
    }
}

/// Reads a Rodrigues vector given with shape `[3]`, `[3, 1]` or `[1, 3]`.
pub fn axis_angle_vector(data: &[f64], shape: &[usize]) -> Result<Vector3<f64>> {
    let shape_ok = matches!(shape, [3] | [3, 1] | [1, 3]);
    if !shape_ok || data.len() != 3 {
        return Err(GeomError::Shape {
            what: "axis-angle vector",
            expected: "shape (3,), (3, 1) or (1, 3) with 3 values",
            got: format!("shape {shape:?} with {} values", data.len()),
        });
    }
    for (index, &value) in data.iter().enumerate() {
        if !value.is_finite() {
            return Err(GeomError::NonFinite {
                what: "axis-angle vector",
                index,
                value,
            });
        }
    }
    Ok(Vector3::new(data[0], data[1], data[2]))
}

/// Converts f32 points (numpy `float32` rows) to f64.
pub fn points_from_f32(points: &[[f32; 3]]) -> Vec<Point3<f64>> {
    points
        .iter()
        .map(|p| Point3::new(p[0].into(), p[1].into(), p[2].into()))
        .collect()
}

/// Converts points to f32 rows (rounding to nearest).
pub fn points_to_f32(points: &[Point3<f64>]) -> Vec<[f32; 3]> {
    points
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect()
}

fn matrix4_from_slice(values: &[f64]) -> Result<Matrix4<f64>> {
    if values.len() != 16 {
        return Err(GeomError::Shape {
            what: "4×4 matrix",
            expected: "16 values",
            got: format!("{} values", values.len()),
        });
    }
    // nalgebra's `from_column_slice` reads column by column.
    Ok(Matrix4::from_column_slice(values))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn column_major_and_row_major_agree() {
        // R = rotation of 90° about z, t = (1, 2, 3).
        let row_major = [
            0., -1., 0., 1., 1., 0., 0., 2., 0., 0., 1., 3., 0., 0., 0., 1.,
        ];
        let mut col_major = [0.0; 16];
        for r in 0..4 {
            for c in 0..4 {
                col_major[4 * c + r] = row_major[4 * r + c];
            }
        }
        let a = RigidTransform::from_row_major(&row_major).unwrap();
        let b = RigidTransform::from_column_major(&col_major).unwrap();
        assert_eq!(a, b);
        let p = a.apply(&Point3::new(1.0, 0.0, 0.0));
        assert_eq!(p, Point3::new(1.0, 3.0, 3.0));
    }

    #[test]
    fn axis_angle_accepts_both_hand_shapes() {
        let t = Vector3::new(0.1, 0.2, 0.3);
        let a = RigidTransform::from_axis_angle(&[0.0, 0.0, FRAC_PI_2], &[3], t).unwrap();
        let b = RigidTransform::from_axis_angle(&[0.0, 0.0, FRAC_PI_2], &[3, 1], t).unwrap();
        assert_eq!(a, b);
        let p = a.apply(&Point3::new(1.0, 0.0, 0.0));
        assert!((p - Point3::new(0.1, 1.2, 0.3)).norm() < 1e-12);
        let err = RigidTransform::from_axis_angle(&[0.0; 3], &[3, 3], t).unwrap_err();
        assert!(err.to_string().contains("shape [3, 3]"), "{err}");
    }

    #[test]
    fn compose_then_inverse_is_identity() {
        let a = RigidTransform::from_axis_angle(&[0.3, -0.2, 0.9], &[3], Vector3::new(1., 2., 3.))
            .unwrap();
        let b = RigidTransform::from_axis_angle(&[-1.0, 0.4, 0.1], &[3], Vector3::new(-4., 0., 2.))
            .unwrap();
        let p = Point3::new(0.5, -0.25, 2.0);
        let ab = a.compose(&b);
        assert!((ab.apply(&p) - a.apply(&b.apply(&p))).norm() < 1e-12);
        assert!((ab.inverse().apply(&ab.apply(&p)) - p).norm() < 1e-12);
        assert!((ab.to_matrix() - a.to_matrix() * b.to_matrix()).abs().max() < 1e-12);
    }

    #[test]
    fn rejects_non_rigid_input() {
        let mut scaled = [0.0; 16];
        for i in 0..4 {
            scaled[5 * i] = 2.0;
        }
        scaled[15] = 1.0;
        assert!(matches!(
            RigidTransform::from_row_major(&scaled),
            Err(GeomError::NotRigid(_))
        ));
        let mirror = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let err = RigidTransform::from_rt(mirror, Vector3::zeros()).unwrap_err();
        assert!(err.to_string().contains("det R"), "{err}");
        let mut bad_bottom = Matrix4::identity();
        bad_bottom[(3, 0)] = 0.5;
        assert!(RigidTransform::from_matrix(&bad_bottom).is_err());
        assert!(RigidTransform::from_row_major(&[1.0; 15]).is_err());
        let nan = RigidTransform::from_rt(Matrix3::identity(), Vector3::new(f64::NAN, 0., 0.));
        assert!(matches!(nan, Err(GeomError::NonFinite { .. })));
    }

    #[test]
    fn f32_edges_round_trip() {
        let pts = [[1.5f32, -2.25, 3.0]];
        let p = points_from_f32(&pts);
        assert_eq!(points_to_f32(&p), pts);
    }
}
