//! The sampling environment: Monte-Carlo frequencies against the exact model, truncation, rewards,
//! seeding.
#![expect(clippy::unwrap_used, reason = "test helpers outside #[test] functions unwrap known-good values")]

use eirl_gridworld::{Dynamics, GridMap, GridWorld, RewardSchedule, WorldParams};

fn world(name: &str, dynamics: Dynamics, reward: RewardSchedule, max_steps: Option<usize>) -> GridWorld {
    GridWorld::new(GridMap::builtin(name).unwrap(), WorldParams { dynamics, reward, max_steps }).unwrap()
}

/// Runs `steps` steps of `Env::step` under a fixed-seed random-action policy (resetting at the
/// end of each episode), counts every `(s, a, s')`, and checks each model entry against its
/// count: `|count − n·p| ≤ 5σ + 1` with `σ = √(n·p·(1−p))`, and no transition outside the model.
/// Also returns the chi-square statistic and its degrees of freedom over well-filled rows.
fn monte_carlo_agrees(world: &GridWorld, steps: usize, seed: u64) -> (f64, usize) {
    let n = world.n_states();
    let mut counts = vec![0u32; n * 4 * n];
    let mut env = world.env();
    let mut s = env.reset(Some(seed));
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    for _ in 0..steps {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let a = (x >> 62) as usize;
        let st = env.step(a).unwrap();
        assert!((st.info.prob - world.model().prob(s, a, st.obs)).abs() == 0.0);
        counts[(s * 4 + a) * n + st.obs] += 1;
        s = if st.terminated || st.truncated { env.reset(None) } else { st.obs };
    }
    let (mut chi2, mut dof) = (0.0, 0usize);
    for s in 0..n {
        for a in 0..4 {
            let row = &counts[(s * 4 + a) * n..(s * 4 + a + 1) * n];
            let visits: u32 = row.iter().sum();
            let (next, prob) = world.model().row(s, a);
            let in_model: u32 = next.iter().map(|&t| row[t as usize]).sum();
            assert_eq!(in_model, visits, "({s}, {a}) reached a state outside the model");
            let nv = f64::from(visits);
            for (&t, &p) in next.iter().zip(prob) {
                let c = f64::from(row[t as usize]);
                let sigma = (nv * p * (1.0 - p)).sqrt();
                assert!((c - nv * p).abs() <= 5.0 * sigma + 1.0, "({s}, {a}, {t}): {c} of {nv}, p = {p}");
            }
            if visits >= 2000 && next.len() > 1 {
                chi2 += next
                    .iter()
                    .zip(prob)
                    .map(|(&t, &p)| (f64::from(row[t as usize]) - nv * p).powi(2) / (nv * p))
                    .sum::<f64>();
                dof += next.len() - 1;
            }
        }
    }
    (chi2, dof)
}

/// Chi-square bound at a tiny false-alarm rate: mean + 6 standard deviations.
fn chi2_ok(chi2: f64, dof: usize) -> bool {
    chi2 <= dof as f64 + 6.0 * (2.0 * dof as f64).sqrt()
}

#[test]
fn monte_carlo_matches_the_model_under_wind() {
    let w = world("8x8", Dynamics::windy(0.3), RewardSchedule::default(), None);
    let (chi2, dof) = monte_carlo_agrees(&w, 400_000, 1);
    assert!(dof > 20 && chi2_ok(chi2, dof), "chi2 {chi2} with {dof} dof");
}

#[test]
fn monte_carlo_matches_the_model_under_slip_and_wind() {
    let w = world("8x8", Dynamics::slippery(1.0 / 3.0, 0.2), RewardSchedule::default(), None);
    let (chi2, dof) = monte_carlo_agrees(&w, 400_000, 2);
    assert!(dof > 20 && chi2_ok(chi2, dof), "chi2 {chi2} with {dof} dof");
    let w = world("4x4", Dynamics::slippery(0.8, 0.1), RewardSchedule::default(), None);
    let (chi2, dof) = monte_carlo_agrees(&w, 200_000, 3);
    assert!(dof > 10 && chi2_ok(chi2, dof), "chi2 {chi2} with {dof} dof");
}

#[test]
fn deterministic_steps_follow_the_moves() {
    let w = world("4x4", Dynamics::default(), RewardSchedule::default(), None);
    let mut env = w.env();
    assert_eq!(env.reset(Some(0)), 0);
    // RIGHT RIGHT DOWN DOWN DOWN RIGHT: 1, 2, 6, 10, 14, 15 (goal).
    let mut obs = Vec::new();
    for a in [2, 2, 1, 1, 1, 2] {
        let st = env.step(a).unwrap();
        assert!(!st.info.deviated && st.info.prob == 1.0);
        obs.push(st.obs);
    }
    assert_eq!(obs, [1, 2, 6, 10, 14, 15]);
    assert_eq!(env.steps(), 6);
}

#[test]
fn truncation_comes_exactly_and_only_from_the_step_limit() {
    for limit in [1usize, 5, 200] {
        let w = world("8x8", Dynamics::default(), RewardSchedule::default(), Some(limit));
        let mut env = w.env();
        env.reset(Some(0));
        for t in 1..=limit {
            // LEFT at the start cell bumps into the border forever.
            let st = env.step(0).unwrap();
            assert_eq!(st.obs, 0);
            assert!(!st.terminated);
            assert_eq!(st.truncated, t == limit, "step {t} of {limit}");
        }
        // A fresh episode starts the count again.
        env.reset(None);
        assert!(!env.step(0).unwrap().truncated || limit == 1);
    }
    // The built-in step limits (Gymnasium: 100 on 4x4, 200 on 8x8).
    assert_eq!(world("4x4", Dynamics::default(), RewardSchedule::default(), None).max_steps(), 100);
    assert_eq!(world("8x8", Dynamics::default(), RewardSchedule::default(), None).max_steps(), 200);
    // Terminating on the last allowed step is termination, not truncation.
    let w = world("4x4", Dynamics::default(), RewardSchedule::default(), Some(2));
    let mut env = w.env();
    env.reset(Some(0));
    assert!(!env.step(1).unwrap().truncated); // DOWN to 4
    let st = env.step(1).unwrap(); // DOWN to 8
    assert!(st.truncated && !st.terminated);
    env.reset(None);
    env.step(2).unwrap(); // RIGHT to 1
    let st = env.step(1).unwrap(); // DOWN into the hole at 5, on the limit
    assert_eq!(st.obs, 5);
    assert!(st.terminated && !st.truncated);
}

#[test]
fn shaped_rewards_pay_the_tile_entered_and_zero_on_terminal_loops() {
    let w = world("4x4", Dynamics::default(), RewardSchedule::SHAPED, None);
    let mut env = w.env();
    env.reset(Some(0));
    let st = env.step(2).unwrap(); // frozen
    assert_eq!((st.obs, st.reward, st.terminated), (1, -1.0, false));
    let st = env.step(1).unwrap(); // hole
    assert_eq!((st.obs, st.reward, st.terminated), (5, -10.0, true));
    let st = env.step(3).unwrap(); // the hole's self-loop
    assert_eq!((st.obs, st.reward, st.terminated), (5, 0.0, true));
    env.reset(None);
    let st = env.step(0).unwrap(); // bump into the border: re-enter the start cell (frozen)
    assert_eq!((st.obs, st.reward), (0, -1.0));
    for a in [1, 1, 2, 1, 2] {
        env.step(a).unwrap(); // 4, 8, 9, 13, 14
    }
    let st = env.step(2).unwrap(); // goal
    assert_eq!((st.obs, st.reward, st.terminated), (15, 100.0, true));
    assert_eq!(env.step(2).unwrap().reward, 0.0);
    // Gymnasium's default schedule pays 1 only on the goal.
    let w = world("4x4", Dynamics::default(), RewardSchedule::default(), None);
    assert_eq!(w.state_rewards().iter().filter(|&&r| r != 0.0).count(), 1);
    assert_eq!(w.state_rewards()[15], 1.0);
    assert_eq!(w.reward(14, 15), 1.0);
    assert_eq!(w.reward(15, 15), 0.0);
}

#[test]
fn the_same_seed_gives_the_same_episode() {
    let w = world("8x8", Dynamics::slippery(1.0 / 3.0, 0.2), RewardSchedule::SHAPED, None);
    let run = |seed: u64| {
        let mut env = w.env();
        env.reset(Some(seed));
        (0..500).map(|i| env.step(i % 4).unwrap()).map(|st| (st.obs, st.terminated)).collect::<Vec<_>>()
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
    // `reset(None)` keeps the stream going, `reset(Some)` restarts it.
    let mut env = w.env();
    env.reset(Some(3));
    let a: Vec<usize> = (0..50).map(|_| env.sample_next(9, 2)).collect();
    env.reset(Some(3));
    let b: Vec<usize> = (0..50).map(|_| env.sample_next(9, 2)).collect();
    assert_eq!(a, b);
}

#[test]
fn deviated_flags_wind_pushes_and_slips() {
    let w = world("8x8", Dynamics::windy(1.0), RewardSchedule::default(), None);
    let mut env = w.env();
    env.reset(Some(0));
    let mut deviations = 0;
    for _ in 0..100 {
        env.reset(None);
        let st = env.step(2).unwrap(); // RIGHT to 1, then always pushed (maybe into the border)
        assert_eq!(st.info.deviated, st.obs != 1);
        deviations += usize::from(st.info.deviated);
    }
    assert!(deviations > 50, "{deviations}");
}
