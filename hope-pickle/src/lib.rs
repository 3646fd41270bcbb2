//! A safe reader of Python pickles holding numpy arrays (HO-3D and ObMan annotations).
//!
//! Loading a pickle in Python runs whatever code the file names. This reader parses the
//! opcodes of protocols 0–5 into a [`Value`] tree and calls nothing: only the globals numpy
//! arrays, dtypes and scalars need are accepted (`numpy.core.*` and numpy 2's `numpy._core.*`
//! `_reconstruct`, `scalar`, `_frombuffer`; `numpy.ndarray`, `numpy.dtype`; `_codecs.encode` for
//! protocol-2 bytes; `copyreg`/`copy_reg._reconstructor`; builtin `set`, `frozenset`,
//! `bytearray`, `bytes`) and each is interpreted by this crate, not looked up. Any other global
//! is refused with its name. Truncated files, lengths beyond the end of the file, arrays whose
//! data disagrees with their shape, stack and memo misuse are errors; nothing is allocated from
//! a declared size before it is checked against the bytes that remain; nesting is bounded.
//! `collections.OrderedDict` decodes as a dict. With [`Options`], a caller may accept more
//! globals — recorded as [`Value::Global`] / [`Value::Call`], still never called — and
//! persistent ids ([`Value::PersistentId`]): that is how [`torch`] (feature `torch`) reads
//! PyTorch checkpoints.
#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod dict;
mod latin1;
pub mod npy;
#[cfg(feature = "npz")]
pub mod npz;
mod value;
mod vm;
mod writer;

#[cfg(feature = "torch")]
pub mod torch;
#[cfg(any(feature = "torch", feature = "npz"))]
mod zip_entry;

pub use self::value::{bigint_to_string, Dtype, NdArray, Value};
pub use self::vm::{load_prefix, MAX_DEPTH};
pub use self::writer::to_pickle;

/// Why a pickle could not be decoded. Offsets are of the opcode at fault.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PickleError {
    /// A global outside the allow-list.
    #[error("refusing to call {name} (offset {offset}): not on the allow-list")]
    Refused {
        /// Offset of the GLOBAL / STACK_GLOBAL opcode.
        offset: usize,
        /// `module.name`.
        name: String,
    },
    /// The file ends before an argument does.
    #[error("truncated at offset {offset}: needs {needed} more bytes, {remaining} remain")]
    Truncated {
        /// Offset of the opcode.
        offset: usize,
        /// Bytes the opcode declares.
        needed: u64,
        /// Bytes left in the file.
        remaining: u64,
    },
    /// A byte that is no opcode.
    #[error("unknown opcode {opcode:#04x} at offset {offset}")]
    UnknownOpcode {
        /// Where.
        offset: usize,
        /// The byte.
        opcode: u8,
    },
    /// A memo index that was never stored.
    #[error("memo index {index} used before it was stored (offset {offset})")]
    Memo {
        /// Where.
        offset: usize,
        /// The index.
        index: u64,
    },
    /// Containers nested deeper than [`MAX_DEPTH`] (or a cycle).
    #[error("nesting deeper than {max} levels (or a cycle)")]
    TooDeep {
        /// The bound.
        max: usize,
    },
    /// Anything else malformed, with what was expected.
    #[error("offset {offset}: {message}")]
    Invalid {
        /// Where.
        offset: usize,
        /// What was wrong.
        message: String,
    },
}

/// What a decode accepts beyond the numpy allow-list.
#[derive(Debug, Clone, Copy, Default)]
pub struct Options<'a> {
    /// Globals (`module.name`) that are accepted and recorded, never called: a reference
    /// decodes to [`Value::Global`], a call to [`Value::Call`] with its arguments, for the
    /// caller to interpret (e.g. PyTorch's `torch._utils._rebuild_tensor_v2`).
    pub recorded_globals: &'a [&'a str],
    /// Accept BINPERSID and decode it as [`Value::PersistentId`] (PyTorch's storages).
    pub persistent_ids: bool,
}

/// Decodes a pickle from memory.
pub fn from_slice(data: &[u8]) -> Result<Value, PickleError> {
    vm::load(data)
}
