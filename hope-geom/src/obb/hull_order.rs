//! The convex hull trimesh's search runs on, in qhull's terms: what `trimesh_oriented_with_hull`
//! takes and the `qhull` feature's hulls produce.

/// A convex hull in qhull's terms, to run trimesh's search on qhull's own output.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct QhullOrder {
    /// Indices of the hull vertices into the input points, ascending.
    pub vertices: Vec<usize>,
    /// Triangles in qhull's facet order, indices into `vertices`, outward winding.
    pub faces: Vec<[usize; 3]>,
    /// Where the 2D hull edges of the final in-plane step come from (they depend on the plane
    /// the search picks, so only a fixture can list them beforehand).
    pub edges_2d: Edges2d,
}

/// The 2D hull edges of trimesh's in-plane step (`oriented_bounds_2D`), which decide the sign of
/// the box's first two axes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Edges2d {
    /// qhull's edges in its facet and vertex order, indices into [`QhullOrder::vertices`]
    /// (recorded for one plane, e.g. by a fixture).
    Given(Vec<[usize; 2]>),
    /// Our 2D hull, walked counter-clockwise.
    CounterClockwise,
    /// qhull run on the projected points, as trimesh does (feature `qhull`).
    #[cfg(feature = "qhull")]
    Qhull,
}
