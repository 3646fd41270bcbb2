//! numpy's `.npy` format, read and written: the other way numpy arrays reach the toolkit (the
//! HOPE `.npy` files, predictions, fixtures). One reader for every crate and command.
//!
//! Reading accepts format versions 1.0–3.0, either byte order, C or Fortran order, the plain
//! numeric dtypes of [`Dtype`] and unicode strings (`<U…`, `>U…`); object arrays (`|O`, which
//! hold pickles) are refused. The shape declared in the header is checked against the bytes
//! that follow before anything is allocated from it. Writing produces version 1.0 headers,
//! little-endian, C order, padded to 64 bytes as numpy pads them.

use crate::value::{fortran_to_c, Dtype, NdArray};

/// The first bytes of every `.npy` file.
pub const MAGIC: &[u8] = b"\x93NUMPY";

/// Why a `.npy` file could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NpyError {
    /// The header is malformed.
    #[error("not a valid .npy file: {0}")]
    Header(String),
    /// A dtype this reader does not read.
    #[error("unsupported dtype '{0}' (numbers, bools and unicode strings only)")]
    Dtype(String),
    /// The data does not have the size the header declares.
    #[error("shape {shape:?} of '{descr}' needs {needed} data bytes, the file has {found}")]
    Size {
        /// Declared shape.
        shape: Vec<usize>,
        /// Declared dtype.
        descr: String,
        /// Bytes the shape needs.
        needed: u64,
        /// Bytes after the header.
        found: u64,
    },
    /// A string with a code point that is not a character.
    #[error("string {index}: invalid code point {code:#x}")]
    CodePoint {
        /// Which string.
        index: usize,
        /// The value.
        code: u32,
    },
}

/// What a `.npy` file holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Npy {
    /// A numeric or bool array (its bytes as stored: byte and memory order kept).
    Array(NdArray),
    /// A unicode string array, in C order, trailing NULs removed as numpy removes them.
    Strings {
        /// The shape.
        shape: Vec<usize>,
        /// The strings.
        values: Vec<String>,
    },
}

impl Npy {
    /// The shape.
    pub fn shape(&self) -> &[usize] {
        match self {
            Npy::Array(a) => &a.shape,
            Npy::Strings { shape, .. } => shape,
        }
    }
}

/// The header's fields.
struct Header {
    descr: String,
    fortran: bool,
    shape: Vec<usize>,
    /// Offset of the data.
    data: usize,
}

fn parse_header(bytes: &[u8]) -> Result<Header, NpyError> {
    let bad = |m: &str| NpyError::Header(m.to_string());
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad("no magic"));
    }
    let (len, start): (usize, usize) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(bad(&format!("version {v}"))),
    };
    let dict = bytes
        .get(start..start.saturating_add(len))
        .ok_or_else(|| bad("header longer than the file"))?;
    let dict = std::str::from_utf8(dict).map_err(|_| bad("header is not text"))?;
    let field = |key: &str| -> Option<&str> {
        let at = dict.find(&format!("'{key}':"))? + key.len() + 3;
        Some(dict[at..].trim_start())
    };
    let descr = field("descr")
        .and_then(|s| s.strip_prefix('\'')?.split('\'').next())
        .ok_or_else(|| bad("no descr (a structured dtype?)"))?;
    let fortran = match field("fortran_order") {
        Some(s) if s.starts_with("True") => true,
        Some(s) if s.starts_with("False") => false,
        _ => return Err(bad("no fortran_order")),
    };
    let shape_text = field("shape")
        .and_then(|s| s.strip_prefix('(')?.split(')').next())
        .ok_or_else(|| bad("no shape"))?;
    let shape = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| bad(&format!("shape '{s}'"))))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Header {
        descr: descr.to_string(),
        fortran,
        shape,
        data: start + len,
    })
}

/// Reads a `.npy` file's bytes.
pub fn read_npy(bytes: &[u8]) -> Result<Npy, NpyError> {
    let h = parse_header(bytes)?;
    let data = &bytes[h.data..];
    let count = h
        .shape
        .iter()
        .try_fold(1u64, |a, &d| a.checked_mul(d as u64));
    let check = |item: u64| -> Result<(), NpyError> {
        let needed = count.and_then(|c| c.checked_mul(item));
        if needed != Some(data.len() as u64) {
            return Err(NpyError::Size {
                shape: h.shape.clone(),
                descr: h.descr.clone(),
                needed: needed.unwrap_or(u64::MAX),
                found: data.len() as u64,
            });
        }
        Ok(())
    };
    if let Some(width) = unicode_width(&h.descr) {
        check(4 * width as u64)?;
        let big = h.descr.starts_with('>');
        let mut values: Vec<String> = data
            .chunks_exact(4 * width.max(1))
            .enumerate()
            .map(|(index, chunk)| {
                let codes = chunk.chunks_exact(4).map(|c| {
                    let c: [u8; 4] = c.try_into().expect("4 bytes");
                    if big {
                        u32::from_be_bytes(c)
                    } else {
                        u32::from_le_bytes(c)
                    }
                });
                codes
                    .take_while(|&c| c != 0)
                    .map(|code| char::from_u32(code).ok_or(NpyError::CodePoint { index, code }))
                    .collect()
            })
            .collect::<Result<_, _>>()?;
        if width == 0 {
            values = vec![String::new(); count.unwrap_or(0) as usize];
        }
        if h.fortran && h.shape.len() > 1 {
            values = fortran_to_c(&values, &h.shape);
        }
        return Ok(Npy::Strings {
            shape: h.shape,
            values,
        });
    }
    let dtype = Dtype::parse(&h.descr).ok_or_else(|| NpyError::Dtype(h.descr.clone()))?;
    check(dtype.size as u64)?;
    Ok(Npy::Array(NdArray {
        dtype,
        shape: h.shape,
        fortran: h.fortran,
        data: data.to_vec(),
    }))
}

/// `<U12` / `>U12` / `U12` → 12.
fn unicode_width(descr: &str) -> Option<usize> {
    descr
        .trim_start_matches(['<', '>', '=', '|'])
        .strip_prefix('U')?
        .parse()
        .ok()
}

/// A version 1.0 header for `descr` (e.g. `<f8`) and `shape`, C order, padded so that the data
/// starts at a multiple of 64 bytes.
pub fn npy_header(descr: &str, shape: &[usize]) -> Vec<u8> {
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
    let unpadded = MAGIC.len() + 2 + 2 + dict.len() + 1;
    dict.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    dict.push('\n');
    let mut out = MAGIC.to_vec();
    out.extend([1u8, 0]);
    out.extend((dict.len() as u16).to_le_bytes());
    out.extend(dict.as_bytes());
    out
}

/// A float64 array of `shape` (row-major `data`).
pub fn f64_npy(shape: &[usize], data: &[f64]) -> Vec<u8> {
    debug_assert_eq!(shape.iter().product::<usize>(), data.len());
    let mut out = npy_header("<f8", shape);
    out.reserve(data.len() * 8);
    for v in data {
        out.extend(v.to_le_bytes());
    }
    out
}

/// A float32 array of `shape` (values rounded to f32, as numpy's `astype`).
pub fn f32_npy(shape: &[usize], data: &[f64]) -> Vec<u8> {
    debug_assert_eq!(shape.iter().product::<usize>(), data.len());
    let mut out = npy_header("<f4", shape);
    out.reserve(data.len() * 4);
    for v in data {
        out.extend((*v as f32).to_le_bytes());
    }
    out
}

/// A 1-D int64 array.
pub fn i64_npy(values: &[i64]) -> Vec<u8> {
    let mut out = npy_header("<i8", &[values.len()]);
    out.reserve(values.len() * 8);
    for v in values {
        out.extend(v.to_le_bytes());
    }
    out
}

/// A 1-D bool array.
pub fn bool_npy(flags: &[bool]) -> Vec<u8> {
    let mut out = npy_header("|b1", &[flags.len()]);
    out.extend(flags.iter().map(|&b| u8::from(b)));
    out
}

/// A 1-D unicode array (`<U{longest}`), as `np.array(list_of_str)` makes it; an empty list as
/// numpy writes `np.array([])` (float64, shape `(0,)`).
pub fn strings_npy(strings: &[String]) -> Vec<u8> {
    if strings.is_empty() {
        return f64_npy(&[0], &[]);
    }
    let width = strings
        .iter()
        .map(|s| s.chars().count())
        .max()
        .unwrap_or(0)
        .max(1);
    let mut out = npy_header(&format!("<U{width}"), &[strings.len()]);
    for s in strings {
        let n = s.chars().count();
        for c in s.chars() {
            out.extend((c as u32).to_le_bytes());
        }
        out.extend(std::iter::repeat_n(0u8, 4 * (width - n)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_header(dict: &str, data: &[u8]) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        out.extend([1u8, 0]);
        out.extend((dict.len() as u16).to_le_bytes());
        out.extend(dict.as_bytes());
        out.extend(data);
        out
    }

    #[test]
    fn written_arrays_read_back() {
        let v = [1.5, -2.0, 3.25, 0.0, 7.0, 8.5];
        let Npy::Array(a) = read_npy(&f64_npy(&[2, 3], &v)).unwrap() else {
            panic!()
        };
        assert_eq!(
            (a.shape.as_slice(), a.to_f64_c_order()),
            (&[2, 3][..], v.to_vec())
        );
        assert_eq!(npy_header("<f8", &[2, 3]).len() % 64, 0);
        let Npy::Array(b) = read_npy(&bool_npy(&[true, false])).unwrap() else {
            panic!()
        };
        assert_eq!(b.to_f64_c_order(), vec![1.0, 0.0]);
        let s = vec!["a/é.jpeg".to_string(), "bb".to_string()];
        assert_eq!(
            read_npy(&strings_npy(&s)).unwrap(),
            Npy::Strings {
                shape: vec![2],
                values: s
            }
        );
        assert_eq!(read_npy(&strings_npy(&[])).unwrap().shape(), &[0]);
    }

    #[test]
    fn big_endian_and_fortran_order_read_as_numpy_does() {
        // np.arange(6, dtype='>f4').reshape(2, 3) saved in Fortran order: column-major data.
        let data: Vec<u8> = [0.0f32, 3.0, 1.0, 4.0, 2.0, 5.0]
            .iter()
            .flat_map(|v| v.to_be_bytes())
            .collect();
        let f = with_header(
            "{'descr': '>f4', 'fortran_order': True, 'shape': (2, 3), }\n",
            &data,
        );
        let Npy::Array(a) = read_npy(&f).unwrap() else {
            panic!()
        };
        assert_eq!(a.to_f64_c_order(), vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        // Big-endian strings in Fortran order.
        let codes: Vec<u8> = ["ac", "bd"]
            .concat()
            .chars()
            .flat_map(|c| (c as u32).to_be_bytes())
            .collect();
        let f = with_header(
            "{'descr': '>U1', 'fortran_order': True, 'shape': (2, 2), }\n",
            &codes,
        );
        let Npy::Strings { values, .. } = read_npy(&f).unwrap() else {
            panic!()
        };
        assert_eq!(values, ["a", "b", "c", "d"]);
    }

    #[test]
    fn lying_and_unsupported_files_are_refused() {
        let mut f = f64_npy(&[4], &[1.0, 2.0, 3.0, 4.0]);
        f.truncate(f.len() - 8);
        let e = read_npy(&f).unwrap_err().to_string();
        assert!(e.contains("needs 32 data bytes, the file has 24"), "{e}");
        // A huge declared shape is refused before any allocation.
        let f = with_header(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (4611686018427387904, 8), }\n",
            &[0; 16],
        );
        assert!(matches!(read_npy(&f), Err(NpyError::Size { .. })));
        let f = with_header(
            "{'descr': '|O', 'fortran_order': False, 'shape': (1,), }\n",
            &[0; 8],
        );
        assert_eq!(read_npy(&f), Err(NpyError::Dtype("|O".into())));
        assert!(matches!(read_npy(b"\x93NUMPY"), Err(NpyError::Header(_))));
        assert!(matches!(
            read_npy(b"not npy at all"),
            Err(NpyError::Header(_))
        ));
    }
}
