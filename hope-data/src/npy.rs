//! `.npy` files as the official HOPE-Net code reads them: `images-{split}.npy` (numpy unicode
//! strings), `points2d-{split}.npy` (N×29×2 float64) and `points3d-{split}.npy` (N×29×3 float64),
//! written atomically. An empty split is written as numpy writes `np.array([])`: shape `(0,)`,
//! float64. The format itself (read and written) is hope-pickle's [`hope_pickle::npy`], the one
//! `.npy` reader of the workspace: either byte order, C or Fortran order, numbers, bools and
//! unicode strings.

use std::path::{Path, PathBuf};

use crate::error::{DataError, Result};

pub use hope_pickle::npy::{
    bool_npy, f32_npy, f64_npy, i64_npy, read_npy, strings_npy, Npy, NpyError,
};

/// Bytes of an N×29×`dim` points array (float32 when `single`); an empty split as numpy writes
/// `np.array([])`.
pub fn points_bytes(n: usize, dim: usize, values: &[f64], single: bool) -> Vec<u8> {
    let nodes = hope_geom::skeleton::NUM_NODES;
    match (n, single) {
        (0, _) => f64_npy(&[0], &[]),
        (_, true) => f32_npy(&[n, nodes, dim], values),
        (_, false) => f64_npy(&[n, nodes, dim], values),
    }
}

/// Writes one split's `images-`, `points2d-` and `points3d-{split}.npy` into `dir` (points as
/// float32 where asked, numpy's promotion of float32 inputs); returns the paths.
pub fn write_split(
    dir: &Path,
    split: &str,
    images: &[String],
    points2d: &[f64],
    points3d: &[f64],
    single: [bool; 2],
) -> Result<Vec<PathBuf>> {
    let n = images.len();
    let files = [
        (format!("images-{split}.npy"), strings_npy(images)),
        (
            format!("points2d-{split}.npy"),
            points_bytes(n, 2, points2d, single[0]),
        ),
        (
            format!("points3d-{split}.npy"),
            points_bytes(n, 3, points3d, single[1]),
        ),
    ];
    let mut written = Vec::new();
    for (file, bytes) in files {
        let path = dir.join(file);
        write_atomic(&path, &bytes)?;
        written.push(path);
    }
    Ok(written)
}

/// The workspace's one atomic write ([`hope_geom::io::write_atomic`]), re-exported where the
/// `.npy` writers are; its [`WriteError`](hope_geom::io::WriteError) converts into
/// [`DataError::Io`](crate::DataError::Io).
pub use hope_geom::io::write_atomic;

/// One split of a HOPE `.npy` dataset, read back.
#[derive(Debug, Clone, PartialEq)]
pub struct HopeSplit {
    /// Image paths.
    pub images: Vec<String>,
    /// N×29×2 pixels, row-major.
    pub points2d: Vec<f64>,
    /// N×29×3 camera coordinates, row-major.
    pub points3d: Vec<f64>,
    /// Keypoints per frame (29).
    pub keypoints: usize,
}

impl HopeSplit {
    /// Frames.
    pub fn len(&self) -> usize {
        self.images.len()
    }

    /// No frame.
    pub fn is_empty(&self) -> bool {
        self.images.is_empty()
    }

    /// The three file paths of a split in `dir`.
    pub fn paths(dir: &Path, split: &str) -> [PathBuf; 3] {
        ["images", "points2d", "points3d"].map(|f| dir.join(format!("{f}-{split}.npy")))
    }

    /// Reads `images-`, `points2d-` and `points3d-{split}.npy` from `dir` and checks they agree.
    pub fn load(dir: &Path, split: &str) -> Result<Self> {
        let [img_path, p2_path, p3_path] = Self::paths(dir, split);
        let images = read_strings(&img_path)?;
        let (s2, points2d) = read_f64(&p2_path)?;
        let (s3, points3d) = read_f64(&p3_path)?;
        let n = images.len();
        let shape_ok = |s: &[usize], d: usize| {
            (n == 0 && s.iter().product::<usize>() == 0) || (s.len() == 3 && s[0] == n && s[2] == d)
        };
        if !shape_ok(&s2, 2) || !shape_ok(&s3, 3) || (n > 0 && s2[1] != s3[1]) {
            return Err(DataError::invalid(
                dir,
                format!("{n} images but points2d {s2:?} and points3d {s3:?}"),
            ));
        }
        Ok(HopeSplit {
            images,
            points2d,
            points3d,
            keypoints: if n > 0 { s3[1] } else { 0 },
        })
    }
}

/// Reads a `.npy` file.
pub fn read(path: &Path) -> Result<Npy> {
    let bytes = std::fs::read(path).map_err(DataError::io(path))?;
    read_npy(&bytes).map_err(|e| DataError::invalid(path, e.to_string()))
}

/// Reads a float array (float32 or float64, either byte order, C or Fortran order) as its shape
/// and its values in C order.
pub fn read_f64(path: &Path) -> Result<(Vec<usize>, Vec<f64>)> {
    match read(path)? {
        Npy::Array(a) if a.dtype.kind == 'f' && matches!(a.dtype.size, 4 | 8) => {
            Ok((a.shape.clone(), a.to_f64_c_order()))
        }
        other => {
            let descr = match &other {
                Npy::Array(a) => a.dtype.str(),
                Npy::Strings { .. } => "a unicode string array".into(),
            };
            Err(DataError::invalid(
                path,
                format!("expected float32 or float64 values, got {descr}"),
            ))
        }
    }
}

/// Reads a 1-D numpy unicode array (`images-*.npy`); an empty float64 array (what numpy writes
/// for an empty list) reads as no string.
pub fn read_strings(path: &Path) -> Result<Vec<String>> {
    match read(path)? {
        Npy::Strings { shape, values } if shape.len() == 1 => Ok(values),
        Npy::Strings { shape, .. } => Err(DataError::invalid(
            path,
            format!("expected a 1-D array, got shape {shape:?}"),
        )),
        Npy::Array(a) if a.shape == [0] => Ok(Vec::new()),
        Npy::Array(a) => Err(DataError::invalid(
            path,
            format!(
                "expected a unicode string array ('<U…'), got '{}'",
                a.dtype.str()
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_are_aligned_and_round_trip() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-data-npy");
        let imgs = vec!["a/é.jpeg".to_string(), "bb".to_string()];
        let p2: Vec<f64> = (0..2 * 29 * 2).map(f64::from).collect();
        let p3: Vec<f64> = (0..2 * 29 * 3).map(|v| v as f64 * 0.5).collect();
        let [a, b, c] = HopeSplit::paths(&dir, "train");
        for (path, bytes) in [
            (&a, strings_npy(&imgs)),
            (&b, f64_npy(&[2, 29, 2], &p2)),
            (&c, f64_npy(&[2, 29, 3], &p3)),
        ] {
            assert_eq!((bytes[8] as usize + 10) % 64, 0);
            write_atomic(path, &bytes).unwrap();
        }
        let split = HopeSplit::load(&dir, "train").unwrap();
        assert_eq!(split.images, imgs);
        assert_eq!(
            (&split.points2d, &split.points3d, split.keypoints),
            (&p2, &p3, 29)
        );
        // Empty split, as np.array([]).
        for path in HopeSplit::paths(&dir, "val") {
            write_atomic(&path, &strings_npy(&[])).unwrap();
        }
        assert!(HopeSplit::load(&dir, "val").unwrap().is_empty());
        // A lying shape is caught.
        let mut bytes = f64_npy(&[2, 29, 2], &p2);
        bytes.truncate(bytes.len() - 8);
        write_atomic(&b, &bytes).unwrap();
        assert!(HopeSplit::load(&dir, "train")
            .unwrap_err()
            .to_string()
            .contains("needs"));
    }
}
