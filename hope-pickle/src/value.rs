//! The values a pickle decodes to: a small tree of Python builtins and numpy arrays.

use std::fmt;

/// A numpy dtype: kind, item size and byte order (plain numeric dtypes only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dtype {
    /// `f` float, `i` signed int, `u` unsigned int, `b` bool, `c` complex.
    pub kind: char,
    /// Bytes per item.
    pub size: usize,
    /// Big-endian data (`>`); single-byte types are neither.
    pub big_endian: bool,
}

impl Dtype {
    /// Parses a numpy type code such as `f8`, `<i4`, `>f8`, `|u1`, `b1` (native = little-endian).
    pub fn parse(code: &str) -> Option<Dtype> {
        let (big_endian, rest) = match code.chars().next()? {
            '>' => (true, &code[1..]),
            '<' | '|' | '=' => (false, &code[1..]),
            _ => (false, code),
        };
        let mut chars = rest.chars();
        let kind = chars.next()?;
        let size: usize = chars.as_str().parse().ok()?;
        let ok = match kind {
            'f' => matches!(size, 2 | 4 | 8),
            'i' | 'u' => matches!(size, 1 | 2 | 4 | 8),
            'b' => size == 1,
            'c' => matches!(size, 8 | 16),
            _ => false,
        };
        ok.then_some(Dtype {
            kind,
            size,
            big_endian: big_endian && size > 1,
        })
    }

    /// numpy's `dtype.str`: `<f8`, `>i4`, `|u1`, `|b1`.
    pub fn str(&self) -> String {
        let order = if self.size == 1 {
            '|'
        } else if self.big_endian {
            '>'
        } else {
            '<'
        };
        format!("{order}{}{}", self.kind, self.size)
    }

    /// Item `i` of raw data as f64 (bools as 0/1; complex: the real part).
    pub fn read_f64(&self, data: &[u8], i: usize) -> f64 {
        let b = &data[i * self.size..(i + 1) * self.size];
        macro_rules! num {
            ($t:ty) => {{
                let arr: [u8; std::mem::size_of::<$t>()] = b[..std::mem::size_of::<$t>()]
                    .try_into()
                    .expect("item size");
                (if self.big_endian {
                    <$t>::from_be_bytes(arr)
                } else {
                    <$t>::from_le_bytes(arr)
                }) as f64
            }};
        }
        match (self.kind, self.size) {
            ('f', 2) => {
                let bits = if self.big_endian {
                    u16::from_be_bytes([b[0], b[1]])
                } else {
                    u16::from_le_bytes([b[0], b[1]])
                };
                half_to_f64(bits)
            }
            ('f', 4) => num!(f32),
            ('f', 8) => num!(f64),
            ('c', 8) => num!(f32),
            ('c', 16) => num!(f64),
            ('i', 1) => b[0] as i8 as f64,
            ('i', 2) => num!(i16),
            ('i', 4) => num!(i32),
            ('i', 8) => num!(i64),
            ('u', 1) | ('b', 1) => b[0] as f64,
            ('u', 2) => num!(u16),
            ('u', 4) => num!(u32),
            ('u', 8) => num!(u64),
            _ => f64::NAN,
        }
    }
}

pub(crate) fn half_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((h >> 10) & 0x1f) as i32;
    let frac = (h & 0x3ff) as f64;
    match exp {
        0 => sign * frac * 2f64.powi(-24),
        31 => {
            if frac == 0.0 {
                sign * f64::INFINITY
            } else {
                f64::NAN
            }
        }
        e => sign * (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

/// A numpy array: dtype, shape, memory order and raw bytes (checked to fit the shape).
#[derive(Debug, Clone, PartialEq)]
pub struct NdArray {
    /// Element type.
    pub dtype: Dtype,
    /// Shape (empty for a 0-d array).
    pub shape: Vec<usize>,
    /// Data in Fortran (column-major) order.
    pub fortran: bool,
    /// Raw data, `len = product(shape) · itemsize`.
    pub data: Vec<u8>,
}

impl NdArray {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// No element.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// All elements as f64 in C (row-major) order, whatever the dtype, byte order and memory order.
    pub fn to_f64_c_order(&self) -> Vec<f64> {
        let n = self.len();
        let raw: Vec<f64> = (0..n).map(|i| self.dtype.read_f64(&self.data, i)).collect();
        if !self.fortran || self.shape.len() < 2 {
            return raw;
        }
        fortran_to_c(&raw, &self.shape)
    }
}

/// A decoded pickle value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `None`.
    None,
    /// `True` / `False`.
    Bool(bool),
    /// An int that fits in i64.
    Int(i64),
    /// A larger int, as little-endian two's-complement bytes (LONG1/LONG4).
    BigInt(Vec<u8>),
    /// A float.
    Float(f64),
    /// A Python 3 `str`.
    Str(String),
    /// Python 3 `bytes` (BINBYTES, SHORT_BINBYTES, BINBYTES8).
    Bytes(Vec<u8>),
    /// A Python 2 `str` (STRING, BINSTRING, SHORT_BINSTRING): bytes, which `pickle.load` gives
    /// as `bytes` with `encoding="bytes"` and decodes to `str` with `encoding="latin1"`; read as
    /// latin-1 text by [`Value::as_text`].
    Py2Str(Vec<u8>),
    /// `bytearray`.
    ByteArray(Vec<u8>),
    /// `list`.
    List(Vec<Value>),
    /// `tuple`.
    Tuple(Vec<Value>),
    /// `dict`, in insertion order.
    Dict(Vec<(Value, Value)>),
    /// `set`.
    Set(Vec<Value>),
    /// `frozenset`.
    FrozenSet(Vec<Value>),
    /// A numpy array.
    Array(NdArray),
    /// A numpy scalar (e.g. `np.float32(0.5)`): dtype and raw bytes.
    Scalar(Dtype, Vec<u8>),
    /// A reference to one of [`Options::recorded_globals`](crate::Options), uncalled
    /// (`module.name`).
    Global(String),
    /// A call of one of [`Options::recorded_globals`](crate::Options), recorded, not run.
    Call {
        /// `module.name`.
        name: String,
        /// The positional arguments.
        args: Vec<Value>,
    },
    /// An object the pickle asks its loader for by a persistent id (BINPERSID; PyTorch's
    /// storages), when [`Options::persistent_ids`](crate::Options) allows them: the id.
    PersistentId(Box<Value>),
}

impl Value {
    /// The value of a `str` (or latin-1 `bytes`) key of a dict.
    pub fn get(&self, key: &str) -> Option<&Value> {
        let Value::Dict(items) = self else {
            return None;
        };
        items
            .iter()
            .find(|(k, _)| k.as_text().as_deref() == Some(key))
            .map(|(_, v)| v)
    }

    /// Text of a `str`, or of a Python 2 `str` or `bytes` read as latin-1.
    pub fn as_text(&self) -> Option<String> {
        match self {
            Value::Str(s) => Some(s.clone()),
            Value::Bytes(b) | Value::Py2Str(b) => Some(b.iter().map(|&c| c as char).collect()),
            _ => None,
        }
    }

    /// The array, if this is one.
    pub fn as_array(&self) -> Option<&NdArray> {
        match self {
            Value::Array(a) => Some(a),
            _ => None,
        }
    }

    /// A number: ints, floats, bools, numpy scalars and 0-d / 1-element arrays.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            Value::Bool(b) => Some(f64::from(u8::from(*b))),
            Value::Scalar(d, data) => Some(d.read_f64(data, 0)),
            Value::Array(a) if a.len() == 1 => Some(a.dtype.read_f64(&a.data, 0)),
            _ => None,
        }
    }

    /// Whether this is `None`.
    pub fn is_none(&self) -> bool {
        matches!(self, Value::None)
    }

    /// A short name of the type, for error messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::None => "None",
            Value::Bool(_) => "bool",
            Value::Int(_) | Value::BigInt(_) => "int",
            Value::Float(_) => "float",
            Value::Str(_) => "str",
            Value::Bytes(_) => "bytes",
            Value::Py2Str(_) => "str (Python 2)",
            Value::ByteArray(_) => "bytearray",
            Value::List(_) => "list",
            Value::Tuple(_) => "tuple",
            Value::Dict(_) => "dict",
            Value::Set(_) => "set",
            Value::FrozenSet(_) => "frozenset",
            Value::Array(_) => "ndarray",
            Value::Scalar(..) => "numpy scalar",
            Value::Global(_) => "global",
            Value::Call { .. } => "call",
            Value::PersistentId(_) => "persistent id",
        }
    }
}

/// Decimal text of a little-endian two's-complement integer.
pub fn bigint_to_string(le: &[u8]) -> String {
    let negative = le.last().is_some_and(|b| b & 0x80 != 0);
    let mut mag: Vec<u8> = le.to_vec();
    if negative {
        // Two's complement → magnitude: invert and add one.
        let mut carry = 1u16;
        for b in mag.iter_mut() {
            let v = (!*b) as u16 + carry;
            *b = v as u8;
            carry = v >> 8;
        }
    }
    // Repeated division by 10 on the big-endian magnitude.
    let mut be: Vec<u8> = mag.into_iter().rev().collect();
    let mut digits = Vec::new();
    while be.iter().any(|&b| b != 0) {
        let mut rem = 0u16;
        for b in be.iter_mut() {
            let cur = (rem << 8) | *b as u16;
            *b = (cur / 10) as u8;
            rem = cur % 10;
        }
        digits.push(b'0' + rem as u8);
    }
    if digits.is_empty() {
        digits.push(b'0');
    }
    if negative {
        digits.push(b'-');
    }
    digits.reverse();
    String::from_utf8(digits).expect("ASCII digits")
}

impl fmt::Display for Dtype {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.str())
    }
}

/// Items stored in Fortran order (element `(i0, …, ik)` at `Σ i_j · Π_{l<j} shape_l`), in C
/// order.
pub(crate) fn fortran_to_c<T: Clone>(items: &[T], shape: &[usize]) -> Vec<T> {
    let mut idx = vec![0usize; shape.len()];
    (0..items.len())
        .map(|c| {
            let mut rem = c;
            for (i, &s) in idx.iter_mut().zip(shape).rev() {
                *i = rem % s;
                rem /= s;
            }
            let (mut f, mut stride) = (0, 1);
            for (&i, &s) in idx.iter().zip(shape) {
                f += i * stride;
                stride *= s;
            }
            items[f].clone()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dtypes() {
        assert_eq!(Dtype::parse("f8").unwrap().str(), "<f8");
        assert_eq!(Dtype::parse(">i4").unwrap().str(), ">i4");
        assert_eq!(Dtype::parse("b1").unwrap().str(), "|b1");
        assert!(
            Dtype::parse("O8").is_none()
                && Dtype::parse("U10").is_none()
                && Dtype::parse("f3").is_none()
        );
        let d = Dtype::parse(">f8").unwrap();
        assert_eq!(d.read_f64(&1.5f64.to_be_bytes(), 0), 1.5);
        assert_eq!(
            Dtype::parse("f2")
                .unwrap()
                .read_f64(&0x3c00u16.to_le_bytes(), 0),
            1.0
        );
    }

    #[test]
    fn fortran_to_c() {
        // [[1, 2, 3], [4, 5, 6]] stored column by column.
        let data: Vec<u8> = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let a = NdArray {
            dtype: Dtype::parse("f8").unwrap(),
            shape: vec![2, 3],
            fortran: true,
            data,
        };
        assert_eq!(a.to_f64_c_order(), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn big_ints() {
        assert_eq!(bigint_to_string(&[0xff]), "-1");
        assert_eq!(
            bigint_to_string(&[0, 0, 0, 0, 0, 0, 0, 0, 1]),
            "18446744073709551616"
        );
        assert_eq!(bigint_to_string(&[]), "0");
    }
}
