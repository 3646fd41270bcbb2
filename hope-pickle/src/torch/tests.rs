//! Legacy-format checkpoints built here with the pickle writer: the records, views and bounds.

use super::*;
use crate::{to_pickle, Value};

fn text(s: &str) -> Value {
    Value::Str(s.into())
}

/// `_rebuild_tensor_v2` of a float32 storage `key` of `numel` elements.
fn tensor(key: &str, numel: i64, offset: i64, shape: &[i64], stride: &[i64]) -> Value {
    let ints = |v: &[i64]| Value::Tuple(v.iter().map(|&i| Value::Int(i)).collect());
    Value::Call {
        name: "torch._utils._rebuild_tensor_v2".into(),
        args: vec![
            Value::PersistentId(Box::new(Value::Tuple(vec![
                text("storage"),
                Value::Global("torch.FloatStorage".into()),
                text(key),
                text("cpu"),
                Value::Int(numel),
                Value::None,
            ]))),
            Value::Int(offset),
            ints(shape),
            ints(stride),
            Value::Bool(false),
            Value::Dict(vec![]),
        ],
    }
}

/// A legacy file: the five pickles, then each storage's element count and float32 data.
fn legacy(
    dict: Vec<(Value, Value)>,
    storages: &[(&str, Vec<f32>)],
    numel_field: Option<u64>,
) -> Vec<u8> {
    let magic = 0x1950a86a20f9469cfc6cu128.to_le_bytes()[..10].to_vec();
    let mut out = to_pickle(&Value::BigInt(magic));
    out.extend(to_pickle(&Value::Int(1001)));
    out.extend(to_pickle(&Value::Dict(vec![
        (text("protocol_version"), Value::Int(1001)),
        (text("little_endian"), Value::Bool(true)),
    ])));
    out.extend(to_pickle(&Value::Dict(dict)));
    out.extend(to_pickle(&Value::List(
        storages.iter().map(|(k, _)| text(k)).collect(),
    )));
    for (_, data) in storages {
        out.extend(numel_field.unwrap_or(data.len() as u64).to_le_bytes());
        data.iter().for_each(|v| out.extend(v.to_le_bytes()));
    }
    out
}

#[test]
fn a_legacy_file_reads_strided_views_with_offsets() {
    let data: Vec<f32> = (0..12).map(|i| i as f32).collect();
    let bytes = legacy(
        vec![
            (text("w"), tensor("7", 12, 0, &[3, 4], &[4, 1])),
            // w transposed, starting one element in: a 2×3 view.
            (text("t"), tensor("7", 12, 1, &[2, 3], &[1, 4])),
            (text("epoch"), Value::Int(3)),
        ],
        &[("7", data)],
        None,
    );
    let mut file = TorchFile::from_bytes(bytes, "mem.pt").unwrap();
    assert_eq!(file.tensors().len(), 2);
    assert_eq!(file.others(), &[("epoch".to_string(), "int")]);
    let records: Vec<TensorRecord> = file.tensors().to_vec();
    let refs: Vec<&TensorRecord> = records.iter().collect();
    assert_eq!(file.storage_bytes(refs.iter().copied()), 48);
    let values = file.read(&refs, 72).unwrap(); // 48 bytes of storage, 72 of values
    assert_eq!(values[0], (0..12).map(|i| i as f32).collect::<Vec<_>>());
    assert_eq!(values[1], vec![1.0, 5.0, 9.0, 2.0, 6.0, 10.0]);
    // One byte under the storage's size: refused before reading.
    let err = file.read(&refs, 47).unwrap_err().to_string();
    assert!(err.contains("need 48 bytes"), "{err}");
}

#[test]
fn views_beyond_their_storage_and_lying_records_are_refused() {
    let data = vec![0f32; 4];
    let view = legacy(
        vec![(text("w"), tensor("0", 4, 1, &[2, 2], &[2, 1]))],
        &[("0", data.clone())],
        None,
    );
    let err = TorchFile::from_bytes(view, "v.pt").unwrap_err().to_string();
    assert!(
        err.contains("needs more than the 4 elements of storage 0"),
        "{err}"
    );

    let huge = legacy(
        vec![(text("w"), tensor("0", 4, 0, &[2, 2], &[2, 1]))],
        &[("0", data.clone())],
        Some(1 << 40),
    );
    let err = TorchFile::from_bytes(huge, "h.pt").unwrap_err().to_string();
    assert!(err.contains("declares 4398046511104 bytes"), "{err}");

    let mismatch = legacy(
        vec![(text("w"), tensor("0", 3, 0, &[3], &[1]))],
        &[("0", data)],
        None,
    );
    let err = TorchFile::from_bytes(mismatch, "m.pt")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("the pickle declares 3 elements, the file holds 4"),
        "{err}"
    );
}

#[test]
fn other_globals_and_truncated_files_are_refused() {
    let evil = Value::Call {
        name: "os.system".into(),
        args: vec![text("touch x")],
    };
    let bytes = legacy(vec![(text("w"), evil)], &[], None);
    let err = TorchFile::from_bytes(bytes, "e.pt")
        .unwrap_err()
        .to_string();
    assert!(err.contains("refusing to call os.system"), "{err}");

    let data = vec![0f32; 4];
    let mut bytes = legacy(
        vec![(text("w"), tensor("0", 4, 0, &[4], &[1]))],
        &[("0", data)],
        None,
    );
    bytes.truncate(bytes.len() - 1);
    let err = TorchFile::from_bytes(bytes, "t.pt")
        .unwrap_err()
        .to_string();
    assert!(err.contains("only 15 remain"), "{err}");
    let err = TorchFile::from_bytes(b"PK\x03\x04junk".to_vec(), "z.pt")
        .unwrap_err()
        .to_string();
    assert!(err.contains("zip"), "{err}");
    let err = TorchFile::from_bytes(b"\x80\x02K\x01.".to_vec(), "n.pt")
        .unwrap_err()
        .to_string();
    assert!(err.contains("not a torch checkpoint"), "{err}");
}

#[test]
fn a_stride_zero_view_counts_by_the_values_it_makes() {
    // One float viewed as 1000 × 1000: 4 bytes of storage, 4 MB of values.
    let bytes = legacy(
        vec![(text("w"), tensor("0", 1, 0, &[1000, 1000], &[0, 0]))],
        &[("0", vec![2.5])],
        None,
    );
    let mut file = TorchFile::from_bytes(bytes, "s.pt").unwrap();
    let records = file.tensors().to_vec();
    let err = file.read(&[&records[0]], 1 << 20).unwrap_err().to_string();
    assert!(err.contains("1000000 values"), "{err}");
    let values = file.read(&[&records[0]], 4_000_000).unwrap();
    assert!(values[0].len() == 1_000_000 && values[0].iter().all(|&v| v == 2.5));
}
