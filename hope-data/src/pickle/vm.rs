//! The pickle virtual machine: protocols 0–5, an allow-list of globals, nothing executed.
//!
//! Objects live in an arena and refer to each other by index, so the memo shares them the way
//! Python does (BUILD and APPEND on a memoised object are seen through every reference) and no
//! input can make the decoder recurse or drop deeply. Every length read from the file is checked
//! against the bytes that remain before anything is allocated.

use std::borrow::Cow;

use super::value::{Dtype, NdArray, Value};
use super::PickleError;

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
        _ => return None,
    })
}

#[derive(Debug, Clone)]
enum Node<'a> {
    None,
    Bool(bool),
    Int(i64),
    BigInt(Vec<u8>),
    Float(f64),
    /// UTF-8 text as stored (validated when read as text).
    Str(Cow<'a, [u8]>),
    Bytes(Cow<'a, [u8]>),
    ByteArray(Vec<u8>),
    List(Vec<Id>),
    /// `(start, len)` in the VM's tuple pool (tuples are immutable).
    Tuple(u32, u32),
    Dict(Vec<(Id, Id)>),
    Set(Vec<Id>),
    FrozenSet(Vec<Id>),
    Global(Callable),
    Dtype(Dtype),
    /// `_reconstruct(ndarray, …)` before its BUILD.
    PendingArray,
    Array(Box<NdArray>),
    Scalar(Box<(Dtype, Vec<u8>)>),
}

impl Node<'_> {
    fn kind(&self) -> &'static str {
        match self {
            Node::None => "None",
            Node::Bool(_) => "bool",
            Node::Int(_) | Node::BigInt(_) => "int",
            Node::Float(_) => "float",
            Node::Str(_) => "str",
            Node::Bytes(_) => "bytes",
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
        }
    }
}

struct Vm<'a> {
    data: &'a [u8],
    pos: usize,
    /// Offset of the opcode being executed (for errors).
    op_at: usize,
    nodes: Vec<Node<'a>>,
    /// `shared[id]`: the node may be referenced more than once (it was fetched from the memo,
    /// duplicated, or its items were copied). Nodes referenced once are moved, not copied.
    shared: Vec<bool>,
    /// Items of all tuples.
    pool: Vec<Id>,

    stack: Vec<Id>,
    marks: Vec<usize>,
    /// Memo slots (indices are bounded by the file length).
    memo: Vec<Option<Id>>,
    /// Filled memo slots (MEMOIZE stores at this index).
    memo_len: usize,
    proto: u8,
    /// Values and bytes the result may still hold: shared references are copied into the
    /// owned result, so a small file could otherwise expand exponentially.
    budget: std::cell::Cell<(usize, usize)>,
}

/// The result may hold at most this many values per opcode-made object, plus a constant …
pub const EXPANSION_FACTOR: usize = 8;
/// … and this many bytes of strings and array data per input byte, plus a constant.
const BYTES_FACTOR: usize = 8;

/// Decodes a pickle.
pub fn load(data: &[u8]) -> Result<Value, PickleError> {
    load_boxed(data).map_err(|e| *e)
}

fn load_boxed(data: &[u8]) -> Result<Value, Fail> {
    let mut vm = Vm {
        data,
        pos: 0,
        op_at: 0,
        nodes: Vec::with_capacity(data.len() / 4),
        shared: Vec::with_capacity(data.len() / 4),
        pool: Vec::with_capacity(data.len() / 8),

        stack: Vec::with_capacity(64),
        marks: Vec::new(),
        memo: Vec::new(),
        memo_len: 0,
        proto: 0,
        budget: std::cell::Cell::new((0, 0)),
    };
    let top = vm.run()?;
    vm.budget.set((
        EXPANSION_FACTOR * vm.nodes.len() + 1024,
        BYTES_FACTOR * data.len() + (1 << 20),
    ));
    vm.convert(top, 0, true)
}

impl<'a> Vm<'a> {
    #[cold]
    fn err(&self, message: impl Into<String>) -> Fail {
        Box::new(PickleError::Invalid {
            offset: self.op_at,
            message: message.into(),
        })
    }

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

    fn u8(&mut self) -> Result<u8, Fail> {
        Ok(self.take(1)?[0])
    }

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

    fn push(&mut self, node: Node<'a>) -> Id {
        let id = self.nodes.len() as Id;
        self.nodes.push(node);
        self.shared.push(false);
        self.stack.push(id);
        id
    }

    fn pop(&mut self) -> Result<Id, Fail> {
        if self.marks.last().is_some_and(|&m| m >= self.stack.len()) {
            return Err(self.err("stack underflow: only a mark above"));
        }
        self.stack.pop().ok_or_else(|| self.err("stack underflow"))
    }

    fn top(&self) -> Result<Id, Fail> {
        self.stack
            .last()
            .copied()
            .ok_or_else(|| self.err("stack underflow"))
    }

    fn pop_mark(&mut self) -> Result<Vec<Id>, Fail> {
        let mark = self
            .marks
            .pop()
            .ok_or_else(|| self.err("no mark on the stack"))?;
        Ok(self.stack.split_off(mark))
    }

    fn memo_get(&mut self, index: u64) -> Result<(), Fail> {
        let id = self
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
        self.shared[id as usize] = true;
        self.stack.push(id);
        Ok(())
    }

    fn memo_put(&mut self, index: u64) -> Result<(), Fail> {
        // Writers number memo entries from 0; an index beyond the file's length cannot come from
        // one (CPython's C unpickler would try to allocate a memo that large).
        if index >= self.data.len() as u64 {
            return Err(self.err(format!(
                "memo index {index} is beyond the file's {} bytes",
                self.data.len()
            )));
        }
        let id = self.top()?;
        let i = index as usize;
        if i >= self.memo.len() {
            self.memo.resize(i + 1, None);
        }
        if self.memo[i].replace(id).is_none() {
            self.memo_len += 1;
        }
        Ok(())
    }

    fn global(&mut self, module: &str, name: &str) -> Result<(), Fail> {
        match resolve(module, name) {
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
                b'(' => self.marks.push(self.stack.len()),
                b'0' => {
                    if self.marks.last() == Some(&self.stack.len()) {
                        self.marks.pop();
                    } else {
                        self.pop()?;
                    }
                }
                b'1' => {
                    self.pop_mark()?;
                }
                b'2' => {
                    let t = self.top()?;
                    self.shared[t as usize] = true;
                    self.stack.push(t);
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
                    let bytes = self.take(n)?;
                    self.push(long_node(bytes));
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
                    self.push(Node::Bytes(Cow::Owned(bytes)));
                }
                b'V' => {
                    let l = self.line()?;
                    let s = raw_unicode_escape(l).ok_or_else(|| self.err("bad UNICODE escape"))?;
                    self.push(Node::Str(Cow::Owned(s.into_bytes())));
                }
                b'T' | b'U' => {
                    let n = if op == b'U' {
                        u64::from(self.u8()?)
                    } else {
                        u64::from(u32::from_le_bytes(self.le()?))
                    };
                    let b = self.take(n)?;
                    self.push(Node::Bytes(Cow::Borrowed(b)));
                }
                b'B' | b'C' | 0x8e | 0x96 => {
                    let n = match op {
                        b'C' => u64::from(self.u8()?),
                        b'B' => u64::from(u32::from_le_bytes(self.le()?)),
                        _ => u64::from_le_bytes(self.le()?),
                    };
                    let b = self.take(n)?;
                    self.push(if op == 0x96 {
                        Node::ByteArray(b.to_vec())
                    } else {
                        Node::Bytes(Cow::Borrowed(b))
                    });
                }
                b'X' | 0x8c | 0x8d => {
                    let n = match op {
                        0x8c => u64::from(self.u8()?),
                        b'X' => u64::from(u32::from_le_bytes(self.le()?)),
                        _ => u64::from_le_bytes(self.le()?),
                    };
                    // Validated when read as text (array data only goes through _codecs.encode).
                    let b = self.take(n)?;
                    self.push(Node::Str(Cow::Borrowed(b)));
                }
                0x98 => {} // READONLY_BUFFER: in-band buffers are plain bytes already.
                0x97 => return Err(self.err("out-of-band buffers (NEXT_BUFFER) are not supported")),
                b')' => {
                    self.push(Node::Tuple(self.pool.len() as u32, 0));
                }
                0x85..=0x87 => {
                    let n = (op - 0x84) as usize;
                    if self.stack.len() < n
                        || self.marks.last().is_some_and(|&m| m > self.stack.len() - n)
                    {
                        return Err(self.err("stack underflow"));
                    }
                    let start = self.stack.len() - n;
                    self.tuple_from_stack(start);
                }
                b't' => {
                    let mark = self
                        .marks
                        .pop()
                        .ok_or_else(|| self.err("no mark on the stack"))?;
                    self.tuple_from_stack(mark);
                }
                b']' => {
                    self.push(Node::List(Vec::new()));
                }
                b'l' => {
                    let items = self.pop_mark()?;
                    self.push(Node::List(items));
                }
                b'}' => {
                    self.push(Node::Dict(Vec::new()));
                }
                b'd' => {
                    let items = self.pop_mark()?;
                    if items.len() % 2 != 0 {
                        return Err(self.err("DICT with an odd number of items"));
                    }
                    let pairs = items.chunks_exact(2).map(|c| (c[0], c[1])).collect();
                    self.push(Node::Dict(pairs));
                }
                0x8f => {
                    self.push(Node::Set(Vec::new()));
                }
                0x91 => {
                    let items = self.pop_mark()?;
                    self.push(Node::FrozenSet(items));
                }
                b'a' => {
                    let v = self.pop()?;
                    let list = self.top()?;
                    self.extend(list, vec![v])?;
                }
                b'e' | 0x90 => {
                    let items = self.pop_mark()?;
                    let target = self.top()?;
                    self.extend(target, items)?;
                }
                b's' => {
                    let v = self.pop()?;
                    let k = self.pop()?;
                    let d = self.top()?;
                    self.set_items(d, vec![k, v])?;
                }
                b'u' => {
                    let items = self.pop_mark()?;
                    if items.len() % 2 != 0 {
                        return Err(self.err("SETITEMS with an odd number of items"));
                    }
                    let d = self.top()?;
                    self.set_items(d, items)?;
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
                }
                0x93 => {
                    let name = self.pop()?;
                    let module = self.pop()?;
                    match (&self.nodes[module as usize], &self.nodes[name as usize]) {
                        (Node::Str(m), Node::Str(n)) => {
                            let (m, n) = (m.clone(), n.clone());
                            let (m, n) = (self.utf8(&m)?.to_string(), self.utf8(&n)?.to_string());
                            self.global(&m, &n)?;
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
                }
                0x92 => {
                    let kwargs = self.pop()?;
                    let args = self.pop()?;
                    let cls = self.pop()?;
                    if !matches!(&self.nodes[kwargs as usize], Node::Dict(d) if d.is_empty()) {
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
    fn tuple_from_stack(&mut self, start: usize) {
        let pool_start = self.pool.len() as u32;
        self.pool.extend_from_slice(&self.stack[start..]);
        let len = (self.stack.len() - start) as u32;
        self.stack.truncate(start);
        self.push(Node::Tuple(pool_start, len));
    }

    /// The items of a tuple, list, set or frozenset.
    fn items(&self, id: Id) -> Option<&[Id]> {
        match &self.nodes[id as usize] {
            Node::Tuple(start, len) => Some(&self.pool[*start as usize..(*start + *len) as usize]),
            Node::List(v) | Node::Set(v) | Node::FrozenSet(v) => Some(v),
            _ => None,
        }
    }

    fn tuple_items(&self, id: Id) -> Result<Args, Fail> {
        match &self.nodes[id as usize] {
            Node::Tuple(..) => Args::from_slice(self.items(id).expect("a tuple"))
                .ok_or_else(|| self.err("more than 16 call arguments")),
            other => Err(self.err(format!(
                "call arguments must be a tuple, got {}",
                other.kind()
            ))),
        }
    }

    fn extend(&mut self, target: Id, items: Vec<Id>) -> Result<(), Fail> {
        match &mut self.nodes[target as usize] {
            Node::List(v) | Node::Set(v) => {
                v.extend(items);
                Ok(())
            }
            other => {
                let kind = other.kind();
                Err(self.err(format!("cannot append to a {kind}")))
            }
        }
    }

    fn set_items(&mut self, target: Id, items: Vec<Id>) -> Result<(), Fail> {
        match &mut self.nodes[target as usize] {
            Node::Dict(d) => {
                d.extend(items.chunks_exact(2).map(|c| (c[0], c[1])));
                Ok(())
            }
            other => {
                let kind = other.kind();
                Err(self.err(format!("cannot set items on a {kind}")))
            }
        }
    }

    fn utf8<'b>(&self, raw: &'b [u8]) -> Result<&'b str, Fail> {
        std::str::from_utf8(raw).map_err(|_| self.err("unicode string is not UTF-8"))
    }

    fn bytes_of(&self, id: Id) -> Option<Cow<'a, [u8]>> {
        match &self.nodes[id as usize] {
            Node::Bytes(b) => Some(b.clone()),
            Node::ByteArray(b) => Some(Cow::Owned(b.clone())),
            _ => None,
        }
    }

    /// Text of a str (borrowed) or of latin-1 bytes (Python 2 strings).
    fn text_of(&self, id: Id) -> Option<Cow<'_, str>> {
        match &self.nodes[id as usize] {
            Node::Str(s) => std::str::from_utf8(s).ok().map(Cow::Borrowed),
            Node::Bytes(b) => Some(Cow::Owned(b.iter().map(|&c| c as char).collect())),
            _ => None,
        }
    }

    fn int_of(&self, id: Id) -> Option<i64> {
        match &self.nodes[id as usize] {
            Node::Int(i) => Some(*i),
            Node::Bool(b) => Some(i64::from(*b)),
            _ => None,
        }
    }

    fn shape_of(&self, id: Id) -> Result<Vec<usize>, Fail> {
        let single = [id];
        let items: &[Id] = match &self.nodes[id as usize] {
            Node::Tuple(..) | Node::List(_) => self.items(id).expect("a sequence"),
            Node::Int(_) => &single,
            other => {
                return Err(self.err(format!("array shape must be a tuple, got {}", other.kind())))
            }
        };
        items
            .iter()
            .map(|&d| match self.int_of(d) {
                Some(v) if v >= 0 => Ok(v as usize),
                _ => Err(self.err("array shape must hold non-negative ints")),
            })
            .collect()
    }

    fn array(
        &self,
        dtype: Dtype,
        shape: Vec<usize>,
        fortran: bool,
        data: Vec<u8>,
    ) -> Result<Node<'a>, Fail> {
        let expected = shape.iter().try_fold(dtype.size, |a, &d| a.checked_mul(d));
        if expected != Some(data.len()) {
            return Err(self.err(format!(
                "array of shape {shape:?} and dtype {dtype} needs {} bytes, the data has {}",
                expected.map_or("too many".to_string(), |e| e.to_string()),
                data.len()
            )));
        }
        Ok(Node::Array(Box::new(NdArray {
            dtype,
            shape,
            fortran,
            data,
        })))
    }

    fn call(&mut self, f: Id, args: &[Id]) -> Result<Node<'a>, Fail> {
        let Node::Global(callable) = self.nodes[f as usize] else {
            return Err(self.err(format!("cannot call a {}", self.nodes[f as usize].kind())));
        };
        let name = callable.name();
        let bad = |vm: &Self, what: &str| vm.err(format!("{name}: {what}"));
        let arg = |i: usize| args.get(i).copied();
        Ok(match callable {
            Callable::Reconstruct => match arg(0).map(|c| &self.nodes[c as usize]) {
                Some(Node::Global(Callable::NdArrayClass)) => Node::PendingArray,
                _ => return Err(bad(self, "only numpy.ndarray can be reconstructed")),
            },
            // copyreg._reconstructor(cls, base, state) = base.__new__(cls, state).
            Callable::CopyregReconstructor => {
                match arg(0).map(|c| self.nodes[c as usize].clone()) {
                    Some(Node::Global(Callable::NdArrayClass)) => Node::PendingArray,
                    Some(Node::Global(
                        Callable::Set | Callable::FrozenSet | Callable::ByteArray | Callable::Bytes,
                    )) => {
                        let cls = arg(0).expect("matched");
                        let state: Vec<Id> = arg(2)
                            .filter(|&s| !matches!(self.nodes[s as usize], Node::None))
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
                }
            }
            Callable::DtypeClass => {
                let code = arg(0)
                    .and_then(|a| self.text_of(a))
                    .ok_or_else(|| bad(self, "expected a type code"))?;
                Node::Dtype(Dtype::parse(&code).ok_or_else(|| {
                    bad(
                        self,
                        &format!("unsupported dtype '{code}' (plain numeric dtypes only)"),
                    )
                })?)
            }
            Callable::Scalar => {
                let dtype = match arg(0).map(|a| &self.nodes[a as usize]) {
                    Some(Node::Dtype(d)) => *d,
                    _ => return Err(bad(self, "expected a dtype")),
                };
                let data = arg(1)
                    .and_then(|a| self.bytes_of(a))
                    .ok_or_else(|| bad(self, "expected the scalar's bytes"))?;
                if data.len() != dtype.size {
                    return Err(bad(
                        self,
                        &format!(
                            "a {dtype} scalar needs {} bytes, got {}",
                            dtype.size,
                            data.len()
                        ),
                    ));
                }
                Node::Scalar(Box::new((dtype, data.into_owned())))
            }
            Callable::FromBuffer => {
                let data = arg(0)
                    .and_then(|a| self.bytes_of(a))
                    .ok_or_else(|| bad(self, "expected a buffer"))?;
                let dtype = match arg(1).map(|a| &self.nodes[a as usize]) {
                    Some(Node::Dtype(d)) => *d,
                    _ => return Err(bad(self, "expected a dtype")),
                };
                let shape = self.shape_of(arg(2).ok_or_else(|| bad(self, "expected a shape"))?)?;
                let order = arg(3)
                    .and_then(|a| self.text_of(a))
                    .map_or(false, |o| o == "F");
                self.array(dtype, shape, order, data.into_owned())?
            }
            Callable::CodecsEncode => {
                let enc = arg(1).and_then(|a| self.text_of(a)).unwrap_or_default();
                if !matches!(&*enc, "latin1" | "latin-1" | "iso-8859-1") {
                    return Err(bad(self, &format!("only latin1 is supported, got '{enc}'")));
                }
                let bytes = match arg(0).map(|a| &self.nodes[a as usize]) {
                    Some(Node::Str(raw)) => latin1_from_utf8(raw),
                    Some(Node::Bytes(b)) => Some(b.to_vec()),
                    _ => return Err(bad(self, "expected text")),
                };
                let bytes = bytes
                    .ok_or_else(|| bad(self, "text is not UTF-8 or has a code point above 0xFF"))?;
                Node::Bytes(Cow::Owned(bytes))
            }
            Callable::Set | Callable::FrozenSet => {
                let items = match arg(0).map(|a| &self.nodes[a as usize]) {
                    None => Vec::new(),
                    Some(Node::List(_) | Node::Tuple(..) | Node::Set(_) | Node::FrozenSet(_)) => {
                        let items = self
                            .items(arg(0).expect("matched"))
                            .expect("a sequence")
                            .to_vec();
                        for &i in &items {
                            self.shared[i as usize] = true;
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
                if callable == Callable::Set {
                    Node::Set(items)
                } else {
                    Node::FrozenSet(items)
                }
            }
            Callable::ByteArray | Callable::Bytes => {
                let data = match arg(0) {
                    None => Vec::new(),
                    Some(a) => match &self.nodes[a as usize] {
                        Node::Bytes(b) => b.to_vec(),
                        Node::ByteArray(b) => b.clone(),
                        Node::Str(raw) => latin1_from_utf8(raw).ok_or_else(|| {
                            bad(self, "text is not UTF-8 or has a code point above 0xFF")
                        })?,
                        Node::List(_) | Node::Tuple(..) => self
                            .items(a)
                            .expect("a sequence")
                            .iter()
                            .map(|&i| {
                                self.int_of(i)
                                    .and_then(|x| u8::try_from(x).ok())
                                    .ok_or_else(|| bad(self, "byte values must be 0..=255"))
                            })
                            .collect::<Result<_, _>>()?,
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
                    Node::Bytes(Cow::Owned(data))
                }
            }
            Callable::NdArrayClass | Callable::Object => return Err(bad(self, "cannot be called")),
        })
    }

    fn build(&mut self, obj: Id, state: Id) -> Result<(), Fail> {
        let st = match &self.nodes[state as usize] {
            Node::Tuple(..) => self.tuple_items(state)?,
            other => {
                return Err(self.err(format!("BUILD state must be a tuple, got {}", other.kind())))
            }
        };
        let new = match &self.nodes[obj as usize] {
            Node::PendingArray => {
                // (version, shape, dtype, is_fortran, data) or, from older numpy, without version.
                let st = if st.len() == 5 { &st[1..] } else { &st[..] };
                let [shape, dtype, fortran, data] = st else {
                    return Err(self.err(format!(
                        "ndarray state needs 4 or 5 items, got {}",
                        st.len()
                    )));
                };
                let shape = self.shape_of(*shape)?;
                let Node::Dtype(dtype) = self.nodes[*dtype as usize] else {
                    return Err(self.err("ndarray state: expected a dtype"));
                };
                let fortran = self
                    .int_of(*fortran)
                    .ok_or_else(|| self.err("ndarray state: expected a bool"))?
                    != 0;
                let data = *data;
                // Referenced by this state only: move the bytes instead of copying them.
                let movable = !self.shared[state as usize]
                    && !self.shared[data as usize]
                    && matches!(
                        self.nodes[data as usize],
                        Node::Bytes(Cow::Owned(_)) | Node::ByteArray(_)
                    );
                if movable {
                    if let Node::Bytes(Cow::Owned(b)) | Node::ByteArray(b) =
                        &mut self.nodes[data as usize]
                    {
                        let data = std::mem::take(b);
                        let array = self.array(dtype, shape, fortran, data)?;
                        self.nodes[obj as usize] = array;
                        return Ok(());
                    }
                }
                let data = match &self.nodes[data as usize] {
                    Node::Bytes(b) => b.to_vec(),
                    Node::ByteArray(b) => b.clone(),
                    Node::Str(raw) => latin1_from_utf8(raw).ok_or_else(|| self.err("ndarray state: text data is not latin-1"))?,
                    other => return Err(self.err(format!("ndarray state: expected raw bytes, got {} (object arrays are not supported)", other.kind()))),
                };
                self.array(dtype, shape, fortran, data)?
            }
            Node::Dtype(d) => {
                let mut d = *d;
                let endian = st
                    .get(1)
                    .and_then(|&e| self.text_of(e))
                    .ok_or_else(|| self.err("dtype state: expected a byte order"))?;
                let structured = st
                    .iter()
                    .skip(2)
                    .take(3)
                    .any(|&x| !matches!(self.nodes[x as usize], Node::None));
                if structured {
                    return Err(self.err("structured dtypes are not supported"));
                }
                d.big_endian = endian == ">" && d.size > 1;
                Node::Dtype(d)
            }
            other => return Err(self.err(format!("cannot BUILD a {}", other.kind()))),
        };
        self.nodes[obj as usize] = new;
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
    /// once, so a node that is not [`shared`](Vm::shared) is reached only this once and is moved
    /// out of the arena instead of copied.
    fn convert(&mut self, id: Id, depth: usize, unique: bool) -> Result<Value, Fail> {
        if depth > MAX_DEPTH {
            return Err(PickleError::TooDeep { max: MAX_DEPTH }.into());
        }
        let bytes = match &self.nodes[id as usize] {
            Node::Str(s) => s.len(),
            Node::Bytes(b) => b.len(),
            Node::ByteArray(b) | Node::BigInt(b) => b.len(),
            Node::Scalar(s) => s.1.len(),
            Node::Array(a) => a.data.len(),
            _ => 0,
        };
        self.spend(bytes)?;
        let unique = unique && !self.shared[id as usize];
        let node = match &self.nodes[id as usize] {
            // Ids and scalars: as cheap to copy as to move.
            Node::Tuple(..) | Node::None | Node::Bool(_) | Node::Int(_) | Node::Float(_) => {
                self.nodes[id as usize].clone()
            }
            _ if unique => std::mem::replace(&mut self.nodes[id as usize], Node::None),
            other => other.clone(),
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
            Node::BigInt(b) => Value::BigInt(b),
            Node::Float(f) => Value::Float(f),
            Node::Str(Cow::Borrowed(s)) => Value::Str(self.utf8(s)?.to_string()),
            Node::Str(Cow::Owned(s)) => Value::Str(
                String::from_utf8(s).map_err(|_| self.err("unicode string is not UTF-8"))?,
            ),
            Node::Bytes(b) => Value::Bytes(b.into_owned()),
            Node::ByteArray(b) => Value::ByteArray(b),
            Node::List(v) => Value::List(items(self, &v)?),
            Node::Tuple(start, len) => {
                let mut out = Vec::with_capacity(len as usize);
                for k in start..start + len {
                    let item = self.pool[k as usize];
                    out.push(self.convert(item, depth + 1, unique)?);
                }
                Value::Tuple(out)
            }
            Node::Set(v) => Value::Set(items(self, &v)?),
            Node::FrozenSet(v) => Value::FrozenSet(items(self, &v)?),
            Node::Dict(pairs) => {
                let mut out: Vec<(Value, Value)> = Vec::with_capacity(pairs.len());
                for (k, v) in pairs {
                    let k = self.convert(k, depth + 1, unique)?;
                    let v = self.convert(v, depth + 1, unique)?;
                    // A repeated key keeps its first position and its last value, as in Python.
                    match out.iter_mut().find(|(ok, _)| *ok == k) {
                        Some(slot) => slot.1 = v,
                        None => out.push((k, v)),
                    }
                }
                Value::Dict(out)
            }
            Node::Array(a) => Value::Array(*a),
            Node::Scalar(s) => Value::Scalar(s.0, s.1),
            other => {
                return Err(self.err(format!(
                    "unsupported object in the result: {}",
                    other.kind()
                )))
            }
        })
    }
}

/// UTF-8 text whose code points are all ≤ 0xFF → one byte each (protocol 2 stores bytes as
/// `_codecs.encode(text, 'latin1')`). Decodes and validates in one pass; `None` otherwise.
fn latin1_from_utf8(raw: &[u8]) -> Option<Vec<u8>> {
    let (Some(&first), Some(&last)) = (raw.first(), raw.last()) else {
        return Some(Vec::new());
    };
    let is_cont = |b: u8| b & 0xC0 == 0x80;
    // Validation, pairwise and without branches (so it vectorises): a continuation byte exactly
    // after each lead byte, and only the lead bytes C2 and C3 (U+0080..U+00FF).
    let pairs = raw.iter().zip(&raw[1..]);
    let bad = pairs.fold(false, |bad, (&a, &b)| {
        bad | ((a >= 0xC0) != is_cont(b)) | ((a >= 0xC0) & (a & 0xFE != 0xC2))
    });
    if bad || is_cont(first) || last >= 0xC0 {
        return None;
    }
    // Decoding: every byte that is not a continuation yields one output byte, ASCII as is, a
    // lead byte with its continuation. Eight bytes at a time, with bit masks instead of branches
    // on the data (array bytes are about half above 0x7F: such branches would mispredict).
    const HIGH: u64 = 0x8080_8080_8080_8080;
    let mut out = vec![0u8; raw.len() + 8];
    let mut o = 0;
    let mut chunks = raw.chunks_exact(8);
    let mut offset = 0;
    for chunk in &mut chunks {
        let w = u64::from_le_bytes(chunk.try_into().expect("8 bytes"));
        let after = raw.get(offset + 8).copied().unwrap_or(0);
        offset += 8;
        // Byte k of `next` is byte k + 1 of the input.
        let next = (w >> 8) | (u64::from(after) << 56);
        // Bit 7 of byte k: byte k is 11xx_xxxx (lead) / 10xx_xxxx (continuation).
        let lead = w & (w << 1) & HIGH;
        let cont = w & !(w << 1) & HIGH;
        let lead_bytes = (lead >> 7) * 0xFF;
        let decoded = ((w & 0x0303_0303_0303_0303) << 6) | (next & 0x3F3F_3F3F_3F3F_3F3F);
        let value = ((decoded & lead_bytes) | (w & !lead_bytes)).to_le_bytes();
        if cont == 0 {
            out[o..o + 8].copy_from_slice(&value);
            o += 8;
            continue;
        }
        for (k, &v) in value.iter().enumerate() {
            out[o] = v;
            o += usize::from(cont >> (8 * k + 7) & 1 == 0);
        }
    }
    let rest = chunks.remainder();
    for (k, &a) in rest.iter().enumerate() {
        let b = rest.get(k + 1).copied().unwrap_or(0);
        out[o] = if a >= 0xC0 {
            ((a & 0x03) << 6) | (b & 0x3F)
        } else {
            a
        };
        o += usize::from(!is_cont(a));
    }
    out.truncate(o);
    Some(out)
}

/// LONG1/LONG4 payload: little-endian two's complement.
fn long_node(bytes: &[u8]) -> Node<'static> {
    if bytes.len() <= 8 {
        let negative = bytes.last().is_some_and(|b| b & 0x80 != 0);
        let mut buf = [if negative { 0xff } else { 0 }; 8];
        buf[..bytes.len()].copy_from_slice(bytes);
        Node::Int(i64::from_le_bytes(buf))
    } else {
        Node::BigInt(bytes.to_vec())
    }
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
    fn latin1_decoding() {
        // Every code point, with two-byte sequences across each position of the 8-byte chunks.
        for skip in 0..9 {
            let all: Vec<u8> = (0..skip)
                .map(|_| b'a')
                .chain(0..=255u8)
                .chain((0..=255u8).rev())
                .chain([0xE9, 0x41, 0xFF])
                .collect();
            let text: String = all.iter().map(|&b| b as char).collect();
            assert_eq!(latin1_from_utf8(text.as_bytes()), Some(all));
        }
        assert_eq!(latin1_from_utf8(b""), Some(vec![]));
        for bad in [
            &[0xC2][..],         // lead byte at the end
            &[0x80],             // continuation without a lead
            &[0x41, 0xC3],       // truncated after ASCII
            &[0xC2, 0x41],       // lead byte followed by ASCII
            &[0xC2, 0x80, 0x80], // two continuations
            &[0xC4, 0x80],       // U+0100 is not latin-1
            &[0xE2, 0x82, 0xAC], // a three-byte sequence (€)
        ] {
            assert_eq!(latin1_from_utf8(bad), None, "{bad:x?}");
        }
    }

    #[test]
    fn nodes_stay_small() {
        // Nodes are copied on every push: keep them two words plus a tag.
        assert!(
            std::mem::size_of::<Node>() <= 32,
            "Node is {} bytes",
            std::mem::size_of::<Node>()
        );
    }
}
