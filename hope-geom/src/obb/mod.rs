//! Oriented bounding boxes and their 8 corners — the object nodes 21–28 of the HOPE graph.
//!
//! Three constructions, one result type [`Obb`]:
//! - [`pca`]: the paper's "tight oriented bounding box (simply PCA on vertex coordinates)".
//! - [`min_volume`]: the minimum-volume box among boxes with a face on a hull face — what trimesh's
//!   `bounding_box_oriented` searches for — found exactly, in trimesh's axis convention.
//! - [`trimesh_oriented`]: trimesh 5.2.4's `bounding_box_oriented` step by step, approximations
//!   included: the box behind the official HOPE-Net FPHA files, corner for corner.
//! - [`aabb`]: axis-aligned in the model frame.
//!
//! Compute a box once per object model, in the model frame, then pose its corners with each
//! frame's 6D pose ([`Obb::transformed`]): the corner order is then the same in every frame.

mod aabb;
mod frames;
mod hull_order;
mod min_volume;
mod pca;
#[cfg(feature = "qhull")]
pub mod qhull;
mod trimesh;

use std::fmt;
use std::str::FromStr;

use nalgebra::{Matrix3, Point3, Vector3};

pub use self::aabb::aabb;
pub use self::min_volume::min_volume;
pub use self::pca::pca;
pub use self::trimesh::{
    trimesh_oriented, trimesh_oriented_own_hull, trimesh_oriented_with_hull, Edges2d, QhullOrder,
    ANGLE_GRID_RAD,
};
use crate::error::{GeomError, Result};
use crate::transform::RigidTransform;

/// A box: `center + rotation · diag(±half_extents)`. The columns of `rotation` are the box axes
/// in the input frame (a proper rotation, `det = +1`); `half_extents[k] ≥ 0` is the half size
/// along axis `k`, in the input's units. A flat box has a zero half extent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    /// Box centre.
    pub center: Point3<f64>,
    /// Box axes as columns.
    pub rotation: Matrix3<f64>,
    /// Half sizes along the three axes.
    pub half_extents: Vector3<f64>,
}

/// The order in which [`Obb::corners_in`] lists the 8 corners. Signs refer to the box axes
/// (`−` = minimum, `+` = maximum along that axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CornerOrder {
    /// Corner `i` has signs `(bit 2, bit 1, bit 0)` of `i` on axes (0, 1, 2):
    /// `i = 4·[x max] + 2·[y max] + [z max]` — `−−−, −−+, −+−, −++, +−−, +−+, ++−, +++`.
    /// This is HO-3D's order (its corner-drawing edges `[0,1,3,2,0], [4,5,7,6,4], [0,4], …`) and
    /// the order of the vertices of trimesh's `Box` primitive, hence of `bounding_box_oriented`.
    #[default]
    Binary,
    /// The bottom face (axis 2 minimum) counter-clockwise, then the top face: `−−−, +−−, ++−, −+−,
    /// −−+, +−+, +++, −++` — trimesh's `bounds.corners(mesh.bounds)`, used by re-implementations
    /// that annotate FPHA and DexYCB with axis-aligned model boxes.
    BottomTop,
}

/// The 12 box edges as corner index pairs in [`CornerOrder::Binary`].
pub const BOX_EDGES_BINARY: [[usize; 2]; 12] = [
    [0, 1],
    [1, 3],
    [3, 2],
    [2, 0], // x min face
    [4, 5],
    [5, 7],
    [7, 6],
    [6, 4], // x max face
    [0, 4],
    [1, 5],
    [2, 6],
    [3, 7], // along x
];

/// Sign patterns (−1/+1 per axis) of corner `i` in each order.
const fn signs(order: CornerOrder, i: usize) -> [f64; 3] {
    let bits = match order {
        CornerOrder::Binary => [(i >> 2) & 1, (i >> 1) & 1, i & 1],
        CornerOrder::BottomTop => {
            const XY: [[usize; 2]; 4] = [[0, 0], [1, 0], [1, 1], [0, 1]];
            [XY[i % 4][0], XY[i % 4][1], i / 4]
        }
    };
    [
        bits[0] as f64 * 2.0 - 1.0,
        bits[1] as f64 * 2.0 - 1.0,
        bits[2] as f64 * 2.0 - 1.0,
    ]
}

impl Obb {
    /// The 8 corners in [`CornerOrder::Binary`].
    pub fn corners(&self) -> [Point3<f64>; 8] {
        self.corners_in(CornerOrder::Binary)
    }

    /// The 8 corners in the given order.
    pub fn corners_in(&self, order: CornerOrder) -> [Point3<f64>; 8] {
        std::array::from_fn(|i| {
            let s = signs(order, i);
            let local = Vector3::new(
                s[0] * self.half_extents.x,
                s[1] * self.half_extents.y,
                s[2] * self.half_extents.z,
            );
            self.center + self.rotation * local
        })
    }

    /// Full sizes along the three axes.
    pub fn extents(&self) -> Vector3<f64> {
        self.half_extents * 2.0
    }

    /// Volume (0 for a flat box).
    pub fn volume(&self) -> f64 {
        8.0 * self.half_extents.x * self.half_extents.y * self.half_extents.z
    }

    /// Axis `k` (column `k` of `rotation`).
    pub fn axis(&self, k: usize) -> Vector3<f64> {
        self.rotation.column(k).into_owned()
    }

    /// Whether `p` lies in the box, allowing `tol` outside each face.
    pub fn contains(&self, p: &Point3<f64>, tol: f64) -> bool {
        let local = self.rotation.transpose() * (p - self.center);
        (0..3).all(|k| local[k].abs() <= self.half_extents[k] + tol)
    }

    /// The box moved by a rigid transform (e.g. an object's 6D pose). Corner `i` of the result is
    /// the transform of corner `i` of `self`.
    pub fn transformed(&self, pose: &RigidTransform) -> Obb {
        Obb {
            center: pose.apply(&self.center),
            rotation: pose.rotation() * self.rotation,
            half_extents: self.half_extents,
        }
    }
}

/// How to build the object box; parsed from `pca`, `min-volume`, `min-volume-exact` or `aabb`
/// (`trimesh` is accepted for `min-volume`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ObbMethod {
    /// [`pca`] — the paper's method.
    #[default]
    Pca,
    /// [`trimesh_oriented`] — the minimum-volume box as the official script computes it
    /// (trimesh's `bounding_box_oriented`), corners in trimesh's order: the official files'.
    MinVolume,
    /// [`min_volume`] — the exact minimum over hull-face boxes (never larger than
    /// `MinVolume`), in trimesh's axis convention.
    MinVolumeExact,
    /// [`aabb`] — axis-aligned in the model frame.
    Aabb,
}

impl ObbMethod {
    /// Every method, in CLI order.
    pub const ALL: [ObbMethod; 4] = [
        ObbMethod::Pca,
        ObbMethod::MinVolume,
        ObbMethod::MinVolumeExact,
        ObbMethod::Aabb,
    ];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            ObbMethod::Pca => "pca",
            ObbMethod::MinVolume => "min-volume",
            ObbMethod::MinVolumeExact => "min-volume-exact",
            ObbMethod::Aabb => "aabb",
        }
    }

    /// Builds the box of `points` with this method.
    pub fn compute(self, points: &[Point3<f64>]) -> Result<Obb> {
        match self {
            ObbMethod::Pca => pca(points),
            ObbMethod::MinVolume => trimesh_oriented(points),
            ObbMethod::MinVolumeExact => min_volume(points),
            ObbMethod::Aabb => aabb(points),
        }
    }
}

impl fmt::Display for ObbMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ObbMethod {
    type Err = GeomError;

    fn from_str(s: &str) -> Result<Self> {
        if s == "trimesh" {
            return Ok(ObbMethod::MinVolume);
        }
        ObbMethod::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| GeomError::Shape {
                what: "bounding box method",
                expected: "one of pca, min-volume, min-volume-exact, aabb",
                got: format!("'{s}'"),
            })
    }
}

/// Shared validation: enough finite points.
pub(crate) fn check_points(points: &[Point3<f64>], min: usize) -> Result<()> {
    crate::error::check_finite_points("bounding box input", points)?;
    if points.len() < min {
        return Err(GeomError::Degenerate(format!(
            "a bounding box needs at least {min} points, got {}",
            points.len()
        )));
    }
    Ok(())
}

/// Min/max projections of the points on the columns of `rotation` → the box.
pub(crate) fn fit_to_axes(points: &[Point3<f64>], rotation: Matrix3<f64>) -> Obb {
    let rt = rotation.transpose();
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in points {
        let q = rt * p.coords;
        lo = lo.inf(&q);
        hi = hi.sup(&q);
    }
    Obb {
        center: Point3::from(rotation * ((lo + hi) / 2.0)),
        rotation,
        half_extents: (hi - lo) / 2.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> Obb {
        Obb {
            center: Point3::new(1.0, 2.0, 3.0),
            rotation: Matrix3::identity(),
            half_extents: Vector3::new(1.0, 2.0, 3.0),
        }
    }

    #[test]
    fn binary_corner_order() {
        let c = unit_box().corners();
        assert_eq!(c[0], Point3::new(0.0, 0.0, 0.0));
        assert_eq!(c[1], Point3::new(0.0, 0.0, 6.0));
        assert_eq!(c[2], Point3::new(0.0, 4.0, 0.0));
        assert_eq!(c[4], Point3::new(2.0, 0.0, 0.0));
        assert_eq!(c[7], Point3::new(2.0, 4.0, 6.0));
    }

    #[test]
    fn bottom_top_corner_order() {
        let c = unit_box().corners_in(CornerOrder::BottomTop);
        let expected = [
            [0., 0., 0.],
            [2., 0., 0.],
            [2., 4., 0.],
            [0., 4., 0.],
            [0., 0., 6.],
            [2., 0., 6.],
            [2., 4., 6.],
            [0., 4., 6.],
        ];
        for (got, e) in c.iter().zip(expected) {
            assert_eq!(*got, Point3::from(e));
        }
    }

    #[test]
    fn edges_join_corners_differing_in_one_axis() {
        let c = unit_box().corners();
        for [a, b] in BOX_EDGES_BINARY {
            let d = c[a] - c[b];
            assert_eq!(d.iter().filter(|v| **v != 0.0).count(), 1, "{a}-{b}");
        }
    }

    #[test]
    fn method_names_round_trip() {
        for m in ObbMethod::ALL {
            assert_eq!(m.name().parse::<ObbMethod>().unwrap(), m);
        }
        let err = "pcaa".parse::<ObbMethod>().unwrap_err().to_string();
        assert!(
            err.contains("'pcaa'") && err.contains("min-volume"),
            "{err}"
        );
    }

    #[test]
    fn volume_and_containment() {
        let b = unit_box();
        assert_eq!(b.volume(), 48.0);
        assert!(b.contains(&Point3::new(2.0, 4.0, 6.0), 0.0));
        assert!(!b.contains(&Point3::new(2.1, 4.0, 6.0), 0.0));
    }
}
