//! Our boxes against trimesh 5.2.4's `bounding_box_oriented`, on fixtures made once by
//! `fixtures/gen_trimesh_obb.py` (the committed JSON; no Python needed here).

use hope_geom::nalgebra::Point3;
use hope_geom::obb::{
    min_volume, trimesh_oriented, trimesh_oriented_own_hull, trimesh_oriented_with_hull, Edges2d,
    QhullOrder,
};
use hope_geom::Obb;
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    versions: serde_json::Value,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    points: Vec<[f64; 3]>,
    vertices: Vec<[f64; 3]>,
    volume: f64,
    hull_vertices: Vec<usize>,
    hull_faces: Vec<[usize; 3]>,
    hull2d_edges: Vec<[usize; 2]>,
    /// False where trimesh's own result flips under 2-ulp noise (exact geometric ties).
    roundoff_stable: bool,
}

impl Case {
    fn points(&self) -> Vec<Point3<f64>> {
        self.points.iter().map(|p| Point3::from(*p)).collect()
    }

    /// The same volume: relative 1e-9, or 1e-15 m³ (1 mm³ · 1e-6) for flat boxes, whose
    /// volume is round-off.
    fn same_volume(&self, ours: &Obb) -> bool {
        (ours.volume() - self.volume).abs() <= 1e-9 * self.volume + 1e-15
    }

    /// Corner `i` of `ours` equals trimesh's vertex `i` for every `i` (1e-9 m).
    fn same_corners(&self, ours: &Obb) -> bool {
        let c = ours.corners();
        (0..8).all(|i| (c[i] - Point3::from(self.vertices[i])).norm() < 1e-9)
    }
}

fn fixture() -> Fixture {
    let fixture: Fixture =
        serde_json::from_str(include_str!("fixtures/trimesh_obb.json")).expect("fixture parses");
    assert_eq!(fixture.versions["trimesh"], "5.2.4");
    assert!(fixture.cases.len() >= 40);
    fixture
}

/// Given qhull's facet and 2D edge order, the re-implemented search is trimesh's, corner for
/// corner, on every case whose result is not a round-off tie.
#[test]
fn trimesh_search_with_qhull_order_is_exact() {
    for case in fixture().cases {
        let order = QhullOrder {
            vertices: case.hull_vertices.clone(),
            faces: case.hull_faces.clone(),
            edges_2d: Edges2d::Given(case.hull2d_edges.clone()),
        };
        let ours = trimesh_oriented_with_hull(&case.points(), &order).unwrap();
        assert!(
            case.same_volume(&ours),
            "{}: volume {} vs {}",
            case.name,
            ours.volume(),
            case.volume
        );
        if case.roundoff_stable {
            assert!(
                case.same_corners(&ours),
                "{}: corners differ\n{:?}\n{:?}",
                case.name,
                ours.corners(),
                case.vertices
            );
        }
    }
}

/// With our own hull the box is trimesh's wherever qhull's order does not decide it.
#[test]
fn trimesh_search_with_our_hull() {
    let cases = fixture().cases;
    let (mut same_box, mut same_corners) = (0, 0);
    for case in &cases {
        // Our hull refuses flat input (trimesh joggles it through qhull).
        let Ok(ours) = trimesh_oriented_own_hull(&case.points()) else {
            continue;
        };
        if case.same_volume(&ours) {
            same_box += 1;
            same_corners += usize::from(case.same_corners(&ours));
        }
    }
    eprintln!(
        "our hull: {same_box}/{} same boxes, {same_corners} corner for corner",
        cases.len()
    );
    assert!(
        same_box >= cases.len() / 2,
        "only {same_box} of {} boxes agree",
        cases.len()
    );
}

/// qhull's hull, wound as trimesh winds it, is trimesh's `mesh.convex_hull`: the same vertices
/// and the same faces in the same order, vertex for vertex. On flat (joggled) hulls trimesh's
/// `fix_normals` then re-winds faces, which we do not reproduce: there the faces are the same up
/// to winding.
#[cfg(feature = "qhull")]
#[test]
fn qhull_hull_is_trimeshs_hull() {
    let mut differ = Vec::new();
    let mut flat = 0;
    for case in fixture().cases {
        let hull = hope_geom::obb::qhull::qhull_hull(&case.points()).unwrap();
        assert_eq!(
            hull.vertices, case.hull_vertices,
            "{}: hull vertices",
            case.name
        );
        if hull.faces == case.hull_faces {
            continue;
        }
        let up_to_winding = hull.faces.len() == case.hull_faces.len()
            && hull
                .faces
                .iter()
                .zip(&case.hull_faces)
                .all(|(f, g)| f == g || [f[2], f[1], f[0]] == *g);
        if case.volume < 1e-15 && up_to_winding {
            flat += 1;
        } else {
            differ.push(case.name.clone());
        }
    }
    assert!(
        differ.is_empty(),
        "faces differ from trimesh's on {differ:?}"
    );
    assert!(flat <= 2, "{flat} flat hulls wound differently");
}

/// With the real qhull, `trimesh_oriented` is trimesh's box corner for corner.
#[cfg(feature = "qhull")]
#[test]
fn trimesh_oriented_on_qhull_is_trimesh() {
    let mut differ = Vec::new();
    for case in fixture().cases {
        let ours = trimesh_oriented(&case.points()).unwrap();
        if !case.same_corners(&ours) {
            differ.push(case.name.clone());
        }
    }
    assert!(
        differ.is_empty(),
        "corners differ from trimesh's on {differ:?}"
    );
}

/// The exact search is never larger than trimesh's approximate one.
#[test]
fn min_volume_is_at_most_trimesh() {
    for case in fixture().cases {
        let ours = min_volume(&case.points()).unwrap();
        assert!(
            ours.volume() <= case.volume * (1.0 + 1e-9),
            "{}: {} > {}",
            case.name,
            ours.volume(),
            case.volume
        );
    }
}

/// On blocks both searches find the block itself (the same corner set). The labels may differ:
/// a block is reached from each of its three face directions, and trimesh picks among them by its
/// approximate score — only `trimesh_oriented` reproduces that choice.
#[test]
fn both_searches_find_blocks() {
    for (k, rotvec) in [
        [0.3, 1.2, -0.4],
        [2.0, -0.1, 0.7],
        [-1.3, 0.9, 2.2],
        [0.0, 0.0, 0.4],
    ]
    .iter()
    .enumerate()
    {
        let pose = hope_geom::RigidTransform::from_axis_angle(
            rotvec,
            &[3],
            hope_geom::nalgebra::Vector3::new(0.1, -0.2, 0.4),
        )
        .unwrap();
        let mut block: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                Point3::new(
                    (i >> 2 & 1) as f64 * 0.07,
                    (i >> 1 & 1) as f64 * 0.05,
                    (i & 1) as f64 * 0.2,
                )
            })
            .collect();
        block.extend([Point3::new(0.03, 0.02, 0.1), Point3::new(0.01, 0.04, 0.15)]);
        let points = pose.apply_points(&block);
        let (exact, approx) = (
            min_volume(&points).unwrap(),
            trimesh_oriented(&points).unwrap(),
        );
        assert!(
            (exact.volume() / approx.volume() - 1.0).abs() < 1e-9,
            "block {k}: different boxes"
        );
        let theirs = approx.corners();
        for a in exact.corners() {
            assert!(
                theirs.iter().any(|b| (a - b).norm() < 1e-9),
                "block {k}: corner {a:?}"
            );
        }
    }
}
