//! Per-map precomputation for fast queries: the connected components of the free cells,
//! so a query between two components fails at once, and landmarks with their costs to every
//! cell, for the search's ALT bounds ([`super::search`]).
//!
//! Landmarks are placed per component by farthest-point selection: the first is the cell a
//! breadth-first search from any cell of the component reaches last, each next one the
//! cell whose cost from the landmarks chosen so far is largest. Landmarks at the far ends of
//! the free space give the tightest bounds for the queries between. Components of fewer than
//! [`MIN_CELLS`] cells get none (a search there is cheap anyway). The cost: one Dijkstra over
//! each component per landmark, in `set_map`.

use super::cost::CostGrid;
use super::search::{Bounds, Search, LANDMARKS};

/// The smallest component that gets landmarks.
pub(crate) const MIN_CELLS: usize = 64;

#[derive(Debug, Clone, Default)]
pub(crate) struct Landmarks {
    /// Component of each node, from 1; 0 for blocked and padding nodes.
    pub component: Vec<u32>,
    /// Costs from the node's component's landmarks to it.
    pub table: Vec<Bounds>,
    /// Nodes grouped by component, each group in breadth-first order.
    order: Vec<u32>,
    /// Scratch: each node's cost from the nearest landmark chosen so far.
    nearest: Vec<u32>,
}

impl Landmarks {
    /// Labels the components of `costs` and places `per_component` landmarks (at most
    /// [`LANDMARKS`]) in each large enough one. Allocates only when the grid's size changed.
    pub fn compute(&mut self, costs: &CostGrid, search: &mut Search, per_component: usize) {
        let nodes = costs.stride() * (costs.height() + 2);
        let per_component = per_component.min(LANDMARKS);
        self.component.clear();
        self.component.resize(nodes, 0);
        self.table.clear();
        self.table.resize(nodes, [0; LANDMARKS]);
        self.nearest.resize(nodes, 0);
        if self.order.capacity() < nodes {
            self.order = Vec::with_capacity(nodes);
        }
        self.order.clear();
        let mut label = 0;
        for seed in 0..nodes as u32 {
            if self.component[seed as usize] != 0 || !costs.node_is_free(seed) {
                continue;
            }
            label += 1;
            let begin = self.order.len();
            self.component[seed as usize] = label;
            self.order.push(seed);
            let mut head = begin;
            while let Some(&n) = self.order.get(head) {
                head += 1;
                for (m, _) in costs.successors(n) {
                    if self.component[m as usize] == 0 {
                        self.component[m as usize] = label;
                        self.order.push(m);
                    }
                }
            }
            if per_component > 0 && self.order.len() - begin >= MIN_CELLS {
                let Self {
                    table,
                    order,
                    nearest,
                    ..
                } = self;
                place(
                    costs,
                    search,
                    &order[begin..],
                    per_component,
                    table,
                    nearest,
                );
            }
        }
    }

    /// Whether a path may exist between two free nodes.
    pub fn connected(&self, a: u32, b: u32) -> bool {
        self.component[a as usize] == self.component[b as usize]
    }
}

fn place(
    costs: &CostGrid,
    search: &mut Search,
    members: &[u32],
    count: usize,
    table: &mut [Bounds],
    nearest: &mut [u32],
) {
    for &m in members {
        nearest[m as usize] = u32::MAX;
    }
    let mut landmark = members[members.len() - 1];
    for k in (0..LANDMARKS).take(count) {
        search.run::<false>(costs, landmark, landmark, None);
        let generation = search.generation();
        let mut farthest = (0, landmark);
        for &m in members {
            let st = &search.states[m as usize];
            debug_assert_eq!(st.generation, generation, "a component is connected");
            table[m as usize][k] = st.g as i32;
            let n = &mut nearest[m as usize];
            *n = (*n).min(st.g);
            if *n > farthest.0 {
                farthest = (*n, m);
            }
        }
        landmark = farthest.1;
    }
}
