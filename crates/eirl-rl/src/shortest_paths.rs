//! Counting and enumerating all shortest start→goal paths (holes as walls, 4 moves).

use crate::error::{Error, Result};
use eirl_gridworld::{Action, GridMap, Tile, limits};
use std::collections::VecDeque;

const UNSEEN: u32 = u32::MAX;

/// BFS distances from `sources` through non-hole cells, not expanding from cells in `stop`.
fn bfs(map: &GridMap, sources: &[usize], stop_at_goals: bool) -> Vec<u32> {
    let mut dist = vec![UNSEEN; map.n_states()];
    let mut queue = VecDeque::new();
    for &s in sources {
        dist[s] = 0;
        queue.push_back(s);
    }
    while let Some(s) = queue.pop_front() {
        if stop_at_goals && map.tile(s) == Tile::Goal {
            continue;
        }
        for a in Action::ALL {
            let t = map.neighbor(s, a);
            if dist[t] == UNSEEN && map.tile(t) != Tile::Hole {
                dist[t] = dist[s] + 1;
                queue.push_back(t);
            }
        }
    }
    dist
}

/// The BFS distance (moves) from the start to the nearest goal, holes as walls; `None` when no
/// goal can be reached. The reference the A* tests compare against.
pub fn bfs_distance(map: &GridMap) -> Option<usize> {
    let dist = bfs(map, &[map.start()], true);
    map.goals().iter().map(|&g| dist[g]).filter(|&d| d != UNSEEN).min().map(|d| d as usize)
}

/// The number of distinct shortest paths from the start to the nearest goal(s), saturating at
/// `u128::MAX`; 0 when no goal can be reached.
///
/// # Examples
/// ```
/// use eirl_gridworld::GridMap;
/// let open = GridMap::from_rows(&["SFF", "FFF", "FFG"]).unwrap();
/// assert_eq!(eirl_rl::count_shortest_paths(&open), 6); // C(4, 2)
/// ```
pub fn count_shortest_paths(map: &GridMap) -> u128 {
    let dist = bfs(map, &[map.start()], true);
    let Some(d_min) = map.goals().iter().map(|&g| dist[g]).filter(|&d| d != UNSEEN).min() else {
        return 0;
    };
    let n = map.n_states();
    let mut order: Vec<usize> = (0..n).filter(|&s| dist[s] != UNSEEN && dist[s] <= d_min).collect();
    order.sort_by_key(|&s| dist[s]);
    let mut count = vec![0u128; n];
    count[map.start()] = 1;
    for &s in &order {
        if map.tile(s) == Tile::Goal || count[s] == 0 {
            continue;
        }
        for a in Action::ALL {
            let t = map.neighbor(s, a);
            if t != s && dist[t] == dist[s] + 1 {
                count[t] = count[t].saturating_add(count[s]);
            }
        }
    }
    map.goals().iter().filter(|&&g| dist[g] == d_min).fold(0u128, |acc, &g| acc.saturating_add(count[g]))
}

/// Up to `limit` shortest paths from the start to the nearest goal(s), each a list of states,
/// in lexicographic order of their actions (`0 LEFT, 1 DOWN, 2 RIGHT, 3 UP` at every step).
///
/// # Errors
/// [`Error::Unreachable`] when no goal can be reached; a size error (wrapped) when more than
/// [`limits::MAX_BUFFER_BYTES`] of paths would be listed (never reserved from `limit`).
///
/// # Examples
/// ```
/// use eirl_gridworld::GridMap;
/// let map = GridMap::from_rows(&["SF", "FG"]).unwrap();
/// assert_eq!(eirl_rl::enumerate_shortest_paths(&map, 10).unwrap(), vec![vec![0, 2, 3], vec![0, 1, 3]]);
/// ```
pub fn enumerate_shortest_paths(map: &GridMap, limit: usize) -> Result<Vec<Vec<usize>>> {
    let from_start = bfs(map, &[map.start()], true);
    let d_min = map
        .goals()
        .iter()
        .map(|&g| from_start[g])
        .filter(|&d| d != UNSEEN)
        .min()
        .ok_or(Error::Unreachable { from: map.start() })?;
    let to_goal = bfs(map, map.goals(), false);
    let on_path = |s: usize, d: u32| from_start[s] == d && to_goal[s] == d_min - d;
    let max_paths = (limits::MAX_BUFFER_BYTES / (8 * (d_min as usize + 1))).min(limit.max(1));
    let mut paths = Vec::new();
    // Depth-first, each frame the next action index to try.
    let mut path = vec![map.start()];
    let mut next_action = vec![0usize];
    while let Some(&s) = path.last() {
        if paths.len() >= limit {
            break;
        }
        let depth = path.len() - 1;
        if depth as u32 == d_min {
            // Each path holds d_min + 1 states: the list is grown within the size policy.
            limits::try_grow("the shortest paths", &mut paths, max_paths)?;
            if paths.len() % 4096 == 4095 {
                limits::check_interrupt()?;
            }
            paths.push(path.clone());
            path.pop();
            next_action.pop();
            continue;
        }
        let Some(i) = next_action.last_mut() else { break };
        if *i >= 4 {
            path.pop();
            next_action.pop();
            continue;
        }
        let t = map.neighbor(s, Action::ALL[*i]);
        *i += 1;
        if t != s && map.tile(t) != Tile::Hole && on_path(t, depth as u32 + 1) {
            path.push(t);
            next_action.push(0);
        }
    }
    Ok(paths)
}
