//! The search's node states and its open set: a bucket queue over integer keys.
//!
//! A binary heap spent half of a search in sift-down's unpredictable branches. The keys here
//! are integers that never decrease from one pop to the next (Dijkstra's g, or A*'s f with a
//! consistent heuristic) and that a push raises by a bounded amount above the last pop (at
//! most a move there and back, see [`BUCKETS`]), so a circular array of buckets indexed by
//! `key mod BUCKETS`, with a bitmap of the non-empty ones, orders them exactly: a pop finds
//! the next set bit from the last popped key, a push links the node into its bucket. The
//! lists are intrusive (links in the node states) and doubly linked, so lowering a node's
//! key moves it in O(1) and each node is in the queue at most once: nothing ever grows.
//! Within a bucket the last pushed node comes out first, which on open ground follows the
//! node nearest the goal among equals.

/// One node's search state, valid when `generation` is the current search's.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct NodeState {
    pub generation: u32,
    /// Best cost from the start found so far (units).
    pub g: u32,
    /// Its key: g plus the heuristic.
    pub f: u32,
    pub parent: u32,
    /// Links in the bucket list; `prev` is [`CLOSED`] once the node was expanded.
    prev: u32,
    next: u32,
}

impl NodeState {
    pub fn new(generation: u32, g: u32, f: u32, parent: u32) -> Self {
        Self {
            generation,
            g,
            f,
            parent,
            prev: NIL,
            next: NIL,
        }
    }

    pub fn is_closed(&self) -> bool {
        self.prev == CLOSED
    }
}

const NIL: u32 = u32::MAX;
const CLOSED: u32 = u32::MAX - 1;

/// Buckets in the circle: keys in the queue must all lie within this of the last popped
/// key. The cost model keeps every move's cost (penalty included) under `MAX_MOVE_UNITS`, a
/// key is raised by at most a move and the move back (the heuristic is consistent in both
/// directions), hence the factor 2.
pub(crate) const BUCKETS: usize = 1 << 16;
/// The most a move may cost (units), so that keys stay within [`BUCKETS`].
pub(crate) const MAX_MOVE_UNITS: u32 = (BUCKETS as u32) / 2 - 1;
const WORDS: usize = BUCKETS / 64;

#[derive(Debug, Clone)]
pub(crate) struct OpenSet {
    heads: Vec<u32>,
    bits: Vec<u64>,
    cursor: usize,
    len: usize,
}

impl Default for OpenSet {
    fn default() -> Self {
        Self {
            heads: vec![NIL; BUCKETS],
            bits: vec![0; WORDS],
            cursor: 0,
            len: 0,
        }
    }
}

impl OpenSet {
    /// Empties the queue for a search whose first key is `key`.
    pub fn reset(&mut self, key: u32) {
        if self.len > 0 {
            self.bits.fill(0);
        }
        self.len = 0;
        self.cursor = key as usize % BUCKETS;
    }

    /// Queues a node whose state is set, with key `states[node].f`.
    #[inline(always)]
    pub fn push(&mut self, states: &mut [NodeState], node: u32) {
        let b = states[node as usize].f as usize % BUCKETS;
        let (w, bit) = (b / 64, 1u64 << (b % 64));
        let next = if self.bits[w] & bit != 0 {
            let head = self.heads[b];
            states[head as usize].prev = node;
            head
        } else {
            self.bits[w] |= bit;
            NIL
        };
        let st = &mut states[node as usize];
        (st.prev, st.next) = (NIL, next);
        self.heads[b] = node;
        self.len += 1;
    }

    /// Takes a queued node out (before its key changes).
    #[inline(always)]
    pub fn unlink(&mut self, states: &mut [NodeState], node: u32) {
        let st = states[node as usize];
        if st.prev == NIL {
            let b = st.f as usize % BUCKETS;
            self.heads[b] = st.next;
            if st.next == NIL {
                self.bits[b / 64] &= !(1u64 << (b % 64));
            }
        } else {
            states[st.prev as usize].next = st.next;
        }
        if st.next != NIL {
            states[st.next as usize].prev = st.prev;
        }
        self.len -= 1;
    }

    /// The node of lowest key, marked closed.
    #[inline(always)]
    pub fn pop(&mut self, states: &mut [NodeState]) -> Option<u32> {
        if self.len == 0 {
            return None;
        }
        let mut w = self.cursor / 64;
        let mut word = self.bits[w] & (!0u64 << (self.cursor % 64));
        while word == 0 {
            w = (w + 1) % WORDS;
            word = self.bits[w];
        }
        let b = w * 64 + word.trailing_zeros() as usize;
        self.cursor = b;
        let node = self.heads[b];
        let next = states[node as usize].next;
        self.heads[b] = next;
        if next == NIL {
            self.bits[w] &= !(1u64 << (b % 64));
        } else {
            states[next as usize].prev = NIL;
        }
        states[node as usize].prev = CLOSED;
        self.len -= 1;
        Some(node)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pops_in_key_order_across_the_circle_with_moves() {
        let mut states = vec![NodeState::default(); 16];
        let mut open = OpenSet::default();
        let base = 3 * BUCKETS as u32 - 100; // keys wrap around the circle
        open.reset(base);
        let push = |open: &mut OpenSet, states: &mut Vec<NodeState>, node: u32, key: u32| {
            states[node as usize] = NodeState::new(1, 0, base + key, 0);
            open.push(states, node);
        };
        for (node, key) in [
            (3u32, 500u32),
            (7, 10),
            (1, 300),
            (9, 200),
            (4, 400),
            (5, 200),
        ] {
            push(&mut open, &mut states, node, key);
        }
        // Node 4 improves to 5: out of its bucket and into another.
        open.unlink(&mut states, 4);
        states[4].f = base + 5;
        open.push(&mut states, 4);
        // Node 9 leaves the shared bucket 200 from behind node 5's... wherever it is.
        open.unlink(&mut states, 9);
        states[9].f = base + 150;
        open.push(&mut states, 9);
        let order: Vec<u32> = std::iter::from_fn(|| open.pop(&mut states)).collect();
        assert_eq!(order, [4, 7, 9, 5, 1, 3]);
        assert!(order.iter().all(|&n| states[n as usize].is_closed()));
        open.reset(0);
        assert_eq!(open.pop(&mut states), None);
    }
}
