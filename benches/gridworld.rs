//! Grid-world benches: env steps per second on the 8×8 map with wind 0.1 (the figure
//! `benches/python/bench_env.py` compares with Gymnasium's `FrozenLake-v1`), beside the peer
//! `model_draw` (the same episode loop drawing `s'` with one uniform from the model's row, as
//! `Env::step` did before it stepped through the move-then-push sampler), exact-model building
//! from 64×64 to 1024×1024, and 1024×1024 random-map generation.
//!
//! Run: `cargo bench -p eirl-benches --bench gridworld -- --noplot`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use eirl_benches::quick_group;
use eirl_gridworld::{Dynamics, GridMap, GridWorld, RewardSchedule, TransitionModel, WorldParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

/// Steps per measured iteration of the env bench.
const STEPS: u64 = 10_000;

/// A xorshift64 generator for the random-action policy: two actions per 64-bit draw would do,
/// but one draw per step keeps the policy's cost (about 1 ns) negligible next to the env's.
struct XorShift(u64);

impl XorShift {
    #[inline]
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
}

fn world_8x8(dynamics: Dynamics) -> GridWorld {
    let map = GridMap::builtin("8x8").expect("the built-in 8x8 map parses");
    GridWorld::new(map, WorldParams { dynamics, reward: RewardSchedule::SHAPED, max_steps: None })
        .expect("valid parameters")
}

/// `STEPS` steps of a random-action policy, resetting on termination or truncation.
fn run_steps(world: &GridWorld, seed: u64) -> f64 {
    let mut env = world.env();
    env.reset(Some(seed));
    let mut policy = XorShift(seed | 1);
    let mut total = 0.0;
    for _ in 0..STEPS {
        let a = (policy.next() >> 62) as usize;
        let st = env.step(a).expect("actions are in 0..4 and the env was reset");
        total += st.reward;
        if st.terminated || st.truncated {
            env.reset(None);
        }
    }
    total
}

/// The peer of [`run_steps`]: the same loop, `s'` drawn with one uniform by inverse CDF over the
/// model's row (no push reported), reward and termination as the env computes them.
fn run_model_draws(world: &GridWorld, seed: u64) -> f64 {
    let (map, model) = (world.map(), world.model());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut policy = XorShift(seed | 1);
    let (mut s, mut steps, mut total) = (map.start(), 0, 0.0);
    for _ in 0..STEPS {
        let a = (policy.next() >> 62) as usize;
        let (s_next, p) = model.sample_with_prob(s, a, rng.random());
        total += world.reward(s, s_next);
        black_box(p);
        steps += 1;
        s = s_next;
        if map.is_terminal(s) || steps >= world.max_steps() {
            (s, steps) = (map.start(), 0);
        }
    }
    total
}

fn env_steps(c: &mut Criterion) {
    let mut group = quick_group(c, "gridworld/env_step_8x8");
    group.throughput(Throughput::Elements(STEPS));
    for (name, dynamics) in [
        ("wind0.1", Dynamics::windy(0.1)),
        ("slippery_wind0.1", Dynamics::slippery(1.0 / 3.0, 0.1)),
        ("deterministic", Dynamics::default()),
    ] {
        let world = world_8x8(dynamics);
        let mut seed = 0u64;
        group.bench_function(name, |b| {
            b.iter(|| {
                seed += 1;
                black_box(run_steps(&world, seed))
            })
        });
        group.bench_function(format!("{name}/model_draw"), |b| {
            b.iter(|| {
                seed += 1;
                black_box(run_model_draws(&world, seed))
            })
        });
    }
    group.finish();
}

fn model_building(c: &mut Criterion) {
    let mut group = quick_group(c, "gridworld/model_build_wind0.1");
    for size in [64usize, 128, 256, 512, 1024] {
        let map = GridMap::random(size, 0.8, 0).expect("p = 0.8 maps are solvable");
        group.throughput(Throughput::Elements((size * size) as u64));
        group.bench_with_input(BenchmarkId::from_parameter(size), &map, |b, map| {
            b.iter(|| TransitionModel::new(black_box(map), &Dynamics::windy(0.1)).map(|m| m.nnz()))
        });
    }
    group.finish();
}

fn random_maps(c: &mut Criterion) {
    let mut group = quick_group(c, "gridworld/random_map");
    group.throughput(Throughput::Elements(1 << 20));
    let mut seed = 0u64;
    group.bench_function("1024", |b| {
        b.iter(|| {
            seed += 1;
            GridMap::random(1024, 0.8, black_box(seed)).map(|m| m.n_states())
        })
    });
    group.finish();
}

criterion_group!(benches, env_steps, model_building, random_maps);
criterion_main!(benches);
