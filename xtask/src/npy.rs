//! Reading `.npy` keypoint arrays (N×K×D, float32 or float64, either byte order, C or Fortran
//! order) through hope-data's reader (hope-pickle's `npy`, the workspace's one): the declared
//! size is checked against the file before any allocation.

use std::path::Path;

use anyhow::{bail, Context};
use hope_eval::Keypoints;

/// Reads an `N×K×D` float array (D = 2 or 3) as keypoints in C order.
pub fn read_keypoints(path: &Path) -> anyhow::Result<Keypoints> {
    let (shape, values) = hope_data::npy::read_f64(path)?;
    let [n, k, d] = shape[..] else {
        bail!(
            "{}: expected an N×K×3 (or N×K×2) array, got shape {shape:?}",
            path.display()
        );
    };
    if !(d == 2 || d == 3) {
        bail!(
            "{}: last dimension must be 2 or 3, got shape {shape:?}",
            path.display()
        );
    }
    Keypoints::new(values, [n, k, d]).with_context(|| format!("{}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use hope_data::npy::f64_npy;

    /// The array as `name` in a temporary folder, removed with the guard.
    fn write(
        name: &str,
        shape: &[usize],
        data: &[f64],
        fortran: bool,
    ) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        let mut bytes = f64_npy(shape, data);
        if fortran {
            // The same header with `True ` for `False`: one length, Fortran order declared.
            let at = bytes
                .windows(5)
                .position(|w| w == b"False")
                .expect("fortran_order in the header");
            bytes[at..at + 5].copy_from_slice(b"True ");
        }
        std::fs::write(&path, bytes).unwrap();
        (dir, path)
    }

    #[test]
    fn reads_c_and_fortran_order() {
        let data: Vec<f64> = (0..12).map(f64::from).collect();
        let c = read_keypoints(&write("c.npy", &[2, 2, 3], &data, false).1).unwrap();
        assert_eq!(c.point(1, 0), &[6.0, 7.0, 8.0]);
        // The same logical array written in Fortran order.
        let mut f = vec![0.0; 12];
        for i in 0..2 {
            for j in 0..2 {
                for k in 0..3 {
                    f[i + 2 * (j + 2 * k)] = data[(i * 2 + j) * 3 + k];
                }
            }
        }
        let fo = read_keypoints(&write("f.npy", &[2, 2, 3], &f, true).1).unwrap();
        assert_eq!(fo, c);
    }

    #[test]
    fn bad_shapes_and_lying_headers() {
        let err = read_keypoints(&write("s.npy", &[4, 3], &[0.0; 12], false).1).unwrap_err();
        assert!(err.to_string().contains("N×K×3"), "{err}");
        let (_tmp, path) = write("big.npy", &[2, 2, 3], &[0.0; 12], false);
        let mut bytes = std::fs::read(&path).unwrap();
        // Same header length, 9 frames declared where the data holds 2.
        let at = bytes
            .windows(4)
            .position(|w| w == b"(2, ")
            .expect("shape in header");
        bytes[at + 1] = b'9';
        std::fs::write(&path, &bytes).unwrap();
        let err = read_keypoints(&path).unwrap_err();
        assert!(err.to_string().contains("needs"), "{err}");
    }
}
