//! HO-3D export equals what the official `datasets/ho/make_data.py` writes (run once by
//! `fixtures/ho3d_official/gen_expected.py` on the committed tree; rows sorted by image path,
//! paths relative to the root): every array equal, in numpy's dtypes.

use std::path::Path;

use hope_data::fpha::Part;
use hope_data::ho3d::Index;
use hope_data::ho3d::{prepare, PrepareOptions};
use hope_data::Export;
use hope_data::HopeSplit;

/// The dtype (`<f4` / `<f8`) of a written `.npy` array.
fn dtype(path: &Path) -> String {
    match hope_data::npy::read(path).unwrap() {
        hope_data::npy::Npy::Array(a) => a.dtype.str(),
        other => panic!("{}: {other:?}", path.display()),
    }
}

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
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("hope-ho3d-official");
    prepared.write_npy(&out).unwrap();
    let prefix = format!("{}/", root.display());
    let expected_dir = fixture.join("expected");
    let mut float32_2d = 0;
    for part in Part::ALL {
        let expected = HopeSplit::load(&expected_dir, part.name()).unwrap();
        let ours = &prepared.parts[&part];
        let rel: Vec<String> = ours
            .images
            .iter()
            .map(|p| p.strip_prefix(&prefix).unwrap_or(p).to_string())
            .collect();
        assert_eq!(rel, expected.images, "{}", part.name());
        let written = HopeSplit::load(&out, part.name()).unwrap();
        // numpy's promotion, part by part (train mixes float32 and float64 metas, val has a
        // float32 camMat), and the values bit for bit: the projection follows the script's
        // dtypes (a fused multiply-add per term, as numpy's BLAS product computes it).
        for stem in ["points2d", "points3d"] {
            let file = format!("{stem}-{}.npy", part.name());
            assert_eq!(
                dtype(&out.join(&file)),
                dtype(&expected_dir.join(&file)),
                "{file}"
            );
        }
        float32_2d += usize::from(ours.single_2d);
        assert_eq!(
            written.points3d,
            expected.points3d,
            "{} points3d",
            part.name()
        );
        assert_eq!(
            written.points2d,
            expected.points2d,
            "{} points2d",
            part.name()
        );
    }
    assert_eq!(float32_2d, 1, "val's points2d is float32");
}
