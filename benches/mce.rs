//! Maximum-causal-entropy IRL benches: one MCE iteration (the soft backup over horizon 200 and
//! the occupancy of its time-indexed policy) on the slippery 8×8 map — the unit that
//! `benches/python/bench_mce.py` compares with `imitation`'s `mce_partition_fh` +
//! `mce_occupancy_measures` — also with wind 0.1, and whole MCE runs on the 8×8 map (five safe
//! expert paths) and a random 64×64 map (an A* path), discounted, with their iterations printed. Throughput: state-steps
//! (`S × H`) for the iteration benches, evaluations for the whole runs. `cargo test --benches`
//! (no `--bench`: each bench once) takes a 16×16 random map in place of the 64×64 one, whose
//! whole run takes seconds.
//!
//! Run: `cargo bench -p eirl-benches --bench mce -- --noplot`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use eirl_benches::quick_group;
use eirl_gridworld::{Action, Dynamics, GridMap, GridWorld, WorldParams};
use eirl_irl::{DemoStep, Demonstrations, Features, MceParams, Trajectory, mce_irl};
use eirl_rl::{SoftViParams, soft_value_iteration, state_occupancy};
use std::hint::black_box;

const EXPERTS: [&str; 5] =
    ["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD", "RRRRRDRRDDDDDD", "RRRRDRRRDDDDDD", "RRRRRRDDRDDDDD"];

/// The reward of `benches/python/bench_mce.py`: the default features times these weights.
const W: [f64; 6] = [0.1, -0.2, -0.6, -2.0, 3.0, -0.7];

fn bench(c: &mut Criterion) {
    let slippery = GridWorld::new(
        GridMap::builtin("8x8").expect("built-in map"),
        WorldParams { dynamics: Dynamics::slippery(1.0 / 3.0, 0.0), ..Default::default() },
    )
    .expect("world");
    let phi = Features::default_for(slippery.map());
    let r = phi.state_reward(&W).expect("reward");
    let params = SoftViParams { gamma: 0.99, horizon: Some(200), ..SoftViParams::default() };
    let mut g = quick_group(c, "mce");
    // Throughput in state-steps (S × H = 12,800 per iteration).
    g.throughput(Throughput::Elements((slippery.n_states() * 200) as u64));
    g.bench_function("iteration_8x8_slippery_h200", |b| {
        b.iter(|| {
            let soft = soft_value_iteration(black_box(&slippery), &r, &params).expect("soft");
            state_occupancy(&slippery, &soft.policy, 0.99, Some(200)).expect("occupancy")
        })
    });

    // The same with wind 0.1 (the paper's range is 0.1–0.3): the backup and the occupancy go
    // through the model's two stages (move, then the wind's push).
    let windy = GridWorld::new(
        GridMap::builtin("8x8").expect("built-in map"),
        WorldParams { dynamics: Dynamics::slippery(1.0 / 3.0, 0.1), ..Default::default() },
    )
    .expect("world");
    g.bench_function("iteration_8x8_slippery_wind0.1_h200", |b| {
        b.iter(|| {
            let soft = soft_value_iteration(black_box(&windy), &r, &params).expect("soft");
            state_occupancy(&windy, &soft.policy, 0.99, Some(200)).expect("occupancy")
        })
    });

    g.bench_function("soft_backup_8x8_slippery_h200", |b| {
        b.iter(|| soft_value_iteration(black_box(&slippery), &r, &params).expect("soft"))
    });
    let pi = soft_value_iteration(&slippery, &r, &params).expect("soft").policy;
    g.bench_function("occupancy_8x8_slippery_h200", |b| {
        b.iter(|| state_occupancy(black_box(&slippery), &pi, 0.99, Some(200)).expect("occupancy"))
    });

    let world = GridWorld::deterministic(GridMap::builtin("8x8").expect("built-in map")).expect("world");
    let demos = Demonstrations::from_actions(&world, &EXPERTS).expect("expert paths");
    let mce = MceParams::default();
    let rep = mce_irl(&world, &phi, &demos, &mce).expect("run");
    println!(
        "8x8 MCE: {} after {} iterations ({} soft backups + occupancies), gradient norm {:.1e}, {:.2} ms",
        rep.status.as_str(),
        rep.iterations,
        rep.evaluations,
        rep.grad_norm,
        rep.total_time * 1e3
    );
    // Throughput in evaluations (soft backups + occupancies) per second.
    g.throughput(Throughput::Elements(rep.evaluations as u64));
    g.bench_function("run_8x8", |b| b.iter(|| mce_irl(black_box(&world), &phi, &demos, &mce).expect("run")));

    let side = if std::env::args().any(|a| a == "--bench") { 64 } else { 16 };
    let big = GridWorld::deterministic(GridMap::random(side, 0.8, 1).expect("random map")).expect("world");
    let big_phi = Features::default_for(big.map());
    let path = eirl_rl::astar(big.map()).expect("a path");
    let steps = path
        .windows(2)
        .map(|p| {
            let a = Action::ALL.iter().find(|&&a| big.map().neighbor(p[0], a) == p[1]).expect("a move");
            DemoStep::new(p[0], *a as u8, p[1])
        })
        .collect();
    let big_demos = Demonstrations::new(vec![Trajectory { meta: Default::default(), steps }]);
    let rep = mce_irl(&big, &big_phi, &big_demos, &mce).expect("run");
    println!(
        "{side}x{side} MCE: {} after {} iterations ({} soft backups + occupancies), gradient norm {:.1e}, {:.1} ms",
        rep.status.as_str(),
        rep.iterations,
        rep.evaluations,
        rep.grad_norm,
        rep.total_time * 1e3
    );
    g.throughput(Throughput::Elements(rep.evaluations as u64));
    g.bench_function(format!("run_{side}x{side}"), |b| {
        b.iter(|| mce_irl(black_box(&big), &big_phi, &big_demos, &mce).expect("run"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
