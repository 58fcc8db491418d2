//! A* on the grid: Manhattan heuristic, 4 moves, holes as walls, unit cost.

use crate::error::{Error, Result};
use eirl_gridworld::{Action, GridMap, Tile};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// How A* orders frontier nodes of equal `f = g + h`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TieBreak {
    /// Smaller `h` first (deeper nodes first: the usual choice, fewest expansions). Default.
    #[default]
    LowH,
    /// Smaller `g` first (shallower nodes first: breadth-like).
    LowG,
}

/// The fixed tie-breaking of [`astar_with`].
///
/// Frontier nodes are ordered by `f`, then by [`TieBreak`], then first pushed first out (FIFO).
/// Neighbours are pushed in `order`; a neighbour's parent changes only on a strictly shorter `g`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AstarOptions {
    /// Expansion order of the four moves. Default `[Left, Down, Right, Up]` (action index order).
    pub order: [Action; 4],
    /// Ordering among equal `f`. Default [`TieBreak::LowH`].
    pub tie: TieBreak,
}

impl Default for AstarOptions {
    fn default() -> Self {
        Self { order: Action::ALL, tie: TieBreak::LowH }
    }
}

/// A reusable A* search: flat per-state arrays and a binary heap, reset in time proportional to
/// the nodes the last search touched (so many searches on one map, as in [`astar_policy`], do
/// not pay `O(S)` each).
#[derive(Debug, Clone)]
pub struct Astar<'m> {
    map: &'m GridMap,
    opts: AstarOptions,
    goal_rc: Vec<(u32, u32)>,
    /// `g + 1`, 0 = not reached.
    g1: Vec<u32>,
    parent: Vec<u32>,
    closed: Vec<bool>,
    touched: Vec<u32>,
    heap: BinaryHeap<Reverse<u128>>,
}

impl<'m> Astar<'m> {
    /// A search over `map` with `opts`.
    pub fn new(map: &'m GridMap, opts: AstarOptions) -> Self {
        let n = map.n_states();
        let goal_rc = map.goals().iter().map(|&g| (map.coords(g).0 as u32, map.coords(g).1 as u32)).collect();
        Self {
            map,
            opts,
            goal_rc,
            g1: vec![0; n],
            parent: vec![0; n],
            closed: vec![false; n],
            // Reserved up front (pages are only touched when used): a large search then never
            // copies its frontier on growth.
            touched: Vec::with_capacity(n),
            heap: BinaryHeap::with_capacity(n),
        }
    }

    /// Manhattan distance from cell `(r, c)` to the nearest goal.
    #[inline]
    fn h(&self, r: u32, c: u32) -> u32 {
        match self.goal_rc.as_slice() {
            [(gr, gc)] => r.abs_diff(*gr) + c.abs_diff(*gc),
            goals => goals.iter().map(|&(gr, gc)| r.abs_diff(gr) + c.abs_diff(gc)).min().unwrap_or(0),
        }
    }

    fn reset(&mut self) {
        for &s in &self.touched {
            let s = s as usize;
            self.g1[s] = 0;
            self.closed[s] = false;
        }
        self.touched.clear();
        self.heap.clear();
    }

    #[inline]
    fn push(&mut self, s: usize, h: u32, g: u32, seq: &mut u32) {
        let tie = match self.opts.tie {
            TieBreak::LowH => h,
            TieBreak::LowG => g,
        };
        let key = (u128::from(g + h) << 96) | (u128::from(tie) << 64) | (u128::from(*seq) << 32) | s as u128;
        *seq = seq.wrapping_add(1);
        self.heap.push(Reverse(key));
    }

    /// A shortest path of states from `from` to the nearest goal (both included).
    ///
    /// # Errors
    /// [`Error::InvalidState`] when `from` is outside the map or a hole; [`Error::Unreachable`]
    /// when no goal can be reached.
    pub fn search(&mut self, from: usize) -> Result<Vec<usize>> {
        let map = self.map;
        let n = map.n_states();
        if from >= n || map.tile(from) == Tile::Hole {
            return Err(Error::InvalidState { state: from, n_states: n });
        }
        self.reset();
        let tiles = map.tiles();
        let mut seq = 0u32;
        self.g1[from] = 1;
        self.touched.push(from as u32);
        let cols = map.cols();
        let (rows, cols32) = (map.rows() as u32, cols as u32);
        self.push(from, self.h((from / cols) as u32, (from % cols) as u32), 0, &mut seq);
        while let Some(Reverse(key)) = self.heap.pop() {
            let s = (key & 0xffff_ffff) as usize;
            if self.closed[s] {
                continue;
            }
            self.closed[s] = true;
            if tiles[s] == Tile::Goal {
                let mut path = vec![s];
                let mut v = s;
                while v != from {
                    v = self.parent[v] as usize;
                    path.push(v);
                }
                path.reverse();
                return Ok(path);
            }
            let ng1 = self.g1[s] + 1;
            let (r, c) = ((s / cols) as u32, (s % cols) as u32);
            for a in self.opts.order {
                // The neighbour without a division: a move into the border is skipped.
                let (t, tr, tc) = match a {
                    Action::Left if c > 0 => (s - 1, r, c - 1),
                    Action::Down if r + 1 < rows => (s + cols, r + 1, c),
                    Action::Right if c + 1 < cols32 => (s + 1, r, c + 1),
                    Action::Up if r > 0 => (s - cols, r - 1, c),
                    _ => continue,
                };
                if tiles[t] == Tile::Hole {
                    continue;
                }
                let old = self.g1[t];
                if old != 0 && old <= ng1 {
                    continue;
                }
                if old == 0 {
                    self.touched.push(t as u32);
                }
                self.g1[t] = ng1;
                self.parent[t] = s as u32;
                self.push(t, self.h(tr, tc), ng1 - 1, &mut seq);
            }
        }
        Err(Error::Unreachable { from })
    }
}

/// A* from the start with the default [`AstarOptions`]: states from start to the nearest goal.
///
/// On the built-in 8×8 map (107 shortest paths of 14 moves, risks 4 to 20) the default order
/// `[Left, Down, Right, Up]` returns `0 8 16 24 25 26 27 28 36 44 45 53 61 62 63` (down three
/// rows, then through the holes' neighbourhood), of risk 18; any order that tries `Right` before
/// `Down`, e.g. `[Right, Down, Left, Up]`, returns `0 1 2 3 4 5 6 7 15 23 31 39 47 55 63` (along
/// the top row, then down the right edge), of risk 4 (tested in `tests/astar.rs`).
///
/// # Errors
/// [`Error::Unreachable`] when holes cut the start off every goal.
///
/// # Examples
/// ```
/// use eirl_gridworld::GridMap;
/// let map = GridMap::builtin("4x4").unwrap();
/// let path = eirl_rl::astar(&map).unwrap();
/// assert_eq!(path.len(), 7);
/// assert_eq!((path[0], path[6]), (0, 15));
/// ```
pub fn astar(map: &GridMap) -> Result<Vec<usize>> {
    astar_with(map, map.start(), &AstarOptions::default())
}

/// A* from state `from` with the default [`AstarOptions`].
///
/// # Errors
/// As [`Astar::search`].
pub fn astar_from(map: &GridMap, from: usize) -> Result<Vec<usize>> {
    astar_with(map, from, &AstarOptions::default())
}

/// A* from state `from` with the given tie-breaking.
///
/// # Errors
/// As [`Astar::search`].
pub fn astar_with(map: &GridMap, from: usize, opts: &AstarOptions) -> Result<Vec<usize>> {
    Astar::new(map, *opts).search(from)
}

/// The closed-loop A* policy with the default options: per state a first move of a shortest
/// path to the nearest goal (holes as walls), from one backward breadth-first search from the
/// goals — linear in the cells (the former one A* search per state took 9 s at 256 × 256).
/// Terminal cells (holes, goals) and cells from which no goal can be reached get action 0
/// (LEFT).
///
/// The tie-break, when several moves lead one step closer to a goal: the neighbour with the
/// smaller Manhattan distance to the nearest goal (A*'s heuristic, so the move A* expands
/// first), then the first move in `order`. On the built-in maps this is, for every move order,
/// the first move of the path [`astar_from`] returns from each state; on random maps it is so
/// for all but about 0.1 % of the cells, where A*'s frontier order picks another shortest path
/// of the same length (measured in `tests/astar.rs` against the per-state searches).
///
/// # Examples
/// ```
/// use eirl_gridworld::GridMap;
/// let map = GridMap::builtin("8x8").unwrap();
/// let policy = eirl_rl::astar_policy(&map);
/// assert_eq!(policy[0], 1); // DOWN, the first move of `astar(&map)`
/// ```
pub fn astar_policy(map: &GridMap) -> Vec<u8> {
    astar_policy_with(map, &AstarOptions::default())
}

/// [`astar_policy`] with the given move order (`opts.tie` orders A*'s frontier and plays no part
/// here).
pub fn astar_policy_with(map: &GridMap, opts: &AstarOptions) -> Vec<u8> {
    let n = map.n_states();
    // BFS over the reversed grid from every goal: moves are symmetric between non-hole cells, so
    // the distance to the nearest goal is a BFS from the goals through non-hole cells.
    let mut dist = vec![u32::MAX; n];
    let mut queue = std::collections::VecDeque::with_capacity(map.goals().len());
    for &g in map.goals() {
        dist[g] = 0;
        queue.push_back(g);
    }
    while let Some(s) = queue.pop_front() {
        for a in Action::ALL {
            let t = map.neighbor(s, a);
            if dist[t] == u32::MAX && map.tile(t) != Tile::Hole {
                dist[t] = dist[s] + 1;
                queue.push_back(t);
            }
        }
    }
    let goal_rc: Vec<(usize, usize)> = map.goals().iter().map(|&g| map.coords(g)).collect();
    let h = |t: usize| {
        let (r, c) = map.coords(t);
        goal_rc.iter().map(|&(gr, gc)| r.abs_diff(gr) + c.abs_diff(gc)).min().unwrap_or(0)
    };
    (0..n)
        .map(|s| {
            if map.is_terminal(s) || dist[s] == u32::MAX {
                return 0;
            }
            let mut best: Option<(usize, Action)> = None;
            for a in opts.order {
                let t = map.neighbor(s, a);
                if t != s && dist[t] != u32::MAX && dist[t] + 1 == dist[s] {
                    let ht = h(t);
                    if best.is_none_or(|(bh, _)| ht < bh) {
                        best = Some((ht, a));
                    }
                }
            }
            best.map_or(0, |(_, a)| a as u8)
        })
        .collect()
}
