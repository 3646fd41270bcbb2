//! HO-3D end to end on a synthetic tree whose meta pickles our writer made.

use hope_data::fpha::Part;
use hope_data::ho3d::annotate::annotate;
use hope_data::ho3d::synth::{write_tree, SynthConfig};
use hope_data::ho3d::{meta::Meta, Index};
use hope_data::ho3d::{prepare, PrepareOptions};
use hope_data::Export;
use hope_data::{pickle, HopeSplit};

#[test]
fn prepare_splits_flips_and_reports() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("hope-data-ho3d");
    let synth = write_tree(&root, &SynthConfig::tiny()).unwrap();
    let index = Index::build(&root).unwrap();
    assert_eq!(
        index.frames.len(),
        synth.train_frames + synth.evaluation_frames
    );
    assert_eq!(index.from_lists.len(), 2);
    let p = prepare(&index, &PrepareOptions::default(), |_| {}).unwrap();
    assert_eq!(p.skipped.len(), synth.frames_without_annotation);
    assert!(
        p.skipped[0].reason.contains("handJoints3D"),
        "{:?}",
        p.skipped
    );
    assert_eq!(p.parts[&Part::Val].images.len(), 5); // MC6
    assert_eq!(p.parts[&Part::Train].images.len(), 4);
    assert_eq!(p.parts[&Part::Test].images.len(), 5);
    assert!(p.parts[&Part::Test].wrist_only.iter().all(|&w| w));
    // The corners agree with Rest · R(objRot)ᵀ + objTrans (to float32 precision).
    assert!(
        p.corner_check_max_m.unwrap() < 1e-6,
        "{:?}",
        p.corner_check_max_m
    );
    // One training frame had float64 joints: its split is float64; the others float32.
    assert!(!p.parts[&Part::Train].single && p.parts[&Part::Val].single);
    // OpenCV frame: objects in front of the camera, projections inside the 640×480 image.
    for part in Part::ALL {
        let d = &p.parts[&part];
        assert!(d.points3d.chunks(3).all(|c| c[2] > 0.0));
        assert!(d
            .points2d
            .chunks(2)
            .all(|c| (0.0..640.0).contains(&c[0]) && (0.0..480.0).contains(&c[1])));
    }
    let out = root.join("out");
    p.write_npy(&out).unwrap();
    let val = HopeSplit::load(&out, "val").unwrap();
    assert_eq!(val.points3d, p.parts[&Part::Val].points3d);
    // Evaluation frames: the wrist repeated on every hand node.
    let meta =
        Meta::from_value(&pickle::load(&index.frames.last().unwrap().meta).unwrap()).unwrap();
    let (p3, _, wrist_only, _, _) = annotate(&meta).unwrap();
    assert!(wrist_only && p3[..21].iter().all(|j| *j == p3[0]));
    // The rest corners are the corners of the YCB model's axis-aligned box.
    let path = hope_data::ho3d::annotate::ycb_model_path(
        &root.join("models"),
        meta.obj_name.as_deref().unwrap(),
    );
    let model = hope_geom::mesh::load_obj(&path, hope_geom::mesh::ObjObjects::Merged, 1.0).unwrap();
    let corners = hope_geom::obb::aabb(&model.vertices).unwrap().corners();
    assert!(hope_data::ho3d::annotate::rest_corners_vs_model(&meta, &corners).unwrap() < 1e-6);
    let shifted = corners.map(|c| c + hope_geom::nalgebra::Vector3::new(0.01, 0.0, 0.0));
    assert!(hope_data::ho3d::annotate::rest_corners_vs_model(&meta, &shifted).unwrap() > 0.005);
    // Strict mode: the first frame without annotation is an error naming it.
    let err = prepare(&index, &PrepareOptions { strict: true }, |_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("ABF10") && err.contains("--strict"), "{err}");
}
