//! The event queue: a complete binary tournament tree over the particles'
//! next-event times.
//!
//! Every particle owns exactly one key (the time of its earliest predicted
//! event); an update walks from the leaf to the root, O(log N), and the
//! minimum is the root. Stale events are not removed from the tree: they are
//! recognised when they reach the root by comparing event counters
//! (the "one event per particle" scheme of Rapaport, *The Art of Molecular
//! Dynamics Simulation*, 2nd ed., ch. 14). Ties are broken by the lower
//! particle index, so the order of simultaneous events is deterministic.

/// One node of the tree: the minimal key below it and its index (the key is
/// stored inline, so a level of the update reads one cache line and no
/// second, dependent load).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(16))]
struct Node {
    key: f64,
    idx: u32,
}

/// Tournament tree of `f64` keys, one per particle.
#[derive(Debug, Clone)]
pub struct EventTree {
    size: usize,
    /// `node[p]`: the minimal (key, index) below node `p` (1-based heap
    /// layout; leaves at `size..2 size`, siblings share a cache line).
    node: Vec<Node>,
}

impl EventTree {
    /// A tree for `n` keys, all +∞.
    pub fn new(n: usize) -> Self {
        let size = n.max(1).next_power_of_two();
        let mut node = vec![
            Node {
                key: f64::INFINITY,
                idx: 0
            };
            2 * size
        ];
        for i in 0..size {
            node[size + i].idx = i as u32;
        }
        for p in (1..size).rev() {
            node[p] = node[2 * p];
        }
        Self { size, node }
    }

    /// Sets key `i` to `k` and restores the tournament, O(log N).
    ///
    /// If `i` is the current minimum (the particle of the event just
    /// processed, the common case), every node on its path changes: the walk
    /// goes to the root without the early-exit test, whose outcome would be
    /// mispredicted once per level otherwise.
    #[inline]
    pub fn update(&mut self, i: usize, k: f64) {
        let mut p = i + self.size;
        debug_assert!(p < self.node.len());
        let full = self.node[1].idx as usize == i;
        let node = &mut self.node[..];
        node[p] = Node {
            key: k,
            idx: i as u32,
        };
        if full {
            while p > 1 {
                let l = p & !1;
                // SAFETY: 2 ≤ l < l + 1 < 2 size = node.len().
                let (a, b) = unsafe { (*node.get_unchecked(l), *node.get_unchecked(l + 1)) };
                p >>= 1;
                // SAFETY: 1 ≤ p < size.
                let dst = unsafe { node.get_unchecked_mut(p) };
                // `<=` breaks ties towards the lower index (left subtree).
                *dst = if b.key < a.key { b } else { a };
            }
            return;
        }
        while p > 1 {
            let l = p & !1;
            // SAFETY: 2 ≤ l < l + 1 < 2 size = node.len().
            let (a, b) = unsafe { (*node.get_unchecked(l), *node.get_unchecked(l + 1)) };
            // `<=` breaks ties towards the lower index (left subtree).
            let win = if b.key < a.key { b } else { a };
            p >>= 1;
            // SAFETY: 1 ≤ p < size.
            let dst = unsafe { node.get_unchecked_mut(p) };
            // Unchanged node: nothing above can change.
            if dst.idx == win.idx && dst.key.to_bits() == win.key.to_bits() {
                break;
            }
            *dst = win;
        }
    }

    /// The index with the minimal key and the key.
    #[inline]
    pub fn min(&self) -> (usize, f64) {
        let n = self.node[1];
        (n.idx as usize, n.key)
    }

    /// The key of `i`.
    #[inline]
    pub fn key(&self, i: usize) -> f64 {
        self.node[self.size + i].key
    }

    /// Memory used, in bytes.
    pub fn bytes(&self) -> usize {
        self.node.len() * std::mem::size_of::<Node>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_and_ties() {
        let mut q = EventTree::new(5);
        for (i, k) in [3.0, 1.0, 2.0, 1.0, 5.0].iter().enumerate() {
            q.update(i, *k);
        }
        assert_eq!(q.min(), (1, 1.0));
        q.update(1, 4.0);
        assert_eq!(q.min(), (3, 1.0));
        q.update(3, f64::INFINITY);
        assert_eq!(q.min(), (2, 2.0));
    }
}
