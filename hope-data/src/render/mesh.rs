//! Triangle meshes for the renderer, built from primitives: spheres, frusta (capsule segments
//! once spheres cap them) and slabs (a polygon with thickness).

use std::f32::consts::TAU;

/// Vertices (camera frame, f32) and index triples.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<[f32; 3]>,
    /// Triangles as vertex indices.
    pub faces: Vec<[u32; 3]>,
}

/// Segments around a sphere or frustum.
const SEGMENTS: usize = 10;
/// Rings from pole to pole of a sphere.
const RINGS: usize = 6;

/// `a − b`.
pub(crate) fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a × b`.
pub(crate) fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `a / |a|` (zero stays zero).
pub(crate) fn normalize(a: [f32; 3]) -> [f32; 3] {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt().max(1e-20);
    a.map(|v| v / n)
}

/// `a + k·b`.
pub(crate) fn add(a: [f32; 3], b: [f32; 3], k: f32) -> [f32; 3] {
    [a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2]]
}

/// Two unit vectors orthogonal to `axis` and to each other.
fn basis(axis: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let helper = if axis[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let u = normalize(cross(axis, helper));
    (u, cross(axis, u))
}

impl TriMesh {
    fn base(&self) -> u32 {
        self.vertices.len() as u32
    }

    /// Appends another mesh.
    pub fn append(&mut self, other: &TriMesh) {
        let base = self.base();
        self.vertices.extend_from_slice(&other.vertices);
        self.faces
            .extend(other.faces.iter().map(|f| f.map(|i| i + base)));
    }

    /// A UV sphere.
    pub fn add_sphere(&mut self, centre: [f32; 3], radius: f32) {
        let base = self.base();
        self.vertices.push(add(centre, [0.0, 0.0, radius], 1.0));
        for r in 1..RINGS {
            let theta = r as f32 / RINGS as f32 * std::f32::consts::PI;
            let (s, c) = theta.sin_cos();
            for k in 0..SEGMENTS {
                let phi = k as f32 / SEGMENTS as f32 * TAU;
                self.vertices.push([
                    centre[0] + radius * s * phi.cos(),
                    centre[1] + radius * s * phi.sin(),
                    centre[2] + radius * c,
                ]);
            }
        }
        self.vertices.push(add(centre, [0.0, 0.0, -radius], 1.0));
        let ring = |r: usize, k: usize| base + 1 + ((r - 1) * SEGMENTS + k % SEGMENTS) as u32;
        let bottom = self.base() - 1;
        for k in 0..SEGMENTS {
            self.faces.push([base, ring(1, k), ring(1, k + 1)]);
            self.faces
                .push([bottom, ring(RINGS - 1, k + 1), ring(RINGS - 1, k)]);
            for r in 1..RINGS - 1 {
                self.faces
                    .push([ring(r, k), ring(r + 1, k), ring(r + 1, k + 1)]);
                self.faces
                    .push([ring(r, k), ring(r + 1, k + 1), ring(r, k + 1)]);
            }
        }
    }

    /// The side of a truncated cone from `a` (radius `ra`) to `b` (radius `rb`), open ends.
    pub fn add_frustum(&mut self, a: [f32; 3], b: [f32; 3], ra: f32, rb: f32) {
        let axis = normalize(sub(b, a));
        let (u, v) = basis(axis);
        let base = self.base();
        for (centre, r) in [(a, ra), (b, rb)] {
            for k in 0..SEGMENTS {
                let (s, c) = (k as f32 / SEGMENTS as f32 * TAU).sin_cos();
                self.vertices.push(add(add(centre, u, r * c), v, r * s));
            }
        }
        let idx = |end: usize, k: usize| base + (end * SEGMENTS + k % SEGMENTS) as u32;
        for k in 0..SEGMENTS {
            self.faces.push([idx(0, k), idx(0, k + 1), idx(1, k + 1)]);
            self.faces.push([idx(0, k), idx(1, k + 1), idx(1, k)]);
        }
    }

    /// A capsule: a frustum capped by spheres.
    pub fn add_capsule(&mut self, a: [f32; 3], b: [f32; 3], ra: f32, rb: f32) {
        self.add_frustum(a, b, ra, rb);
        self.add_sphere(a, ra);
        self.add_sphere(b, rb);
    }

    /// A planar polygon (vertices in order around it) made `thickness` thick along `normal`,
    /// closed: both faces as fans around the centroid, and the sides.
    pub fn add_slab(&mut self, polygon: &[[f32; 3]], normal: [f32; 3], thickness: f32) {
        let n = polygon.len();
        let normal = normalize(normal);
        let centroid = polygon
            .iter()
            .fold([0.0; 3], |acc, p| add(acc, *p, 1.0 / n as f32));
        let base = self.base();
        for side in [0.5f32, -0.5] {
            self.vertices.push(add(centroid, normal, side * thickness));
            for p in polygon {
                self.vertices.push(add(*p, normal, side * thickness));
            }
        }
        let top = |k: usize| base + 1 + (k % n) as u32;
        let bottom = |k: usize| base + n as u32 + 2 + (k % n) as u32;
        for k in 0..n {
            self.faces.push([base, top(k), top(k + 1)]);
            self.faces
                .push([base + n as u32 + 1, bottom(k + 1), bottom(k)]);
            self.faces.push([top(k), bottom(k), bottom(k + 1)]);
            self.faces.push([top(k), bottom(k + 1), top(k + 1)]);
        }
    }
}
