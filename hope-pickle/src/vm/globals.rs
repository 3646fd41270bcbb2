//! The allow-list: the globals a pickle may name, each interpreted here (never looked up or
//! called), and BUILD on the objects they make.

use super::callable::{is_global, resolve, Callable};
use super::nodes::{ArrayParts, Buf, Node};
use super::{Fail, Id, Vm};
use crate::value::Dtype;
use crate::PickleError;

impl<'a> Vm<'a> {
    pub(super) fn global(&mut self, module: &str, name: &str) -> Result<(), Fail> {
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

    pub(super) fn array(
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
    pub(super) fn call(&mut self, f: Id, args: &[Id]) -> Result<Node, Fail> {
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

    pub(super) fn build(&mut self, obj: Id, state: Id) -> Result<(), Fail> {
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
}
