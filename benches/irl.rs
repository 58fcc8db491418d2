//! eirl-irl benches: a whole max-margin run on the deterministic 8×8 map with exact μ (five
//! expert paths of risk 4), one max-margin SOCP solve (k = 6, 6 learner μ's) beside Clarabel's
//! own solve time, the simplex QP, exact μ, and whole max-margin runs on 64×64 and 256×256
//! random maps (iterations and the time of value iteration, exact μ and Clarabel printed).
//!
//! Run: `cargo bench -p eirl-benches --bench irl -- --noplot`.

use criterion::{Criterion, criterion_group, criterion_main};
use eirl_benches::quick_group;
use eirl_gridworld::{Action, GridMap, GridWorld};
use eirl_irl::{
    ApprenticeshipParams, DemoStep, Demonstrations, Features, Policy, Trajectory, apprenticeship,
    empirical_expectations, feature_expectations, max_margin, nearest_mixture,
};
use std::hint::black_box;

const EXPERTS: [&str; 5] =
    ["RRRRDRRDRDDDDD", "RRRRDRRRDDDDDD", "RRRRRDRDRDDDDD", "RRRRRDRRDDDDDD", "RRRRRRDDRDDDDD"];

/// A demonstration set of one trajectory following a state path.
fn demos_from_path(world: &GridWorld, path: &[usize]) -> Option<Demonstrations> {
    let map = world.map();
    let steps = path
        .windows(2)
        .map(|p| {
            Action::ALL
                .iter()
                .find(|&&a| map.neighbor(p[0], a) == p[1])
                .map(|&a| DemoStep::new(p[0], a as u8, p[1]))
        })
        .collect::<Option<Vec<_>>>()?;
    Some(Demonstrations::new(vec![Trajectory { meta: Default::default(), steps }]))
}

fn bench(c: &mut Criterion) {
    let world = GridWorld::deterministic(GridMap::builtin("8x8").expect("built-in map")).expect("world");
    let phi = Features::default_for(world.map());
    let demos = Demonstrations::from_actions(&world, &EXPERTS).expect("expert paths");
    let mu_e = empirical_expectations(&phi, &demos.trajectories, 0.9).expect("mu_e");
    let params = ApprenticeshipParams::default();
    let report = apprenticeship(&world, &phi, &mu_e, &params).expect("run");
    println!(
        "8x8 max-margin: {:?} after {} iterations, final t = {:.2e}, {:.3} ms in total ({:.3} ms in value \
         iteration, {:.3} ms Clarabel SOCP solve time)",
        report.status,
        report.iterations,
        report.margins.last().copied().unwrap_or(f64::NAN),
        report.total_time * 1e3,
        report.inner_times.iter().sum::<f64>() * 1e3,
        report.solver_times.iter().sum::<f64>() * 1e3
    );
    let mut g = quick_group(c, "irl");
    g.bench_function("max_margin_run_8x8_exact_mu", |b| {
        b.iter(|| apprenticeship(black_box(&world), &phi, &mu_e, &params).expect("run"))
    });

    // One SOCP with the learner μ's of the run (k = 6).
    let mus = report.mus[..report.mus.len().min(6)].to_vec();
    let sol = max_margin(&mu_e, &mus).expect("socp");
    let times: Vec<f64> =
        (0..200).map(|_| max_margin(&mu_e, &mus).expect("socp")).map(|s| s.solver_time).collect();
    let walls: Vec<f64> =
        (0..200).map(|_| max_margin(&mu_e, &mus).expect("socp")).map(|s| s.wall_time).collect();
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "SOCP (k = 6, m = {}): {} interior-point iterations; median Clarabel solve_time {:.1} µs, median wall time of max_margin() {:.1} µs",
        mus.len(),
        sol.iterations,
        median(times) * 1e6,
        median(walls) * 1e6
    );
    g.bench_function("max_margin_socp_k6", |b| b.iter(|| max_margin(black_box(&mu_e), &mus).expect("socp")));
    g.bench_function("simplex_qp_k6", |b| b.iter(|| nearest_mixture(black_box(&mu_e), &mus).expect("qp")));
    let policy = report.policy().to_vec();
    g.bench_function("exact_mu_8x8", |b| {
        b.iter(|| {
            feature_expectations(&world, &phi, Policy::Deterministic(black_box(&policy)), 0.9).expect("mu")
        })
    });

    // Random maps: the expert follows an A* path; learner μ's exactly, value iteration inside.
    // Sizes from `EIRL_BENCH_MM_SIZES` (default `64,256` with `--bench`, `64` in test mode, where
    // CI's `cargo test --benches` runs each bench once); the criterion timing on 64×64.
    let bench_mode = std::env::args().any(|a| a == "--bench");
    let sizes: Vec<usize> = std::env::var("EIRL_BENCH_MM_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| if bench_mode { vec![64, 256] } else { vec![64] });
    for &size in &sizes {
        let big =
            GridWorld::deterministic(GridMap::random(size, 0.8, 1).expect("random map")).expect("world");
        let big_phi = Features::default_for(big.map());
        let path = eirl_rl::astar(big.map()).expect("a path");
        let big_demos = demos_from_path(&big, &path).expect("a walk");
        let big_mu = empirical_expectations(&big_phi, &big_demos.trajectories, 0.9).expect("mu_e");
        for _ in 0..3 {
            let r = apprenticeship(&big, &big_phi, &big_mu, &params).expect("run");
            println!(
                "{size}x{size} max-margin: {:?} after {} iterations, final t = {:.2e}, {:.1} ms in total: \
                 value iteration {:.1} ms, exact mu {:.1} ms, Clarabel {:.1} ms",
                r.status,
                r.iterations,
                r.margins.last().copied().unwrap_or(f64::NAN),
                r.total_time * 1e3,
                r.inner_times.iter().sum::<f64>() * 1e3,
                r.mu_times.iter().sum::<f64>() * 1e3,
                r.solver_times.iter().sum::<f64>() * 1e3
            );
        }
        if size == 64 {
            g.bench_function("max_margin_run_64x64_exact_mu", |b| {
                b.iter(|| apprenticeship(black_box(&big), &big_phi, &big_mu, &params).expect("run"))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
