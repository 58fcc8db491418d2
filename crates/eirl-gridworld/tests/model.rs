//! The exact transition model against an independent dense construction, and its invariants on
//! random maps under random slip and wind (proptest).
#![expect(clippy::unwrap_used, reason = "test helpers outside #[test] functions unwrap known-good values")]

use eirl_gridworld::{Dynamics, GridMap, Tile, TransitionModel};
use proptest::prelude::*;

/// `(row, col)` moved by action `a` (`0 L, 1 D, 2 R, 3 U`), clipped at the border — written
/// from the coordinates, not from `GridMap::neighbor`.
fn moved(rows: usize, cols: usize, s: usize, a: usize) -> usize {
    let (r, c) = ((s / cols) as i64, (s % cols) as i64);
    let (dr, dc) = [(0, -1), (1, 0), (0, 1), (-1, 0)][a];
    let (r2, c2) = (r + dr, c + dc);
    if r2 < 0 || c2 < 0 || r2 >= rows as i64 || c2 >= cols as i64 {
        s
    } else {
        (r2 as usize) * cols + c2 as usize
    }
}

/// The dense `S × 4 × S` model built straight from docs/method.md §6: slip over the three moves
/// `a−1, a, a+1` (mod 4), then wind from a non-terminal cell, accumulating duplicates.
fn reference_dense(map: &GridMap, d: &Dynamics) -> Vec<f64> {
    let (rows, cols, n) = (map.rows(), map.cols(), map.n_states());
    let terminal = |s: usize| matches!(map.tile(s), Tile::Hole | Tile::Goal);
    let mut t = vec![0.0; n * 4 * n];
    for s in 0..n {
        for a in 0..4 {
            let row = &mut t[(s * 4 + a) * n..(s * 4 + a + 1) * n];
            if terminal(s) {
                row[s] = 1.0;
                continue;
            }
            let slips: Vec<(usize, f64)> = if d.slippery {
                let q = d.success_rate;
                vec![((a + 3) % 4, (1.0 - q) / 2.0), (a, q), ((a + 1) % 4, (1.0 - q) / 2.0)]
            } else {
                vec![(a, 1.0)]
            };
            for (b, pb) in slips {
                let s1 = moved(rows, cols, s, b);
                if terminal(s1) {
                    row[s1] += pb;
                    continue;
                }
                row[s1] += pb * (1.0 - d.wind);
                for e in 0..4 {
                    row[moved(rows, cols, s1, e)] += pb * d.wind / 4.0;
                }
            }
        }
    }
    t
}

/// A random `rows × cols` map: holes with probability `hole_p`, one start and one goal at
/// distinct random cells (not necessarily solvable — the model does not care).
fn arb_map() -> impl Strategy<Value = GridMap> {
    (1usize..7, 2usize..7, 0.0f64..0.5, any::<u64>()).prop_map(|(rows, cols, hole_p, seed)| {
        let n = rows * cols;
        let mut x = seed | 1;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut tiles: Vec<Tile> = (0..n)
            .map(|_| {
                if ((next() >> 11) as f64 / (1u64 << 53) as f64) < hole_p { Tile::Hole } else { Tile::Frozen }
            })
            .collect();
        let start = (next() % n as u64) as usize;
        let goal = (start + 1 + (next() % (n as u64 - 1)) as usize) % n;
        tiles[start] = Tile::Start;
        tiles[goal] = Tile::Goal;
        GridMap::from_tiles(rows, cols, tiles).unwrap()
    })
}

fn arb_dynamics() -> impl Strategy<Value = Dynamics> {
    (any::<bool>(), 0.0f64..=1.0, prop_oneof![Just(0.0), Just(1.0), 0.0f64..=1.0])
        .prop_map(|(slippery, success_rate, wind)| Dynamics { slippery, success_rate, wind })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn rows_sum_to_one_sorted_distinct_and_match_the_reference(map in arb_map(), d in arb_dynamics()) {
        let m = TransitionModel::new(&map, &d).unwrap();
        let n = map.n_states();
        for s in 0..n {
            for a in 0..4 {
                let (next, prob) = m.row(s, a);
                prop_assert!(!next.is_empty());
                prop_assert!(next.windows(2).all(|w| w[0] < w[1]), "row ({s}, {a}) not sorted/distinct: {next:?}");
                prop_assert!(next.iter().all(|&t| (t as usize) < n));
                prop_assert!(prob.iter().all(|&p| p > 0.0 && p <= 1.0 + 1e-12), "row ({s}, {a}): {prob:?}");
                let total: f64 = prob.iter().sum();
                prop_assert!((total - 1.0).abs() < 1e-12, "row ({s}, {a}) sums to {total}");
            }
        }
        let dense = m.to_dense(1 << 30).unwrap();
        let reference = reference_dense(&map, &d);
        for (i, (x, y)) in dense.iter().zip(&reference).enumerate() {
            prop_assert!((x - y).abs() < 1e-12, "entry {i}: model {x} reference {y}");
        }
    }

    #[test]
    fn sampling_inverts_the_cdf(map in arb_map(), d in arb_dynamics(), u in 0.0f64..1.0) {
        let m = TransitionModel::new(&map, &d).unwrap();
        for s in 0..map.n_states() {
            for a in 0..4 {
                let (next, prob) = m.row(s, a);
                // The reference: the first index whose cumulative probability exceeds u.
                let mut acc = 0.0;
                let mut want = *next.last().unwrap() as usize;
                for (&t, &p) in next.iter().zip(prob) {
                    acc += p;
                    if u < acc {
                        want = t as usize;
                        break;
                    }
                }
                let (got, p) = m.sample_with_prob(s, a, u);
                prop_assert_eq!(got, want);
                prop_assert_eq!(m.sample(s, a, u), got);
                prop_assert!((p - m.prob(s, a, got)).abs() == 0.0);
            }
        }
    }
}

#[test]
fn builtin_slippery_rows_match_gymnasium_counts() {
    // Gymnasium's env.P for 4x4 slippery: the corner (0, LEFT) gives {0: 2/3, 4: 1/3}.
    let map = GridMap::builtin("4x4").unwrap();
    let m = TransitionModel::new(&map, &Dynamics::slippery(1.0 / 3.0, 0.0)).unwrap();
    let (next, prob) = m.row(0, 0);
    assert_eq!(next, &[0, 4]);
    assert!((prob[0] - 2.0 / 3.0).abs() < 1e-15 && (prob[1] - 1.0 / 3.0).abs() < 1e-15);
    // Terminal states loop to themselves.
    for s in [5, 7, 11, 12, 15] {
        for a in 0..4 {
            assert_eq!(m.row(s, a), (&[s as u32][..], &[1.0][..]));
        }
    }
}

#[test]
fn full_wind_pushes_every_move() {
    let map = GridMap::builtin("8x8").unwrap();
    let m = TransitionModel::new(&map, &Dynamics::windy(1.0)).unwrap();
    // From 9 RIGHT → 10, then pushed to 9, 18, 11 or 2 with 1/4 each.
    let (next, prob) = m.row(9, 2);
    assert_eq!(next, &[2, 9, 11, 18]);
    assert!(prob.iter().all(|&p| (p - 0.25).abs() < 1e-15));
}
