//! `hope_rs.load_pickle`: hope-pickle's reader, its values as Python objects.

use std::borrow::Cow;
use std::path::PathBuf;

use hope_data::pickle::{NdArray, PickleError, Value};
use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyFrozenSet, PyList, PySet, PyTuple};

create_exception!(
    hope_rs,
    UnsafePickleError,
    PyValueError,
    "A pickle names a global outside the allow-list (it would run code in `pickle.load`)."
);

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("UnsafePickleError", m.py().get_type::<UnsafePickleError>())?;
    m.add_function(wrap_pyfunction!(load_pickle, m)?)?;
    Ok(())
}

/// The reader's error as a Python exception (`what`: the file, or `bytes`).
pub fn pickle_err(what: &str, e: PickleError) -> PyErr {
    match e {
        PickleError::Refused { .. } => UnsafePickleError::new_err(format!("{what}: {e}")),
        other => PyValueError::new_err(format!("{what}: {other}")),
    }
}

/// A path (str or os.PathLike) or the pickle's bytes (read in place, not copied).
#[derive(FromPyObject)]
pub enum Source<'py> {
    Bytes(Bound<'py, PyBytes>),
    Path(PathBuf),
}

/// Below this size a pickle is decoded without releasing the GIL: releasing and taking it back
/// costs more than the decoding it would let other threads overlap.
const DETACH_BYTES: usize = 64 * 1024;

impl Source<'_> {
    /// The bytes (borrowed from Python, or read from the file) and a name for messages.
    pub fn read(&self) -> PyResult<(Cow<'_, [u8]>, String)> {
        match self {
            Source::Bytes(b) => Ok((Cow::Borrowed(b.as_bytes()), "bytes".into())),
            Source::Path(p) => {
                let bytes = std::fs::read(p)
                    .map_err(|e| PyOSError::new_err(format!("{}: {e}", p.display())))?;
                Ok((Cow::Owned(bytes), p.display().to_string()))
            }
        }
    }
}

/// Decodes a pickle without executing anything; the GIL is released while decoding.
pub fn decode(py: Python<'_>, source: Source<'_>) -> PyResult<(Value, String)> {
    let (bytes, what) = source.read()?;
    let bytes: &[u8] = &bytes;
    let value = if bytes.len() < DETACH_BYTES {
        hope_data::pickle::from_slice(bytes)
    } else {
        py.detach(|| hope_data::pickle::from_slice(bytes))
    }
    .map_err(|e| pickle_err(&what, e))?;
    Ok((value, what))
}

/// load_pickle(source, encoding="bytes") -> object
///
/// Decodes a pickle (a path, or its bytes) safely: dicts, lists, tuples, sets, numbers,
/// strings, bytes, None and numpy arrays (as numpy.ndarray with their dtype, shape, byte order
/// and memory order) and numpy scalars. Nothing is executed: a global outside the allow-list
/// raises UnsafePickleError naming it; truncated or lying files raise ValueError with the offset.
///
/// `encoding` is pickle.load's for Python 2 strings (HO-3D v2's metas): "bytes" keeps them as
/// bytes, "latin1" decodes them to str (as `pickle.load(f, encoding="latin1")`); Python 3
/// bytes stay bytes either way.
#[pyfunction]
#[pyo3(signature = (source, encoding = "bytes"))]
fn load_pickle(py: Python<'_>, source: Source<'_>, encoding: &str) -> PyResult<Py<PyAny>> {
    let latin1 = match encoding {
        "bytes" => false,
        "latin1" | "latin-1" => true,
        other => {
            return Err(PyValueError::new_err(format!(
                "encoding: expected \"bytes\" or \"latin1\", got {other:?}"
            )))
        }
    };
    let (value, _) = decode(py, source)?;
    to_python(py, &value, latin1)
}

/// A little-endian array of a type numpy and Rust share, made without calling Python: a new
/// numpy array of the right shape and memory order, its buffer filled with the pickle's bytes.
fn native<T: numpy::Element>(py: Python<'_>, a: &NdArray) -> PyResult<Py<PyAny>> {
    let elements: usize = a.shape.iter().product();
    if a.data.len() != elements * std::mem::size_of::<T>() {
        return Err(PyValueError::new_err(format!(
            "array of shape {:?} with {} data bytes",
            a.shape,
            a.data.len()
        )));
    }
    // SAFETY: the array is new (no other reference to its buffer exists), its buffer holds
    // `elements` values of `T` (checked above to be `a.data.len()` bytes), and every bit
    // pattern is a valid value of the integer and float types this is called with.
    unsafe {
        let out = PyArrayDyn::<T>::new(py, &a.shape[..], a.fortran);
        std::ptr::copy_nonoverlapping(a.data.as_ptr(), out.data().cast::<u8>(), a.data.len());
        Ok(out.into_any().unbind())
    }
}

fn array(py: Python<'_>, a: &NdArray) -> PyResult<Py<PyAny>> {
    if !a.dtype.big_endian {
        match (a.dtype.kind, a.dtype.size) {
            ('f', 8) => return native::<f64>(py, a),
            ('f', 4) => return native::<f32>(py, a),
            ('i', 8) => return native::<i64>(py, a),
            ('i', 4) => return native::<i32>(py, a),
            ('i', 2) => return native::<i16>(py, a),
            ('i', 1) => return native::<i8>(py, a),
            ('u', 8) => return native::<u64>(py, a),
            ('u', 4) => return native::<u32>(py, a),
            ('u', 2) => return native::<u16>(py, a),
            ('u', 1) => return native::<u8>(py, a),
            // bool: through numpy (it keeps the bytes as they are, as pickle.load does).
            _ => {}
        }
    }
    // Big-endian, half and complex arrays: through numpy's own frombuffer.
    let np = py.import("numpy")?;
    let dtype = np.call_method1("dtype", (a.dtype.str(),))?;
    let flat = np.call_method1("frombuffer", (PyBytes::new(py, &a.data), dtype))?;
    let shape = PyTuple::new(py, &a.shape)?;
    let order = if a.fortran { "F" } else { "C" };
    let kwargs = PyDict::new(py);
    kwargs.set_item("order", order)?;
    // frombuffer views immutable bytes: copy so the array is writable, as pickle.load's is.
    let out = flat
        .call_method("reshape", (shape,), Some(&kwargs))?
        .call_method1("copy", (order,))?;
    Ok(out.unbind())
}

/// A decoded value as the Python object `pickle.load` would give (`latin1`: Python 2 strings
/// as latin-1 str, as `pickle.load(f, encoding="latin1")` gives them).
pub fn to_python(py: Python<'_>, v: &Value, latin1: bool) -> PyResult<Py<PyAny>> {
    let items = |v: &[Value]| -> PyResult<Vec<Py<PyAny>>> {
        v.iter().map(|x| to_python(py, x, latin1)).collect()
    };
    Ok(match v {
        Value::None => py.None(),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        Value::Int(i) => i.into_pyobject(py)?.into_any().unbind(),
        Value::BigInt(le) => {
            let kw = PyDict::new(py);
            kw.set_item("signed", true)?;
            py.get_type::<pyo3::types::PyInt>()
                .call_method("from_bytes", (PyBytes::new(py, le), "little"), Some(&kw))?
                .unbind()
        }
        Value::Float(f) => f.into_pyobject(py)?.into_any().unbind(),
        Value::Str(s) => s.into_pyobject(py)?.into_any().unbind(),
        Value::Py2Str(b) if latin1 => {
            let text: String = b.iter().map(|&c| char::from(c)).collect();
            text.into_pyobject(py)?.into_any().unbind()
        }
        Value::Bytes(b) | Value::Py2Str(b) => PyBytes::new(py, b).into_any().unbind(),
        Value::ByteArray(b) => pyo3::types::PyByteArray::new(py, b).into_any().unbind(),
        Value::List(v) => PyList::new(py, items(v)?)?.into_any().unbind(),
        Value::Tuple(v) => PyTuple::new(py, items(v)?)?.into_any().unbind(),
        Value::Set(v) => PySet::new(py, items(v)?)?.into_any().unbind(),
        Value::FrozenSet(v) => PyFrozenSet::new(py, items(v)?)?.into_any().unbind(),
        Value::Dict(kv) => {
            let d = PyDict::new(py);
            for (k, v) in kv {
                d.set_item(to_python(py, k, latin1)?, to_python(py, v, latin1)?)?;
            }
            d.into_any().unbind()
        }
        Value::Array(a) => array(py, a)?,
        Value::Scalar(d, data) => {
            let a = NdArray {
                dtype: *d,
                shape: vec![],
                fortran: false,
                data: data.clone(),
            };
            // np.float32(…) etc.: item 0 of a 0-d array, as a numpy scalar.
            array(py, &a)?
                .bind(py)
                .call_method1("__getitem__", (PyTuple::empty(py),))?
                .unbind()
        }
        Value::Global(_) | Value::Call { .. } | Value::PersistentId(_) => {
            return Err(PyValueError::new_err(format!(
                "a {} (only with the torch reader's options)",
                v.type_name()
            )))
        }
    })
}
