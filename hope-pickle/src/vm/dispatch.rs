//! The opcode loop: each opcode read, its arguments checked against the bytes left, its effect
//! on the stack and memo.

use super::nodes::Node;
use super::opcodes::*;
use super::{Fail, Id, Vm};
use crate::PickleError;

// TUPLE1..=TUPLE3 counts its items from the opcode.
const _: () = assert!(TUPLE2 == TUPLE1 + 1 && TUPLE3 == TUPLE2 + 1);

impl<'a> Vm<'a> {
    /// Runs the opcodes to STOP.
    ///
    /// Over 100 lines: the opcode dispatch, one arm per opcode in one loop, so that an opcode
    /// costs one jump; what an arm needs beyond a few lines lives in the other modules.
    pub(super) fn run(&mut self) -> Result<Id, Fail> {
        loop {
            self.op_at = self.pos;
            let op = self.u8()?;
            match op {
                PROTO => {
                    self.proto = self.u8()?;
                    if self.proto > 5 {
                        return Err(self.err(format!("unsupported protocol {}", self.proto)));
                    }
                }
                FRAME => {
                    let n = u64::from_le_bytes(self.le()?);
                    self.check_remaining(n)?;
                }
                STOP => {
                    let top = self.pop()?;
                    return Ok(top);
                }
                MARK => self.t.marks.push(self.t.stack.len()),
                POP => {
                    if self.t.marks.last() == Some(&self.t.stack.len()) {
                        self.t.marks.pop();
                    } else {
                        self.pop()?;
                    }
                }
                POP_MARK => {
                    self.pop_mark()?;
                }
                DUP => {
                    let t = self.top()?;
                    self.share(t);
                    self.t.stack.push(t);
                }
                NONE => {
                    self.push(Node::None);
                }
                NEWTRUE => {
                    self.push(Node::Bool(true));
                }
                NEWFALSE => {
                    self.push(Node::Bool(false));
                }
                BININT => {
                    let v = i32::from_le_bytes(self.le()?);
                    self.push(Node::Int(v.into()));
                }
                BININT1 => {
                    let v = self.u8()?;
                    self.push(Node::Int(v.into()));
                }
                BININT2 => {
                    let v = u16::from_le_bytes(self.le()?);
                    self.push(Node::Int(v.into()));
                }
                LONG1 | LONG4 => {
                    let n = if op == LONG1 {
                        u64::from(self.u8()?)
                    } else {
                        u64::from(i32::from_le_bytes(self.le()?).max(0) as u32)
                    };
                    let buf = self.take_buf(n)?;
                    let node = long_node(self.bytes(buf)).unwrap_or(Node::BigInt(buf));
                    self.push(node);
                }
                BINFLOAT => {
                    let v = f64::from_be_bytes(self.le()?);
                    self.push(Node::Float(v));
                }
                INT => {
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
                LONG => {
                    let l = self.line()?;
                    let t = l.trim().trim_end_matches('L');
                    let v: i64 = t
                        .parse()
                        .map_err(|_| self.err(format!("LONG '{l}' does not fit in 64 bits")))?;
                    self.push(Node::Int(v));
                }
                FLOAT => {
                    let l = self.line()?;
                    let v: f64 = l
                        .trim()
                        .parse()
                        .map_err(|_| self.err(format!("FLOAT '{l}' is not a number")))?;
                    self.push(Node::Float(v));
                }
                STRING => {
                    let l = self.line()?;
                    let bytes = unquote(l)
                        .ok_or_else(|| self.err(format!("STRING {l} is not a quoted string")))?;
                    let buf = self.store(&bytes)?;
                    self.push(Node::Str2(buf));
                }
                UNICODE => {
                    let l = self.line()?;
                    let s = raw_unicode_escape(l).ok_or_else(|| self.err("bad UNICODE escape"))?;
                    let buf = self.store(s.as_bytes())?;
                    self.push(Node::Str(buf));
                }
                BINSTRING | SHORT_BINSTRING => {
                    let n = if op == SHORT_BINSTRING {
                        u64::from(self.u8()?)
                    } else {
                        u64::from(u32::from_le_bytes(self.le()?))
                    };
                    let buf = self.take_buf(n)?;
                    self.push(Node::Str2(buf));
                }
                BINBYTES | SHORT_BINBYTES | BINBYTES8 | BYTEARRAY8 => {
                    let n = match op {
                        SHORT_BINBYTES => u64::from(self.u8()?),
                        BINBYTES => u64::from(u32::from_le_bytes(self.le()?)),
                        _ => u64::from_le_bytes(self.le()?),
                    };
                    let buf = self.take_buf(n)?;
                    // Nothing in a pickle can mutate a bytearray: it may share the file's bytes.
                    self.push(if op == BYTEARRAY8 {
                        Node::ByteArray(buf)
                    } else {
                        Node::Bytes(buf)
                    });
                }
                BINUNICODE | SHORT_BINUNICODE | BINUNICODE8 => {
                    let n = match op {
                        SHORT_BINUNICODE => u64::from(self.u8()?),
                        BINUNICODE => u64::from(u32::from_le_bytes(self.le()?)),
                        _ => u64::from_le_bytes(self.le()?),
                    };
                    // Validated when read as text (array data only goes through _codecs.encode).
                    let buf = self.take_buf(n)?;
                    self.push(Node::Str(buf));
                    self.memo_next()?;
                }
                READONLY_BUFFER => {} // READONLY_BUFFER: in-band buffers are plain bytes already.
                NEXT_BUFFER => {
                    return Err(self.err("out-of-band buffers (NEXT_BUFFER) are not supported"))
                }
                EMPTY_TUPLE => {
                    self.push(Node::Tuple(self.t.pool.len() as u32, 0));
                }
                TUPLE1..=TUPLE3 => {
                    let n = usize::from(op - TUPLE1) + 1;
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
                TUPLE => {
                    let mark = self.mark()?;
                    self.tuple_from_stack(mark);
                    self.memo_next()?;
                }
                EMPTY_LIST => {
                    let seq = self.new_seq(Vec::new());
                    self.push(Node::List(seq));
                }
                LIST => {
                    let items = self.pop_mark()?;
                    let seq = self.new_seq(items);
                    self.push(Node::List(seq));
                }
                EMPTY_DICT => {
                    let dict = self.new_dict(Vec::new());
                    self.push(Node::Dict(dict));
                }
                DICT => {
                    let items = self.pop_mark()?;
                    if items.len() % 2 != 0 {
                        return Err(self.err("DICT with an odd number of items"));
                    }
                    let pairs = items.chunks_exact(2).map(|c| (c[0], c[1])).collect();
                    let dict = self.new_dict(pairs);
                    self.push(Node::Dict(dict));
                }
                EMPTY_SET => {
                    let seq = self.new_seq(Vec::new());
                    self.push(Node::Set(seq));
                }
                FROZENSET => {
                    let items = self.pop_mark()?;
                    let seq = self.new_seq(items);
                    self.push(Node::FrozenSet(seq));
                }
                APPEND => {
                    let v = self.pop()?;
                    let list = self.top()?;
                    let at = self.t.stack.len();
                    self.t.stack.push(v);
                    self.extend_from(list, at)?;
                }
                APPENDS | ADDITEMS => {
                    let (mark, target) = self.pop_mark_target()?;
                    self.extend_from(target, mark)?;
                }
                SETITEM => {
                    let v = self.pop()?;
                    let k = self.pop()?;
                    let d = self.top()?;
                    let at = self.t.stack.len();
                    self.t.stack.extend([k, v]);
                    self.set_items_from(d, at)?;
                }
                SETITEMS => {
                    let (mark, d) = self.pop_mark_target()?;
                    if !(self.t.stack.len() - mark).is_multiple_of(2) {
                        return Err(self.err("SETITEMS with an odd number of items"));
                    }
                    self.set_items_from(d, mark)?;
                }
                BINPUT => {
                    let i = self.u8()?;
                    self.memo_put(i.into())?;
                }
                LONG_BINPUT => {
                    let i = u32::from_le_bytes(self.le()?);
                    self.memo_put(i.into())?;
                }
                PUT => {
                    let l = self.line()?;
                    let i = l
                        .trim()
                        .parse()
                        .map_err(|_| self.err(format!("PUT '{l}' is not an index")))?;
                    self.memo_put(i)?;
                }
                MEMOIZE => {
                    self.memo_put(self.memo_len as u64)?;
                }
                BINGET => {
                    let i = self.u8()?;
                    self.memo_get(i.into())?;
                }
                LONG_BINGET => {
                    let i = u32::from_le_bytes(self.le()?);
                    self.memo_get(i.into())?;
                }
                GET => {
                    let l = self.line()?;
                    let i = l
                        .trim()
                        .parse()
                        .map_err(|_| self.err(format!("GET '{l}' is not an index")))?;
                    self.memo_get(i)?;
                }
                GLOBAL => {
                    let module = self.line()?;
                    let name = self.line()?;
                    self.global(module, name)?;
                    self.memo_next()?;
                }
                STACK_GLOBAL => {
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
                REDUCE | NEWOBJ => {
                    let args = self.pop()?;
                    let f = self.pop()?;
                    let args = self.tuple_items(args)?;
                    let out = self.call(f, &args)?;
                    self.push(out);
                    self.memo_next()?;
                }
                NEWOBJ_EX => {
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
                OBJ => {
                    let items = self.pop_mark()?;
                    let (&cls, args) = items
                        .split_first()
                        .ok_or_else(|| self.err("OBJ without a class"))?;
                    let out = self.call(cls, args)?;
                    self.push(out);
                }
                INST => {
                    let module = self.line()?.to_string();
                    let name = self.line()?.to_string();
                    let args = self.pop_mark()?;
                    self.global(&module, &name)?;
                    let cls = self.pop()?;
                    let out = self.call(cls, &args)?;
                    self.push(out);
                }
                BUILD => {
                    let state = self.pop()?;
                    let obj = self.top()?;
                    self.build(obj, state)?;
                }
                BINPERSID if self.persistent_ids => {
                    let pid = self.pop()?;
                    self.push(Node::Persistent(pid));
                }
                PERSID | BINPERSID => return Err(self.err("persistent ids are not supported")),
                EXT1..=EXT4 => {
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
