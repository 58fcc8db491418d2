//! Trade-off benchmark benches (`eirl_irl::transfer::tradeoff`): the planner of a learned
//! trade-off (Dijkstra on `0.1 + ρ̂·ℓ`) against A* on the same 40×40 map (its peer: the
//! risk-blind shortest path), with their ratio printed from the same run; and the learning of one
//! run per method (one operator type, one source seed, its source maps), with the run's time
//! printed. Throughput: maps planned, runs learned.
//!
//! Run: `cargo bench -p eirl-benches --bench tradeoff -- --noplot`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use eirl_benches::quick_group;
use eirl_gridworld::GridMap;
use eirl_irl::transfer::tradeoff::{OperatorType, RiskFeature, TradeoffConfig, learn_runs, plan};
use eirl_rl::astar;
use std::hint::black_box;
use std::time::Instant;

fn best_of<T>(n: usize, mut f: impl FnMut() -> T) -> f64 {
    (0..n)
        .map(|_| {
            let t = Instant::now();
            black_box(f());
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn bench(c: &mut Criterion) {
    let map = GridMap::random(40, 0.7, 500).expect("map");
    let levels = RiskFeature::Level.values(&map);
    let mut g = quick_group(c, "tradeoff");
    g.throughput(Throughput::Elements(1));
    g.bench_function("plan_40x40_rho0.3", |b| b.iter(|| plan(black_box(&map), &levels, 0.3).expect("path")));
    g.bench_function("astar_40x40", |b| b.iter(|| astar(black_box(&map)).expect("path")));
    let (p, a) = (best_of(200, || plan(&map, &levels, 0.3)), best_of(200, || astar(&map)));
    println!(
        "tradeoff: plan 40x40 {:.1} µs, A* {:.1} µs, ratio plan/A* {:.2} (best of 200)",
        p * 1e6,
        a * 1e6,
        p / a
    );
    for method in ["max-margin", "projection", "mce"] {
        let cfg = TradeoffConfig {
            operators: vec![OperatorType::level(0.3, 0.02)],
            source_seeds: vec![0],
            methods: vec![method.into()],
            fixed_method: method.into(),
            source_maps: 2,
            trials: 10,
            ..TradeoffConfig::default()
        };
        let t = Instant::now();
        let runs = learn_runs(&cfg).expect("runs");
        let rho = runs[0].learned.as_ref().and_then(|l| l.rho_hat);
        println!(
            "tradeoff: learn one {method} run (2 source maps, 10 trials) {:.3} s, rho_hat {rho:?}",
            t.elapsed().as_secs_f64()
        );
        g.bench_function(format!("learn_run_{method}"), |b| {
            b.iter(|| learn_runs(black_box(&cfg)).expect("runs"))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
