//! The VM's stack and memo: pushes (with the BINPUT / MEMOIZE that usually follows), pops,
//! marks, and the memo's gets and puts, each checked against misuse by the file.

use super::nodes::Node;
use super::opcodes;
use super::{Fail, Id, Vm};
use crate::PickleError;

impl<'a> Vm<'a> {
    pub(super) fn push(&mut self, node: Node) -> Id {
        let id = self.t.nodes.len() as Id;
        self.t.nodes.push(node);
        self.t.stack.push(id);
        id
    }

    /// Most pushes are followed by BINPUT (or MEMOIZE). Handling it in the handler of the
    /// opcode that pushed, where the branch is predictable per opcode, saves a trip through the
    /// dispatch's indirect jump (the VM's most mispredicted branch).
    #[inline(always)]
    pub(super) fn memo_next(&mut self) -> Result<(), Fail> {
        match self.data.get(self.pos) {
            Some(&opcodes::BINPUT) if self.pos + 1 < self.data.len() => {
                self.op_at = self.pos;
                let i = self.data[self.pos + 1];
                self.pos += 2;
                self.memo_put(i.into())
            }
            Some(&opcodes::MEMOIZE) => {
                self.op_at = self.pos;
                self.pos += 1;
                self.memo_put(self.memo_len as u64)
            }
            _ => Ok(()),
        }
    }

    pub(super) fn share(&mut self, id: Id) {
        let i = id as usize;
        if i >= self.t.shared.len() {
            self.t.shared.resize(i + 1, false);
        }
        self.t.shared[i] = true;
    }

    pub(super) fn new_seq(&mut self, items: Vec<Id>) -> u32 {
        self.t.seqs.push(items);
        (self.t.seqs.len() - 1) as u32
    }

    pub(super) fn new_dict(&mut self, pairs: Vec<(Id, Id)>) -> u32 {
        self.t.dicts.push(pairs);
        (self.t.dicts.len() - 1) as u32
    }

    #[inline(always)]
    pub(super) fn pop(&mut self) -> Result<Id, Fail> {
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
    pub(super) fn top(&self) -> Result<Id, Fail> {
        self.t
            .stack
            .last()
            .copied()
            .ok_or_else(|| self.err("stack underflow"))
    }

    /// The stack length at the innermost mark, which is removed.
    pub(super) fn mark(&mut self) -> Result<usize, Fail> {
        self.t
            .marks
            .pop()
            .ok_or_else(|| self.err("no mark on the stack"))
    }

    pub(super) fn pop_mark(&mut self) -> Result<Vec<Id>, Fail> {
        let mark = self.mark()?;
        Ok(self.t.stack.split_off(mark))
    }

    /// The mark popped, and the object below it (what APPENDS and SETITEMS add to).
    pub(super) fn pop_mark_target(&mut self) -> Result<(usize, Id), Fail> {
        let mark = self.mark()?;
        match mark.checked_sub(1) {
            Some(below) => Ok((mark, self.t.stack[below])),
            None => Err(self.err("stack underflow")),
        }
    }

    #[inline]
    pub(super) fn memo_get(&mut self, index: u64) -> Result<(), Fail> {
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
    pub(super) fn memo_put(&mut self, index: u64) -> Result<(), Fail> {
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
    pub(super) fn memo_put_at(&mut self, index: u64, id: Id) -> Result<(), Fail> {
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
}
