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

/// Tournament tree of `f64` keys, one per particle.
#[derive(Debug, Clone)]
pub struct EventTree {
    size: usize,
    /// `node[p]` is the index of the minimal key below node `p` (1-based heap layout).
    node: Vec<u32>,
    key: Vec<f64>,
}

impl EventTree {
    /// A tree for `n` keys, all +∞.
    pub fn new(n: usize) -> Self {
        let size = n.max(1).next_power_of_two();
        let mut node = vec![0u32; 2 * size];
        for i in 0..size {
            node[size + i] = i as u32;
        }
        for p in (1..size).rev() {
            node[p] = node[2 * p];
        }
        Self {
            size,
            node,
            key: vec![f64::INFINITY; size],
        }
    }

    /// Sets key `i` to `k` and restores the tournament, O(log N).
    #[inline]
    pub fn update(&mut self, i: usize, k: f64) {
        self.key[i] = k;
        let mut p = (i + self.size) >> 1;
        while p >= 1 {
            let l = self.node[2 * p] as usize;
            let r = self.node[2 * p + 1] as usize;
            // `<=` breaks ties towards the lower index (left subtree).
            let win = if self.key[l] <= self.key[r] { l } else { r } as u32;
            let old = self.node[p];
            self.node[p] = win;
            // Unchanged winner with unchanged key: nothing above can change.
            if win == old && old as usize != i {
                break;
            }
            p >>= 1;
        }
    }

    /// The index with the minimal key and the key.
    #[inline]
    pub fn min(&self) -> (usize, f64) {
        let i = self.node[1] as usize;
        (i, self.key[i])
    }

    /// The key of `i`.
    #[inline]
    pub fn key(&self, i: usize) -> f64 {
        self.key[i]
    }

    /// Memory used, in bytes.
    pub fn bytes(&self) -> usize {
        self.node.len() * 4 + self.key.len() * 8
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
