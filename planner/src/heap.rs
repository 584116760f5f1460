//! An indexed 4-ary min-heap for D* Lite's priority queue.
//!
//! Each entry stores one `u64` key and the vertex: 12 bytes. D* Lite packs its whole key
//! into that `u64` (see [`crate::dstar`], "Keys"), so comparisons never read vertex state.
//! A position per vertex (`u32`) allows `O(log n)` decrease-key, increase-key and removal
//! of any vertex. Four children per node halve the depth of a binary heap, and the four
//! children of a node are adjacent in memory (48 bytes, usually one cache line).

use crate::graph::NodeId;

/// `pos` holds index + 1; 0 means "not queued", so a fresh array is zeroed memory.
const ABSENT: u32 = 0;

/// Children per node.
const ARITY: usize = 4;

/// One queue entry: 12 bytes (packed to 4-byte alignment).
#[derive(Clone, Copy, Debug)]
#[repr(C, packed(4))]
struct Entry {
    key: u64,
    node: NodeId,
}

/// Indexed 4-ary heap of `(key, node)`, smallest key first; equal keys in no defined order.
#[derive(Debug, Clone)]
pub struct KeyHeap {
    entries: Vec<Entry>,
    pos: Vec<u32>,
}

impl KeyHeap {
    /// An empty heap for vertices `0..num_nodes`.
    pub fn new(num_nodes: usize) -> Self {
        Self {
            entries: Vec::new(),
            pos: vec![ABSENT; num_nodes],
        }
    }

    /// Removes every entry (keeps the allocation).
    pub fn clear(&mut self) {
        for e in &self.entries {
            let n = e.node as usize;
            if let Some(p) = self.pos.get_mut(n) {
                *p = ABSENT;
            }
        }
        self.entries.clear();
    }

    /// Number of queued vertices.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Whether `node` is queued.
    #[inline]
    pub fn contains(&self, node: NodeId) -> bool {
        self.pos.get(node as usize).is_some_and(|&p| p != ABSENT)
    }

    /// The smallest entry as `(node, key)`.
    #[inline]
    pub fn top(&self) -> Option<(NodeId, u64)> {
        self.entries.first().map(|e| (e.node, e.key))
    }

    /// Bytes allocated by the heap (positions plus entry capacity).
    pub fn allocated_bytes(&self) -> usize {
        self.pos.capacity() * std::mem::size_of::<u32>()
            + self.entries.capacity() * std::mem::size_of::<Entry>()
    }

    /// Size of one queue entry in bytes.
    pub const ENTRY_BYTES: usize = std::mem::size_of::<Entry>();

    /// Inserts `node` with `key`, or changes its key if it is already queued.
    /// Ids outside `0..num_nodes` are ignored.
    #[inline]
    pub fn upsert(&mut self, node: NodeId, key: u64) {
        let Some(&p) = self.pos.get(node as usize) else {
            return;
        };
        if p == ABSENT {
            let i = self.entries.len();
            self.entries.push(Entry { key, node });
            self.sift_up(i, Entry { key, node });
        } else {
            let i = p as usize - 1;
            let old = self.entries.get(i).map_or(key, |e| e.key);
            let e = Entry { key, node };
            if key < old {
                self.sift_up(i, e);
            } else {
                self.sift_down(i, e);
            }
        }
    }

    /// Changes the key of the smallest entry (`top`) to a key that is not smaller.
    #[inline]
    pub fn increase_top(&mut self, key: u64) {
        if let Some(&e) = self.entries.first() {
            self.sift_down(0, Entry { key, node: e.node });
        }
    }

    /// Removes `node` if it is queued.
    pub fn remove(&mut self, node: NodeId) {
        let Some(&p) = self.pos.get(node as usize) else {
            return;
        };
        if p == ABSENT {
            return;
        }
        let i = p as usize - 1;
        if let Some(p) = self.pos.get_mut(node as usize) {
            *p = ABSENT;
        }
        let Some(last) = self.entries.pop() else {
            return;
        };
        if i < self.entries.len() {
            let old = self.entries[i].key;
            if last.key < old {
                self.sift_up(i, last);
            } else {
                self.sift_down(i, last);
            }
        }
    }

    #[inline]
    fn set_pos(&mut self, node: NodeId, i: usize) {
        if let Some(p) = self.pos.get_mut(node as usize) {
            *p = i as u32 + 1;
        }
    }

    /// Places `e` at hole `i` or above.
    #[inline]
    fn sift_up(&mut self, mut i: usize, e: Entry) {
        while i > 0 {
            let parent = (i - 1) / ARITY;
            let pe = self.entries[parent];
            if e.key < pe.key {
                self.entries[i] = pe;
                self.set_pos(pe.node, i);
                i = parent;
            } else {
                break;
            }
        }
        self.entries[i] = e;
        self.set_pos(e.node, i);
    }

    /// Places `e` at hole `i` or below.
    #[inline]
    fn sift_down(&mut self, mut i: usize, e: Entry) {
        let n = self.entries.len();
        loop {
            let first = ARITY * i + 1;
            if first >= n {
                break;
            }
            let end = (first + ARITY).min(n);
            let mut c = first;
            let mut ck = self.entries[first].key;
            for j in first + 1..end {
                let k = self.entries[j].key;
                if k < ck {
                    c = j;
                    ck = k;
                }
            }
            if ck < e.key {
                let ce = self.entries[c];
                self.entries[i] = ce;
                self.set_pos(ce.node, i);
                i = c;
            } else {
                break;
            }
        }
        self.entries[i] = e;
        self.set_pos(e.node, i);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::collections::BTreeMap;

    #[test]
    fn entry_is_12_bytes() {
        assert_eq!(KeyHeap::ENTRY_BYTES, 12);
    }

    /// Random upserts/removes/pops/top increases against a BTreeMap model.
    #[test]
    fn matches_model() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 200u32;
        let mut h = KeyHeap::new(n as usize);
        let mut model: BTreeMap<u32, u64> = BTreeMap::new();
        for _ in 0..40_000 {
            let node = rng.gen_range(0..n);
            match rng.gen_range(0..5) {
                0 | 1 => {
                    let k = rng.gen_range(0..40);
                    h.upsert(node, k);
                    model.insert(node, k);
                }
                2 => {
                    h.remove(node);
                    model.remove(&node);
                }
                3 => {
                    if let Some((nd, k)) = h.top() {
                        let k2 = k + rng.gen_range(0..10);
                        h.increase_top(k2);
                        model.insert(nd, k2);
                    }
                }
                _ => {
                    let best = model.values().min().copied();
                    let got = h.top().map(|(_, k)| k);
                    assert_eq!(best, got);
                    if let Some((nd, k)) = h.top() {
                        assert_eq!(model.get(&nd), Some(&k));
                        h.remove(nd);
                        model.remove(&nd);
                    }
                }
            }
            assert_eq!(h.len(), model.len());
            assert_eq!(h.contains(node), model.contains_key(&node));
        }
        // Drain in order.
        let mut last = 0;
        while let Some((nd, k)) = h.top() {
            assert!(k >= last);
            assert_eq!(model.remove(&nd), Some(k));
            last = k;
            h.remove(nd);
        }
        assert!(model.is_empty());
        h.upsert(3, 1);
        h.upsert(500, 1); // out of range: ignored
        h.clear();
        assert!(h.is_empty());
        assert!((0..n).all(|x| !h.contains(x)));
    }
}
