//! The exported arrays equal what the official `make_data.py` writes (run once by
//! `fixtures/fpha_official/gen_expected.py` with trimesh 5.2.4 on the committed fixture tree;
//! rows sorted by image path, paths relative to the root): to 1e-6 mm and 1e-6 px.

use std::path::Path;

use hope_data::fpha::{prepare, Arithmetic, Index, Part, PrepareOptions};
use hope_data::HopeSplit;
use hope_geom::ObbMethod;

#[test]
fn export_equals_the_official_script() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/fpha_official");
    let root = fixture.join("tree");
    let index = Index::build(&root).unwrap();
    let options = PrepareOptions {
        obb: ObbMethod::MinVolume,
        arithmetic: Arithmetic::Official,
        ..Default::default()
    };
    let prepared = prepare(&index, &options, |_| {}).unwrap();
    assert!(prepared.skipped.is_empty());
    let prefix = format!("{}/", root.display());
    for part in Part::ALL {
        let expected = HopeSplit::load(&fixture.join("expected"), part.name()).unwrap();
        let ours = &prepared.parts[&part];
        let ours_rel: Vec<String> = ours
            .images
            .iter()
            .map(|p| p.strip_prefix(&prefix).unwrap_or(p).to_string())
            .collect();
        assert_eq!(ours_rel, expected.images, "{}: image lists", part.name());
        assert_eq!(expected.len(), 16);
        for (what, a, b) in [
            ("points3d", &ours.points3d, &expected.points3d),
            ("points2d", &ours.points2d, &expected.points2d),
        ] {
            assert_eq!(a.len(), b.len());
            let worst = a
                .iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(
                worst <= 1e-6,
                "{} {what}: max difference {worst:e}",
                part.name()
            );
        }
    }
}
