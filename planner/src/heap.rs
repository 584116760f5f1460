//! An indexed binary min-heap for D* Lite's priority queue.
//!
//! Each entry stores the first key component `k1` and the vertex; the second component
//! `k2` is not stored but read through a callback. D* Lite keeps `k2 == min(g, rhs)` for
//! every queued vertex (it re-keys a vertex right after changing its `g` or `rhs`), so the
//! callback returns exactly the value that would have been stored. This keeps the queue at
//! 12 bytes per entry plus a 4-byte position per vertex.
//!
//! Positions allow `O(log n)` decrease-key, increase-key and removal of any vertex.

use crate::graph::NodeId;

/// `pos` holds index + 1; 0 means "not queued", so a fresh array is zeroed memory.
const ABSENT: u32 = 0;

/// One queue entry: 12 bytes (packed to 4-byte alignment).
#[derive(Clone, Copy, Debug)]
#[repr(C, packed(4))]
struct Entry {
    k1: u64,
    node: NodeId,
}

/// Indexed binary heap keyed by `(k1, k2(node))`, smallest first.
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

    /// The smallest entry as `(node, k1)`.
    #[inline]
    pub fn top(&self) -> Option<(NodeId, u64)> {
        self.entries.first().map(|e| (e.node, e.k1))
    }

    /// Bytes allocated by the heap (positions plus entry capacity).
    pub fn allocated_bytes(&self) -> usize {
        self.pos.capacity() * std::mem::size_of::<u32>()
            + self.entries.capacity() * std::mem::size_of::<Entry>()
    }

    /// Size of one queue entry in bytes.
    pub const ENTRY_BYTES: usize = std::mem::size_of::<Entry>();

    /// Inserts `node` with first key `k1`, or changes its key if already queued.
    /// `k2` must already return the vertex's new second key component.
    pub fn upsert(&mut self, node: NodeId, k1: u64, k2: &impl Fn(NodeId) -> u64) {
        let Some(&p) = self.pos.get(node as usize) else {
            return;
        };
        if p == ABSENT {
            let i = self.entries.len();
            self.entries.push(Entry { k1, node });
            self.set_pos(node, i);
            self.sift_up(i, k2);
        } else {
            let i = p as usize - 1;
            if let Some(e) = self.entries.get_mut(i) {
                e.k1 = k1;
            }
            let i = self.sift_up(i, k2);
            self.sift_down(i, k2);
        }
    }

    /// Removes `node` if it is queued. `k2` must be valid for every other queued vertex.
    pub fn remove(&mut self, node: NodeId, k2: &impl Fn(NodeId) -> u64) {
        let Some(&p) = self.pos.get(node as usize) else {
            return;
        };
        if p == ABSENT {
            return;
        }
        let i = p as usize - 1;
        let last = self.entries.len() - 1;
        self.entries.swap(i, last);
        self.entries.pop();
        if let Some(p) = self.pos.get_mut(node as usize) {
            *p = ABSENT;
        }
        if i < self.entries.len() {
            let moved = self.entries[i].node;
            self.set_pos(moved, i);
            let j = self.sift_up(i, k2);
            self.sift_down(j, k2);
        }
    }

    #[inline]
    fn set_pos(&mut self, node: NodeId, i: usize) {
        if let Some(p) = self.pos.get_mut(node as usize) {
            *p = i as u32 + 1;
        }
    }

    #[inline]
    fn less(a: &Entry, b: &Entry, k2: &impl Fn(NodeId) -> u64) -> bool {
        let (ak, bk) = (a.k1, b.k1);
        ak < bk || (ak == bk && k2(a.node) < k2(b.node))
    }

    fn sift_up(&mut self, mut i: usize, k2: &impl Fn(NodeId) -> u64) -> usize {
        let e = self.entries[i];
        while i > 0 {
            let parent = (i - 1) / 2;
            let pe = self.entries[parent];
            if Self::less(&e, &pe, k2) {
                self.entries[i] = pe;
                self.set_pos(pe.node, i);
                i = parent;
            } else {
                break;
            }
        }
        self.entries[i] = e;
        self.set_pos(e.node, i);
        i
    }

    fn sift_down(&mut self, mut i: usize, k2: &impl Fn(NodeId) -> u64) -> usize {
        let n = self.entries.len();
        let e = self.entries[i];
        loop {
            let l = 2 * i + 1;
            if l >= n {
                break;
            }
            let r = l + 1;
            let c = if r < n && Self::less(&self.entries[r], &self.entries[l], k2) {
                r
            } else {
                l
            };
            let ce = self.entries[c];
            if Self::less(&ce, &e, k2) {
                self.entries[i] = ce;
                self.set_pos(ce.node, i);
                i = c;
            } else {
                break;
            }
        }
        self.entries[i] = e;
        self.set_pos(e.node, i);
        i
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

    /// Random upserts/removes/pops against a BTreeMap model, with a fixed k2 per node.
    #[test]
    fn matches_model() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 200u32;
        let k2v: Vec<u64> = (0..n).map(|_| rng.gen_range(0..5)).collect();
        let k2 = |x: NodeId| k2v[x as usize];
        let mut h = KeyHeap::new(n as usize);
        let mut model: BTreeMap<u32, u64> = BTreeMap::new();
        for _ in 0..20_000 {
            let node = rng.gen_range(0..n);
            match rng.gen_range(0..4) {
                0 | 1 => {
                    let k1 = rng.gen_range(0..20);
                    h.upsert(node, k1, &k2);
                    model.insert(node, k1);
                }
                2 => {
                    h.remove(node, &k2);
                    model.remove(&node);
                }
                _ => {
                    let best = model.iter().map(|(&nd, &k)| (k, k2(nd))).min();
                    let got = h.top().map(|(nd, k)| (k, k2(nd)));
                    assert_eq!(best, got);
                    if let Some((nd, _)) = h.top() {
                        h.remove(nd, &k2);
                        model.remove(&nd);
                    }
                }
            }
            assert_eq!(h.len(), model.len());
            assert_eq!(h.contains(node), model.contains_key(&node));
        }
        h.clear();
        assert!(h.is_empty());
        assert!((0..n).all(|x| !h.contains(x)));
    }
}
