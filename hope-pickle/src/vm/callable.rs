//! The allow-list's names: the globals a pickle may name, as the closed set of what calling
//! each does ([`super::globals`] interprets them).

/// What an allow-listed global does when called.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Callable {
    Reconstruct,
    Scalar,
    FromBuffer,
    NdArrayClass,
    DtypeClass,
    CodecsEncode,
    CopyregReconstructor,
    Set,
    FrozenSet,
    ByteArray,
    Bytes,
    Object,
    /// `collections.OrderedDict`: a dict.
    OrderedDict,
    /// The global at this index of [`crate::Options::recorded_globals`]: called, it is recorded as a
    /// [`crate::Value::Call`], never run.
    Recorded(u16),
}

impl Callable {
    /// The name used in messages.
    pub(super) fn name(self) -> &'static str {
        match self {
            Callable::Reconstruct => "numpy.core.multiarray._reconstruct",
            Callable::Scalar => "numpy.core.multiarray.scalar",
            Callable::FromBuffer => "numpy.core.numeric._frombuffer",
            Callable::NdArrayClass => "numpy.ndarray",
            Callable::DtypeClass => "numpy.dtype",
            Callable::CodecsEncode => "_codecs.encode",
            Callable::CopyregReconstructor => "copyreg._reconstructor",
            Callable::Set => "builtins.set",
            Callable::FrozenSet => "builtins.frozenset",
            Callable::ByteArray => "builtins.bytearray",
            Callable::Bytes => "builtins.bytes",
            Callable::Object => "builtins.object",
            Callable::OrderedDict => "collections.OrderedDict",
            Callable::Recorded(_) => "a recorded global",
        }
    }
}

pub(super) fn resolve(module: &str, name: &str) -> Option<Callable> {
    let numpy = |m: &str, sub: &str| {
        m.strip_prefix("numpy.core.")
            .or_else(|| m.strip_prefix("numpy._core."))
            == Some(sub)
    };
    Some(match (module, name) {
        (m, "_reconstruct") if numpy(m, "multiarray") => Callable::Reconstruct,
        (m, "scalar") if numpy(m, "multiarray") => Callable::Scalar,
        (m, "_frombuffer") if numpy(m, "numeric") => Callable::FromBuffer,
        ("numpy", "ndarray") => Callable::NdArrayClass,
        ("numpy", "dtype") => Callable::DtypeClass,
        ("_codecs", "encode") => Callable::CodecsEncode,
        ("copyreg" | "copy_reg", "_reconstructor") => Callable::CopyregReconstructor,
        ("builtins" | "__builtin__", "set") => Callable::Set,
        ("builtins" | "__builtin__", "frozenset") => Callable::FrozenSet,
        ("builtins" | "__builtin__", "bytearray") => Callable::ByteArray,
        ("builtins" | "__builtin__", "bytes") => Callable::Bytes,
        ("builtins" | "__builtin__", "object") => Callable::Object,
        ("collections", "OrderedDict") => Callable::OrderedDict,
        _ => return None,
    })
}

/// Whether `full` is `module.name`.
pub(super) fn is_global(full: &str, module: &str, name: &str) -> bool {
    full.len() == module.len() + 1 + name.len()
        && full.starts_with(module)
        && full.ends_with(name)
        && full.as_bytes()[module.len()] == b'.'
}
