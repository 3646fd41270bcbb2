//! The same YCB model boxed for DexYCB and for HO-3D: HO-3D's rest corners (`objCorners3DRest`,
//! the model's axis-aligned box) are the corners `prepare dexycb --obb aabb` poses, in the same
//! order, to the metas' float32.

use hope_data::dexycb::{self, PrepareOptions, Setup};
use hope_data::ho3d::meta::Meta;
use hope_data::{ho3d, Part};
use hope_geom::ObbMethod;

#[test]
fn dexycb_boxes_agree_with_ho3d_rest_corners_of_the_same_model() {
    let tmp = tempfile::tempdir().unwrap();
    let ho3d_root = tmp.path().join("ho3d");
    ho3d::write_tree(&ho3d_root, &ho3d::SynthConfig::tiny()).unwrap();
    let root = tmp.path().join("dexycb");
    let config = dexycb::SynthConfig {
        subjects: vec![6],
        ..dexycb::SynthConfig::tiny()
    };
    dexycb::write_tree(&root, &config).unwrap();
    // HO-3D's copy of 011_banana (DexYCB id 10, grasped in sequences 45–49) replaces ours.
    let model = "models/011_banana/textured_simple.obj";
    std::fs::copy(ho3d_root.join(model), root.join(model)).unwrap();
    let options = PrepareOptions {
        setup: Setup::S1,
        parts: vec![Part::Val],
        obb: ObbMethod::Aabb,
        ..PrepareOptions::default()
    };
    let prepared =
        dexycb::prepare_tree(&root, &tmp.path().join("out"), &options, |_, _| {}).unwrap();
    let corners = prepared.models[&10];
    let index = ho3d::Index::build(&ho3d_root).unwrap();
    let mut compared = 0;
    for f in &index.frames {
        let meta = Meta::from_value(&hope_data::pickle::load(&f.meta).unwrap()).unwrap();
        let Some(rest) = &meta.obj_corners_rest else {
            continue;
        };
        for (i, c) in corners.iter().enumerate() {
            let d = (0..3)
                .map(|k| (rest.values[3 * i + k] - c[k]).abs())
                .fold(0.0, f64::max);
            assert!(d < 1e-7, "{} corner {i}: {d} m", f.meta.display());
        }
        compared += 1;
    }
    assert!(compared > 0);
}
