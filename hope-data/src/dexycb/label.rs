//! A frame's `labels_%06d.npz` (`np.savez_compressed` by the release): `joint_3d` (1×21×3, m,
//! camera frame), `joint_2d` (1×21×2, px), `pose_y` (n_obj×3×4 `[R|t]`, model → camera, m),
//! `pose_m` (1×51: 48 MANO pose PCA + 3 translation) and `seg` (480×640), which is never
//! inflated here. Unlabelled frames have `joint_3d` all −1.

use std::path::Path;

use hope_geom::skeleton::NUM_HAND_JOINTS;
use hope_pickle::npy::Npy;
use hope_pickle::npz::Npz;

use crate::error::{DataError, Result};

/// Joint arrays' largest `.npy` entry (header + a float64 1×21×3), bytes.
const MAX_JOINT_BYTES: u64 = 4096;
/// `pose_y`'s largest entry: up to 64 objects of 3×4 float64, bytes.
const MAX_POSE_BYTES: u64 = 128 + 64 * 12 * 8;

/// The arrays of one label file that the toolkit reads for hand and object pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// 21 joints in HOPE order, m, camera frame.
    pub joint_3d: [[f64; 3]; NUM_HAND_JOINTS],
    /// Their pixels.
    pub joint_2d: [[f64; 2]; NUM_HAND_JOINTS],
    /// Each object's `[R|t]` (row-major 3×4), in `ycb_ids` order.
    pub pose_y: Vec<[f64; 12]>,
    /// MANO pose (48 PCA coefficients, then the translation); `None` when not read
    /// ([`Arrays::Poses`]).
    pub pose_m: Option<[f64; 51]>,
}

/// Which arrays [`read_label_with`] inflates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrays {
    /// `joint_3d`, `joint_2d`, `pose_y` and `pose_m`.
    All,
    /// Only what the 29 nodes need: `joint_3d`, `joint_2d` and `pose_y`.
    Poses,
}

impl Label {
    /// Whether the frame is annotated: the evaluator skips `np.all(joint_3d == -1)`.
    pub fn is_labelled(&self) -> bool {
        !self.joint_3d.iter().flatten().all(|&v| v == -1.0)
    }
}

/// One array of `npz`, its shape checked against `shape`, as f64 in C order.
fn array(
    npz: &mut Npz<impl std::io::Read + std::io::Seek>,
    name: &str,
    max: u64,
) -> std::result::Result<(Vec<usize>, Vec<f64>), String> {
    match npz.read(name, max).map_err(|e| e.to_string())? {
        Npy::Array(a) => Ok((a.shape.clone(), a.to_f64_c_order())),
        Npy::Strings { .. } => Err(format!("'{name}' holds strings, expected numbers")),
    }
}

fn expect_shape(
    name: &str,
    shape: &[usize],
    expected: &[usize],
) -> std::result::Result<(), String> {
    if shape == expected {
        Ok(())
    } else {
        Err(format!(
            "'{name}' has shape {shape:?}, expected {expected:?}"
        ))
    }
}

/// Reads the label file at `path`; an unreadable, truncated or malformed file is an error
/// naming it and the array at fault.
pub fn read_label(path: &Path) -> Result<Label> {
    read_label_with(path, Arrays::All)
}

/// [`read_label`] of the `arrays` asked for.
pub fn read_label_with(path: &Path, arrays: Arrays) -> Result<Label> {
    let bad = |m: String| DataError::invalid(path, m);
    // A label archive is small (KBs, `seg` deflated): read whole, in one call.
    let bytes = std::fs::read(path).map_err(DataError::io(path))?;
    let mut npz = Npz::from_bytes(bytes).map_err(|e| bad(e.to_string()))?;
    let (shape, j3) = array(&mut npz, "joint_3d", MAX_JOINT_BYTES).map_err(bad)?;
    expect_shape("joint_3d", &shape, &[1, NUM_HAND_JOINTS, 3]).map_err(bad)?;
    let (shape, j2) = array(&mut npz, "joint_2d", MAX_JOINT_BYTES).map_err(bad)?;
    expect_shape("joint_2d", &shape, &[1, NUM_HAND_JOINTS, 2]).map_err(bad)?;
    let (shape, pose) = array(&mut npz, "pose_y", MAX_POSE_BYTES).map_err(bad)?;
    if shape.len() != 3 || shape[1..] != [3, 4] {
        return Err(bad(format!(
            "'pose_y' has shape {shape:?}, expected [n_obj, 3, 4]"
        )));
    }
    let pose_m = match arrays {
        Arrays::Poses => None,
        Arrays::All => {
            let (shape, pose_m) = array(&mut npz, "pose_m", MAX_JOINT_BYTES).map_err(bad)?;
            expect_shape("pose_m", &shape, &[1, 51]).map_err(bad)?;
            Some(pose_m.try_into().expect("shape checked"))
        }
    };
    let mut label = Label {
        joint_3d: [[0.0; 3]; NUM_HAND_JOINTS],
        joint_2d: [[0.0; 2]; NUM_HAND_JOINTS],
        pose_y: pose
            .chunks_exact(12)
            .map(|c| c.try_into().expect("12 values"))
            .collect(),
        pose_m,
    };
    for k in 0..NUM_HAND_JOINTS {
        label.joint_3d[k].copy_from_slice(&j3[3 * k..3 * k + 3]);
        label.joint_2d[k].copy_from_slice(&j2[2 * k..2 * k + 2]);
    }
    Ok(label)
}

/// The `.npz` bytes of a label as the release writes it (float32 arrays, `seg` of `seg_value`
/// everywhere, deflated), for synthetic trees.
pub fn label_npz(label: &Label, seg_value: u8) -> Vec<u8> {
    use hope_pickle::npy::{f32_npy, npy_header};
    use hope_pickle::npz::{npz_bytes, NpzCompression};
    let (h, w) = (super::IMAGE_HEIGHT as usize, super::IMAGE_WIDTH as usize);
    let mut seg = npy_header("|u1", &[h, w]);
    seg.resize(seg.len() + h * w, seg_value);
    let n = label.pose_y.len();
    let pose_y: Vec<f64> = label.pose_y.iter().flatten().copied().collect();
    let j3: Vec<f64> = label.joint_3d.iter().flatten().copied().collect();
    let j2: Vec<f64> = label.joint_2d.iter().flatten().copied().collect();
    let entries = [
        ("seg", seg),
        ("pose_y", f32_npy(&[n, 3, 4], &pose_y)),
        (
            "pose_m",
            f32_npy(&[1, 51], &label.pose_m.unwrap_or([0.0; 51])),
        ),
        ("joint_3d", f32_npy(&[1, NUM_HAND_JOINTS, 3], &j3)),
        ("joint_2d", f32_npy(&[1, NUM_HAND_JOINTS, 2], &j2)),
    ];
    let refs: Vec<(&str, &[u8])> = entries.iter().map(|(n, b)| (*n, b.as_slice())).collect();
    npz_bytes(&refs, NpzCompression::Deflated).expect("writing into memory")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn label() -> Label {
        let mut l = Label {
            joint_3d: [[0.0; 3]; NUM_HAND_JOINTS],
            joint_2d: [[0.0; 2]; NUM_HAND_JOINTS],
            pose_y: vec![[0.5; 12], [0.25; 12]],
            pose_m: Some([0.125; 51]),
        };
        for k in 0..NUM_HAND_JOINTS {
            l.joint_3d[k] = [k as f64 / 128.0, -0.03125, 0.5];
            l.joint_2d[k] = [300.0 + k as f64, 200.5];
        }
        l
    }

    #[test]
    fn a_label_reads_back_and_an_unlabelled_one_is_recognised() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("labels_000000.npz");
        std::fs::write(&p, label_npz(&label(), 0)).unwrap();
        let back = read_label(&p).unwrap();
        assert_eq!(back, label());
        assert!(back.is_labelled());
        let poses = read_label_with(&p, Arrays::Poses).unwrap();
        assert_eq!(poses.pose_m, None);
        assert_eq!(poses.pose_y, back.pose_y);
        let mut none = label();
        none.joint_3d = [[-1.0; 3]; NUM_HAND_JOINTS];
        std::fs::write(&p, label_npz(&none, 0)).unwrap();
        assert!(!read_label(&p).unwrap().is_labelled());
    }

    #[test]
    fn a_truncated_or_malformed_label_names_the_file() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("labels_000007.npz");
        let bytes = label_npz(&label(), 0);
        std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        let e = read_label(&p).unwrap_err().to_string();
        assert!(
            e.contains("labels_000007.npz: not a readable .npz archive"),
            "{e}"
        );
        let e = read_label(&tmp.path().join("labels_000008.npz"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("labels_000008.npz"), "{e}");
        let j = hope_pickle::npy::f32_npy(&[21, 3], &[0.0; 63]);
        let bytes = hope_pickle::npz::npz_bytes(
            &[("joint_3d", &j)],
            hope_pickle::npz::NpzCompression::Stored,
        )
        .unwrap();
        std::fs::write(&p, bytes).unwrap();
        let e = read_label(&p).unwrap_err().to_string();
        assert!(
            e.contains("'joint_3d' has shape [21, 3], expected [1, 21, 3]"),
            "{e}"
        );
    }
}
