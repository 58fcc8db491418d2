//! eirl-rl benches: A* against the `pathfinding` crate's `astar` on the same maps with the same
//! heuristic (8×8 and a 1024×1024 random map), 60,000 Q-learning episodes on the deterministic
//! 8×8 map, value iteration at γ = 0.99 beside the solvers it replaced (issue 10;
//! `EIRL_BENCH_VI_SIZES=64,256,1024` for other sizes) with the cost in sparse sweeps, value
//! iteration and exact evaluation on 64×64 → 256×256 slippery windy maps, and Monte-Carlo
//! evaluation throughput.
//!
//! Run: `cargo bench -p eirl-benches --bench rl -- --noplot`. The A* group also prints the
//! speed-up over `pathfinding` measured by a short side-by-side timing loop.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use eirl_benches::quick_group;
use eirl_gridworld::{Action, Dynamics, GridMap, GridWorld, RewardSchedule, Tile, WorldParams};
use eirl_rl::{
    Astar, AstarOptions, Epsilon, Horizon, QParams, Reward, SweepOrder, ViOptions, ViParams, ViSolver,
    astar_policy, evaluate_exact, evaluate_exact_with, evaluate_monte_carlo, q_learning, value_iteration,
    value_iteration_with,
};
use std::hint::black_box;
use std::time::Instant;

/// The `pathfinding` baseline: the same search (Manhattan to the nearest goal, 4 moves, holes as
/// walls, unit cost) through its generic `astar` with a `Vec` of successors per node.
fn pathfinding_astar(map: &GridMap) -> Option<(Vec<usize>, u32)> {
    let cols = map.cols();
    let goals: Vec<(usize, usize)> = map.goals().iter().map(|&g| map.coords(g)).collect();
    pathfinding::prelude::astar(
        &map.start(),
        |&s| {
            Action::ALL
                .iter()
                .map(|&a| map.neighbor(s, a))
                .filter(|&t| t != s && map.tile(t) != Tile::Hole)
                .map(|t| (t, 1u32))
                .collect::<Vec<_>>()
        },
        |&s| {
            let (r, c) = (s / cols, s % cols);
            goals.iter().map(|&(gr, gc)| (r.abs_diff(gr) + c.abs_diff(gc)) as u32).min().unwrap_or(0)
        },
        |&s| map.tile(s) == Tile::Goal,
    )
}

fn ours(map: &GridMap) -> usize {
    eirl_rl::astar(map).map_or(0, |p| p.len())
}

/// Mean seconds per call of `f` over `reps` calls.
fn time_it(reps: u32, mut f: impl FnMut() -> usize) -> f64 {
    let t = Instant::now();
    for _ in 0..reps {
        black_box(f());
    }
    t.elapsed().as_secs_f64() / f64::from(reps)
}

fn bench_astar(c: &mut Criterion) {
    let maps = [
        ("8x8", GridMap::builtin("8x8").expect("built-in"), 20_000u32),
        ("random1024", GridMap::random(1024, 0.8, 0).expect("solvable"), 20),
    ];
    let mut g = quick_group(c, "astar");
    for (name, map, reps) in &maps {
        let a = ours(map);
        let b = pathfinding_astar(map).map_or(0, |(p, _)| p.len());
        assert_eq!(a, b, "both find a shortest path");
        g.bench_with_input(BenchmarkId::new("eirl", name), map, |bch, m| bch.iter(|| ours(black_box(m))));
        g.bench_with_input(BenchmarkId::new("pathfinding", name), map, |bch, m| {
            bch.iter(|| pathfinding_astar(black_box(m)).map_or(0, |(p, _)| p.len()))
        });
        let t_ours = time_it(*reps, || ours(map));
        let t_pf = time_it(*reps, || pathfinding_astar(map).map_or(0, |(p, _)| p.len()));
        println!(
            "astar {name}: eirl {:.3} us, pathfinding {:.3} us, speed-up {:.2}x",
            t_ours * 1e6,
            t_pf * 1e6,
            t_pf / t_ours
        );
    }
    // A reusable search (as the closed-loop policy uses it) on the large map.
    let (_, big, _) = &maps[1];
    let mut search = Astar::new(big, AstarOptions::default());
    g.bench_function("eirl-reused/random1024", |bch| {
        bch.iter(|| search.search(black_box(big.start())).map_or(0, |p| p.len()))
    });
    g.finish();
    let map64 = GridMap::random(64, 0.8, 0).expect("solvable");
    let mut g = quick_group(c, "astar_policy");
    g.throughput(Throughput::Elements(map64.n_states() as u64));
    g.bench_function("random64", |bch| bch.iter(|| astar_policy(black_box(&map64))));
    g.finish();
}

fn bench_q_learning(c: &mut Criterion) {
    let map = GridMap::builtin("8x8").expect("built-in");
    let mut g = quick_group(c, "q_learning_60k_det8x8");
    for (name, reward, epsilon) in [
        ("shaped_eps0.1", RewardSchedule::SHAPED, Epsilon::Fixed(0.1)),
        ("shaped_exp1to0.01", RewardSchedule::SHAPED, Epsilon::Exponential { start: 1.0, end: 0.01 }),
        ("default_exp1to0.01", RewardSchedule::default(), Epsilon::Exponential { start: 1.0, end: 0.01 }),
    ] {
        let world = GridWorld::new(map.clone(), WorldParams { reward, ..Default::default() }).expect("valid");
        let params = QParams { epsilon, ..Default::default() };
        let steps = q_learning(&world, Reward::Schedule, &params, None).expect("valid").steps;
        println!("q_learning {name}: {steps} steps in 60,000 episodes");
        g.bench_function(name, |bch| {
            bch.iter(|| q_learning(black_box(&world), Reward::Schedule, &params, None).map(|r| r.steps))
        });
    }
    g.finish();
}

fn windy_slippery(size: usize) -> GridWorld {
    let map = GridMap::random(size, 0.9, 1).expect("solvable");
    let params = WorldParams {
        dynamics: Dynamics::slippery(0.8, 0.1),
        reward: RewardSchedule::SHAPED,
        max_steps: None,
    };
    GridWorld::new(map, params).expect("valid")
}

/// Issue 10's setting: `GridMap::random(size, 0.8, 7)`, wind 0.1, deterministic or slippery
/// (success 1/3) moves.
fn issue10_world(size: usize, slippery: bool) -> GridWorld {
    let map = GridMap::random(size, 0.8, 7).expect("solvable");
    let dynamics = if slippery { Dynamics::slippery(1.0 / 3.0, 0.1) } else { Dynamics::windy(0.1) };
    GridWorld::new(map, WorldParams { dynamics, ..Default::default() }).expect("valid")
}

/// One sparse sweep: a CSR product `y = P v` over every `(s, a)` row of the model.
fn sparse_sweep(w: &GridWorld, v: &[f64], y: &mut [f64]) {
    let m = w.model();
    for (sa, out) in y.iter_mut().enumerate() {
        let (next, prob) = m.row(sa / 4, sa % 4);
        *out = next.iter().zip(prob).map(|(&t, &p)| p * v[t as usize]).sum();
    }
}

/// Value iteration at γ = 0.99, tol 1e-8 (issue 10): the default solver (policy iteration with
/// value-ordered sweeps) beside the previous default (alternating sweeps + solves) and the
/// state-order sweeps, in the same run, and the cost of each in sparse sweeps of the model. Sizes
/// from `EIRL_BENCH_VI_SIZES` (default `64,128,256,512` with `--bench`, `64` in test mode; 1024
/// through the variable or `benches/python/bench_planning.py`).
fn bench_value_iteration_issue10(c: &mut Criterion) {
    // `cargo test --benches` (CI, 2 cores) runs each bench once without `--bench`: 64² only there.
    let bench_mode = std::env::args().any(|a| a == "--bench");
    let sizes: Vec<usize> = std::env::var("EIRL_BENCH_VI_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| if bench_mode { vec![64, 128, 256, 512] } else { vec![64] });
    let params = ViParams { gamma: 0.99, tol: 1e-8, max_iter: 1_000_000 };
    let old = ViOptions { order: SweepOrder::State, solver: ViSolver::Sweeps, init: None };
    // The default before the value order (issue 10's first part): alternating sweeps + solves.
    let alternating =
        ViOptions { order: SweepOrder::Alternating, solver: ViSolver::PolicyIteration, init: None };
    for slippery in [false, true] {
        let name = if slippery { "slippery_wind0.1" } else { "deterministic_wind0.1" };
        let mut g = quick_group(c, &format!("value_iteration_gamma0.99_{name}"));
        for &n in &sizes {
            let w = issue10_world(n, slippery);
            let (v, mut y) = (vec![1.0; w.n_states()], vec![0.0; 4 * w.n_states()]);
            let t_sweep = time_it(5, || {
                sparse_sweep(&w, &v, &mut y);
                y.len()
            });
            let t_new = time_it(2, || {
                value_iteration(&w, Reward::Schedule, &params).map(|r| r.iterations).expect("converges")
            });
            let new = value_iteration(&w, Reward::Schedule, &params).expect("converges");
            let t_alt = time_it(1, || {
                value_iteration_with(&w, Reward::Schedule, &params, &alternating)
                    .map(|r| r.iterations)
                    .expect("converges")
            });
            let alt = value_iteration_with(&w, Reward::Schedule, &params, &alternating).expect("converges");
            let t_old = time_it(1, || {
                value_iteration_with(&w, Reward::Schedule, &params, &old)
                    .map(|r| r.iterations)
                    .expect("converges")
            });
            let reference = value_iteration_with(&w, Reward::Schedule, &params, &old).expect("converges");
            let diff =
                new.values.iter().zip(&reference.values).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            println!(
                "value_iteration {name} {n}x{n}: new {:.1} ms ({} sweeps + {} linear iterations in {} solves, \
                 = {:.0} sparse sweeps of {:.2} ms); alternating + solves {:.1} ms ({} sweeps + {} linear \
                 iterations, = {:.0} sparse sweeps, {:.1}x); state-order sweeps {:.1} ms ({} sweeps, = {:.0} \
                 sparse sweeps, {:.1}x); max |ΔV| {diff:.1e}",
                t_new * 1e3,
                new.iterations,
                new.linear_iterations,
                new.policy_solves,
                t_new / t_sweep,
                t_sweep * 1e3,
                t_alt * 1e3,
                alt.iterations,
                alt.linear_iterations,
                t_alt / t_sweep,
                t_alt / t_new,
                t_old * 1e3,
                reference.iterations,
                t_old / t_sweep,
                t_old / t_new
            );
            if n <= 256 {
                g.throughput(Throughput::Elements(w.model().nnz() as u64));
                g.bench_with_input(BenchmarkId::new("eirl", n), &w, |bch, w| {
                    bch.iter(|| value_iteration(w, Reward::Schedule, &params).map(|v| v.iterations))
                });
                g.bench_with_input(BenchmarkId::new("state_order_sweeps", n), &w, |bch, w| {
                    bch.iter(|| {
                        value_iteration_with(w, Reward::Schedule, &params, &old).map(|v| v.iterations)
                    })
                });
            }
            // Exact evaluation of the optimal policy: the step limit and the infinite horizon.
            let t_lim = time_it(1, || evaluate_exact(&w, &new.policy).map(|_| 0).expect("valid"));
            let t_inf = time_it(1, || {
                evaluate_exact_with(&w, &new.policy, Horizon::Infinite).map(|_| 0).expect("valid")
            });
            let ev = evaluate_exact_with(&w, &new.policy, Horizon::Infinite).expect("valid");
            println!(
                "evaluate_exact {name} {n}x{n} (optimal policy): step limit {:.1} ms, infinite horizon {:.1} ms \
                 (success {:.4}, steps {:.1}, unresolved {:.1e})",
                t_lim * 1e3,
                t_inf * 1e3,
                ev.success_rate,
                ev.mean_steps,
                ev.unresolved
            );
        }
        g.finish();
    }
}

fn bench_planning_growth(c: &mut Criterion) {
    let worlds: Vec<(usize, GridWorld)> =
        [64, 128, 256].into_iter().map(|n| (n, windy_slippery(n))).collect();
    let mut g = quick_group(c, "value_iteration_slippery0.8_wind0.1");
    for (n, w) in &worlds {
        let vi = value_iteration(w, Reward::Schedule, &ViParams::default()).expect("converges");
        println!("value_iteration {n}x{n}: {} sweeps, nnz {}", vi.iterations, w.model().nnz());
        g.throughput(Throughput::Elements(w.model().nnz() as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), w, |bch, w| {
            bch.iter(|| value_iteration(w, Reward::Schedule, &ViParams::default()).map(|v| v.iterations))
        });
    }
    g.finish();
    let mut g = quick_group(c, "evaluate_exact_slippery0.8_wind0.1");
    for (n, w) in &worlds {
        // The closed-loop A* policy (baseline 2), with the step limit and without. The γ = 0.9
        // optimal policy on 128² and 256² prefers wandering to a goal hundreds of steps away,
        // which makes the step-limited evaluation run the whole 2·S limit (tens of seconds);
        // the infinite horizon solves its chain instead (the `value_iteration_gamma0.99` groups
        // time it).
        let policy = astar_policy(w.map());
        let ev = evaluate_exact(w, &policy).expect("valid policy");
        println!(
            "evaluate_exact {n}x{n} (A* policy, limit {}): success {:.4}, hole {:.4}, steps {:.1}, unresolved {:e}",
            w.max_steps(),
            ev.success_rate,
            ev.hole_rate,
            ev.mean_steps,
            ev.unresolved
        );
        g.bench_with_input(BenchmarkId::from_parameter(n), &(w, policy.clone()), |bch, (w, p)| {
            bch.iter(|| evaluate_exact(w, p).map(|e| e.success_rate))
        });
        g.bench_with_input(BenchmarkId::new("infinite", n), &(w, policy), |bch, (w, p)| {
            bch.iter(|| evaluate_exact_with(w, p, Horizon::Infinite).map(|e| e.success_rate))
        });
    }
    g.finish();
}

fn bench_monte_carlo(c: &mut Criterion) {
    let map = GridMap::builtin("8x8").expect("built-in");
    let world = GridWorld::new(
        map.clone(),
        WorldParams {
            dynamics: Dynamics::slippery(0.8, 0.2),
            reward: RewardSchedule::SHAPED,
            max_steps: None,
        },
    )
    .expect("valid");
    let policy = astar_policy(&map);
    const ROLLOUTS: usize = 20_000;
    let mut g = quick_group(c, "evaluate_monte_carlo_8x8_slippery0.8_wind0.2");
    g.throughput(Throughput::Elements(ROLLOUTS as u64));
    g.bench_function("20k_rollouts", |bch| {
        bch.iter(|| evaluate_monte_carlo(&world, &policy, ROLLOUTS, 0).map(|e| e.success_rate))
    });
    g.finish();
}

criterion_group!(
    benches,
    bench_astar,
    bench_q_learning,
    bench_value_iteration_issue10,
    bench_planning_growth,
    bench_monte_carlo
);
criterion_main!(benches);
