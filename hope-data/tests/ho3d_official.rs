//! HO-3D export equals what the official `datasets/ho/make_data.py` writes (run once by
//! `fixtures/ho3d_official/gen_expected.py` on the committed tree; rows sorted by image path,
//! paths relative to the root): points3d exactly (float32, like numpy), points2d to 1e-9 px.

use std::path::Path;

use hope_data::fpha::Part;
use hope_data::ho3d::Index;
use hope_data::ho3d::{prepare, PrepareOptions};
use hope_data::Export;
use hope_data::HopeSplit;

#[test]
fn export_equals_the_official_script() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/ho3d_official");
    let root = fixture.join("tree");
    let prepared = prepare(
        &Index::build(&root).unwrap(),
        &PrepareOptions { strict: true },
        |_| {},
    )
    .unwrap();
    let out = std::env::temp_dir().join(format!("hope-ho3d-official-{}", std::process::id()));
    prepared.write_npy(&out).unwrap();
    let prefix = format!("{}/", root.display());
    for part in Part::ALL {
        let expected = HopeSplit::load(&fixture.join("expected"), part.name()).unwrap();
        let ours = &prepared.parts[&part];
        let rel: Vec<String> = ours
            .images
            .iter()
            .map(|p| p.strip_prefix(&prefix).unwrap_or(p).to_string())
            .collect();
        assert_eq!(rel, expected.images, "{}", part.name());
        assert_eq!(expected.len(), 4);
        // float32 like numpy's promotion of the float32 joints and corners.
        assert!(ours.single, "{}: points3d should be float32", part.name());
        let written = HopeSplit::load(&out, part.name()).unwrap();
        assert_eq!(
            written.points3d,
            expected.points3d,
            "{} points3d",
            part.name()
        );
        let worst = written
            .points2d
            .iter()
            .zip(&expected.points2d)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-9, "{} points2d: {worst:e}", part.name());
    }
}
