//! A*: the documented 8×8 paths, BFS agreement on random maps, shortest-path counts, errors.

use eirl_gridworld::{Action, GridMap, GridWorld};
use eirl_rl::{
    AstarOptions, Error, Outcome, TieBreak, astar, astar_from, astar_policy, astar_with, bfs_distance,
    count_shortest_paths, enumerate_shortest_paths, rollout,
};
use proptest::prelude::*;

const RISK18: [usize; 15] = [0, 8, 16, 24, 25, 26, 27, 28, 36, 44, 45, 53, 61, 62, 63];
const RISK4: [usize; 15] = [0, 1, 2, 3, 4, 5, 6, 7, 15, 23, 31, 39, 47, 55, 63];

#[test]
fn the_8x8_paths_of_risk_18_and_4() {
    let map = GridMap::builtin("8x8").unwrap();
    let path = astar(&map).unwrap();
    assert_eq!(path, RISK18);
    assert_eq!(map.path_risk(&path).unwrap().total, 18.0);
    for tie in [TieBreak::LowH, TieBreak::LowG] {
        let right_first =
            AstarOptions { order: [Action::Right, Action::Down, Action::Left, Action::Up], tie };
        let path = astar_with(&map, 0, &right_first).unwrap();
        assert_eq!(path, RISK4);
        assert_eq!(map.path_risk(&path).unwrap().total, 4.0);
    }
}

#[test]
fn the_8x8_has_107_shortest_paths_of_risk_4_to_20() {
    let map = GridMap::builtin("8x8").unwrap();
    assert_eq!(count_shortest_paths(&map), 107);
    let all = enumerate_shortest_paths(&map, usize::MAX).unwrap();
    assert_eq!(all.len(), 107);
    let mut distinct = all.clone();
    distinct.sort();
    distinct.dedup();
    assert_eq!(distinct.len(), 107);
    let risks: Vec<f64> = all.iter().map(|p| map.path_risk(p).unwrap().total).collect();
    assert_eq!(risks.iter().copied().fold(f64::INFINITY, f64::min), 4.0);
    assert_eq!(risks.iter().copied().fold(0.0, f64::max), 20.0);
    assert!(all.iter().all(|p| p.len() == 15 && p[0] == 0 && p[14] == 63));
    assert!(all.contains(&RISK4.to_vec()) && all.contains(&RISK18.to_vec()));
    assert_eq!(enumerate_shortest_paths(&map, 5).unwrap().len(), 5);
}

#[test]
fn the_closed_loop_policy_replays_the_path_and_recovers() {
    let map = GridMap::builtin("8x8").unwrap();
    let world = GridWorld::deterministic(map.clone()).unwrap();
    let policy = astar_policy(&map);
    let t = rollout(&world, &policy, 0).unwrap();
    assert_eq!(t.outcome, Outcome::Goal);
    assert_eq!(t.states, RISK18);
    // From every safe cell, following the policy reaches a goal along a shortest path.
    for s in 0..map.n_states() {
        if map.is_terminal(s) {
            assert_eq!(policy[s], 0);
            continue;
        }
        let d = astar_from(&map, s).unwrap().len() - 1;
        let mut cur = s;
        for _ in 0..d {
            cur = map.neighbor(cur, Action::ALL[usize::from(policy[cur])]);
        }
        assert!(map.goals().contains(&cur), "from {s}");
    }
}

#[test]
fn unreachable_and_bad_states_are_typed_errors() {
    let walled = GridMap::from_rows(&["SH", "HG"]).unwrap();
    assert_eq!(astar(&walled), Err(Error::Unreachable { from: 0 }));
    assert_eq!(count_shortest_paths(&walled), 0);
    assert!(matches!(enumerate_shortest_paths(&walled, 3), Err(Error::Unreachable { .. })));
    assert_eq!(astar_policy(&walled), vec![0, 0, 0, 0]);
    let map = GridMap::builtin("4x4").unwrap();
    assert_eq!(astar_from(&map, 16), Err(Error::InvalidState { state: 16, n_states: 16 }));
    assert_eq!(astar_from(&map, 5), Err(Error::InvalidState { state: 5, n_states: 16 }));
    assert_eq!(astar_from(&map, 15).unwrap(), vec![15]);
    assert!(Error::Unreachable { from: 0 }.to_string().contains("state 0"));
}

#[test]
fn nearest_of_several_goals() {
    let map = GridMap::from_rows(&["GFFSFG", "FFFFFF"]).unwrap();
    // Goal 0 is three moves away, goal 5 two.
    assert_eq!(astar(&map).unwrap(), vec![3, 4, 5]);
    assert_eq!(count_shortest_paths(&map), 1);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn astar_cost_equals_bfs_distance(size in 2usize..40, p in 0.6f64..1.0, seed in 0u64..1_000_000) {
        let map = GridMap::random(size, p, seed).unwrap();
        prop_assert!(map.is_solvable());
        let d = bfs_distance(&map).unwrap();
        for tie in [TieBreak::LowH, TieBreak::LowG] {
            let path = astar_with(&map, map.start(), &AstarOptions { tie, ..Default::default() }).unwrap();
            prop_assert_eq!(path.len() - 1, d);
            prop_assert!(map.check_path(&path).is_ok());
            prop_assert!(path[1..].iter().all(|&s| !map.is_terminal(s) || s == *path.last().unwrap()));
            prop_assert!(map.goals().contains(path.last().unwrap()));
        }
        prop_assert!(count_shortest_paths(&map) >= 1);
    }

    #[test]
    fn enumerated_paths_are_shortest_and_counted(size in 2usize..8, p in 0.7f64..1.0, seed in 0u64..1_000) {
        let map = GridMap::random(size, p, seed).unwrap();
        let d = bfs_distance(&map).unwrap();
        let all = enumerate_shortest_paths(&map, 10_000).unwrap();
        prop_assert_eq!(all.len() as u128, count_shortest_paths(&map).min(10_000));
        for path in &all {
            prop_assert_eq!(path.len() - 1, d);
            prop_assert!(map.check_path(path).is_ok());
        }
    }
}

/// The former `astar_policy_with`: one A* search per state, its path's first move. Kept as the
/// reference of the backward search.
fn per_cell_policy(map: &GridMap, opts: &AstarOptions) -> Vec<u8> {
    let mut search = eirl_rl::Astar::new(map, *opts);
    (0..map.n_states())
        .map(|s| {
            if map.is_terminal(s) {
                return 0;
            }
            match search.search(s) {
                Ok(path) if path.len() >= 2 => {
                    Action::ALL.iter().position(|&a| map.neighbor(s, a) == path[1]).map_or(0, |a| a as u8)
                }
                _ => 0,
            }
        })
        .collect()
}

/// Every permutation of the four moves.
fn all_orders() -> Vec<[Action; 4]> {
    let mut out = Vec::new();
    for a in 0..4usize {
        for b in (0..4).filter(|&b| b != a) {
            for c in (0..4).filter(|&c| c != a && c != b) {
                let d = 6 - a - b - c;
                out.push([Action::ALL[a], Action::ALL[b], Action::ALL[c], Action::ALL[d]]);
            }
        }
    }
    assert_eq!(out.len(), 24);
    out
}

#[test]
fn the_backward_policy_equals_the_per_cell_searches_on_the_builtin_maps() {
    for name in ["4x4", "8x8"] {
        let map = GridMap::builtin(name).unwrap();
        for order in all_orders() {
            for tie in [TieBreak::LowH, TieBreak::LowG] {
                let opts = AstarOptions { order, tie };
                assert_eq!(
                    eirl_rl::astar_policy_with(&map, &opts),
                    per_cell_policy(&map, &opts),
                    "{name} {order:?} {tie:?}"
                );
            }
        }
    }
}

#[test]
fn the_backward_policy_takes_shortest_paths_and_mostly_the_per_cell_move() {
    let (mut cells, mut differ) = (0usize, 0usize);
    for size in [5usize, 9, 16, 24] {
        for p in [0.65, 0.8, 1.0] {
            for seed in 0..6 {
                let Ok(map) = GridMap::random(size, p, seed) else { continue };
                let dist_to_goal = |s: usize| astar_from(&map, s).map(|path| path.len() - 1).ok();
                for order in [Action::ALL, [Action::Right, Action::Down, Action::Left, Action::Up]] {
                    let opts = AstarOptions { order, ..Default::default() };
                    let fast = eirl_rl::astar_policy_with(&map, &opts);
                    let slow = per_cell_policy(&map, &opts);
                    for s in 0..map.n_states() {
                        if map.is_terminal(s) {
                            assert_eq!(fast[s], 0);
                            continue;
                        }
                        let Some(d) = dist_to_goal(s) else {
                            assert_eq!((fast[s], slow[s]), (0, 0));
                            continue;
                        };
                        // Each move is one step closer to a goal, as A*'s.
                        let t = map.neighbor(s, Action::ALL[usize::from(fast[s])]);
                        assert_eq!(dist_to_goal(t), Some(d - 1), "size {size} p {p} seed {seed} state {s}");
                        cells += 1;
                        differ += usize::from(fast[s] != slow[s]);
                    }
                }
            }
        }
    }
    // Both are shortest-path policies; they pick the same move at all but a few cells.
    assert!(differ * 100 < cells, "{differ} of {cells} cells differ");
}

#[test]
fn the_backward_policy_is_linear_on_a_large_map() {
    // 1024 x 1024: one BFS (the per-cell searches did not finish in 40 s). No timing asserted.
    let map = GridMap::random(1024, 0.8, 1).unwrap();
    let policy = astar_policy(&map);
    let world = GridWorld::deterministic(map.clone()).unwrap();
    let t = rollout(&world, &policy, 0).unwrap();
    assert_eq!(t.outcome, Outcome::Goal);
    assert_eq!(t.states.len() - 1, bfs_distance(&map).unwrap());
}
