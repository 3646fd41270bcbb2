//! What [`Options`] adds to the numpy allow-list: recorded globals and persistent ids.

use hope_pickle::{from_slice, load_prefix, to_pickle, Options, PickleError, Value};

const REBUILD: &str = "torch._utils._rebuild_tensor_v2";

fn call() -> Value {
    Value::Call {
        name: REBUILD.into(),
        args: vec![
            Value::PersistentId(Box::new(Value::Tuple(vec![
                Value::Str("storage".into()),
                Value::Global("torch.FloatStorage".into()),
            ]))),
            Value::Int(0),
        ],
    }
}

#[test]
fn recorded_globals_are_refused_by_default_and_recorded_when_allowed() {
    let bytes = to_pickle(&Value::Dict(vec![(Value::Str("w".into()), call())]));
    let err = from_slice(&bytes).unwrap_err();
    assert!(
        matches!(&err, PickleError::Refused { name, .. } if name == REBUILD),
        "{err}"
    );
    let globals = [REBUILD];
    let options = Options {
        recorded_globals: &globals,
        persistent_ids: true,
    };
    // The storage class is not allowed: refused by name.
    let err = load_prefix(&bytes, &options).unwrap_err();
    assert!(err.to_string().contains("torch.FloatStorage"), "{err}");
    let globals = [REBUILD, "torch.FloatStorage"];
    let options = Options {
        recorded_globals: &globals,
        persistent_ids: true,
    };
    let (value, used) = load_prefix(&bytes, &options).unwrap();
    assert_eq!(used, bytes.len());
    assert_eq!(value, Value::Dict(vec![(Value::Str("w".into()), call())]));
    // Persistent ids need their own permission.
    let no_pid = Options {
        persistent_ids: false,
        ..options
    };
    let err = load_prefix(&bytes, &no_pid).unwrap_err();
    assert!(err.to_string().contains("persistent ids"), "{err}");
}

#[test]
fn an_ordered_dict_with_attributes_is_a_dict_and_trailing_bytes_are_left() {
    // OrderedDict() · SETITEMS {'a': 1} · BUILD {'_metadata': {}} (a torch state_dict's shape).
    let mut bytes = b"\x80\x02ccollections\nOrderedDict\n)R(X\x01\x00\x00\x00aK\x01u}X\x09\x00\x00\x00_metadata}sb.".to_vec();
    let pickle_len = bytes.len();
    bytes.extend(b"raw storage bytes");
    let (value, used) = load_prefix(&bytes, &Options::default()).unwrap();
    assert_eq!(used, pickle_len);
    assert_eq!(value.get("a"), Some(&Value::Int(1)));
    assert_eq!(
        value,
        Value::Dict(vec![(Value::Str("a".into()), Value::Int(1))])
    );
}
