//! The pickle virtual machine: protocols 0–5, an allow-list of globals, nothing executed.
//!
//! Objects live in an arena and refer to each other by index, so the memo shares them the way
//! Python does (BUILD and APPEND on a memoised object are seen through every reference) and no
//! input can make the decoder recurse or drop deeply. Strings and bytes are ranges of the file
//! (or of a heap of the bytes the VM decoded), copied once, into the result. Every length read
//! from the file is checked against the bytes that remain before anything is allocated, and the
//! bytes the VM makes are bounded by a multiple of the file's size.

use std::borrow::Cow;
use std::cell::Cell;

use super::dict::DictBuilder;
use super::latin1::latin1_from_utf8;
use super::value::{Dtype, NdArray, Value};
use super::{Options, PickleError};

/// Errors inside the VM are boxed: every opcode returns a `Result`, and a one-word error keeps
/// those results in registers.
type Fail = Box<PickleError>;

/// Containers nested deeper than this in the result are refused.
pub const MAX_DEPTH: usize = 256;

type Id = u32;

/// Call arguments (and BUILD states): at most 16 items, no allocation.
#[derive(Clone, Copy)]
struct Args {
    ids: [Id; 16],
    len: usize,
}

impl Args {
    fn from_slice(s: &[Id]) -> Option<Args> {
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

/// What an allow-listed global does when called.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Callable {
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
    /// The global at this index of [`Options::recorded_globals`]: called, it is recorded as a
    /// [`Value::Call`], never run.
    Recorded(u16),
}

impl Callable {
    /// The name used in messages.
    fn name(self) -> &'static str {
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

fn resolve(module: &str, name: &str) -> Option<Callable> {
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
/// Bytes of a str, bytes, bytearray or long: a range of the file, or of the VM's heap (bytes the
/// VM made, e.g. protocol 2's latin-1 decoded array data).
#[derive(Debug, Clone, Copy)]
struct Buf {
    heap: bool,
    start: u32,
    len: u32,
}

impl Buf {
    const EMPTY: Buf = Buf {
        heap: false,
        start: 0,
        len: 0,
    };
}

/// An object. Nodes are `Copy` and own nothing: what varies in size lives in the VM's side
/// tables, so the arena is freed at once instead of node by node.
#[derive(Debug, Clone, Copy)]
enum Node {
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
    fn kind(&self) -> &'static str {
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
struct ArrayParts {
    dtype: Dtype,
    shape: Vec<usize>,
    fortran: bool,
    data: Buf,
}

struct Vm<'a> {
    data: &'a [u8],
    /// `module.name` of the globals that are recorded, not refused.
    recorded: &'a [&'a str],
    persistent_ids: bool,
    pos: usize,
    /// Offset of the opcode being executed (for errors).
    op_at: usize,
    /// The arena and the VM's other tables.
    t: Tables,
    /// Bytes the heap may hold.
    heap_limit: usize,
    /// Filled memo slots (MEMOIZE stores at this index).
    memo_len: usize,
    proto: u8,
    /// Values and bytes the result may still hold: shared references are copied into the
    /// owned result, so a small file could otherwise expand exponentially.
    budget: Cell<(usize, usize)>,
    /// Items the VM may still copy while it runs (a set made of a list, an array's shape):
    /// a memoised sequence copied over and over could otherwise fill memory from a small file.
    copies: Cell<usize>,
}

/// The result may hold at most this many values per opcode-made object, plus a constant …
pub const EXPANSION_FACTOR: usize = 8;
/// … and this many bytes of strings and array data per input byte, plus a constant (this also
/// bounds the bytes the VM makes while it runs).
const BYTES_FACTOR: usize = 8;
/// Larger files are refused: offsets are 32-bit, and the heap may grow to `BYTES_FACTOR` times
/// the file.
pub const MAX_FILE_BYTES: usize = 256 << 20;

/// Decodes a pickle.
pub fn load(data: &[u8]) -> Result<Value, PickleError> {
    load_prefix(data, &Options::default()).map(|(value, _)| value)
}

/// Decodes the pickle at the start of `data` with `options`; also returns the bytes it took
/// (through its STOP opcode).
pub fn load_prefix(data: &[u8], options: &Options<'_>) -> Result<(Value, usize), PickleError> {
    load_boxed(data, options).map_err(|e| *e)
}

fn load_boxed(data: &[u8], options: &Options<'_>) -> Result<(Value, usize), Fail> {
    if options.recorded_globals.len() > usize::from(u16::MAX) {
        return Err(PickleError::Invalid {
            offset: 0,
            message: "too many recorded globals".into(),
        }
        .into());
    }
    if data.len() > MAX_FILE_BYTES {
        return Err(PickleError::Invalid {
            offset: 0,
            message: format!(
                "the pickle has {} bytes; at most {MAX_FILE_BYTES} are supported",
                data.len()
            ),
        }
        .into());
    }
    let bytes_limit = BYTES_FACTOR * data.len() + (1 << 20);
    let mut vm = Vm {
        data,
        recorded: options.recorded_globals,
        persistent_ids: options.persistent_ids,
        pos: 0,
        op_at: 0,
        t: SPARE.with(Cell::take).unwrap_or_default(),
        heap_limit: bytes_limit,
        memo_len: 0,
        proto: 0,
        budget: Cell::new((0, 0)),
        copies: Cell::new(EXPANSION_FACTOR * data.len() + (1 << 20)),
    };
    let result = vm.run().and_then(|top| {
        vm.budget
            .set((EXPANSION_FACTOR * vm.t.nodes.len() + 1024, bytes_limit));
        vm.convert(top, 0, true)
    });
    let used = vm.pos;
    vm.recycle();
    result.map(|value| (value, used))
}

/// The VM's tables, kept per thread between calls (emptied) so that decoding many small files
/// does not allocate them again and again.
#[derive(Default)]
struct Tables {
    nodes: Vec<Node>,
    /// `shared[id]` (false beyond its end): the node may be referenced more than once (it was
    /// fetched from the memo, duplicated, or its items were copied). Containers referenced once
    /// are moved into the result, not copied.
    shared: Vec<bool>,
    /// Items of all tuples.
    pool: Vec<Id>,
    /// Items of lists, sets and frozensets.
    seqs: Vec<Vec<Id>>,
    dicts: Vec<Vec<(Id, Id)>>,
    dtypes: Vec<Dtype>,
    arrays: Vec<ArrayParts>,
    scalars: Vec<(Dtype, Buf)>,
    /// Bytes the VM made; at most [`BYTES_FACTOR`] per input byte plus a constant.
    heap: Vec<u8>,
    stack: Vec<Id>,
    marks: Vec<usize>,
    /// Memo slots (indices are bounded by the file length).
    memo: Vec<Option<Id>>,
}

impl Tables {
    fn clear(&mut self) {
        self.nodes.clear();
        self.shared.clear();
        self.pool.clear();
        self.seqs.clear();
        self.dicts.clear();
        self.dtypes.clear();
        self.arrays.clear();
        self.scalars.clear();
        self.heap.clear();
        self.stack.clear();
        self.marks.clear();
        self.memo.clear();
    }
}

/// Tables that grew beyond this many bytes of heap (or nodes) are freed, not kept.
const SPARE_LIMIT: usize = 1 << 20;

thread_local! {
    static SPARE: Cell<Option<Tables>> = const { Cell::new(None) };
}

impl<'a> Vm<'a> {
    /// Empties the tables and keeps them for the next call on this thread (unless large).
    fn recycle(self) {
        let mut t = self.t;
        if t.heap.capacity() > SPARE_LIMIT || t.nodes.capacity() > SPARE_LIMIT / 16 {
            return;
        }
        t.clear();
        SPARE.with(|s| s.set(Some(t)));
    }

    #[cold]
    fn err(&self, message: impl Into<String>) -> Fail {
        Box::new(PickleError::Invalid {
            offset: self.op_at,
            message: message.into(),
        })
    }

    #[inline(always)]
    fn take(&mut self, n: u64) -> Result<&'a [u8], Fail> {
        let remaining = (self.data.len() - self.pos) as u64;
        if n > remaining {
            return Err(PickleError::Truncated {
                offset: self.op_at,
                needed: n,
                remaining,
            }
            .into());
        }
        let s = &self.data[self.pos..self.pos + n as usize];
        self.pos += n as usize;
        Ok(s)
    }

    /// The next `n` bytes of the file, by reference.
    #[inline(always)]
    fn take_buf(&mut self, n: u64) -> Result<Buf, Fail> {
        let start = self.pos as u32;
        let len = self.take(n)?.len() as u32;
        Ok(Buf {
            heap: false,
            start,
            len,
        })
    }

    #[inline(always)]
    fn u8(&mut self) -> Result<u8, Fail> {
        Ok(self.take(1)?[0])
    }

    #[inline(always)]
    fn le<const N: usize>(&mut self) -> Result<[u8; N], Fail> {
        Ok(self.take(N as u64)?.try_into().expect("N bytes"))
    }

    fn line(&mut self) -> Result<&'a str, Fail> {
        let rest = &self.data[self.pos..];
        let end = rest.iter().position(|&b| b == b'\n').ok_or_else(|| {
            Box::new(PickleError::Truncated {
                offset: self.op_at,
                needed: rest.len() as u64 + 1,
                remaining: rest.len() as u64,
            })
        })?;
        self.pos += end + 1;
        let line = &rest[..end];
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        std::str::from_utf8(line).map_err(|_| self.err("text argument is not UTF-8"))
    }

    fn bytes(&self, b: Buf) -> &[u8] {
        let src = if b.heap { &self.t.heap[..] } else { self.data };
        &src[b.start as usize..][..b.len as usize]
    }

    /// Bytes the VM made, into the heap (within its limit).
    fn store(&mut self, bytes: &[u8]) -> Result<Buf, Fail> {
        self.heap_room(bytes.len())?;
        let start = self.t.heap.len() as u32;
        self.t.heap.extend_from_slice(bytes);
        Ok(Buf {
            heap: true,
            start,
            len: bytes.len() as u32,
        })
    }

    fn heap_room(&self, n: usize) -> Result<(), Fail> {
        if self.t.heap.len() + n > self.heap_limit {
            return Err(self.err(format!(
                "the decoded bytes would exceed {} ({BYTES_FACTOR}× the file plus 1 MiB)",
                self.heap_limit
            )));
        }
        Ok(())
    }

    /// Protocol 2's bytes: `_codecs.encode(text, 'latin1')`, decoded into the heap.
    fn latin1(&mut self, text: Buf) -> Option<Buf> {
        self.heap_room(text.len as usize).ok()?;
        let start = self.t.heap.len();
        let ok = if text.heap {
            let raw = self.bytes(text).to_vec();
            latin1_from_utf8(&raw, &mut self.t.heap)
        } else {
            let raw = &self.data[text.start as usize..][..text.len as usize];
            latin1_from_utf8(raw, &mut self.t.heap)
        };
        ok.then(|| Buf {
            heap: true,
            start: start as u32,
            len: (self.t.heap.len() - start) as u32,
        })
    }

    fn push(&mut self, node: Node) -> Id {
        let id = self.t.nodes.len() as Id;
        self.t.nodes.push(node);
        self.t.stack.push(id);
        id
    }

    /// Most pushes are followed by BINPUT (or MEMOIZE). Handling it in the handler of the
    /// opcode that pushed, where the branch is predictable per opcode, saves a trip through the
    /// dispatch's indirect jump (the VM's most mispredicted branch).
    #[inline(always)]
    fn memo_next(&mut self) -> Result<(), Fail> {
        match self.data.get(self.pos) {
            Some(&b'q') if self.pos + 1 < self.data.len() => {
                self.op_at = self.pos;
                let i = self.data[self.pos + 1];
                self.pos += 2;
                self.memo_put(i.into())
            }
            Some(&0x94) => {
                self.op_at = self.pos;
                self.pos += 1;
                self.memo_put(self.memo_len as u64)
            }
            _ => Ok(()),
        }
    }

    fn share(&mut self, id: Id) {
        let i = id as usize;
        if i >= self.t.shared.len() {
            self.t.shared.resize(i + 1, false);
        }
        self.t.shared[i] = true;
    }

    fn new_seq(&mut self, items: Vec<Id>) -> u32 {
        self.t.seqs.push(items);
        (self.t.seqs.len() - 1) as u32
    }

    fn new_dict(&mut self, pairs: Vec<(Id, Id)>) -> u32 {
        self.t.dicts.push(pairs);
        (self.t.dicts.len() - 1) as u32
    }

    #[inline(always)]
    fn pop(&mut self) -> Result<Id, Fail> {
        if self
            .t
            .marks
            .last()
            .is_some_and(|&m| m >= self.t.stack.len())
        {
            return Err(self.err("stack underflow: only a mark above"));
        }
        self.t
            .stack
            .pop()
            .ok_or_else(|| self.err("stack underflow"))
    }

    #[inline(always)]
    fn top(&self) -> Result<Id, Fail> {
        self.t
            .stack
            .last()
            .copied()
            .ok_or_else(|| self.err("stack underflow"))
    }

    /// The stack length at the innermost mark, which is removed.
    fn mark(&mut self) -> Result<usize, Fail> {
        self.t
            .marks
            .pop()
            .ok_or_else(|| self.err("no mark on the stack"))
    }

    fn pop_mark(&mut self) -> Result<Vec<Id>, Fail> {
        let mark = self.mark()?;
        Ok(self.t.stack.split_off(mark))
    }

    /// The mark popped, and the object below it (what APPENDS and SETITEMS add to).
    fn pop_mark_target(&mut self) -> Result<(usize, Id), Fail> {
        let mark = self.mark()?;
        match mark.checked_sub(1) {
            Some(below) => Ok((mark, self.t.stack[below])),
            None => Err(self.err("stack underflow")),
        }
    }

    #[inline]
    fn memo_get(&mut self, index: u64) -> Result<(), Fail> {
        let id = self
            .t
            .memo
            .get(index as usize)
            .copied()
            .flatten()
            .ok_or_else(|| {
                Box::new(PickleError::Memo {
                    offset: self.op_at,
                    index,
                })
            })?;
        self.share(id);
        self.t.stack.push(id);
        Ok(())
    }

    #[inline]
    fn memo_put(&mut self, index: u64) -> Result<(), Fail> {
        let id = self.top()?;
        if index == self.t.memo.len() as u64 && index < self.data.len() as u64 {
            // Writers number memo entries 0, 1, 2, …
            self.t.memo.push(Some(id));
            self.memo_len += 1;
            return Ok(());
        }
        self.memo_put_at(index, id)
    }

    #[cold]
    fn memo_put_at(&mut self, index: u64, id: Id) -> Result<(), Fail> {
        // Writers number memo entries from 0; an index beyond the file's length cannot come from
        // one (CPython's C unpickler would try to allocate a memo that large).
        if index >= self.data.len() as u64 {
            return Err(self.err(format!(
                "memo index {index} is beyond the file's {} bytes",
                self.data.len()
            )));
        }
        let i = index as usize;
        if i >= self.t.memo.len() {
            self.t.memo.resize(i + 1, None);
        }
        if self.t.memo[i].replace(id).is_none() {
            self.memo_len += 1;
        }
        Ok(())
    }

    fn global(&mut self, module: &str, name: &str) -> Result<(), Fail> {
        let recorded = || {
            self.recorded
                .iter()
                .position(|g| g.split_once('.').is_some() && is_global(g, module, name))
                .map(|i| Callable::Recorded(i as u16))
        };
        match resolve(module, name).or_else(recorded) {
            Some(c) => {
                self.push(Node::Global(c));
                Ok(())
            }
            None => Err(PickleError::Refused {
                offset: self.op_at,
                name: format!("{module}.{name}"),
            }
            .into()),
        }
    }

    /// Runs the opcodes to STOP.
    ///
    /// Over 100 lines: the opcode dispatch, one arm per opcode in one loop, so that an opcode
    /// costs one jump. (Splitting the VM by concern is open in issue #14.)
    fn run(&mut self) -> Result<Id, Fail> {
        loop {
            self.op_at = self.pos;
            let op = self.u8()?;
            match op {
                0x80 => {
                    self.proto = self.u8()?;
                    if self.proto > 5 {
                        return Err(self.err(format!("unsupported protocol {}", self.proto)));
                    }
                }
                0x95 => {
                    let n = u64::from_le_bytes(self.le()?);
                    let remaining = (self.data.len() - self.pos) as u64;
                    if n > remaining {
                        return Err(PickleError::Truncated {
                            offset: self.op_at,
                            needed: n,
                            remaining,
                        }
                        .into());
                    }
                }
                b'.' => {
                    let top = self.pop()?;
                    return Ok(top);
                }
                b'(' => self.t.marks.push(self.t.stack.len()),
                b'0' => {
                    if self.t.marks.last() == Some(&self.t.stack.len()) {
                        self.t.marks.pop();
                    } else {
                        self.pop()?;
                    }
                }
                b'1' => {
                    self.pop_mark()?;
                }
                b'2' => {
                    let t = self.top()?;
                    self.share(t);
                    self.t.stack.push(t);
                }
                b'N' => {
                    self.push(Node::None);
                }
                0x88 => {
                    self.push(Node::Bool(true));
                }
                0x89 => {
                    self.push(Node::Bool(false));
                }
                b'J' => {
                    let v = i32::from_le_bytes(self.le()?);
                    self.push(Node::Int(v.into()));
                }
                b'K' => {
                    let v = self.u8()?;
                    self.push(Node::Int(v.into()));
                }
                b'M' => {
                    let v = u16::from_le_bytes(self.le()?);
                    self.push(Node::Int(v.into()));
                }
                0x8a | 0x8b => {
                    let n = if op == 0x8a {
                        u64::from(self.u8()?)
                    } else {
                        u64::from(i32::from_le_bytes(self.le()?).max(0) as u32)
                    };
                    let buf = self.take_buf(n)?;
                    let node = long_node(self.bytes(buf)).unwrap_or(Node::BigInt(buf));
                    self.push(node);
                }
                b'G' => {
                    let v = f64::from_be_bytes(self.le()?);
                    self.push(Node::Float(v));
                }
                b'I' => {
                    let l = self.line()?;
                    let node = match l {
                        "01" => Node::Bool(true),
                        "00" => Node::Bool(false),
                        _ => Node::Int(
                            l.trim()
                                .parse()
                                .map_err(|_| self.err(format!("INT '{l}' is not an integer")))?,
                        ),
                    };
                    self.push(node);
                }
                b'L' => {
                    let l = self.line()?;
                    let t = l.trim().trim_end_matches('L');
                    let v: i64 = t
                        .parse()
                        .map_err(|_| self.err(format!("LONG '{l}' does not fit in 64 bits")))?;
                    self.push(Node::Int(v));
                }
                b'F' => {
                    let l = self.line()?;
                    let v: f64 = l
                        .trim()
                        .parse()
                        .map_err(|_| self.err(format!("FLOAT '{l}' is not a number")))?;
                    self.push(Node::Float(v));
                }
                b'S' => {
                    let l = self.line()?;
                    let bytes = unquote(l)
                        .ok_or_else(|| self.err(format!("STRING {l} is not a quoted string")))?;
                    let buf = self.store(&bytes)?;
                    self.push(Node::Str2(buf));
                }
                b'V' => {
                    let l = self.line()?;
                    let s = raw_unicode_escape(l).ok_or_else(|| self.err("bad UNICODE escape"))?;
                    let buf = self.store(s.as_bytes())?;
                    self.push(Node::Str(buf));
                }
                b'T' | b'U' => {
                    let n = if op == b'U' {
                        u64::from(self.u8()?)
                    } else {
                        u64::from(u32::from_le_bytes(self.le()?))
                    };
                    let buf = self.take_buf(n)?;
                    self.push(Node::Str2(buf));
                }
                b'B' | b'C' | 0x8e | 0x96 => {
                    let n = match op {
                        b'C' => u64::from(self.u8()?),
                        b'B' => u64::from(u32::from_le_bytes(self.le()?)),
                        _ => u64::from_le_bytes(self.le()?),
                    };
                    let buf = self.take_buf(n)?;
                    // Nothing in a pickle can mutate a bytearray: it may share the file's bytes.
                    self.push(if op == 0x96 {
                        Node::ByteArray(buf)
                    } else {
                        Node::Bytes(buf)
                    });
                }
                b'X' | 0x8c | 0x8d => {
                    let n = match op {
                        0x8c => u64::from(self.u8()?),
                        b'X' => u64::from(u32::from_le_bytes(self.le()?)),
                        _ => u64::from_le_bytes(self.le()?),
                    };
                    // Validated when read as text (array data only goes through _codecs.encode).
                    let buf = self.take_buf(n)?;
                    self.push(Node::Str(buf));
                    self.memo_next()?;
                }
                0x98 => {} // READONLY_BUFFER: in-band buffers are plain bytes already.
                0x97 => return Err(self.err("out-of-band buffers (NEXT_BUFFER) are not supported")),
                b')' => {
                    self.push(Node::Tuple(self.t.pool.len() as u32, 0));
                }
                0x85..=0x87 => {
                    let n = (op - 0x84) as usize;
                    if self.t.stack.len() < n
                        || self
                            .t
                            .marks
                            .last()
                            .is_some_and(|&m| m > self.t.stack.len() - n)
                    {
                        return Err(self.err("stack underflow"));
                    }
                    let start = self.t.stack.len() - n;
                    self.tuple_from_stack(start);
                    self.memo_next()?;
                }
                b't' => {
                    let mark = self.mark()?;
                    self.tuple_from_stack(mark);
                    self.memo_next()?;
                }
                b']' => {
                    let seq = self.new_seq(Vec::new());
                    self.push(Node::List(seq));
                }
                b'l' => {
                    let items = self.pop_mark()?;
                    let seq = self.new_seq(items);
                    self.push(Node::List(seq));
                }
                b'}' => {
                    let dict = self.new_dict(Vec::new());
                    self.push(Node::Dict(dict));
                }
                b'd' => {
                    let items = self.pop_mark()?;
                    if items.len() % 2 != 0 {
                        return Err(self.err("DICT with an odd number of items"));
                    }
                    let pairs = items.chunks_exact(2).map(|c| (c[0], c[1])).collect();
                    let dict = self.new_dict(pairs);
                    self.push(Node::Dict(dict));
                }
                0x8f => {
                    let seq = self.new_seq(Vec::new());
                    self.push(Node::Set(seq));
                }
                0x91 => {
                    let items = self.pop_mark()?;
                    let seq = self.new_seq(items);
                    self.push(Node::FrozenSet(seq));
                }
                b'a' => {
                    let v = self.pop()?;
                    let list = self.top()?;
                    let at = self.t.stack.len();
                    self.t.stack.push(v);
                    self.extend_from(list, at)?;
                }
                b'e' | 0x90 => {
                    let (mark, target) = self.pop_mark_target()?;
                    self.extend_from(target, mark)?;
                }
                b's' => {
                    let v = self.pop()?;
                    let k = self.pop()?;
                    let d = self.top()?;
                    let at = self.t.stack.len();
                    self.t.stack.extend([k, v]);
                    self.set_items_from(d, at)?;
                }
                b'u' => {
                    let (mark, d) = self.pop_mark_target()?;
                    if (self.t.stack.len() - mark) % 2 != 0 {
                        return Err(self.err("SETITEMS with an odd number of items"));
                    }
                    self.set_items_from(d, mark)?;
                }
                b'q' => {
                    let i = self.u8()?;
                    self.memo_put(i.into())?;
                }
                b'r' => {
                    let i = u32::from_le_bytes(self.le()?);
                    self.memo_put(i.into())?;
                }
                b'p' => {
                    let l = self.line()?;
                    let i = l
                        .trim()
                        .parse()
                        .map_err(|_| self.err(format!("PUT '{l}' is not an index")))?;
                    self.memo_put(i)?;
                }
                0x94 => {
                    self.memo_put(self.memo_len as u64)?;
                }
                b'h' => {
                    let i = self.u8()?;
                    self.memo_get(i.into())?;
                }
                b'j' => {
                    let i = u32::from_le_bytes(self.le()?);
                    self.memo_get(i.into())?;
                }
                b'g' => {
                    let l = self.line()?;
                    let i = l
                        .trim()
                        .parse()
                        .map_err(|_| self.err(format!("GET '{l}' is not an index")))?;
                    self.memo_get(i)?;
                }
                b'c' => {
                    let module = self.line()?;
                    let name = self.line()?;
                    self.global(module, name)?;
                    self.memo_next()?;
                }
                0x93 => {
                    let name = self.pop()?;
                    let module = self.pop()?;
                    match (self.t.nodes[module as usize], self.t.nodes[name as usize]) {
                        (Node::Str(m), Node::Str(n)) => {
                            let m = self.utf8(self.bytes(m))?.to_string();
                            let n = self.utf8(self.bytes(n))?.to_string();
                            self.global(&m, &n)?;
                            self.memo_next()?;
                        }
                        _ => return Err(self.err("STACK_GLOBAL needs two strings")),
                    }
                }
                // REDUCE f(*args) and NEWOBJ cls.__new__(cls, *args): the same call here.
                b'R' | 0x81 => {
                    let args = self.pop()?;
                    let f = self.pop()?;
                    let args = self.tuple_items(args)?;
                    let out = self.call(f, &args)?;
                    self.push(out);
                    self.memo_next()?;
                }
                0x92 => {
                    let kwargs = self.pop()?;
                    let args = self.pop()?;
                    let cls = self.pop()?;
                    if !matches!(self.t.nodes[kwargs as usize], Node::Dict(d) if self.t.dicts[d as usize].is_empty())
                    {
                        return Err(self.err("NEWOBJ_EX with keyword arguments is not supported"));
                    }
                    let args = self.tuple_items(args)?;
                    let out = self.call(cls, &args)?;
                    self.push(out);
                }
                b'o' => {
                    let items = self.pop_mark()?;
                    let (&cls, args) = items
                        .split_first()
                        .ok_or_else(|| self.err("OBJ without a class"))?;
                    let out = self.call(cls, args)?;
                    self.push(out);
                }
                b'i' => {
                    let module = self.line()?.to_string();
                    let name = self.line()?.to_string();
                    let args = self.pop_mark()?;
                    self.global(&module, &name)?;
                    let cls = self.pop()?;
                    let out = self.call(cls, &args)?;
                    self.push(out);
                }
                b'b' => {
                    let state = self.pop()?;
                    let obj = self.top()?;
                    self.build(obj, state)?;
                }
                b'Q' if self.persistent_ids => {
                    let pid = self.pop()?;
                    self.push(Node::Persistent(pid));
                }
                b'P' | b'Q' => return Err(self.err("persistent ids are not supported")),
                0x82..=0x84 => {
                    return Err(self.err("the copyreg extension registry is not supported"))
                }
                other => {
                    return Err(PickleError::UnknownOpcode {
                        offset: self.op_at,
                        opcode: other,
                    }
                    .into())
                }
            }
        }
    }

    /// Moves `stack[start..]` into the pool as a tuple.
    #[inline]
    fn tuple_from_stack(&mut self, start: usize) {
        let pool_start = self.t.pool.len() as u32;
        self.t.pool.extend_from_slice(&self.t.stack[start..]);
        let len = (self.t.stack.len() - start) as u32;
        self.t.stack.truncate(start);
        self.push(Node::Tuple(pool_start, len));
    }

    /// The items of a tuple, list, set or frozenset.
    fn items(&self, id: Id) -> Option<&[Id]> {
        match self.t.nodes[id as usize] {
            Node::Tuple(start, len) => Some(&self.t.pool[start as usize..(start + len) as usize]),
            Node::List(s) | Node::Set(s) | Node::FrozenSet(s) => Some(&self.t.seqs[s as usize]),
            _ => None,
        }
    }

    #[inline]
    fn tuple_items(&self, id: Id) -> Result<Args, Fail> {
        match &self.t.nodes[id as usize] {
            Node::Tuple(..) => Args::from_slice(self.items(id).expect("a tuple"))
                .ok_or_else(|| self.err("more than 16 call arguments")),
            other => Err(self.err(format!(
                "call arguments must be a tuple, got {}",
                other.kind()
            ))),
        }
    }

    /// Moves `stack[at..]` to the end of list or set `target`.
    fn extend_from(&mut self, target: Id, at: usize) -> Result<(), Fail> {
        match self.t.nodes[target as usize] {
            Node::List(s) | Node::Set(s) => {
                self.t.seqs[s as usize].extend_from_slice(&self.t.stack[at..]);
                self.t.stack.truncate(at);
                Ok(())
            }
            other => Err(self.err(format!("cannot append to a {}", other.kind()))),
        }
    }

    /// Moves the key-value pairs `stack[at..]` into dict `target`.
    fn set_items_from(&mut self, target: Id, at: usize) -> Result<(), Fail> {
        match self.t.nodes[target as usize] {
            Node::Dict(d) => {
                let pairs = self.t.stack[at..].chunks_exact(2).map(|c| (c[0], c[1]));
                self.t.dicts[d as usize].extend(pairs);
                self.t.stack.truncate(at);
                Ok(())
            }
            other => Err(self.err(format!("cannot set items on a {}", other.kind()))),
        }
    }

    fn utf8<'b>(&self, raw: &'b [u8]) -> Result<&'b str, Fail> {
        std::str::from_utf8(raw).map_err(|_| self.err("unicode string is not UTF-8"))
    }

    fn bytes_of(&self, id: Id) -> Option<Buf> {
        match self.t.nodes[id as usize] {
            Node::Bytes(b) | Node::Str2(b) | Node::ByteArray(b) => Some(b),
            _ => None,
        }
    }

    /// The stored bytes of a str (UTF-8, not validated) or of bytes (Python 2 strings): for
    /// comparing with ASCII names.
    fn raw_text(&self, id: Id) -> Option<&[u8]> {
        match self.t.nodes[id as usize] {
            Node::Str(b) | Node::Bytes(b) | Node::Str2(b) => Some(self.bytes(b)),
            _ => None,
        }
    }

    /// Text of a str (borrowed) or of latin-1 bytes (Python 2 strings).
    fn text_of(&self, id: Id) -> Option<Cow<'_, str>> {
        match self.t.nodes[id as usize] {
            Node::Str(s) => std::str::from_utf8(self.bytes(s)).ok().map(Cow::Borrowed),
            Node::Bytes(b) | Node::Str2(b) => Some(Cow::Owned(
                self.bytes(b).iter().map(|&c| c as char).collect(),
            )),
            _ => None,
        }
    }

    fn dtype_of(&self, id: Id) -> Option<Dtype> {
        match self.t.nodes[id as usize] {
            Node::Dtype(d) => Some(self.t.dtypes[d as usize]),
            _ => None,
        }
    }

    fn int_of(&self, id: Id) -> Option<i64> {
        match self.t.nodes[id as usize] {
            Node::Int(i) => Some(i),
            Node::Bool(b) => Some(i64::from(b)),
            _ => None,
        }
    }

    /// Takes `n` items from the [`copies`](Vm::copies) budget.
    fn copy_items(&self, n: usize) -> Result<(), Fail> {
        let left = self.copies.get();
        if n > left {
            return Err(self.err(format!(
                "the pickle copies more items than {EXPANSION_FACTOR}× its size allows (a shared sequence copied over and over)"
            )));
        }
        self.copies.set(left - n);
        Ok(())
    }

    fn shape_of(&self, id: Id) -> Result<Vec<usize>, Fail> {
        let single = [id];
        let items: &[Id] = match &self.t.nodes[id as usize] {
            Node::Tuple(..) | Node::List(_) => self.items(id).expect("a sequence"),
            Node::Int(_) => &single,
            other => {
                return Err(self.err(format!("array shape must be a tuple, got {}", other.kind())))
            }
        };
        self.copy_items(items.len())?;
        items
            .iter()
            .map(|&d| match self.int_of(d) {
                Some(v) if v >= 0 => Ok(v as usize),
                _ => Err(self.err("array shape must hold non-negative ints")),
            })
            .collect()
    }

    fn array(
        &mut self,
        dtype: Dtype,
        shape: Vec<usize>,
        fortran: bool,
        data: Buf,
    ) -> Result<Node, Fail> {
        let expected = shape.iter().try_fold(dtype.size, |a, &d| a.checked_mul(d));
        if expected != Some(data.len as usize) {
            return Err(self.err(format!(
                "array of shape {shape:?} and dtype {dtype} needs {} bytes, the data has {}",
                expected.map_or("too many".to_string(), |e| e.to_string()),
                data.len
            )));
        }
        self.t.arrays.push(ArrayParts {
            dtype,
            shape,
            fortran,
            data,
        });
        Ok(Node::Array((self.t.arrays.len() - 1) as u32))
    }

    /// Interprets a call of an allow-listed global (never calls anything).
    ///
    /// Over 100 lines: one arm per allow-listed callable, each checking its arguments.
    fn call(&mut self, f: Id, args: &[Id]) -> Result<Node, Fail> {
        let Node::Global(callable) = self.t.nodes[f as usize] else {
            return Err(self.err(format!("cannot call a {}", self.t.nodes[f as usize].kind())));
        };
        if let Callable::Recorded(_) = callable {
            let mut items = Vec::with_capacity(args.len() + 1);
            items.push(f);
            items.extend_from_slice(args);
            self.copy_items(args.len())?;
            return Ok(Node::Call(self.new_seq(items)));
        }
        let name = callable.name();
        let bad = |vm: &Self, what: &str| vm.err(format!("{name}: {what}"));
        let arg = |i: usize| args.get(i).copied();
        Ok(match callable {
            Callable::Reconstruct => match arg(0).map(|c| self.t.nodes[c as usize]) {
                Some(Node::Global(Callable::NdArrayClass)) => Node::PendingArray,
                _ => return Err(bad(self, "only numpy.ndarray can be reconstructed")),
            },
            // copyreg._reconstructor(cls, base, state) = base.__new__(cls, state).
            Callable::CopyregReconstructor => match arg(0).map(|c| self.t.nodes[c as usize]) {
                Some(Node::Global(Callable::NdArrayClass)) => Node::PendingArray,
                Some(Node::Global(
                    Callable::Set | Callable::FrozenSet | Callable::ByteArray | Callable::Bytes,
                )) => {
                    let cls = arg(0).expect("matched");
                    let state: Vec<Id> = arg(2)
                        .filter(|&s| !matches!(self.t.nodes[s as usize], Node::None))
                        .into_iter()
                        .collect();
                    return self.call(cls, &state);
                }
                _ => {
                    return Err(bad(
                        self,
                        "only numpy.ndarray and builtin sets and bytes can be reconstructed",
                    ))
                }
            },
            Callable::DtypeClass => {
                let code = arg(0)
                    .and_then(|a| self.text_of(a))
                    .ok_or_else(|| bad(self, "expected a type code"))?;
                let dtype = Dtype::parse(&code).ok_or_else(|| {
                    bad(
                        self,
                        &format!("unsupported dtype '{code}' (plain numeric dtypes only)"),
                    )
                })?;
                self.t.dtypes.push(dtype);
                Node::Dtype((self.t.dtypes.len() - 1) as u32)
            }
            Callable::Scalar => {
                let dtype = arg(0)
                    .and_then(|a| self.dtype_of(a))
                    .ok_or_else(|| bad(self, "expected a dtype"))?;
                let data = arg(1)
                    .and_then(|a| self.bytes_of(a))
                    .ok_or_else(|| bad(self, "expected the scalar's bytes"))?;
                if data.len as usize != dtype.size {
                    return Err(bad(
                        self,
                        &format!(
                            "a {dtype} scalar needs {} bytes, got {}",
                            dtype.size, data.len
                        ),
                    ));
                }
                self.t.scalars.push((dtype, data));
                Node::Scalar((self.t.scalars.len() - 1) as u32)
            }
            Callable::FromBuffer => {
                let data = arg(0)
                    .and_then(|a| self.bytes_of(a))
                    .ok_or_else(|| bad(self, "expected a buffer"))?;
                let dtype = arg(1)
                    .and_then(|a| self.dtype_of(a))
                    .ok_or_else(|| bad(self, "expected a dtype"))?;
                let shape = self.shape_of(arg(2).ok_or_else(|| bad(self, "expected a shape"))?)?;
                let order = arg(3)
                    .and_then(|a| self.raw_text(a))
                    .is_some_and(|o| o == b"F");
                self.array(dtype, shape, order, data)?
            }
            Callable::CodecsEncode => {
                // ASCII names: the raw bytes of a str (or Python 2 str) compare as text.
                let enc = arg(1).and_then(|a| self.raw_text(a)).unwrap_or_default();
                if !matches!(enc, b"latin1" | b"latin-1" | b"iso-8859-1") {
                    let enc = String::from_utf8_lossy(enc);
                    return Err(bad(self, &format!("only latin1 is supported, got '{enc}'")));
                }
                let bytes = match arg(0).map(|a| self.t.nodes[a as usize]) {
                    Some(Node::Str(raw)) => self.latin1(raw),
                    Some(Node::Bytes(b) | Node::Str2(b)) => Some(b),
                    _ => return Err(bad(self, "expected text")),
                };
                let bytes = bytes
                    .ok_or_else(|| bad(self, "text is not UTF-8 or has a code point above 0xFF"))?;
                Node::Bytes(bytes)
            }
            Callable::Set | Callable::FrozenSet => {
                let items = match arg(0).map(|a| self.t.nodes[a as usize]) {
                    None => Vec::new(),
                    Some(Node::List(_) | Node::Tuple(..) | Node::Set(_) | Node::FrozenSet(_)) => {
                        let items = self.items(arg(0).expect("matched")).expect("a sequence");
                        self.copy_items(items.len())?;
                        let items = items.to_vec();
                        for &i in &items {
                            self.share(i);
                        }
                        items
                    }
                    Some(other) => {
                        return Err(bad(
                            self,
                            &format!("cannot make a set of a {}", other.kind()),
                        ))
                    }
                };
                let seq = self.new_seq(items);
                if callable == Callable::Set {
                    Node::Set(seq)
                } else {
                    Node::FrozenSet(seq)
                }
            }
            Callable::ByteArray | Callable::Bytes => {
                let data = match arg(0) {
                    None => Buf::EMPTY,
                    Some(a) => match self.t.nodes[a as usize] {
                        Node::Bytes(b) | Node::Str2(b) | Node::ByteArray(b) => b,
                        Node::Str(raw) => self.latin1(raw).ok_or_else(|| {
                            bad(self, "text is not UTF-8 or has a code point above 0xFF")
                        })?,
                        Node::List(_) | Node::Tuple(..) => {
                            let bytes = self
                                .items(a)
                                .expect("a sequence")
                                .iter()
                                .map(|&i| {
                                    self.int_of(i)
                                        .and_then(|x| u8::try_from(x).ok())
                                        .ok_or_else(|| bad(self, "byte values must be 0..=255"))
                                })
                                .collect::<Result<Vec<u8>, _>>()?;
                            self.store(&bytes)?
                        }
                        other => {
                            return Err(bad(
                                self,
                                &format!("cannot make bytes of a {}", other.kind()),
                            ))
                        }
                    },
                };
                if callable == Callable::ByteArray {
                    Node::ByteArray(data)
                } else {
                    Node::Bytes(data)
                }
            }
            // OrderedDict() or OrderedDict(pairs), the pairs as 2-item tuples or lists.
            Callable::OrderedDict => {
                let pairs = match arg(0) {
                    None => Vec::new(),
                    Some(items) => {
                        let items = self
                            .items(items)
                            .ok_or_else(|| bad(self, "expected a sequence of pairs"))?
                            .to_vec();
                        self.copy_items(items.len())?;
                        let mut pairs = Vec::with_capacity(items.len());
                        for item in items {
                            match self.items(item) {
                                Some(&[k, v]) => pairs.push((k, v)),
                                _ => return Err(bad(self, "expected (key, value) pairs")),
                            }
                        }
                        pairs
                    }
                };
                Node::Dict(self.new_dict(pairs))
            }
            Callable::Recorded(_) => unreachable!("handled above"),
            Callable::NdArrayClass | Callable::Object => return Err(bad(self, "cannot be called")),
        })
    }

    fn build(&mut self, obj: Id, state: Id) -> Result<(), Fail> {
        // A dict subclass's attributes (an OrderedDict state_dict's `_metadata` of module
        // versions): a dict has none, so they are not kept.
        if let (Node::Dict(_), Node::Dict(_)) =
            (self.t.nodes[obj as usize], self.t.nodes[state as usize])
        {
            return Ok(());
        }
        let st = match &self.t.nodes[state as usize] {
            Node::Tuple(..) => self.tuple_items(state)?,
            other => {
                return Err(self.err(format!("BUILD state must be a tuple, got {}", other.kind())))
            }
        };
        match self.t.nodes[obj as usize] {
            Node::PendingArray => {
                // (version, shape, dtype, is_fortran, data) or, from older numpy, without version.
                let st = if st.len() == 5 { &st[1..] } else { &st[..] };
                let [shape, dtype, fortran, data] = *st else {
                    return Err(self.err(format!(
                        "ndarray state needs 4 or 5 items, got {}",
                        st.len()
                    )));
                };
                let shape = self.shape_of(shape)?;
                let dtype = self
                    .dtype_of(dtype)
                    .ok_or_else(|| self.err("ndarray state: expected a dtype"))?;
                let fortran = self
                    .int_of(fortran)
                    .ok_or_else(|| self.err("ndarray state: expected a bool"))?
                    != 0;
                let data = match self.t.nodes[data as usize] {
                    Node::Bytes(b) | Node::Str2(b) | Node::ByteArray(b) => b,
                    Node::Str(raw) => self
                        .latin1(raw)
                        .ok_or_else(|| self.err("ndarray state: text data is not latin-1"))?,
                    other => {
                        return Err(self.err(format!(
                        "ndarray state: expected raw bytes, got {} (object arrays are not supported)",
                        other.kind()
                    )))
                    }
                };
                self.t.nodes[obj as usize] = self.array(dtype, shape, fortran, data)?;
            }
            Node::Dtype(d) => {
                let endian = st
                    .get(1)
                    .and_then(|&e| self.raw_text(e))
                    .ok_or_else(|| self.err("dtype state: expected a byte order"))?;
                let structured = st
                    .iter()
                    .skip(2)
                    .take(3)
                    .any(|&x| !matches!(self.t.nodes[x as usize], Node::None));
                if structured {
                    return Err(self.err("structured dtypes are not supported"));
                }
                let big = endian == b">";
                let dtype = &mut self.t.dtypes[d as usize];
                dtype.big_endian = big && dtype.size > 1;
            }
            other => return Err(self.err(format!("cannot BUILD a {}", other.kind()))),
        }
        Ok(())
    }

    /// Takes one value and `bytes` bytes from the budget.
    fn spend(&self, bytes: usize) -> Result<(), Fail> {
        let (values, left) = self.budget.get();
        if values == 0 || left < bytes {
            return Err(self.err("the result would expand far beyond the file (shared references copied over and over)"));
        }
        self.budget.set((values - 1, left - bytes));
        Ok(())
    }

    /// The result value of node `id`. `unique`: every container on the way here was referenced
    /// once, so a container that is not [`shared`](Vm::shared) is reached only this once and
    /// its items and shape are moved out of the side tables instead of copied.
    ///
    /// Over 100 lines: one arm per node kind.
    fn convert(&mut self, id: Id, depth: usize, unique: bool) -> Result<Value, Fail> {
        if depth > MAX_DEPTH {
            return Err(PickleError::TooDeep { max: MAX_DEPTH }.into());
        }
        let node = self.t.nodes[id as usize];
        let bytes = match node {
            Node::Str(b)
            | Node::Bytes(b)
            | Node::Str2(b)
            | Node::ByteArray(b)
            | Node::BigInt(b) => b.len,
            Node::Scalar(s) => self.t.scalars[s as usize].1.len,
            Node::Array(a) => self.t.arrays[a as usize].data.len,
            _ => 0,
        };
        self.spend(bytes as usize)?;
        let unique = unique && !self.t.shared.get(id as usize).copied().unwrap_or(false);
        let seq = |vm: &mut Self, s: u32| {
            if unique {
                std::mem::take(&mut vm.t.seqs[s as usize])
            } else {
                vm.t.seqs[s as usize].clone()
            }
        };
        let items = |vm: &mut Self, ids: &[Id]| {
            ids.iter()
                .map(|&i| vm.convert(i, depth + 1, unique))
                .collect::<Result<Vec<_>, _>>()
        };
        Ok(match node {
            Node::None => Value::None,
            Node::Bool(b) => Value::Bool(b),
            Node::Int(i) => Value::Int(i),
            Node::BigInt(b) => Value::BigInt(self.bytes(b).to_vec()),
            Node::Float(f) => Value::Float(f),
            Node::Str(s) => Value::Str(self.utf8(self.bytes(s))?.to_string()),
            Node::Bytes(b) => Value::Bytes(self.bytes(b).to_vec()),
            Node::Str2(b) => Value::Py2Str(self.bytes(b).to_vec()),
            Node::ByteArray(b) => Value::ByteArray(self.bytes(b).to_vec()),
            Node::List(s) => {
                let ids = seq(self, s);
                Value::List(items(self, &ids)?)
            }
            Node::Set(s) => {
                let ids = seq(self, s);
                Value::Set(items(self, &ids)?)
            }
            Node::FrozenSet(s) => {
                let ids = seq(self, s);
                Value::FrozenSet(items(self, &ids)?)
            }
            Node::Tuple(start, len) => {
                let mut out = Vec::with_capacity(len as usize);
                for k in start..start + len {
                    let item = self.t.pool[k as usize];
                    out.push(self.convert(item, depth + 1, unique)?);
                }
                Value::Tuple(out)
            }
            Node::Dict(d) => {
                let pairs = if unique {
                    std::mem::take(&mut self.t.dicts[d as usize])
                } else {
                    self.t.dicts[d as usize].clone()
                };
                let mut out = DictBuilder::with_capacity(pairs.len());
                for (k, v) in pairs {
                    let k = self.convert(k, depth + 1, unique)?;
                    let v = self.convert(v, depth + 1, unique)?;
                    out.insert(k, v);
                }
                Value::Dict(out.finish())
            }
            Node::Array(a) => {
                let parts = &mut self.t.arrays[a as usize];
                let shape = if unique {
                    std::mem::take(&mut parts.shape)
                } else {
                    parts.shape.clone()
                };
                let (dtype, fortran, data) = (parts.dtype, parts.fortran, parts.data);
                Value::Array(NdArray {
                    dtype,
                    shape,
                    fortran,
                    data: self.bytes(data).to_vec(),
                })
            }
            Node::Scalar(s) => {
                let (dtype, data) = self.t.scalars[s as usize];
                Value::Scalar(dtype, self.bytes(data).to_vec())
            }
            Node::Global(Callable::Recorded(i)) => Value::Global(self.recorded[i as usize].into()),
            Node::Call(s) => {
                let ids = seq(self, s);
                let Some((&f, args)) = ids.split_first() else {
                    return Err(self.err("empty recorded call"));
                };
                let Node::Global(Callable::Recorded(i)) = self.t.nodes[f as usize] else {
                    return Err(self.err("recorded call of something else"));
                };
                Value::Call {
                    name: self.recorded[i as usize].into(),
                    args: items(self, args)?,
                }
            }
            Node::Persistent(pid) => {
                Value::PersistentId(Box::new(self.convert(pid, depth + 1, unique)?))
            }
            other => {
                return Err(self.err(format!(
                    "unsupported object in the result: {}",
                    other.kind()
                )))
            }
        })
    }
}

/// Whether `full` is `module.name`.
fn is_global(full: &str, module: &str, name: &str) -> bool {
    full.len() == module.len() + 1 + name.len()
        && full.starts_with(module)
        && full.ends_with(name)
        && full.as_bytes()[module.len()] == b'.'
}

/// LONG1/LONG4 payload (little-endian two's complement), if it fits in an i64.
fn long_node(bytes: &[u8]) -> Option<Node> {
    (bytes.len() <= 8).then(|| {
        let negative = bytes.last().is_some_and(|b| b & 0x80 != 0);
        let mut buf = [if negative { 0xff } else { 0 }; 8];
        buf[..bytes.len()].copy_from_slice(bytes);
        Node::Int(i64::from_le_bytes(buf))
    })
}

/// A protocol-0 `STRING` argument: a Python repr in single or double quotes.
fn unquote(l: &str) -> Option<Vec<u8>> {
    let q = l.chars().next()?;
    if !(q == '\'' || q == '"') || l.len() < 2 || !l.ends_with(q) {
        return None;
    }
    let body = &l.as_bytes()[1..l.len() - 1];
    let mut out = Vec::with_capacity(body.len());
    let mut i = 0;
    while i < body.len() {
        if body[i] == b'\\' && i + 1 < body.len() {
            i += 1;
            match body[i] {
                b'n' => out.push(b'\n'),
                b't' => out.push(b'\t'),
                b'r' => out.push(b'\r'),
                b'x' if i + 2 < body.len() + 1 => {
                    let hex = std::str::from_utf8(body.get(i + 1..i + 3)?).ok()?;
                    out.push(u8::from_str_radix(hex, 16).ok()?);
                    i += 2;
                }
                c => out.push(c),
            }
        } else {
            out.push(body[i]);
        }
        i += 1;
    }
    Some(out)
}

/// A protocol-0 `UNICODE` argument (raw-unicode-escape).
fn raw_unicode_escape(l: &str) -> Option<String> {
    let mut out = String::with_capacity(l.len());
    let mut chars = l.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\\' && matches!(chars.peek(), Some('u' | 'U')) {
            let n = if chars.next()? == 'u' { 4 } else { 8 };
            let hex: String = chars.by_ref().take(n).collect();
            out.push(char::from_u32(u32::from_str_radix(&hex, 16).ok()?)?);
        } else {
            out.push(c);
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copying_a_memoised_list_again_and_again_is_bounded() {
        // [0, 1, …, 999] memoised, then set(that list) over and over: each call is 7 bytes of
        // file and copies 1,000 items.
        let mut p = vec![0x80, 2, b'('];
        for i in 0..1000u32 {
            p.extend([b'K', (i % 256) as u8]);
        }
        p.extend([b'l', b'q', 0]);
        p.extend(b"cbuiltins\nset\nq\x010");
        let calls = 2000;
        for _ in 0..calls {
            p.extend([b'h', 1, b'h', 0, 0x85, b'R', b'0']);
        }
        p.push(b'.');
        let err = load(&p).unwrap_err().to_string();
        assert!(err.contains("copies more items"), "{err}");
        // A few copies are fine.
        let few: Vec<u8> = p[..p.len() - 1 - 7 * (calls - 3)]
            .iter()
            .copied()
            .chain([b'.'])
            .collect();
        assert!(load(&few).is_ok());
    }

    #[test]
    fn python2_strings_are_told_from_python3_bytes() {
        // [SHORT_BINSTRING 'ab', SHORT_BINBYTES b'cd', STRING 'ef', BINSTRING 'g']
        let p = b"\x80\x03](U\x02abC\x02cdS'ef'\nT\x01\x00\x00\x00ge.";
        let v = load(p).unwrap();
        assert_eq!(
            v,
            Value::List(vec![
                Value::Py2Str(b"ab".to_vec()),
                Value::Bytes(b"cd".to_vec()),
                Value::Py2Str(b"ef".to_vec()),
                Value::Py2Str(b"g".to_vec()),
            ])
        );
        let Value::List(items) = &v else { panic!() };
        assert_eq!(items[0].as_text().as_deref(), Some("ab"));
        assert_eq!(items[0].type_name(), "str (Python 2)");
    }

    #[test]
    fn nodes_stay_small() {
        // Nodes are copied on every push and own nothing: two words, and `Copy`.
        fn copy<T: Copy>() {}
        copy::<Node>();
        assert!(
            std::mem::size_of::<Node>() <= 16,
            "Node is {} bytes",
            std::mem::size_of::<Node>()
        );
    }
}
