//! DexYCB's readers on files numpy and PyYAML wrote (`tests/fixtures/dexycb/gen_numpy.py`):
//! `np.savez_compressed` label archives (zip64 local headers, deflate) and `yaml.dump` metas.

use std::path::{Path, PathBuf};

use hope_data::dexycb::label::read_label;
use hope_data::dexycb::meta::{read_betas, read_intrinsics, read_meta, Side};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/dexycb")
        .join(name)
}

fn expected() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(fixture("expected.json")).unwrap()).unwrap()
}

fn values(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn a_numpy_label_archive_reads_as_numpy_wrote_it() {
    let e = expected();
    let label = read_label(&fixture("labels_000000.npz")).unwrap();
    let j3: Vec<f64> = label.joint_3d.iter().flatten().copied().collect();
    let j2: Vec<f64> = label.joint_2d.iter().flatten().copied().collect();
    let pose: Vec<f64> = label.pose_y.iter().flatten().copied().collect();
    assert_eq!(j3, values(&e["joint_3d"]));
    assert_eq!(j2, values(&e["joint_2d"]));
    assert_eq!(pose, values(&e["pose_y"]));
    assert_eq!(label.pose_m.unwrap().to_vec(), values(&e["pose_m"]));
    assert!(label.is_labelled());
    assert!(!read_label(&fixture("labels_unlabelled.npz"))
        .unwrap()
        .is_labelled());
}

#[test]
fn pyyaml_metas_and_calibrations_read_as_the_toolkit_reads_them() {
    let e = expected();
    let meta = read_meta(&fixture("meta.yml")).unwrap();
    assert_eq!(meta.num_frames, 72);
    assert_eq!(meta.ycb_ids, [10, 11, 4, 18]);
    assert_eq!(meta.grasped_id(), 4);
    assert_eq!(meta.side, Side::Left);
    assert_eq!(meta.mano_calib, "20200709-subject-01");
    let k = read_intrinsics(&fixture("intrinsics.yml")).unwrap();
    assert_eq!(
        [k.fx, k.fy, k.ppx, k.ppy],
        ["fx", "fy", "ppx", "ppy"].map(|c| e["intrinsics"][c].as_f64().unwrap())
    );
    assert_eq!(
        read_betas(&fixture("mano.yml")).unwrap(),
        values(&e["betas"])
    );
}
