//! `.npy` files as the official HOPE-Net code reads them: `images-{split}.npy` (numpy unicode
//! strings), `points2d-{split}.npy` (N×29×2 float64) and `points3d-{split}.npy` (N×29×3 float64).
//! Version 1.0 headers, little-endian, C order; written atomically. An empty split is written as
//! numpy writes `np.array([])`: shape `(0,)`, float64.

use std::path::{Path, PathBuf};

use crate::error::{DataError, Result};

const MAGIC: &[u8] = b"\x93NUMPY";

fn header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let dims = match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {dims}, }}");
    // Pad with spaces so that magic + version + length + dict + '\n' is a multiple of 64.
    let unpadded = MAGIC.len() + 2 + 2 + dict.len() + 1;
    dict.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    dict.push('\n');
    let mut out = MAGIC.to_vec();
    out.extend([1u8, 0]);
    out.extend((dict.len() as u16).to_le_bytes());
    out.extend(dict.as_bytes());
    out
}

/// Bytes of a float64 array of the given shape (row-major data).
pub fn f64_array_bytes(shape: &[usize], data: &[f64]) -> Vec<u8> {
    debug_assert_eq!(shape.iter().product::<usize>(), data.len());
    let mut out = header("<f8", shape);
    out.reserve(data.len() * 8);
    for v in data {
        out.extend(v.to_le_bytes());
    }
    out
}

/// Bytes of a float32 array (values rounded to f32).
pub fn f32_array_bytes(shape: &[usize], data: &[f64]) -> Vec<u8> {
    debug_assert_eq!(shape.iter().product::<usize>(), data.len());
    let mut out = header("<f4", shape);
    for v in data {
        out.extend((*v as f32).to_le_bytes());
    }
    out
}

/// Bytes of a 1-D bool array.
pub fn bool_array_bytes(flags: &[bool]) -> Vec<u8> {
    let mut out = header("|b1", &[flags.len()]);
    out.extend(flags.iter().map(|&b| u8::from(b)));
    out
}

/// Bytes of a 1-D numpy unicode array (`<U{max chars}`), as `np.array(list_of_str)` makes it.
pub fn unicode_array_bytes(strings: &[String]) -> Vec<u8> {
    if strings.is_empty() {
        return f64_array_bytes(&[0], &[]);
    }
    let width = strings
        .iter()
        .map(|s| s.chars().count())
        .max()
        .unwrap_or(0)
        .max(1);
    let mut out = header(&format!("<U{width}"), &[strings.len()]);
    for s in strings {
        let n = s.chars().count();
        for c in s.chars() {
            out.extend((c as u32).to_le_bytes());
        }
        out.extend(std::iter::repeat_n(0u8, 4 * (width - n)));
    }
    out
}

/// Bytes of an N×29×`dim` points array (float32 when `single`); an empty split as numpy writes
/// `np.array([])`.
pub fn points_bytes(n: usize, dim: usize, values: &[f64], single: bool) -> Vec<u8> {
    let nodes = hope_geom::skeleton::NUM_NODES;
    match (n, single) {
        (0, _) => f64_array_bytes(&[0], &[]),
        (_, true) => f32_array_bytes(&[n, nodes, dim], values),
        (_, false) => f64_array_bytes(&[n, nodes, dim], values),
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
        (format!("images-{split}.npy"), unicode_array_bytes(images)),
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

/// Writes bytes to `path` through a temporary file and a rename. The temporary name is unique
/// to the call (process id and a counter), so threads writing the same path at once each rename
/// a whole file into place.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(DataError::io(parent))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = parent.join(format!(".{name}.tmp-{}-{call}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(DataError::io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(DataError::io(path))
}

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

/// Parses a v1/v2/v3 header: (descr, fortran, shape, data offset).
fn parse_header(bytes: &[u8], path: &Path) -> Result<(String, bool, Vec<usize>, usize)> {
    let bad = |m: &str| DataError::invalid(path, format!("not a valid .npy file: {m}"));
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad("no magic"));
    }
    let (len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(bad(&format!("version {v}"))),
    };
    let dict = bytes
        .get(start..start + len)
        .ok_or_else(|| bad("header longer than the file"))?;
    let dict = std::str::from_utf8(dict).map_err(|_| bad("header is not text"))?;
    let field = |key: &str| -> Option<&str> {
        let at = dict.find(&format!("'{key}':"))? + key.len() + 3;
        Some(dict[at..].trim_start())
    };
    let descr = field("descr")
        .and_then(|s| s.strip_prefix('\'')?.split('\'').next())
        .ok_or_else(|| bad("no descr"))?;
    let fortran = field("fortran_order").is_some_and(|s| s.starts_with("True"));
    let shape_text = field("shape")
        .and_then(|s| s.strip_prefix('(')?.split(')').next())
        .ok_or_else(|| bad("no shape"))?;
    let shape = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| bad("shape")))
        .collect::<Result<Vec<_>>>()?;
    Ok((descr.to_string(), fortran, shape, start + len))
}

fn read_f64(path: &Path) -> Result<(Vec<usize>, Vec<f64>)> {
    let bytes = std::fs::read(path).map_err(DataError::io(path))?;
    let (descr, fortran, shape, offset) = parse_header(&bytes, path)?;
    let size = match descr.as_str() {
        "<f8" => 8,
        "<f4" => 4,
        _ => 0,
    };
    if size == 0 || fortran {
        let order = if fortran { " (Fortran order)" } else { "" };
        return Err(DataError::invalid(
            path,
            format!("expected little-endian float64 or float32 in C order, got '{descr}'{order}"),
        ));
    }
    let count = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| DataError::invalid(path, "shape overflows"))?;
    let data = &bytes[offset..];
    if Some(data.len()) != count.checked_mul(size) {
        let needed = count.saturating_mul(size);
        return Err(DataError::invalid(
            path,
            format!(
                "shape {shape:?} needs {needed} data bytes, the file has {}",
                data.len()
            ),
        ));
    }
    let values = if size == 8 {
        data.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect()
    } else {
        data.chunks_exact(4)
            .map(|c| f64::from(f32::from_le_bytes(c.try_into().expect("4 bytes"))))
            .collect()
    };
    Ok((shape, values))
}

/// Reads a 1-D numpy unicode array (`<U…`, e.g. `images-*.npy`); an empty float64 array (what
/// numpy writes for an empty list) reads as no string.
pub fn read_strings(path: &Path) -> Result<Vec<String>> {
    let bytes = std::fs::read(path).map_err(DataError::io(path))?;
    let (descr, _, shape, offset) = parse_header(&bytes, path)?;
    if descr == "<f8" && shape == [0] {
        return Ok(Vec::new());
    }
    let width: usize = descr
        .strip_prefix("<U")
        .and_then(|w| w.parse().ok())
        .ok_or_else(|| {
            DataError::invalid(
                path,
                format!("expected a unicode string array ('<U…'), got '{descr}'"),
            )
        })?;
    let [n] = shape[..] else {
        return Err(DataError::invalid(
            path,
            format!("expected a 1-D array, got shape {shape:?}"),
        ));
    };
    let data = &bytes[offset..];
    if Some(data.len()) != n.checked_mul(width).and_then(|v| v.checked_mul(4)) {
        return Err(DataError::invalid(
            path,
            format!(
                "{n} strings of {width} chars need {} bytes, the file has {}",
                n * width * 4,
                data.len()
            ),
        ));
    }
    data.chunks_exact(4 * width.max(1))
        .enumerate()
        .map(|(i, chunk)| {
            chunk
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
                .take_while(|&c| c != 0)
                .map(|c| {
                    char::from_u32(c).ok_or_else(|| {
                        DataError::invalid(path, format!("string {i}: invalid code point {c:#x}"))
                    })
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_are_aligned_and_round_trip() {
        let dir = std::env::temp_dir().join(format!("hope-data-npy-{}", std::process::id()));
        let imgs = vec!["a/é.jpeg".to_string(), "bb".to_string()];
        let p2: Vec<f64> = (0..2 * 29 * 2).map(f64::from).collect();
        let p3: Vec<f64> = (0..2 * 29 * 3).map(|v| v as f64 * 0.5).collect();
        let [a, b, c] = HopeSplit::paths(&dir, "train");
        for (path, bytes) in [
            (&a, unicode_array_bytes(&imgs)),
            (&b, f64_array_bytes(&[2, 29, 2], &p2)),
            (&c, f64_array_bytes(&[2, 29, 3], &p3)),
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
            write_atomic(&path, &unicode_array_bytes(&[])).unwrap();
        }
        assert!(HopeSplit::load(&dir, "val").unwrap().is_empty());
        // A lying shape is caught.
        let mut bytes = f64_array_bytes(&[2, 29, 2], &p2);
        bytes.truncate(bytes.len() - 8);
        write_atomic(&b, &bytes).unwrap();
        assert!(HopeSplit::load(&dir, "train")
            .unwrap_err()
            .to_string()
            .contains("needs"));
    }
}
