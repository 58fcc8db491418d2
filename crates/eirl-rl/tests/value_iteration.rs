//! Value iteration against an independent dense computation (nalgebra), and its errors.
#![expect(clippy::unwrap_used, reason = "the test helpers fail loudly on a bad fixture")]

use eirl_gridworld::{Action, Dynamics, GridMap, GridWorld, RewardSchedule, Tile, WorldParams};
use eirl_rl::{
    Error, Reward, SweepOrder, ViOptions, ViParams, ViSolver, greedy_policy, value_iteration,
    value_iteration_with,
};
use nalgebra::{DMatrix, DVector};

fn world(name: &str, dynamics: Dynamics, reward: RewardSchedule) -> GridWorld {
    GridWorld::new(GridMap::builtin(name).unwrap(), WorldParams { dynamics, reward, max_steps: None })
        .unwrap()
}

/// Solves `(I − γ P_π) v = r_π` densely for policy `pi` with entry rewards `r` (0 on terminal
/// self-loops): the exact value of `pi`, computed without the sparse model's iteration.
fn policy_value(world: &GridWorld, r: &[f64], pi: &[u8], gamma: f64) -> (Vec<f64>, Vec<f64>) {
    let n = world.n_states();
    let dense = world.model().to_dense(1 << 30).unwrap();
    let t = |s: usize, a: usize, s2: usize| dense[(s * 4 + a) * n + s2];
    let rew = |s: usize, s2: usize| if world.map().is_terminal(s) { 0.0 } else { r[s2] };
    let mut m = DMatrix::<f64>::identity(n, n);
    let mut b = DVector::<f64>::zeros(n);
    for s in 0..n {
        let a = usize::from(pi[s]);
        for s2 in 0..n {
            m[(s, s2)] -= gamma * t(s, a, s2);
            b[s] += t(s, a, s2) * rew(s, s2);
        }
    }
    let v = m.lu().solve(&b).unwrap();
    // The one-step lookahead of v under every action.
    let mut q = vec![0.0; n * 4];
    for s in 0..n {
        for a in 0..4 {
            q[s * 4 + a] = (0..n).map(|s2| t(s, a, s2) * (rew(s, s2) + gamma * v[s2])).sum();
        }
    }
    (v.iter().copied().collect(), q)
}

fn check_against_dense(world: &GridWorld, reward: Reward<'_>, gamma: f64) {
    let params = ViParams { gamma, ..Default::default() };
    let vi = value_iteration(world, reward, &params).unwrap();
    let r: Vec<f64> = match reward {
        Reward::Schedule => world.state_rewards().to_vec(),
        Reward::PerState(r) => r.to_vec(),
    };
    let (v, q) = policy_value(world, &r, &vi.policy, gamma);
    let scale = r.iter().fold(1.0f64, |m, x| m.max(x.abs())) / (1.0 - gamma);
    let tol = 1e-7 * scale;
    for s in 0..world.n_states() {
        // V* equals the exact value of its greedy policy ...
        assert!((vi.values[s] - v[s]).abs() < tol, "state {s}: vi {} dense {}", vi.values[s], v[s]);
        // ... and that policy is greedy with respect to its own exact value (Bellman optimality).
        let best = q[s * 4..s * 4 + 4].iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x));
        assert!((best - v[s]).abs() < tol, "state {s} is not optimal: {best} vs {}", v[s]);
        for a in 0..4 {
            assert!((vi.q[s * 4 + a] - q[s * 4 + a]).abs() < tol);
        }
    }
    assert!(vi.residual < params.tol);
}

#[test]
fn matches_dense_policy_evaluation() {
    for dynamics in [Dynamics::default(), Dynamics::slippery(1.0 / 3.0, 0.0), Dynamics::slippery(0.8, 0.2)] {
        for reward in [RewardSchedule::default(), RewardSchedule::SHAPED] {
            for name in ["4x4", "8x8"] {
                let w = world(name, dynamics, reward);
                check_against_dense(&w, Reward::Schedule, 0.9);
                check_against_dense(&w, Reward::Schedule, 0.99);
            }
        }
    }
}

#[test]
fn per_state_reward_matches_dense() {
    let w = world("8x8", Dynamics::windy(0.2), RewardSchedule::default());
    let r: Vec<f64> = (0..w.n_states()).map(|s| ((s * 37) % 11) as f64 / 5.0 - 1.0).collect();
    check_against_dense(&w, Reward::PerState(&r), 0.9);
}

#[test]
fn deterministic_values_are_discounted_path_lengths() {
    let w = world("8x8", Dynamics::default(), RewardSchedule::default());
    let vi = value_iteration(&w, Reward::Schedule, &ViParams::default()).unwrap();
    // 14 moves to the goal: the reward 1 arrives on the 14th, discounted 13 times.
    assert!((vi.values[0] - 0.9f64.powi(13)).abs() < 1e-9);
    assert_eq!(vi.policy, greedy_policy(&vi.q));
    assert_eq!(vi.values[63], 0.0);
}

#[test]
fn bad_input_is_a_typed_error() {
    let w = world("4x4", Dynamics::default(), RewardSchedule::default());
    let bad = |p: ViParams| value_iteration(&w, Reward::Schedule, &p).unwrap_err();
    assert!(matches!(
        bad(ViParams { gamma: 1.5, ..Default::default() }),
        Error::InvalidParameter { name: "gamma", .. }
    ));
    assert!(matches!(
        bad(ViParams { gamma: f64::NAN, ..Default::default() }),
        Error::InvalidParameter { .. }
    ));
    assert!(matches!(
        bad(ViParams { tol: 0.0, ..Default::default() }),
        Error::InvalidParameter { name: "tol", .. }
    ));
    assert!(matches!(bad(ViParams { max_iter: 0, ..Default::default() }), Error::InvalidParameter { .. }));
    assert!(matches!(
        bad(ViParams { gamma: 0.999, max_iter: 1, ..Default::default() }),
        Error::NotConverged { iterations: 1, .. }
    ));
    for tol in [f64::NAN, -1e-9, f64::INFINITY] {
        assert!(matches!(
            bad(ViParams { tol, ..Default::default() }),
            Error::InvalidParameter { name: "tol", .. }
        ));
    }
    // γ = 1 only where wandering cannot pay.
    let pays: Vec<f64> = (0..16).map(|s| if s == 5 { 0.0 } else { 0.1 }).collect();
    let err = value_iteration(&w, Reward::PerState(&pays), &ViParams { gamma: 1.0, ..Default::default() })
        .unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { name: "gamma", .. }), "{err}");
    assert!(err.to_string().contains("gamma = 1 is only allowed"), "{err}");
    let vi = value_iteration(&w, Reward::Schedule, &ViParams { gamma: 1.0, ..Default::default() }).unwrap();
    assert!((vi.values[0] - 1.0).abs() < 1e-9, "the goal is reached surely: {}", vi.values[0]);
    let short_init = vec![0.0; 15];
    let opts = ViOptions { init: Some(&short_init), ..Default::default() };
    assert!(matches!(
        value_iteration_with(&w, Reward::Schedule, &ViParams::default(), &opts),
        Err(Error::GridWorld(eirl_gridworld::Error::BadVector { what: "init", .. }))
    ));
    let short = vec![0.0; 3];
    assert!(matches!(
        value_iteration(&w, Reward::PerState(&short), &ViParams::default()),
        Err(Error::GridWorld(eirl_gridworld::Error::BadVector { .. }))
    ));
    let mut nan = vec![0.0; 16];
    nan[4] = f64::NAN;
    assert!(value_iteration(&w, Reward::PerState(&nan), &ViParams::default()).is_err());
    let msg = bad(ViParams { gamma: -0.1, ..Default::default() }).to_string();
    assert!(msg.contains("gamma") && msg.contains("-0.1"), "{msg}");
}

/// Every sweep order and solver reaches the fixed point of the state-order sweeps (the solver
/// before issue 10) to the tolerance, on random maps with wind, slip and per-state rewards.
#[test]
fn every_order_and_solver_matches_the_state_order_sweeps() {
    let tol = 1e-10;
    for (size, seed) in [(8, 1), (12, 2), (16, 3)] {
        let map = GridMap::random(size, 0.8, seed).unwrap();
        for dynamics in
            [Dynamics::windy(0.1), Dynamics::slippery(1.0 / 3.0, 0.1), Dynamics::slippery(0.8, 0.3)]
        {
            let w = GridWorld::new(map.clone(), WorldParams { dynamics, ..Default::default() }).unwrap();
            let r: Vec<f64> = (0..w.n_states()).map(|s| ((s * 37) % 11) as f64 / 5.0 - 1.0).collect();
            for reward in [Reward::Schedule, Reward::PerState(&r)] {
                for gamma in [0.9, 0.99] {
                    let p = ViParams { gamma, tol, ..Default::default() };
                    let reference_opts =
                        ViOptions { order: SweepOrder::State, solver: ViSolver::Sweeps, init: None };
                    let reference = value_iteration_with(&w, reward, &p, &reference_opts).unwrap();
                    // Each stops within tol·γ/(1 − γ) of V*, so two runs agree to twice that.
                    let bound = 2.0 * tol * gamma / (1.0 - gamma) + 1e-12;
                    for order in [
                        SweepOrder::Value,
                        SweepOrder::Alternating,
                        SweepOrder::GoalDistance,
                        SweepOrder::State,
                    ] {
                        for solver in [ViSolver::PolicyIteration, ViSolver::Sweeps] {
                            let vi = value_iteration_with(
                                &w,
                                reward,
                                &p,
                                &ViOptions { order, solver, init: None },
                            )
                            .unwrap();
                            let worst = vi
                                .values
                                .iter()
                                .zip(&reference.values)
                                .map(|(a, b)| (a - b).abs())
                                .fold(0.0f64, f64::max);
                            assert!(
                                worst < bound,
                                "{size} {dynamics:?} {order:?} {solver:?} γ {gamma}: {worst:e}"
                            );
                            assert!(vi.residual < tol);
                            // A warm start from the answer converges at once to the same values (the
                            // value order sorts the states by the values given, so its sweeps visit
                            // them in another order than the run that produced them: a few sweeps,
                            // and one to confirm the stop on a recomputed wind stage).
                            let warm = ViOptions { order, solver, init: Some(&vi.values) };
                            let again = value_iteration_with(&w, reward, &p, &warm).unwrap();
                            let most = if order == SweepOrder::Value { 6 } else { 2 };
                            assert!(
                                again.iterations <= most,
                                "{size} {dynamics:?} {order:?} {solver:?} γ {gamma}: {} (first run {})",
                                again.iterations,
                                vi.iterations
                            );
                            assert!(again.values.iter().zip(&vi.values).all(|(a, b)| (a - b).abs() < bound));
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn policy_iteration_takes_fewer_sweeps_on_a_slippery_map() {
    let map = GridMap::random(24, 0.8, 7).unwrap();
    let w = GridWorld::new(
        map,
        WorldParams { dynamics: Dynamics::slippery(1.0 / 3.0, 0.1), ..Default::default() },
    )
    .unwrap();
    let p = ViParams { gamma: 0.99, tol: 1e-8, ..Default::default() };
    let old = value_iteration_with(
        &w,
        Reward::Schedule,
        &p,
        &ViOptions { order: SweepOrder::State, solver: ViSolver::Sweeps, init: None },
    )
    .unwrap();
    let new = value_iteration(&w, Reward::Schedule, &p).unwrap();
    assert!(new.policy_solves >= 1);
    assert!(new.iterations + new.linear_iterations < old.iterations, "{new:?} vs {}", old.iterations);
    assert_eq!(old.policy_solves + old.linear_iterations, 0);
}

/// The value order (the default) against a dense exact solve and against the state-order sweeps
/// (the solver before issue 10) on small random maps: deterministic and slippery moves, with and
/// without wind, several discounts, both solvers.
#[test]
fn the_value_order_matches_the_dense_solve_and_the_state_order() {
    for (size, seed) in [(6, 4), (10, 5), (12, 6)] {
        let map = GridMap::random(size, 0.8, seed).unwrap();
        for dynamics in [
            Dynamics::default(),
            Dynamics::windy(0.1),
            Dynamics::windy(0.4),
            Dynamics::slippery(1.0 / 3.0, 0.0),
            Dynamics::slippery(1.0 / 3.0, 0.1),
        ] {
            for reward in [RewardSchedule::default(), RewardSchedule::SHAPED] {
                let w =
                    GridWorld::new(map.clone(), WorldParams { dynamics, reward, max_steps: None }).unwrap();
                let r = w.state_rewards().to_vec();
                for gamma in [0.5, 0.9, 0.99] {
                    let p = ViParams { gamma, tol: 1e-10, ..Default::default() };
                    let old = ViOptions { order: SweepOrder::State, solver: ViSolver::Sweeps, init: None };
                    let reference = value_iteration_with(&w, Reward::Schedule, &p, &old).unwrap();
                    let scale = r.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                    let bound = 2.0 * p.tol * gamma / (1.0 - gamma) * scale + 1e-12;
                    for solver in [ViSolver::PolicyIteration, ViSolver::Sweeps] {
                        let opts = ViOptions { order: SweepOrder::Value, solver, init: None };
                        let vi = value_iteration_with(&w, Reward::Schedule, &p, &opts).unwrap();
                        assert!(vi.residual < p.tol);
                        let (dense, q) = policy_value(&w, &r, &vi.policy, gamma);
                        for s in 0..w.n_states() {
                            let what =
                                format!("{size} {dynamics:?} {reward:?} γ {gamma} {solver:?} state {s}");
                            assert!(
                                (vi.values[s] - reference.values[s]).abs() < bound,
                                "{what}: vs state order"
                            );
                            // V* is the exact value of its greedy policy, and that policy is greedy
                            // with respect to its own exact value.
                            assert!((vi.values[s] - dense[s]).abs() < 1e-7 * scale, "{what}: vs dense");
                            let best = q[s * 4..s * 4 + 4].iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x));
                            assert!((best - dense[s]).abs() < 1e-7 * scale, "{what}: not optimal");
                        }
                        assert_eq!(vi.policy, greedy_policy(&vi.q));
                    }
                }
            }
        }
    }
}

/// The value order's first sweep carries the values of a deterministic map from the goal to
/// every state: exact after one sweep, confirmed by the second.
#[test]
fn the_value_order_solves_a_deterministic_map_in_two_sweeps() {
    let w = GridWorld::deterministic(GridMap::random(32, 0.8, 3).unwrap()).unwrap();
    let vi =
        value_iteration(&w, Reward::Schedule, &ViParams { gamma: 0.99, tol: 1e-12, ..Default::default() })
            .unwrap();
    assert_eq!((vi.iterations, vi.policy_solves), (2, 0));
    // Independent BFS from the goals, holes as walls.
    let map = w.map();
    let mut d = vec![usize::MAX; map.n_states()];
    let mut queue: std::collections::VecDeque<usize> = map.goals().iter().copied().collect();
    for &g in map.goals() {
        d[g] = 0;
    }
    while let Some(s) = queue.pop_front() {
        for a in Action::ALL {
            let t = map.neighbor(s, a);
            if d[t] == usize::MAX && map.tile(t) != Tile::Hole {
                d[t] = d[s] + 1;
                queue.push_back(t);
            }
        }
    }
    for s in (0..w.n_states()).filter(|&s| !map.is_terminal(s)) {
        let want = if d[s] == usize::MAX { 0.0 } else { 0.99f64.powi(d[s] as i32 - 1) };
        assert!((vi.values[s] - want).abs() < 1e-12, "state {s}: {} vs {want}", vi.values[s]);
    }
}

/// On maps large enough for the value order's re-sorts (after passes 1, 4 and 16) and its
/// worklist to act, it reaches the state-order sweeps' fixed point, with fewer backups than
/// the state-order sweeps make (its blocked sweeps included), and the same greedy policy wherever the Q values are not near a tie.
#[test]
fn the_value_order_with_its_worklist_matches_the_state_order_on_larger_maps() {
    let tol = 1e-9;
    for (size, seed, dynamics) in
        [(40, 5, Dynamics::windy(0.1)), (48, 6, Dynamics::windy(0.3)), (32, 7, Dynamics::slippery(0.8, 0.1))]
    {
        let w = GridWorld::new(
            GridMap::random(size, 0.8, seed).unwrap(),
            WorldParams { dynamics, ..Default::default() },
        )
        .unwrap();
        let r: Vec<f64> = (0..w.n_states()).map(|s| ((s * 13) % 7) as f64 / 20.0 - 0.2).collect();
        for reward in [Reward::Schedule, Reward::PerState(&r)] {
            let p = ViParams { gamma: 0.99, tol, max_iter: 1_000_000 };
            let state = ViOptions { order: SweepOrder::State, solver: ViSolver::Sweeps, init: None };
            let reference = value_iteration_with(&w, reward, &p, &state).unwrap();
            let live = (0..w.n_states()).filter(|&s| !w.map().is_terminal(s)).count();
            assert_eq!(reference.backups, reference.iterations * live);
            for solver in [ViSolver::PolicyIteration, ViSolver::Sweeps] {
                let vi = value_iteration_with(
                    &w,
                    reward,
                    &p,
                    &ViOptions { order: SweepOrder::Value, solver, init: None },
                )
                .unwrap();
                let worst = vi
                    .values
                    .iter()
                    .zip(&reference.values)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0f64, f64::max);
                let bound = 2.0 * tol * 0.99 / 0.01;
                assert!(worst < bound, "{size} {dynamics:?} {solver:?}: {worst:e}");
                assert!(vi.residual < tol);
                if !dynamics.slippery {
                    assert!(
                        vi.backups < reference.backups,
                        "{size}: {} backups in {} passes against the state order's {}",
                        vi.backups,
                        vi.iterations,
                        reference.backups
                    );
                }
                for s in 0..w.n_states() {
                    let q = &reference.q[4 * s..4 * s + 4];
                    let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    let second =
                        q.iter().copied().filter(|&x| x < best - 1e-6).fold(f64::NEG_INFINITY, f64::max);
                    let clear = q.iter().filter(|&&x| x > best - 1e-6).count() == 1 && best - second > 1e-6;
                    if clear {
                        assert_eq!(vi.policy[s], reference.policy[s], "{size} {dynamics:?} state {s}");
                    }
                }
            }
        }
    }
}

/// On a slippery map larger than one block (4,096 states on the ice), the default order is the
/// value order without policy solves; it reaches the state-order sweeps' fixed point, with the
/// same greedy policy wherever the Q values are not near a tie.
#[test]
fn the_default_on_a_large_slippery_map_is_the_value_order_and_matches_the_state_order() {
    let tol = 1e-9;
    let w = GridWorld::new(
        GridMap::random(96, 0.8, 3).unwrap(),
        WorldParams { dynamics: Dynamics::slippery(1.0 / 3.0, 0.1), ..Default::default() },
    )
    .unwrap();
    let live = (0..w.n_states()).filter(|&s| !w.map().is_terminal(s)).count();
    assert!(live > 4096, "{live} live states: the map must span more than one block");
    let p = ViParams { gamma: 0.99, tol, max_iter: 1_000_000 };
    let state = ViOptions { order: SweepOrder::State, solver: ViSolver::Sweeps, init: None };
    let reference = value_iteration_with(&w, Reward::Schedule, &p, &state).unwrap();
    let vi = value_iteration(&w, Reward::Schedule, &p).unwrap();
    // The value order's passes, no solves (the alternating sweeps would have solved).
    assert_eq!((vi.policy_solves, vi.linear_iterations), (0, 0));
    assert!(vi.backups < reference.backups, "{} backups against {}", vi.backups, reference.backups);
    let worst = vi.values.iter().zip(&reference.values).map(|(a, b)| (a - b).abs()).fold(0.0f64, f64::max);
    assert!(worst < 2.0 * tol * 0.99 / 0.01, "{worst:e}");
    for s in 0..w.n_states() {
        let q = &reference.q[4 * s..4 * s + 4];
        let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if q.iter().filter(|&&x| x > best - 1e-6).count() == 1 {
            assert_eq!(vi.policy[s], reference.policy[s], "state {s}");
        }
    }
}
