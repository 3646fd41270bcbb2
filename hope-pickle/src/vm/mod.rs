//! The pickle virtual machine: protocols 0–5, an allow-list of globals, nothing executed.
//!
//! Objects live in an arena and refer to each other by index, so the memo shares them the way
//! Python does (BUILD and APPEND on a memoised object are seen through every reference) and no
//! input can make the decoder recurse or drop deeply. Strings and bytes are ranges of the file
//! (or of a heap of the bytes the VM decoded), copied once, into the result. Every length read
//! from the file is checked against the bytes that remain before anything is allocated, and the
//! bytes the VM makes are bounded by a multiple of the file's size.

mod callable;
mod convert;
mod dispatch;
mod globals;
mod nodes;
mod opcodes;
mod stack;

use std::borrow::Cow;
use std::cell::Cell;

use self::nodes::{Args, ArrayParts, Buf, Node};
use crate::latin1::latin1_from_utf8;
use crate::value::{Dtype, Value};
use crate::{Options, PickleError};

/// Errors inside the VM are boxed: every opcode returns a `Result`, and a one-word error keeps
/// those results in registers.
type Fail = Box<PickleError>;

/// Containers nested deeper than this in the result are refused.
pub const MAX_DEPTH: usize = 256;

/// A node's index in the arena.
type Id = u32;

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

    /// An error unless `n` bytes remain after the read position.
    #[inline(always)]
    fn check_remaining(&self, n: u64) -> Result<(), Fail> {
        let remaining = (self.data.len() - self.pos) as u64;
        if n > remaining {
            return Err(PickleError::Truncated {
                offset: self.op_at,
                needed: n,
                remaining,
            }
            .into());
        }
        Ok(())
    }

    #[inline(always)]
    fn take(&mut self, n: u64) -> Result<&'a [u8], Fail> {
        self.check_remaining(n)?;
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
