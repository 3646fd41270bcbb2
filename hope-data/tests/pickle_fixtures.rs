//! The pickle reader against files written by real Python + numpy (1.x and 2.x; protocols 2–5;
//! a Python-2-style file; every dtype; Fortran order; 0-d; big-endian; None) and hostile files,
//! all made once by `fixtures/pickle/gen_pickles.py` and described in its `manifest.json`.

use std::path::Path;

use hope_data::pickle::{bigint_to_string, from_slice, Value};
use serde_json::{json, Value as Json};

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Our value in the manifest's tagged form; set items sorted by their JSON text.
fn canonical(v: &Value) -> Json {
    let items = |v: &[Value]| v.iter().map(canonical).collect::<Vec<_>>();
    let sorted = |v: &[Value]| {
        let mut i = items(v);
        i.sort_by_key(|x| x.to_string());
        i
    };
    match v {
        Value::None => json!({"t": "none"}),
        Value::Bool(b) => json!({"t": "bool", "v": b}),
        Value::Int(i) => json!({"t": "int", "v": i.to_string()}),
        Value::BigInt(b) => json!({"t": "int", "v": bigint_to_string(b)}),
        Value::Float(f) => json!({"t": "float", "v": f}),
        Value::Str(s) => json!({"t": "str", "v": s}),
        Value::Bytes(b) | Value::Py2Str(b) => json!({"t": "bytes", "hex": hex(b)}),
        Value::ByteArray(b) => json!({"t": "bytearray", "hex": hex(b)}),
        Value::List(v) => json!({"t": "list", "items": items(v)}),
        Value::Tuple(v) => json!({"t": "tuple", "items": items(v)}),
        Value::Set(v) => json!({"t": "set", "items": sorted(v)}),
        Value::FrozenSet(v) => json!({"t": "frozenset", "items": sorted(v)}),
        Value::Dict(kv) => {
            json!({"t": "dict", "items": kv.iter().map(|(k, v)| json!([canonical(k), canonical(v)])).collect::<Vec<_>>()})
        }
        Value::Array(a) => {
            json!({"t": "ndarray", "dtype": a.dtype.str(), "shape": a.shape, "fortran": a.fortran, "data_hex": hex(&a.data)})
        }
        Value::Scalar(d, b) => json!({"t": "scalar", "dtype": d.str(), "data_hex": hex(b)}),
        Value::Global(_) | Value::Call { .. } | Value::PersistentId(_) => {
            panic!("recorded globals and persistent ids need Options")
        }
    }
}

/// The manifest's value with set items sorted the same way.
fn normalised(v: &Json) -> Json {
    match v {
        Json::Object(m) => {
            let mut m = m.clone();
            if let Some(Json::Array(items)) = m.get("items").cloned() {
                let mut items: Vec<Json> = items.iter().map(normalised).collect();
                if matches!(m.get("t").and_then(Json::as_str), Some("set" | "frozenset")) {
                    items.sort_by_key(|x| x.to_string());
                }
                m.insert("items".into(), Json::Array(items));
            }
            Json::Object(m)
        }
        Json::Array(a) => Json::Array(a.iter().map(normalised).collect()),
        other => other.clone(),
    }
}

#[test]
fn real_and_hostile_pickles() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pickle");
    let manifest: Json =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    let files = manifest["files"].as_array().unwrap();
    let (mut valid, mut hostile) = (0, 0);
    for entry in files {
        let name = entry["file"].as_str().unwrap();
        let bytes = std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let result = from_slice(&bytes);
        if entry["hostile"].as_bool() == Some(true) {
            hostile += 1;
            let err = result
                .err()
                .unwrap_or_else(|| panic!("{name}: a hostile file decoded"))
                .to_string();
            if let Some(want) = entry["error_contains"].as_str() {
                assert!(
                    err.contains(want),
                    "{name}: error '{err}' should mention '{want}'"
                );
            }
        } else {
            valid += 1;
            let value = result.unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(canonical(&value), normalised(&entry["expected"]), "{name}");
        }
    }
    assert!(
        valid >= 8 && hostile >= 10,
        "{valid} valid, {hostile} hostile"
    );
}

/// Inputs the fuzzer once crashed on (and seeds) must decode or fail cleanly.
#[test]
fn fuzz_regressions_do_not_panic() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/fuzz_regressions");
    for entry in std::fs::read_dir(&dir).unwrap().flatten() {
        let bytes = std::fs::read(entry.path()).unwrap();
        let _ = from_slice(&bytes);
    }
}
