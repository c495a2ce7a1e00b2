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

/// Keys per leaf group: the lowest `log2 GROUP` levels of the tournament
/// are recomputed from one cache line of keys instead of being stored.
const GROUP: usize = 8;

/// Tournament tree of `f64` keys, one per particle.
///
/// The keys live in a flat array; groups of 8 consecutive keys (one
/// cache line) are the leaves of a binary tournament over the groups. An
/// update rewrites one key, reduces its group pairwise (exactly the lowest
/// three levels of a full binary tournament, with the same tie rule) and
/// walks the group tree, which is small enough to stay in cache.
#[derive(Debug, Clone)]
pub struct EventTree {
    /// Number of group leaves (a power of two).
    size: usize,
    /// The keys, `GROUP size` of them (+∞ beyond the particles).
    keys: Vec<f64>,
    /// `node[p]`: the minimal (key, index) below node `p` (1-based heap
    /// layout; group leaves at `size..2 size`, siblings share a cache line).
    node: Vec<Node>,
}

impl EventTree {
    /// A tree for `n` keys, all +∞.
    pub fn new(n: usize) -> Self {
        let size = n.max(1).div_ceil(GROUP).next_power_of_two();
        let mut node = vec![
            Node {
                key: f64::INFINITY,
                idx: 0
            };
            2 * size
        ];
        for g in 0..size {
            node[size + g].idx = (g * GROUP) as u32;
        }
        for p in (1..size).rev() {
            node[p] = node[2 * p];
        }
        Self {
            size,
            keys: vec![f64::INFINITY; GROUP * size],
            node,
        }
    }

    /// The minimal (key, index) of group `g`: a pairwise reduction, ties to
    /// the lower index.
    #[inline(always)]
    fn group_min(&self, g: usize) -> Node {
        debug_assert!((g + 1) * GROUP <= self.keys.len());
        // SAFETY: callers pass g = i / GROUP with i < keys.len() = GROUP size.
        let k: &[f64; GROUP] =
            unsafe { &*(self.keys.as_ptr().add(g * GROUP) as *const [f64; GROUP]) };
        let base = (g * GROUP) as u32;
        let pick = |a: Node, b: Node| if b.key < a.key { b } else { a };
        let leaf = |m: usize| Node {
            key: k[m],
            idx: base + m as u32,
        };
        let a = pick(leaf(0), leaf(1));
        let b = pick(leaf(2), leaf(3));
        let c = pick(leaf(4), leaf(5));
        let d = pick(leaf(6), leaf(7));
        pick(pick(a, b), pick(c, d))
    }

    /// Sets key `i` to `k` and restores the tournament, O(log N).
    ///
    /// If `i`'s group holds the current minimum (the particle of the event
    /// just processed, the common case), every node on its path changes: the
    /// walk goes to the root without the early-exit test, whose outcome
    /// would be mispredicted once per level otherwise.
    #[inline]
    pub fn update(&mut self, i: usize, k: f64) {
        assert!(i < self.keys.len(), "key index out of range");
        self.keys[i] = k;
        let g = i / GROUP;
        let win = self.group_min(g);
        let mut p = g + self.size;
        debug_assert!(p < self.node.len());
        let full = self.node[1].idx as usize / GROUP == g;
        let node = &mut self.node[..];
        node[p] = win;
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
        self.keys[i]
    }

    /// Memory used, in bytes.
    pub fn bytes(&self) -> usize {
        self.keys.len() * std::mem::size_of::<f64>() + self.node.len() * std::mem::size_of::<Node>()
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

    /// Against a brute-force minimum (ties to the lower index) over many
    /// random updates, across several groups.
    #[test]
    fn matches_brute_force() {
        let n = 37;
        let mut q = EventTree::new(n);
        let mut k = vec![f64::INFINITY; n];
        let mut s = 12345u64;
        for _ in 0..5000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let i = (s >> 33) as usize % n;
            // few distinct values: many ties
            let v = ((s >> 20) % 16) as f64;
            q.update(i, v);
            k[i] = v;
            let mut b = (0, k[0]);
            for (j, &x) in k.iter().enumerate() {
                if x < b.1 {
                    b = (j, x);
                }
            }
            assert_eq!(q.min(), b);
            assert_eq!(q.key(i), v);
        }
    }
}
