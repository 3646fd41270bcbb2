//! The arena's nodes: what the VM's stack and memo hold, by index, owning nothing.

use super::callable::Callable;
use super::Id;
use crate::value::Dtype;

/// Call arguments (and BUILD states): at most 16 items, no allocation.
#[derive(Clone, Copy)]
pub(super) struct Args {
    pub(super) ids: [Id; 16],
    pub(super) len: usize,
}

impl Args {
    pub(super) fn from_slice(s: &[Id]) -> Option<Args> {
        (s.len() <= 16).then(|| {
            let mut ids = [0; 16];
            ids[..s.len()].copy_from_slice(s);
            Args { ids, len: s.len() }
        })
    }
}

impl std::ops::Deref for Args {
    type Target = [Id];
    fn deref(&self) -> &[Id] {
        &self.ids[..self.len]
    }
}

/// Bytes of a str, bytes, bytearray or long: a range of the file, or of the VM's heap (bytes the
/// VM made, e.g. protocol 2's latin-1 decoded array data).
#[derive(Debug, Clone, Copy)]
pub(super) struct Buf {
    pub(super) heap: bool,
    pub(super) start: u32,
    pub(super) len: u32,
}

impl Buf {
    pub(super) const EMPTY: Buf = Buf {
        heap: false,
        start: 0,
        len: 0,
    };
}

/// An object. Nodes are `Copy` and own nothing: what varies in size lives in the VM's side
/// tables, so the arena is freed at once instead of node by node.
#[derive(Debug, Clone, Copy)]
pub(super) enum Node {
    None,
    Bool(bool),
    Int(i64),
    BigInt(Buf),
    Float(f64),
    /// UTF-8 text as stored (validated when read as text).
    Str(Buf),
    Bytes(Buf),
    /// A Python 2 `str` (STRING, BINSTRING, SHORT_BINSTRING): bytes wherever bytes are read.
    Str2(Buf),
    ByteArray(Buf),
    /// Index in [`Vm::seqs`].
    List(u32),
    /// `(start, len)` in the VM's tuple pool (tuples are immutable).
    Tuple(u32, u32),
    /// Index in [`Vm::dicts`].
    Dict(u32),
    /// Index in [`Vm::seqs`].
    Set(u32),
    /// Index in [`Vm::seqs`].
    FrozenSet(u32),
    Global(Callable),
    /// Index in [`Vm::dtypes`] (BUILD sets a dtype's byte order in place).
    Dtype(u32),
    /// `_reconstruct(ndarray, …)` before its BUILD.
    PendingArray,
    /// Index in [`Vm::arrays`].
    Array(u32),
    /// Index in [`Vm::scalars`].
    Scalar(u32),
    /// A call of a recorded global: index in [`Vm::seqs`] of `[global, args…]`.
    Call(u32),
    /// What BINPERSID made of the persistent id at this node (when the options allow them).
    Persistent(Id),
}

impl Node {
    pub(super) fn kind(&self) -> &'static str {
        match self {
            Node::None => "None",
            Node::Bool(_) => "bool",
            Node::Int(_) | Node::BigInt(_) => "int",
            Node::Float(_) => "float",
            Node::Str(_) => "str",
            Node::Bytes(_) => "bytes",
            Node::Str2(_) => "str (Python 2)",
            Node::ByteArray(_) => "bytearray",
            Node::List(_) => "list",
            Node::Tuple(..) => "tuple",
            Node::Dict(_) => "dict",
            Node::Set(_) => "set",
            Node::FrozenSet(_) => "frozenset",
            Node::Global(..) => "global",
            Node::Dtype(_) => "numpy.dtype",
            Node::PendingArray => "ndarray (not built)",
            Node::Array(_) => "ndarray",
            Node::Scalar(..) => "numpy scalar",
            Node::Call(_) => "recorded call",
            Node::Persistent(_) => "persistent id",
        }
    }
}

/// A built ndarray, before it goes into the result.
pub(super) struct ArrayParts {
    pub(super) dtype: Dtype,
    pub(super) shape: Vec<usize>,
    pub(super) fortran: bool,
    pub(super) data: Buf,
}
