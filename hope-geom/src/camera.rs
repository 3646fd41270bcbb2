//! Pinhole cameras, the dataset cameras as named constants, and the OpenGL↔OpenCV frame change.
//!
//! Conventions: camera coordinates are OpenCV's (x right, y down, z forward, points in front of
//! the camera have z > 0); pixels are `(u, v)` with `u = fx·x/z + cx`, `v = fy·y/z + cy`, the origin
//! at the top-left corner of the image, no distortion. Units of 3D points are whatever the data
//! uses (mm for FPHA, metres for HO-3D/ObMan); pixels are pixels.

use nalgebra::{Matrix3, Point2, Point3, Vector3};

use crate::error::{GeomError, Result};
use crate::transform::RigidTransform;

/// Pinhole intrinsics in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeIntrinsics {
    /// Focal length along u (px).
    pub fx: f64,
    /// Focal length along v (px).
    pub fy: f64,
    /// Principal point u (px).
    pub cx: f64,
    /// Principal point v (px).
    pub cy: f64,
}

/// FPHA colour camera (1920×1080), from the dataset's calibration.
pub const FPHA_COLOR_INTRINSICS: PinholeIntrinsics = PinholeIntrinsics {
    fx: 1395.749023,
    fy: 1395.749268,
    cx: 935.732544,
    cy: 540.681030,
};

/// FPHA depth camera (640×480). Its frame is FPHA's "world": skeletons and object poses live here.
pub const FPHA_DEPTH_INTRINSICS: PinholeIntrinsics = PinholeIntrinsics {
    fx: 475.065948,
    fy: 475.065857,
    cx: 315.944855,
    cy: 245.287079,
};

/// FPHA colour image size `(width, height)` in pixels.
pub const FPHA_COLOR_SIZE: (u32, u32) = (1920, 1080);

/// FPHA depth image size `(width, height)` in pixels.
pub const FPHA_DEPTH_SIZE: (u32, u32) = (640, 480);

/// FPHA world (depth camera) → colour camera rotation, row-major.
pub const FPHA_COLOR_EXTRINSIC_ROTATION: [[f64; 3]; 3] = [
    [0.999988496304, -0.00468848412856, 0.000982563360594],
    [0.00469115935266, 0.999985218048, -0.00273845880292],
    [-0.000969709653873, 0.00274303671904, 0.99999576807],
];

/// FPHA world (depth camera) → colour camera translation, in mm.
pub const FPHA_COLOR_EXTRINSIC_TRANSLATION_MM: [f64; 3] = [25.7, 1.22, 3.902];

/// ObMan's fixed camera (256×256 renders).
pub const OBMAN_INTRINSICS: PinholeIntrinsics = PinholeIntrinsics {
    fx: 480.0,
    fy: 480.0,
    cx: 128.0,
    cy: 128.0,
};

/// `diag(1, −1, −1)`: converts OpenGL camera coordinates (y up, looking down −z) to OpenCV ones
/// (y down, looking down +z) and back — the matrix is its own inverse. HO-3D annotations and
/// ObMan's world frame use the OpenGL convention.
pub const OPENGL_TO_OPENCV: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];

/// The FPHA world → colour camera extrinsic (mm) as a transform.
pub fn fpha_color_extrinsic() -> RigidTransform {
    let r = FPHA_COLOR_EXTRINSIC_ROTATION;
    let rotation = Matrix3::from_fn(|i, j| r[i][j]);
    let t = FPHA_COLOR_EXTRINSIC_TRANSLATION_MM;
    // The calibration is orthonormal to ~1e-6, far inside the tolerance.
    RigidTransform::from_rt(rotation, Vector3::new(t[0], t[1], t[2]))
        .expect("the FPHA calibration is a rigid transform")
}

/// OpenGL → OpenCV camera coordinates of one point (also OpenCV → OpenGL).
#[inline]
pub fn opengl_to_opencv(p: &Point3<f64>) -> Point3<f64> {
    Point3::new(p.x, -p.y, -p.z)
}

/// OpenCV → OpenGL camera coordinates (the same flip as [`opengl_to_opencv`]).
#[inline]
pub fn opencv_to_opengl(p: &Point3<f64>) -> Point3<f64> {
    opengl_to_opencv(p)
}

impl PinholeIntrinsics {
    /// Builds intrinsics from a 3×3 camera matrix `[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`
    /// (HO-3D's per-frame `camMat`). Skew and a non-canonical last row are rejected.
    pub fn from_matrix(k: &Matrix3<f64>) -> Result<Self> {
        let shape_ok = k[(0, 1)] == 0.0
            && k[(1, 0)] == 0.0
            && k[(2, 0)] == 0.0
            && k[(2, 1)] == 0.0
            && k[(2, 2)] == 1.0;
        if !shape_ok || k.iter().any(|v| !v.is_finite()) || k[(0, 0)] <= 0.0 || k[(1, 1)] <= 0.0 {
            return Err(GeomError::Shape {
                what: "camera matrix",
                expected: "[[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0",
                got: format!("{:?}", k.transpose().as_slice()),
            });
        }
        Ok(Self {
            fx: k[(0, 0)],
            fy: k[(1, 1)],
            cx: k[(0, 2)],
            cy: k[(1, 2)],
        })
    }

    /// The 3×3 camera matrix `K`.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Projects a camera-frame point without checking its depth — the plain `K·X / z` the official
    /// Python scripts compute (a point behind the camera lands mirrored, z = 0 gives infinities).
    #[inline]
    pub fn project_unchecked(&self, p: &Point3<f64>) -> Point2<f64> {
        Point2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }

    /// Projects a camera-frame point to pixels; fails for `z ≤ 0` (or a non-finite z).
    pub fn project(&self, p: &Point3<f64>) -> Result<Point2<f64>> {
        if p.z > 0.0 && p.z.is_finite() {
            Ok(self.project_unchecked(p))
        } else {
            Err(GeomError::BehindCamera { z: p.z })
        }
    }

    /// Projects a batch of camera-frame points; fails on the first with `z ≤ 0`.
    pub fn project_points(&self, points: &[Point3<f64>]) -> Result<Vec<Point2<f64>>> {
        points.iter().map(|p| self.project(p)).collect()
    }

    /// Lifts a pixel at the given depth (z in the camera frame, > 0) back to a camera-frame point.
    pub fn unproject(&self, pixel: &Point2<f64>, depth: f64) -> Result<Point3<f64>> {
        if !(depth > 0.0 && depth.is_finite()) {
            return Err(GeomError::InvalidDepth { depth });
        }
        Ok(Point3::new(
            (pixel.x - self.cx) / self.fx * depth,
            (pixel.y - self.cy) / self.fy * depth,
            depth,
        ))
    }

    /// Whether a pixel lies inside an image of `(width, height)` pixels, pixel centres at integer
    /// coordinates: `0 ≤ u < width` and `0 ≤ v < height`.
    pub fn in_image(pixel: &Point2<f64>, size: (u32, u32)) -> bool {
        pixel.x >= 0.0
            && pixel.y >= 0.0
            && pixel.x < f64::from(size.0)
            && pixel.y < f64::from(size.1)
    }
}

/// A pixel `(u, v)` of an image of size `from` at the same place in the image resized to `to`,
/// pixel centres at integer coordinates: `((u + ½)·sx − ½, (v + ½)·sy − ½)` with
/// `sx = to.w / from.w`, `sy = to.h / from.h` (how Pillow and OpenCV map pixel centres).
pub fn rescale_pixel(uv: [f64; 2], from: (u32, u32), to: (u32, u32)) -> [f64; 2] {
    let sx = f64::from(to.0) / f64::from(from.0);
    let sy = f64::from(to.1) / f64::from(from.1);
    [(uv[0] + 0.5) * sx - 0.5, (uv[1] + 0.5) * sy - 0.5]
}

/// A calibrated camera: intrinsics plus the world → camera extrinsic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Pinhole intrinsics.
    pub intrinsics: PinholeIntrinsics,
    /// World → camera transform.
    pub extrinsic: RigidTransform,
}

impl Camera {
    /// The FPHA colour camera, world = FPHA depth camera frame, mm.
    pub fn fpha_color() -> Self {
        Self {
            intrinsics: FPHA_COLOR_INTRINSICS,
            extrinsic: fpha_color_extrinsic(),
        }
    }

    /// The FPHA depth camera (its frame is the world frame).
    pub fn fpha_depth() -> Self {
        Self {
            intrinsics: FPHA_DEPTH_INTRINSICS,
            extrinsic: RigidTransform::identity(),
        }
    }

    /// World points to camera-frame points.
    pub fn to_camera(&self, world: &[Point3<f64>]) -> Vec<Point3<f64>> {
        self.extrinsic.apply_points(world)
    }

    /// World points to pixels, unchecked (see [`PinholeIntrinsics::project_unchecked`]).
    pub fn project_world_unchecked(&self, world: &[Point3<f64>]) -> Vec<Point2<f64>> {
        world
            .iter()
            .map(|p| self.intrinsics.project_unchecked(&self.extrinsic.apply(p)))
            .collect()
    }

    /// World points to pixels; fails on a point behind the camera.
    pub fn project_world(&self, world: &[Point3<f64>]) -> Result<Vec<Point2<f64>>> {
        world
            .iter()
            .map(|p| self.intrinsics.project(&self.extrinsic.apply(p)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rescaled_pixels_keep_their_centres() {
        assert_eq!(rescale_pixel([3.0, 7.0], (10, 20), (10, 20)), [3.0, 7.0]);
        // Pixel 0 of the small image covers pixels 0 and 1 of the doubled one: centre 0.5.
        assert_eq!(rescale_pixel([0.0, 0.0], (10, 20), (20, 40)), [0.5, 0.5]);
        // The image's edge stays its edge.
        assert_eq!(rescale_pixel([-0.5, 19.5], (10, 20), (30, 5)), [-0.5, 4.5]);
    }

    #[test]
    fn principal_axis_hits_principal_point() {
        let px = FPHA_COLOR_INTRINSICS
            .project(&Point3::new(0.0, 0.0, 400.0))
            .unwrap();
        assert_eq!(
            px,
            Point2::new(FPHA_COLOR_INTRINSICS.cx, FPHA_COLOR_INTRINSICS.cy)
        );
    }

    #[test]
    fn projection_matches_hand_computation() {
        let k = PinholeIntrinsics {
            fx: 100.0,
            fy: 200.0,
            cx: 10.0,
            cy: 20.0,
        };
        let px = k.project(&Point3::new(1.0, -2.0, 4.0)).unwrap();
        assert_eq!(px, Point2::new(35.0, -80.0));
        let back = k.unproject(&px, 4.0).unwrap();
        assert!((back - Point3::new(1.0, -2.0, 4.0)).norm() < 1e-12);
    }

    #[test]
    fn behind_camera_and_bad_depth_are_errors() {
        let k = OBMAN_INTRINSICS;
        assert!(matches!(
            k.project(&Point3::new(0., 0., -1.)),
            Err(GeomError::BehindCamera { .. })
        ));
        assert!(k.project(&Point3::new(0., 0., 0.)).is_err());
        assert!(k.unproject(&Point2::new(0., 0.), 0.0).is_err());
        assert!(k.unproject(&Point2::new(0., 0.), f64::NAN).is_err());
    }

    #[test]
    fn camera_matrix_round_trip_and_validation() {
        let k = FPHA_DEPTH_INTRINSICS;
        assert_eq!(PinholeIntrinsics::from_matrix(&k.matrix()).unwrap(), k);
        let mut skewed = k.matrix();
        skewed[(0, 1)] = 0.5;
        assert!(PinholeIntrinsics::from_matrix(&skewed).is_err());
    }

    #[test]
    fn opengl_flip_is_an_involution() {
        let p = Point3::new(0.1, 0.2, -0.5);
        let cv = opengl_to_opencv(&p);
        assert_eq!(cv, Point3::new(0.1, -0.2, 0.5));
        assert_eq!(opencv_to_opengl(&cv), p);
        let m = Matrix3::from_fn(|i, j| OPENGL_TO_OPENCV[i][j]);
        assert_eq!(m * p.coords, cv.coords);
    }

    #[test]
    fn fpha_colour_camera_matches_the_official_formula() {
        // Xc = R·X + t, then u = fx·Xc/Zc + cx (datasets.md).
        let x = Point3::new(60.0, 50.0, 350.0);
        let r = FPHA_COLOR_EXTRINSIC_ROTATION;
        let t = FPHA_COLOR_EXTRINSIC_TRANSLATION_MM;
        let xc: Vec<f64> = (0..3)
            .map(|i| r[i][0] * x.x + r[i][1] * x.y + r[i][2] * x.z + t[i])
            .collect();
        let k = FPHA_COLOR_INTRINSICS;
        let expected = Point2::new(k.fx * xc[0] / xc[2] + k.cx, k.fy * xc[1] / xc[2] + k.cy);
        let got = Camera::fpha_color().project_world(&[x]).unwrap()[0];
        assert!((got - expected).norm() < 1e-9);
    }
}
