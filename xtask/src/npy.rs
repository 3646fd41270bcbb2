//! Reading `.npy` keypoint arrays (N×K×D, float32 or float64, either byte order, C or Fortran
//! order). The declared size is checked against the file before any allocation.

use std::path::Path;

use anyhow::{bail, Context};
use hope_eval::Keypoints;
use npyz::{NpyFile, Order, TypeChar};

/// Reads an `N×K×D` float array (D = 2 or 3) as keypoints in C order.
pub fn read_keypoints(path: &Path) -> anyhow::Result<Keypoints> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let npy =
        NpyFile::new(&bytes[..]).with_context(|| format!("{}: not a .npy file", path.display()))?;
    let shape: Vec<u64> = npy.shape().to_vec();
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
    let npyz::DType::Plain(ts) = npy.dtype() else {
        bail!(
            "{}: expected a plain float array, got {:?}",
            path.display(),
            npy.dtype()
        );
    };
    let size = ts.size_field();
    if ts.type_char() != TypeChar::Float || !(size == 4 || size == 8) {
        bail!(
            "{}: expected float32 or float64 values, got '{ts}'",
            path.display()
        );
    }
    let count = n
        .checked_mul(k)
        .and_then(|v| v.checked_mul(d))
        .context("shape overflows")?;
    if count.saturating_mul(size) > bytes.len() as u64 {
        bail!(
            "{}: shape {shape:?} needs {} bytes of data, the file has {}",
            path.display(),
            count * size,
            bytes.len()
        );
    }
    let order = npy.order();
    let values: Vec<f64> = if size == 4 {
        npy.into_vec::<f32>()?.into_iter().map(f64::from).collect()
    } else {
        npy.into_vec::<f64>()?
    };
    let (n, k, d) = (n as usize, k as usize, d as usize);
    let values = match order {
        Order::C => values,
        // Fortran order stores index (i, j, c) at i + n·(j + k·c).
        Order::Fortran => {
            let mut c_order = vec![0.0; values.len()];
            for i in 0..n {
                for j in 0..k {
                    for c in 0..d {
                        c_order[(i * k + j) * d + c] = values[i + n * (j + k * c)];
                    }
                }
            }
            c_order
        }
    };
    Keypoints::new(values, [n, k, d]).with_context(|| format!("{}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use npyz::WriterBuilder;

    fn write(name: &str, shape: &[u64], data: &[f64], fortran: bool) -> std::path::PathBuf {
        let path = std::env::temp_dir().join(format!("xtask-npy-{}-{name}", std::process::id()));
        let mut out = Vec::new();
        {
            let mut w = npyz::WriteOptions::new()
                .default_dtype()
                .shape(shape)
                .order(if fortran { Order::Fortran } else { Order::C })
                .writer(&mut out)
                .begin_nd()
                .unwrap();
            w.extend(data.iter().copied()).unwrap();
            w.finish().unwrap();
        }
        std::fs::write(&path, out).unwrap();
        path
    }

    #[test]
    fn reads_c_and_fortran_order() {
        let data: Vec<f64> = (0..12).map(f64::from).collect();
        let c = read_keypoints(&write("c.npy", &[2, 2, 3], &data, false)).unwrap();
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
        let fo = read_keypoints(&write("f.npy", &[2, 2, 3], &f, true)).unwrap();
        assert_eq!(fo, c);
    }

    #[test]
    fn bad_shapes_and_lying_headers() {
        let err = read_keypoints(&write("s.npy", &[4, 3], &[0.0; 12], false)).unwrap_err();
        assert!(err.to_string().contains("N×K×3"), "{err}");
        let path = write("big.npy", &[2, 2, 3], &[0.0; 12], false);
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
