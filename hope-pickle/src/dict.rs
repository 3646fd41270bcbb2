//! Building a decoded dict: Python's rule for a repeated key (it keeps its first position and
//! its last value) without comparing every key with every other.
//!
//! Keys are compared through a structural hash first: a cheap unkeyed one while the dict is
//! small, and, past [`INDEXED_FROM`] entries, a hash map with a randomly keyed hasher, so a
//! hostile file with many keys (or keys made to collide) costs linear time, not quadratic.

use std::collections::hash_map::RandomState;
use std::collections::HashMap;
use std::hash::{BuildHasher, Hash, Hasher};

use super::value::Value;

/// From this many entries on, keys are looked up in a hash map.
pub const INDEXED_FROM: usize = 32;

/// A dict being filled in insertion order.
pub struct DictBuilder {
    entries: Vec<(Value, Value)>,
    /// Cheap hash of each entry's key (while not indexed), inline: no allocation.
    hashes: [u64; INDEXED_FROM],
    /// Keyed hash → entries with that hash (once indexed).
    index: Option<(RandomState, HashMap<u64, Vec<usize>>)>,
}

impl DictBuilder {
    /// Room for `n` entries.
    pub fn with_capacity(n: usize) -> DictBuilder {
        DictBuilder {
            entries: Vec::with_capacity(n),
            hashes: [0; INDEXED_FROM],
            index: None,
        }
    }

    /// `dict[key] = value`.
    pub fn insert(&mut self, key: Value, value: Value) {
        if self.index.is_none() && self.entries.len() >= INDEXED_FROM {
            let state = RandomState::new();
            let mut map: HashMap<u64, Vec<usize>> = HashMap::new();
            for (i, (k, _)) in self.entries.iter().enumerate() {
                map.entry(state.hash_one(Structural(k)))
                    .or_default()
                    .push(i);
            }
            self.index = Some((state, map));
        }
        match &mut self.index {
            None => {
                let h = fx_hash(&key);
                let found = (0..self.entries.len())
                    .find(|&i| self.hashes[i] == h && self.entries[i].0 == key);
                match found {
                    Some(i) => self.entries[i].1 = value,
                    None => {
                        self.hashes[self.entries.len()] = h;
                        self.entries.push((key, value));
                    }
                }
            }
            Some((state, map)) => {
                let slot = map.entry(state.hash_one(Structural(&key))).or_default();
                match slot.iter().find(|&&i| self.entries[i].0 == key) {
                    Some(&i) => self.entries[i].1 = value,
                    None => {
                        slot.push(self.entries.len());
                        self.entries.push((key, value));
                    }
                }
            }
        }
    }

    /// The entries, in insertion order.
    pub fn finish(self) -> Vec<(Value, Value)> {
        self.entries
    }
}

/// A value hashed by its structure, consistently with `Value`'s `==` (0.0 and -0.0 alike).
struct Structural<'a>(&'a Value);

impl Hash for Structural<'_> {
    fn hash<H: Hasher>(&self, h: &mut H) {
        hash_value(self.0, h);
    }
}

fn hash_value<H: Hasher>(v: &Value, h: &mut H) {
    let items = |h: &mut H, tag: u8, items: &[Value]| {
        h.write_u8(tag);
        h.write_usize(items.len());
        items.iter().for_each(|x| hash_value(x, h));
    };
    match v {
        Value::None => h.write_u8(0),
        Value::Bool(b) => h.write_u8(if *b { 2 } else { 1 }),
        Value::Int(i) => {
            h.write_u8(3);
            h.write_i64(*i);
        }
        Value::BigInt(b) => {
            h.write_u8(4);
            h.write(b);
        }
        Value::Float(f) => {
            h.write_u8(5);
            h.write_u64(if *f == 0.0 { 0 } else { f.to_bits() });
        }
        Value::Str(s) => {
            h.write_u8(6);
            h.write(s.as_bytes());
        }
        // Equal as keys when loaded as bytes: one hash.
        Value::Bytes(b) | Value::Py2Str(b) => {
            h.write_u8(7);
            h.write(b);
        }
        Value::ByteArray(b) => {
            h.write_u8(8);
            h.write(b);
        }
        Value::List(v) => items(h, 9, v),
        Value::Tuple(v) => items(h, 10, v),
        Value::Set(v) => items(h, 11, v),
        Value::FrozenSet(v) => items(h, 12, v),
        // Unhashable in Python; only the length, which `==` agrees with.
        Value::Dict(kv) => {
            h.write_u8(13);
            h.write_usize(kv.len());
        }
        Value::Array(a) => {
            h.write_u8(14);
            h.write_usize(a.shape.len());
            h.write(&a.data);
        }
        Value::Scalar(_, data) => {
            h.write_u8(15);
            h.write(data);
        }
        Value::Global(name) => {
            h.write_u8(16);
            h.write(name.as_bytes());
        }
        Value::Call { name, args } => {
            h.write(name.as_bytes());
            items(h, 17, args);
        }
        Value::PersistentId(pid) => {
            h.write_u8(18);
            hash_value(pid, h);
        }
    }
}

/// An unkeyed multiply-rotate hash (as rustc's FxHasher), for the small-dict path only.
fn fx_hash(v: &Value) -> u64 {
    let mut h = Fx(0);
    hash_value(v, &mut h);
    h.0
}

struct Fx(u64);

impl Fx {
    fn add(&mut self, word: u64) {
        self.0 = (self.0.rotate_left(5) ^ word).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

impl Hasher for Fx {
    fn write(&mut self, bytes: &[u8]) {
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            self.add(u64::from_le_bytes(c.try_into().expect("8 bytes")));
        }
        let mut last = [0u8; 8];
        last[..chunks.remainder().len()].copy_from_slice(chunks.remainder());
        self.add(u64::from_le_bytes(last) ^ (bytes.len() as u64) << 56);
    }

    fn write_u8(&mut self, i: u8) {
        self.add(i.into());
    }

    fn write_u64(&mut self, i: u64) {
        self.add(i);
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(x: &str) -> Value {
        Value::Str(x.into())
    }

    #[test]
    fn repeated_keys_keep_first_position_and_last_value() {
        for n in [3, INDEXED_FROM - 1, INDEXED_FROM, 3 * INDEXED_FROM] {
            let mut d = DictBuilder::with_capacity(0);
            for i in 0..n {
                d.insert(Value::Int(i as i64), Value::Int(0));
            }
            d.insert(Value::Int(1), s("again"));
            d.insert(Value::Float(-0.0), s("zero"));
            d.insert(Value::Float(0.0), s("positive zero"));
            let entries = d.finish();
            assert_eq!(entries.len(), n + 1, "n = {n}");
            assert_eq!(entries[1], (Value::Int(1), s("again")));
            assert_eq!(entries[n], (Value::Float(-0.0), s("positive zero")));
        }
    }

    #[test]
    fn many_keys_take_linear_time() {
        // 200,000 distinct keys: quadratic comparison would take minutes.
        let mut d = DictBuilder::with_capacity(0);
        for i in 0..200_000 {
            d.insert(s(&format!("key{i}")), Value::Int(i));
        }
        d.insert(s("key7"), Value::None);
        let entries = d.finish();
        assert_eq!(entries.len(), 200_000);
        assert_eq!(entries[7].1, Value::None);
    }
}
