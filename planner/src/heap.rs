//! An indexed family of 4-ary min-heaps for D* Lite's priority queue.
//!
//! A [`KeyHeap`] holds up to [`MAX_HEAPS`] heaps that share one position array, so a vertex
//! is in at most one of them. D* Lite keeps one heap per facet of its heuristic (see
//! [`crate::dstar`], "Queue"): within a heap the stored keys keep their order while the robot
//! moves, and the caller compares the heaps' tops after adding a per-heap offset.
//!
//! Each entry stores one `u64` key and the vertex: 12 bytes. A position per vertex (`u32`:
//! heap number in the top 3 bits, index + 1 below) allows `O(log n)` decrease-key,
//! increase-key, moves between heaps and removal of any vertex. Four children per node
//! halve the depth of a binary heap, and the four children of a node are adjacent in memory
//! (48 bytes, usually one cache line).
//!
//! ```
//! use planner::heap::KeyHeap;
//! let mut q = KeyHeap::new(10, 2);
//! q.upsert(3, 0, 50);
//! q.upsert(4, 1, 20);
//! q.upsert(5, 0, 30);
//! assert_eq!(q.top(0), Some((5, 30)));
//! q.upsert(5, 1, 10); // moves vertex 5 to heap 1
//! assert_eq!(q.top(0), Some((3, 50)));
//! assert_eq!(q.top(1), Some((5, 10)));
//! q.remove(5);
//! assert_eq!(q.top(1), Some((4, 20)));
//! assert_eq!(q.len(), 2);
//! ```

use crate::graph::NodeId;

/// `pos` holds `(heap << INDEX_BITS) | (index + 1)`; 0 means "not queued", so a fresh array
/// is zeroed memory.
const ABSENT: u32 = 0;

/// Bits of a position that hold the index; the rest hold the heap number.
const INDEX_BITS: u32 = 29;
const INDEX_MASK: u32 = (1 << INDEX_BITS) - 1;

/// Most heaps a [`KeyHeap`] can hold.
pub const MAX_HEAPS: usize = 1 << (32 - INDEX_BITS);

/// Children per node.
const ARITY: usize = 4;

/// One queue entry: 12 bytes (packed to 4-byte alignment).
#[derive(Clone, Copy, Debug)]
#[repr(C, packed(4))]
struct Entry {
    key: u64,
    node: NodeId,
}

/// Indexed 4-ary heaps of `(key, node)`, smallest key first; equal keys in no defined order.
#[derive(Debug, Clone)]
pub struct KeyHeap {
    heaps: Vec<Vec<Entry>>,
    pos: Vec<u32>,
    len: usize,
}

impl KeyHeap {
    /// `heaps` empty heaps (clamped to `1..=MAX_HEAPS`) for vertices `0..num_nodes`
    /// (ids from `2^29 - 1` on are ignored).
    pub fn new(num_nodes: usize, heaps: usize) -> Self {
        Self {
            heaps: vec![Vec::new(); heaps.clamp(1, MAX_HEAPS)],
            pos: vec![ABSENT; num_nodes.min(INDEX_MASK as usize)],
            len: 0,
        }
    }

    /// Number of heaps.
    pub fn heap_count(&self) -> usize {
        self.heaps.len()
    }

    /// Removes every entry (keeps the allocations).
    pub fn clear(&mut self) {
        for h in &mut self.heaps {
            for e in h.iter() {
                if let Some(p) = self.pos.get_mut(e.node as usize) {
                    *p = ABSENT;
                }
            }
            h.clear();
        }
        self.len = 0;
    }

    /// Number of queued vertices, all heaps together.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether `node` is queued.
    #[inline]
    pub fn contains(&self, node: NodeId) -> bool {
        self.pos.get(node as usize).is_some_and(|&p| p != ABSENT)
    }

    /// The heap holding `node`, if it is queued.
    #[inline]
    pub fn heap_of(&self, node: NodeId) -> Option<usize> {
        match self.pos.get(node as usize) {
            Some(&p) if p != ABSENT => Some((p >> INDEX_BITS) as usize),
            _ => None,
        }
    }

    /// The smallest entry of heap `h` as `(node, key)`.
    #[inline]
    pub fn top(&self, h: usize) -> Option<(NodeId, u64)> {
        self.heaps.get(h)?.first().map(|e| (e.node, e.key))
    }

    /// Bytes allocated by the heaps (positions plus entry capacity).
    pub fn allocated_bytes(&self) -> usize {
        self.pos.capacity() * std::mem::size_of::<u32>()
            + self
                .heaps
                .iter()
                .map(|h| h.capacity() * std::mem::size_of::<Entry>())
                .sum::<usize>()
    }

    /// Size of one queue entry in bytes.
    pub const ENTRY_BYTES: usize = std::mem::size_of::<Entry>();

    /// Puts `node` in heap `h` with `key`: inserts it, changes its key, or moves it from
    /// the heap it is in. Ids without a position and heaps out of range are ignored.
    #[inline]
    pub fn upsert(&mut self, node: NodeId, h: usize, key: u64) {
        let Some(&p) = self.pos.get(node as usize) else {
            return;
        };
        if h >= self.heaps.len() {
            return;
        }
        let e = Entry { key, node };
        if p != ABSENT && (p >> INDEX_BITS) as usize == h {
            let i = (p & INDEX_MASK) as usize - 1;
            let old = self.heaps[h].get(i).map_or(key, |e| e.key);
            if key < old {
                self.sift_up(h, i, e);
            } else {
                self.sift_down(h, i, e);
            }
            return;
        }
        if p != ABSENT {
            self.remove(node);
        }
        let heap = &mut self.heaps[h];
        let i = heap.len();
        heap.push(e);
        self.len += 1;
        self.sift_up(h, i, e);
    }

    /// Removes `node` if it is queued.
    pub fn remove(&mut self, node: NodeId) {
        let Some(p) = self.pos.get_mut(node as usize) else {
            return;
        };
        if *p == ABSENT {
            return;
        }
        let (h, i) = ((*p >> INDEX_BITS) as usize, (*p & INDEX_MASK) as usize - 1);
        *p = ABSENT;
        let Some(heap) = self.heaps.get_mut(h) else {
            return;
        };
        let Some(last) = heap.pop() else {
            return;
        };
        self.len -= 1;
        if i < heap.len() {
            let old = heap[i].key;
            if last.key < old {
                self.sift_up(h, i, last);
            } else {
                self.sift_down(h, i, last);
            }
        }
    }

    #[inline]
    fn set_pos(&mut self, node: NodeId, h: usize, i: usize) {
        if let Some(p) = self.pos.get_mut(node as usize) {
            *p = ((h as u32) << INDEX_BITS) | (i as u32 + 1);
        }
    }

    /// Places `e` at hole `i` of heap `h` or above.
    #[inline]
    fn sift_up(&mut self, h: usize, mut i: usize, e: Entry) {
        while i > 0 {
            let parent = (i - 1) / ARITY;
            let pe = self.heaps[h][parent];
            if e.key < pe.key {
                self.heaps[h][i] = pe;
                self.set_pos(pe.node, h, i);
                i = parent;
            } else {
                break;
            }
        }
        self.heaps[h][i] = e;
        self.set_pos(e.node, h, i);
    }

    /// Places `e` at hole `i` of heap `h` or below.
    #[inline]
    fn sift_down(&mut self, h: usize, mut i: usize, e: Entry) {
        let n = self.heaps[h].len();
        loop {
            let first = ARITY * i + 1;
            if first >= n {
                break;
            }
            let end = (first + ARITY).min(n);
            let heap = &self.heaps[h];
            let mut c = first;
            let mut ck = heap[first].key;
            for (j, child) in heap.iter().enumerate().take(end).skip(first + 1) {
                if child.key < ck {
                    c = j;
                    ck = child.key;
                }
            }
            if ck < e.key {
                let ce = heap[c];
                self.heaps[h][i] = ce;
                self.set_pos(ce.node, h, i);
                i = c;
            } else {
                break;
            }
        }
        self.heaps[h][i] = e;
        self.set_pos(e.node, h, i);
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

    /// The smallest `(key, node)` of heap `h` in the model.
    fn model_top(model: &BTreeMap<u32, (usize, u64)>, h: usize) -> Option<u64> {
        model.values().filter(|v| v.0 == h).map(|v| v.1).min()
    }

    /// Random upserts (within and across heaps), removes and pops against a BTreeMap model.
    #[test]
    fn matches_model() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (n, heaps) = (200u32, 3usize);
        let mut q = KeyHeap::new(n as usize, heaps);
        let mut model: BTreeMap<u32, (usize, u64)> = BTreeMap::new();
        for _ in 0..60_000 {
            let node = rng.gen_range(0..n);
            let h = rng.gen_range(0..heaps);
            match rng.gen_range(0..5) {
                0 | 1 => {
                    let k = rng.gen_range(0..40);
                    q.upsert(node, h, k);
                    model.insert(node, (h, k));
                }
                2 => {
                    q.remove(node);
                    model.remove(&node);
                }
                3 => {
                    // Re-key the top of a heap upwards, possibly into another heap.
                    if let Some((nd, k)) = q.top(h) {
                        let to = rng.gen_range(0..heaps);
                        let k2 = k + rng.gen_range(0..10);
                        q.upsert(nd, to, k2);
                        model.insert(nd, (to, k2));
                    }
                }
                _ => {
                    assert_eq!(q.top(h).map(|(_, k)| k), model_top(&model, h));
                    if let Some((nd, k)) = q.top(h) {
                        assert_eq!(model.get(&nd), Some(&(h, k)));
                        q.remove(nd);
                        model.remove(&nd);
                    }
                }
            }
            assert_eq!(q.len(), model.len());
            assert_eq!(q.contains(node), model.contains_key(&node));
            assert_eq!(q.heap_of(node), model.get(&node).map(|v| v.0));
        }
        // Drain every heap in order.
        for h in 0..heaps {
            let mut last = 0;
            while let Some((nd, k)) = q.top(h) {
                assert!(k >= last);
                assert_eq!(model.remove(&nd), Some((h, k)));
                last = k;
                q.remove(nd);
            }
        }
        assert!(model.is_empty());
        assert!(q.is_empty());
        q.upsert(3, 0, 1);
        q.upsert(500, 0, 1); // out of range: ignored
        q.upsert(4, heaps, 1); // no such heap: ignored
        assert_eq!(q.len(), 1);
        q.clear();
        assert!(q.is_empty());
        assert!((0..n).all(|x| !q.contains(x)));
    }
}
