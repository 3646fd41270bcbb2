//! From the arena to the result: nodes to [`Value`]s, moved out where they are referenced once,
//! within the expansion budget.

use super::callable::Callable;
use super::nodes::Node;
use super::{Fail, Id, Vm, MAX_DEPTH};
use crate::dict::DictBuilder;
use crate::value::{NdArray, Value};
use crate::PickleError;

impl<'a> Vm<'a> {
    /// Takes one value and `bytes` bytes from the budget.
    pub(super) fn spend(&self, bytes: usize) -> Result<(), Fail> {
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
    pub(super) fn convert(&mut self, id: Id, depth: usize, unique: bool) -> Result<Value, Fail> {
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
