//! The search itself: A* or Dijkstra over a [`CostGrid`], on state kept between searches.
//!
//! A generation counter says which search a node's state belongs to, so a search never
//! clears a grid-sized array and costs only what it expands. The heuristic is the larger of
//! the octile distance and, when the map has landmarks, the ALT bounds (Goldberg and
//! Harrelson, "Computing the shortest path: A* search meets graph theory", 2005): with
//! `d(L, n)` the cost from landmark L to n, the triangle inequality gives
//! `d(n, goal) >= d(L, goal) - d(L, n)` and `d(n, goal) >= d(n, L) - d(goal, L)`. Moves here
//! cost their length plus the entered cell's penalty, so a path's cost and its reverse's
//! differ only by the penalties of its two ends: `d(n, L) = d(L, n) + pen(L) - pen(n)`,
//! and one Dijkstra from each landmark gives both bounds. Each bound, and so their maximum,
//! is consistent: A* expands every node at most once and returns an optimal path.

use super::cost::{octile, CostGrid, BLOCKED};
use super::open::{NodeState, OpenSet};

/// Landmarks per map component.
pub(crate) const LANDMARKS: usize = 8;
/// Costs from a node's landmarks to it (units; 0 where there are none).
pub(crate) type Bounds = [i32; LANDMARKS];

/// What the heuristic needs to know of the goal.
struct Target {
    x: isize,
    y: isize,
    straight: u32,
    diagonal: u32,
    bounds: Bounds,
    penalty: i32,
}

impl Target {
    #[inline(always)]
    fn heuristic(
        &self,
        node: usize,
        x: isize,
        y: isize,
        enter: &[u32],
        landmarks: Option<&[Bounds]>,
    ) -> u32 {
        let (dx, dy) = (x.abs_diff(self.x) as u32, y.abs_diff(self.y) as u32);
        let octile = octile(dx, dy, self.straight, self.diagonal) as i32;
        let Some(table) = landmarks else {
            return octile as u32;
        };
        let here = &table[node];
        let ends = self.penalty - enter[node] as i32;
        let mut best = [octile; LANDMARKS];
        for k in 0..LANDMARKS {
            let ahead = self.bounds[k] - here[k];
            best[k] = best[k].max(ahead).max(ends - ahead);
        }
        best.into_iter().max().unwrap_or(octile) as u32
    }
}

#[derive(Debug, Clone, Default)]
pub(crate) struct Search {
    pub states: Vec<NodeState>,
    generation: u32,
    open: OpenSet,
}

impl Search {
    /// State for a grid of `nodes` (allocates only when that changes).
    pub fn resize(&mut self, nodes: usize) {
        if self.states.len() != nodes {
            self.states.clear();
            self.states.resize(nodes, NodeState::default());
            self.generation = 0;
        }
    }

    /// The current search's mark: a node's state is this search's when it carries it.
    pub fn generation(&self) -> u32 {
        self.generation
    }

    fn next_generation(&mut self) -> u32 {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            // Once in 2^32 searches: forget every old mark so none can look current.
            self.states.fill(NodeState::default());
            self.generation = 1;
        }
        self.generation
    }

    /// A* from `start` to `goal` (`ASTAR`, with the landmarks' bounds if given), or
    /// Dijkstra from `start` over every node it reaches; the goal's cost if reached.
    pub fn run<const ASTAR: bool>(
        &mut self,
        costs: &CostGrid,
        start: u32,
        goal: u32,
        landmarks: Option<&[Bounds]>,
    ) -> Option<u32> {
        let generation = self.next_generation();
        let stride = costs.stride();
        let (straight, diagonal) = costs.step_units();
        let enter = &costs.enter[..];
        let (gx, gy) = (
            (goal as usize % stride) as isize,
            (goal as usize / stride) as isize,
        );
        let target = Target {
            x: gx,
            y: gy,
            straight,
            diagonal,
            bounds: landmarks.map_or([0; LANDMARKS], |t| t[goal as usize]),
            penalty: enter[goal as usize] as i32,
        };
        macro_rules! h {
            ($node:expr, $x:expr, $y:expr) => {
                if ASTAR {
                    target.heuristic($node, $x, $y, enter, landmarks)
                } else {
                    0
                }
            };
        }

        let Self { states, open, .. } = self;
        let (sx, sy) = (
            (start as usize % stride) as isize,
            (start as usize / stride) as isize,
        );
        let h0 = h!(start as usize, sx, sy);
        states[start as usize] = NodeState::new(generation, 0, h0, start);
        open.reset(h0);
        open.push(states, start);

        // A move to `nb` (at x, y) of length `step`; whether `nb` is free.
        macro_rules! relax {
            ($cur:expr, $g:expr, $nb:expr, $x:expr, $y:expr, $step:expr) => {{
                let nb: usize = $nb;
                let penalty = enter[nb];
                if penalty != BLOCKED {
                    let g2 = $g + $step + penalty;
                    let st = &mut states[nb];
                    if st.generation != generation {
                        *st = NodeState::new(generation, g2, g2 + h!(nb, $x, $y), $cur);
                        open.push(states, nb as u32);
                    } else if g2 < st.g && !st.is_closed() {
                        open.unlink(states, nb as u32);
                        let st = &mut states[nb];
                        (st.f, st.g, st.parent) = (st.f - st.g + g2, g2, $cur);
                        open.push(states, nb as u32);
                    }
                    true
                } else {
                    false
                }
            }};
        }
        while let Some(cur) = open.pop(states) {
            if ASTAR && cur == goal {
                return Some(states[cur as usize].g);
            }
            let c = cur as usize;
            let g = states[c].g;
            let (x, y) = if ASTAR {
                ((c % stride) as isize, (c / stride) as isize)
            } else {
                (0, 0)
            };
            // Straight moves first: a diagonal needs both cells beside it free.
            let east = relax!(cur, g, c + 1, x + 1, y, straight);
            let west = relax!(cur, g, c - 1, x - 1, y, straight);
            let north = relax!(cur, g, c + stride, x, y + 1, straight);
            let south = relax!(cur, g, c - stride, x, y - 1, straight);
            if east && north {
                relax!(cur, g, c + stride + 1, x + 1, y + 1, diagonal);
            }
            if east && south {
                relax!(cur, g, c - stride + 1, x + 1, y - 1, diagonal);
            }
            if west && north {
                relax!(cur, g, c + stride - 1, x - 1, y + 1, diagonal);
            }
            if west && south {
                relax!(cur, g, c - stride - 1, x - 1, y - 1, diagonal);
            }
        }
        None
    }
}
