//! Maps: random maps are solvable and reproducible (proptest), the large-map guarantee, the
//! built-in maps equal Gymnasium's, risk levels.

use eirl_gridworld::{GridMap, Tile};
use proptest::prelude::*;
use std::collections::VecDeque;

/// BFS distance from the start to the nearest goal through non-hole cells (independent of
/// `GridMap::is_solvable`, which is a DFS).
fn bfs_distance(map: &GridMap) -> Option<usize> {
    let (rows, cols) = (map.rows(), map.cols());
    let mut dist = vec![usize::MAX; map.n_states()];
    let mut queue = VecDeque::from([map.start()]);
    dist[map.start()] = 0;
    while let Some(s) = queue.pop_front() {
        if map.tile(s) == Tile::Goal {
            return Some(dist[s]);
        }
        let (r, c) = (s / cols, s % cols);
        let mut nbrs = Vec::with_capacity(4);
        if r > 0 {
            nbrs.push(s - cols);
        }
        if r + 1 < rows {
            nbrs.push(s + cols);
        }
        if c > 0 {
            nbrs.push(s - 1);
        }
        if c + 1 < cols {
            nbrs.push(s + 1);
        }
        for t in nbrs {
            if dist[t] == usize::MAX && map.tile(t) != Tile::Hole {
                dist[t] = dist[s] + 1;
                queue.push_back(t);
            }
        }
    }
    None
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn random_maps_are_solvable_and_reproducible(size in 2usize..=64, p in 0.6f64..=1.0, seed in any::<u64>()) {
        let map = GridMap::random(size, p, seed).unwrap();
        prop_assert_eq!((map.rows(), map.cols()), (size, size));
        prop_assert_eq!(map.start(), 0);
        prop_assert_eq!(map.goals(), &[size * size - 1][..]);
        prop_assert!(map.is_solvable());
        let d = bfs_distance(&map);
        prop_assert!(d.is_some());
        prop_assert!(d.unwrap_or(0) >= 2 * (size - 1));
        prop_assert!(map.tiles()[1..size * size - 1].iter().all(|t| matches!(t, Tile::Frozen | Tile::Hole)));
        prop_assert_eq!(&map, &GridMap::random(size, p, seed).unwrap());
        // It round-trips through its rows.
        prop_assert_eq!(&map, &GridMap::from_rows(&map.to_rows()).unwrap());
    }
}

#[test]
fn a_1024_by_1024_random_map_builds_and_is_solvable() {
    let map = GridMap::random(1024, 0.8, 0).unwrap();
    assert_eq!(map.n_states(), 1 << 20);
    assert!(bfs_distance(&map).is_some());
    let holes = map.tiles().iter().filter(|&&t| t == Tile::Hole).count() as f64 / map.n_states() as f64;
    assert!((holes - 0.2).abs() < 0.01, "hole fraction {holes}");
}

#[test]
fn different_seeds_give_different_maps() {
    assert_ne!(GridMap::random(16, 0.8, 1).unwrap(), GridMap::random(16, 0.8, 2).unwrap());
    assert!(GridMap::random(16, 1.0, 5).unwrap().tiles().iter().all(|&t| t != Tile::Hole));
}

#[test]
fn builtin_maps_equal_gymnasium() {
    let m4 = GridMap::builtin("4x4").unwrap();
    assert_eq!(m4.to_rows(), ["SFFF", "FHFH", "FFFH", "HFFG"]);
    let m8 = GridMap::builtin("8x8").unwrap();
    assert_eq!(
        m8.to_rows(),
        ["SFFFFFFF", "FFFFFFFF", "FFFHFFFF", "FFFFFHFF", "FFFHFFFF", "FHHFFFHF", "FHFFHFHF", "FFFHFFFG"]
    );
    assert_eq!((m8.start(), m8.goals()), (0, &[63][..]));
}

#[test]
fn risk_levels_of_the_8x8_map_by_hand() {
    // Counted by hand from the map (number of hole 4-neighbours per cell).
    #[rustfmt::skip]
    let expected: [u8; 64] = [
        0, 0, 0, 0, 0, 0, 0, 0,
        0, 0, 0, 1, 0, 0, 0, 0,
        0, 0, 1, 0, 1, 1, 0, 0,
        0, 0, 0, 2, 1, 0, 1, 0,
        0, 1, 2, 0, 1, 1, 1, 0,
        1, 2, 1, 2, 1, 1, 1, 1,
        1, 1, 2, 2, 0, 2, 1, 1,
        0, 1, 1, 0, 2, 0, 1, 0,
    ];
    let map = GridMap::builtin("8x8").unwrap();
    assert_eq!(map.risk_levels(), expected);
    let values = map.risk_values();
    assert!(values.iter().zip(expected).all(|(&v, l)| v == 2.0 * f64::from(l)));
    // Along the top row and down the right column: only cells 47 and 55 (level 1 each) count.
    let path: Vec<usize> = (0..8).chain((1..8).map(|r| r * 8 + 7)).collect();
    let r = map.path_risk(&path).unwrap();
    assert_eq!(r.cells, 15);
    assert_eq!(r.total, 4.0);
    assert!((r.per_cell - r.total / 15.0).abs() < 1e-15);
    // A revisited cell counts again; staying put is a valid step.
    assert_eq!(map.path_risk(&[11, 11, 11]).unwrap().total, 6.0);
    assert_eq!(map.path_risk(&[]).unwrap().per_cell, 0.0);
}
