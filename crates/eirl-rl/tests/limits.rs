//! Hostile sizes and interruption in eirl-rl: typed errors, never a panic or an abort.

use eirl_gridworld::{Error as GwError, GridMap, GridWorld, WorldParams, limits};
use eirl_rl::{
    Error, QParams, Reward, enumerate_shortest_paths, evaluate_exact, evaluate_monte_carlo, q_learning,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

fn stopped_after<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    let flag = Arc::new(AtomicBool::new(false));
    std::thread::scope(|s| {
        let setter = Arc::clone(&flag);
        s.spawn(move || {
            std::thread::sleep(Duration::from_millis(200));
            setter.store(true, Ordering::Relaxed);
        });
        limits::with_stop_flag(flag, f)
    })
}

#[test]
fn long_calls_stop_on_the_flag() {
    let map = GridMap::builtin("8x8").unwrap();
    let world = GridWorld::deterministic(map.clone()).unwrap();
    let params = QParams { episodes: usize::MAX, ..Default::default() };
    let e = stopped_after(|| q_learning(&world, Reward::Schedule, &params, None)).unwrap_err();
    assert_eq!(e, Error::GridWorld(GwError::Interrupted));
    let policy = eirl_rl::astar_policy(&map);
    let e = stopped_after(|| evaluate_monte_carlo(&world, &policy, usize::MAX, 0)).unwrap_err();
    assert_eq!(e, Error::GridWorld(GwError::Interrupted));
    // A policy that never leaves the start, an astronomically long step limit.
    let endless =
        GridWorld::new(map, WorldParams { max_steps: Some(usize::MAX), ..Default::default() }).unwrap();
    let e = stopped_after(|| evaluate_exact(&endless, &[0; 64])).unwrap_err();
    assert_eq!(e, Error::GridWorld(GwError::Interrupted));
    // Without a flag the same calls run as before.
    assert!(evaluate_monte_carlo(&world, &policy, 100, 0).is_ok());
}

#[test]
fn listing_more_shortest_paths_than_memory_allows_is_a_size_error() {
    let open = GridMap::random(64, 1.0, 0).unwrap();
    let e = enumerate_shortest_paths(&open, usize::MAX).unwrap_err();
    assert!(matches!(e, Error::GridWorld(GwError::SizeLimit { what: "the shortest paths", .. })), "{e:?}");
    assert_eq!(enumerate_shortest_paths(&open, 10).unwrap().len(), 10);
}

#[test]
fn huge_rewards_are_refused() {
    let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
    let r = vec![1e308; 64];
    let params = QParams { episodes: 10, ..Default::default() };
    let e = q_learning(&world, Reward::PerState(&r), &params, None).unwrap_err();
    assert!(e.to_string().contains("over the magnitude limit 1e100"), "{e}");
}

/// Value iteration (its sweeps and its BiCGSTAB solves) stops on the flag: a solve that would
/// run for hours (γ = 1 − 10⁻⁶, a tolerance no sweep reaches) ends with `Interrupted`.
#[test]
fn value_iteration_stops_on_the_flag() {
    use eirl_gridworld::Dynamics;
    use eirl_rl::{SweepOrder, ViOptions, ViParams, ViSolver, value_iteration_with};
    let map = GridMap::random(128, 0.8, 7).unwrap();
    let params = ViParams { gamma: 1.0 - 1e-6, tol: 1e-300, max_iter: usize::MAX };
    for dynamics in [Dynamics::windy(0.1), Dynamics::slippery(1.0 / 3.0, 0.1)] {
        let world = GridWorld::new(map.clone(), WorldParams { dynamics, ..Default::default() }).unwrap();
        for order in [SweepOrder::Value, SweepOrder::Alternating] {
            for solver in [ViSolver::PolicyIteration, ViSolver::Sweeps] {
                let options = ViOptions { order, solver, init: None };
                let t = std::time::Instant::now();
                let e = stopped_after(|| value_iteration_with(&world, Reward::Schedule, &params, &options))
                    .unwrap_err();
                assert_eq!(e, Error::GridWorld(GwError::Interrupted), "{dynamics:?} {order:?} {solver:?}");
                // Generous: the flag is set after 200 ms and checked every sweep (about 1 ms here).
                assert!(t.elapsed() < Duration::from_secs(60), "{:?}", t.elapsed());
            }
        }
    }
}

#[test]
fn soft_solves_and_the_occupancy_stop_on_the_flag() {
    let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
    let windy = world.with_dynamics(eirl_gridworld::Dynamics { wind: 0.1, ..*world.dynamics() }).unwrap();
    let pi = vec![0.25; 4 * world.n_states()];
    for w in [&world, &windy] {
        let e = stopped_after(|| eirl_rl::state_occupancy(w, &pi, 0.9, Some(usize::MAX))).unwrap_err();
        assert_eq!(e, Error::GridWorld(GwError::Interrupted));
    }
    let big = GridWorld::deterministic(GridMap::random(256, 1.0, 0).unwrap()).unwrap();
    let r = vec![0.0; big.n_states()];
    let params = eirl_rl::SoftViParams { gamma: 0.999_999, tol: 1e-300, max_iter: usize::MAX, horizon: None };
    let e = stopped_after(|| eirl_rl::soft_value_iteration(&big, &r, &params)).unwrap_err();
    assert_eq!(e, Error::GridWorld(GwError::Interrupted));
}

#[test]
fn finite_horizons_too_large_for_memory_are_size_errors() {
    let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
    let r = vec![0.0; world.n_states()];
    for h in [10_000_000, 1_000_000_000_000, usize::MAX] {
        let params = eirl_rl::SoftViParams { horizon: Some(h), ..Default::default() };
        let e = eirl_rl::soft_value_iteration(&world, &r, &params).unwrap_err();
        assert!(matches!(e, Error::GridWorld(GwError::SizeLimit { .. })), "{h}: {e}");
        assert!(e.to_string().contains("horizon"), "{e}");
    }
}
