//! Tiny generated HOPE `.npy` splits for the tests (no dataset, no Python).

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use hope_model::burn::store::burn_pack::Reader;

/// A fresh folder `name` in a temporary folder, removed with the guard.
pub fn temp_dir(name: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join(name);
    std::fs::create_dir_all(&dir).unwrap();
    (tmp, dir)
}

/// A fresh folder `name` ([`temp_dir`]) with [`write_splits`]`(frames, images)` in its `npy/`:
/// `(guard, folder, npy folder)`.
pub fn splits_dir(
    name: &str,
    frames: [usize; 2],
    images: bool,
) -> (tempfile::TempDir, PathBuf, PathBuf) {
    let (tmp, dir) = temp_dir(name);
    let data = dir.join("npy");
    std::fs::create_dir_all(&data).unwrap();
    write_splits(&data, frames, images);
    (tmp, dir, data)
}

/// Deterministic pseudo-random values in [-1, 1).
fn values(seed: u64, n: usize) -> Vec<f64> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407)
        | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
}

/// Writes `train` and `val` splits of `frames` frames each into `dir`: 3D points around a
/// wrist in front of the camera (mm), their pinhole projection as 2D (px, a 64-px image), and,
/// with `images`, 40×32 PNGs whose colours follow the 2D points (written beside the arrays and
/// listed by file name, so `image_root = dir`).
pub fn write_splits(dir: &Path, frames: [usize; 2], images: bool) {
    for (split, n) in [("train", frames[0]), ("val", frames[1])] {
        let seed = if split == "train" { 1 } else { 2 };
        let offsets = values(seed, n * 29 * 3);
        let wrist = values(seed + 10, n * 3);
        let mut p3 = Vec::with_capacity(n * 87);
        let mut p2 = Vec::with_capacity(n * 58);
        for f in 0..n {
            for j in 0..29 {
                let o = &offsets[(f * 29 + j) * 3..][..3];
                let w = &wrist[f * 3..][..3];
                let x = 30.0 * w[0] + 40.0 * o[0];
                let y = 30.0 * w[1] + 40.0 * o[1];
                let z = 400.0 + 50.0 * w[2] + 30.0 * o[2];
                p3.extend([x, y, z]);
                p2.extend([32.0 + 200.0 * x / z, 32.0 + 200.0 * y / z]);
            }
        }
        let names: Vec<String> = (0..n).map(|i| format!("{split}-{i}.png")).collect();
        if images {
            for (i, name) in names.iter().enumerate() {
                let u = p2[i * 58] as u8;
                let v = p2[i * 58 + 1] as u8;
                let img = image::RgbImage::from_fn(40, 32, |x, y| {
                    image::Rgb([
                        u.wrapping_add(x as u8),
                        v.wrapping_add(y as u8),
                        (i * 40) as u8,
                    ])
                });
                img.save(dir.join(name)).unwrap();
            }
        }
        hope_data::npy::write_split(dir, split, &names, &p2, &p3, [false, false]).unwrap();
    }
}

/// The model tensors of a Burnpack file (name → raw bytes), training state left out.
pub fn weights(path: &Path) -> Vec<(String, Vec<u8>)> {
    let reader = Reader::from_file(path).unwrap();
    let mut names: Vec<String> = reader
        .tensor_names()
        .into_iter()
        .filter(|n| !n.starts_with("__train."))
        .map(String::from)
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            let data = reader.tensor_data(&n).unwrap();
            (n, data)
        })
        .collect()
}
