//! A small pickle writer (protocol 2, as HO-3D's files are written) for test fixtures and
//! synthetic trees: the same opcodes Python 3 + numpy emit for dicts of arrays.

use super::value::{Dtype, Value};

/// Encodes a value as a protocol-2 pickle (numpy arrays as `numpy.core.multiarray._reconstruct`
/// + BUILD, bytes via `_codecs.encode`, like numpy 1.x under Python 3).
pub fn to_pickle(value: &Value) -> Vec<u8> {
    let mut out = vec![0x80, 2];
    write(value, &mut out);
    out.push(b'.');
    out
}

fn global(out: &mut Vec<u8>, module: &str, name: &str) {
    out.push(b'c');
    out.extend(module.as_bytes());
    out.push(b'\n');
    out.extend(name.as_bytes());
    out.push(b'\n');
}

fn unicode(out: &mut Vec<u8>, s: &str) {
    out.push(b'X');
    out.extend((s.len() as u32).to_le_bytes());
    out.extend(s.as_bytes());
}

fn bytes(out: &mut Vec<u8>, b: &[u8]) {
    // Protocol 2 has no bytes type: _codecs.encode(latin-1 text, 'latin1').
    global(out, "_codecs", "encode");
    let text: String = b.iter().map(|&c| c as char).collect();
    unicode(out, &text);
    unicode(out, "latin1");
    out.extend([0x86, b'R']);
}

fn dtype(out: &mut Vec<u8>, d: &Dtype) {
    global(out, "numpy", "dtype");
    unicode(out, &format!("{}{}", d.kind, d.size));
    out.extend([0x89, 0x88, 0x87, b'R']); // (code, False, True)
    out.push(b'(');
    out.extend([b'K', 3]);
    unicode(out, &d.str()[..1]);
    out.extend([b'N', b'N', b'N', b'J']);
    out.extend((-1i32).to_le_bytes());
    out.push(b'J');
    out.extend((-1i32).to_le_bytes());
    out.extend([b'K', 0, b't', b'b']);
}

/// Appends the opcodes of `v`.
///
/// Over 100 lines: one arm per value kind.
fn write(v: &Value, out: &mut Vec<u8>) {
    match v {
        Value::None => out.push(b'N'),
        Value::Bool(b) => out.push(if *b { 0x88 } else { 0x89 }),
        Value::Int(i) => match i32::try_from(*i) {
            Ok(i) => {
                out.push(b'J');
                out.extend(i.to_le_bytes());
            }
            Err(_) => {
                out.extend([0x8a, 8]);
                out.extend(i.to_le_bytes());
            }
        },
        Value::BigInt(b) => {
            out.extend([0x8a, b.len() as u8]);
            out.extend(b);
        }
        Value::Float(f) => {
            out.push(b'G');
            out.extend(f.to_be_bytes());
        }
        Value::Str(s) => unicode(out, s),
        Value::Bytes(b) => bytes(out, b),
        Value::Py2Str(b) => {
            // BINSTRING: what Python 2 writes for its str.
            out.push(b'T');
            out.extend((b.len() as u32).to_le_bytes());
            out.extend(b);
        }
        Value::ByteArray(b) => {
            global(out, "__builtin__", "bytearray");
            let text: String = b.iter().map(|&c| c as char).collect();
            unicode(out, &text);
            unicode(out, "latin-1");
            out.extend([0x86, b'R']);
        }
        Value::List(items) | Value::Tuple(items) | Value::Set(items) | Value::FrozenSet(items) => {
            let (open, close) = match v {
                Value::List(_) => (b']', b'e'),
                _ => (b'(', b't'),
            };
            if let Value::Set(_) | Value::FrozenSet(_) = v {
                global(
                    out,
                    "__builtin__",
                    if matches!(v, Value::Set(_)) {
                        "set"
                    } else {
                        "frozenset"
                    },
                );
                out.push(b']');
                out.push(b'(');
                items.iter().for_each(|i| write(i, out));
                out.extend([b'e', 0x85, b'R']);
                return;
            }
            out.push(open);
            if open == b']' {
                out.push(b'(');
            }
            items.iter().for_each(|i| write(i, out));
            out.push(close);
        }
        Value::Dict(items) => {
            out.extend([b'}', b'(']);
            for (k, v) in items {
                write(k, out);
                write(v, out);
            }
            out.push(b'u');
        }
        Value::Array(a) => {
            global(out, "numpy.core.multiarray", "_reconstruct");
            global(out, "numpy", "ndarray");
            out.extend([b'K', 0, 0x85]);
            bytes(out, b"b");
            out.extend([0x87, b'R']);
            out.extend([b'(', b'K', 1]);
            out.push(b'(');
            for &d in &a.shape {
                out.push(b'J');
                out.extend((d as i32).to_le_bytes());
            }
            out.push(b't');
            dtype(out, &a.dtype);
            out.push(if a.fortran { 0x88 } else { 0x89 });
            bytes(out, &a.data);
            out.extend([b't', b'b']);
        }
        Value::Scalar(d, data) => {
            global(out, "numpy.core.multiarray", "scalar");
            dtype(out, d);
            bytes(out, data);
            out.extend([0x86, b'R']);
        }
        Value::Global(name) => {
            let (module, name) = name.rsplit_once('.').unwrap_or(("", name));
            global(out, module, name);
        }
        Value::Call { name, args } => {
            let (module, name) = name.rsplit_once('.').unwrap_or(("", name));
            global(out, module, name);
            out.push(b'(');
            args.iter().for_each(|a| write(a, out));
            out.extend([b't', b'R']);
        }
        Value::PersistentId(pid) => {
            write(pid, out);
            out.push(b'Q');
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{from_slice, NdArray};
    use super::*;

    #[test]
    fn round_trips_through_the_reader() {
        let arr = NdArray {
            dtype: Dtype::parse("f4").unwrap(),
            shape: vec![2, 3],
            fortran: false,
            data: (0..6)
                .flat_map(|v| (v as f32 * 1.5).to_le_bytes())
                .collect(),
        };
        let value = Value::Dict(vec![
            (Value::Str("camMat".into()), Value::Array(arr)),
            (
                Value::Str("objName".into()),
                Value::Str("011_banana".into()),
            ),
            (Value::Str("objLabel".into()), Value::Int(10)),
            (Value::Str("big".into()), Value::Int(1 << 40)),
            (Value::Str("none".into()), Value::None),
            (
                Value::Str("ids".into()),
                Value::List(vec![Value::Str("0".into()), Value::Float(0.25)]),
            ),
            (
                Value::Str("t".into()),
                Value::Tuple(vec![
                    Value::Bool(true),
                    Value::Bytes(vec![0, 255, 10]),
                    Value::Py2Str(b"old \xe9".to_vec()),
                ]),
            ),
            (Value::Str("s".into()), Value::Set(vec![Value::Int(1)])),
            (
                Value::Str("depth".into()),
                Value::Scalar(Dtype::parse("f8").unwrap(), 2.5f64.to_le_bytes().to_vec()),
            ),
        ]);
        assert_eq!(from_slice(&to_pickle(&value)).unwrap(), value);
    }
}
