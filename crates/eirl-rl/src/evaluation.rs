//! Policy evaluation: exact (absorbing Markov chain with the step limit) and Monte-Carlo.

use crate::error::{Error, Result};
use eirl_gridworld::{GridWorld, Tile};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// The exact evaluation stops once the probability of still being on the ice drops below this
/// (the outcome probabilities are then exact up to it; it is reported as `unresolved`).
pub const MASS_CUTOFF: f64 = 1e-15;

/// How a deterministic policy fares from the start state (method.md §7, §10).
///
/// Risk of an episode = the sum of risk values `2·level` over every cell occupied, the start and
/// the final cell (goal or hole) included. Steps = moves made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// Probability (or frequency) of reaching a goal within the step limit.
    pub success_rate: f64,
    /// Probability of falling into a hole within the step limit.
    pub hole_rate: f64,
    /// Probability of being on the ice when the step limit is reached.
    pub truncation_rate: f64,
    /// Expected number of steps.
    pub mean_steps: f64,
    /// Expected path risk `E[R]`.
    pub mean_risk: f64,
    /// `None` for the exact evaluation; the number of rollouts for Monte-Carlo.
    pub rollouts: Option<usize>,
    /// Monte-Carlo standard error of `success_rate` (`None` when exact).
    pub success_se: Option<f64>,
    /// Monte-Carlo standard error of `hole_rate` (`None` when exact).
    pub hole_se: Option<f64>,
    /// Monte-Carlo standard error of `mean_steps` (`None` when exact).
    pub steps_se: Option<f64>,
    /// Monte-Carlo standard error of `mean_risk` (`None` when exact).
    pub risk_se: Option<f64>,
    /// Exact only: probability mass still on the ice when propagation stopped early (below
    /// [`MASS_CUTOFF`]); 0 when it ran the full step limit or for Monte-Carlo.
    pub unresolved: f64,
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Outcome {
    /// A goal was entered.
    Goal,
    /// A hole was entered.
    Hole,
    /// The step limit was reached on the ice.
    Truncated,
}

/// One episode: the states occupied (`steps + 1` of them) and the actions taken.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Trajectory {
    /// States `s_0 … s_T`, start and final cell included.
    pub states: Vec<usize>,
    /// Actions `a_0 … a_{T−1}`.
    pub actions: Vec<u8>,
    /// How it ended.
    pub outcome: Outcome,
}

/// Checks `policy` has one action `< 4` per state of `world`.
///
/// # Errors
/// [`Error::PolicyLength`] or [`Error::PolicyAction`].
pub fn check_policy(world: &GridWorld, policy: &[u8]) -> Result<()> {
    if policy.len() != world.n_states() {
        return Err(Error::PolicyLength { expected: world.n_states(), got: policy.len() });
    }
    if let Some(s) = policy.iter().position(|&a| a >= 4) {
        return Err(Error::PolicyAction { state: s, action: i64::from(policy[s]) });
    }
    Ok(())
}

/// The exact evaluation of `policy`: the state distribution `d_t` of the chain on the ice is
/// pushed through the sparse model `T[s, π(s), ·]` for `t = 1 … max_steps`; mass entering a goal
/// or hole is absorbed (and counted), mass left on the ice after `max_steps` is the truncation
/// probability. `E[steps] = Σ_{t<max_steps} P(on ice at t)`, `E[R] = Σ_t Σ_s P(s_t = s) 2ℓ(s)`
/// over the occupied cells. Only the support of `d_t` is visited, so a step costs
/// `O(nnz of the support)`; propagation stops early once the mass on the ice is below
/// [`MASS_CUTOFF`] (reported in `unresolved`).
///
/// # Errors
/// [`Error::PolicyLength`] or [`Error::PolicyAction`].
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// let map = GridMap::builtin("4x4").unwrap();
/// let world = GridWorld::deterministic(map.clone()).unwrap();
/// let ev = eirl_rl::evaluate_exact(&world, &eirl_rl::astar_policy(&map)).unwrap();
/// assert_eq!((ev.success_rate, ev.mean_steps), (1.0, 6.0));
/// ```
pub fn evaluate_exact(world: &GridWorld, policy: &[u8]) -> Result<Evaluation> {
    check_policy(world, policy)?;
    let (map, model) = (world.map(), world.model());
    let n = world.n_states();
    let risk = map.risk_values();
    let start = map.start();
    let mut cur = vec![0.0f64; n];
    let mut nxt = vec![0.0f64; n];
    let mut in_next = vec![false; n];
    let mut support = vec![start];
    let mut next_support: Vec<usize> = Vec::new();
    cur[start] = 1.0;
    let (mut success, mut hole, mut steps, mut mean_risk) = (0.0, 0.0, 0.0, risk[start]);
    let mut alive = 1.0;
    let mut t = 0;
    while t < world.max_steps() && alive >= MASS_CUTOFF {
        steps += alive;
        for &s in &support {
            let m = cur[s];
            cur[s] = 0.0;
            let (next, prob) = model.row(s, usize::from(policy[s]));
            for (&s2, &p) in next.iter().zip(prob) {
                let s2 = s2 as usize;
                let mp = m * p;
                mean_risk += mp * risk[s2];
                match map.tile(s2) {
                    Tile::Goal => success += mp,
                    Tile::Hole => hole += mp,
                    _ => {
                        nxt[s2] += mp;
                        if !in_next[s2] {
                            in_next[s2] = true;
                            next_support.push(s2);
                        }
                    }
                }
            }
        }
        support.clear();
        std::mem::swap(&mut support, &mut next_support);
        std::mem::swap(&mut cur, &mut nxt);
        alive = 0.0;
        for &s in &support {
            in_next[s] = false;
            alive += cur[s];
        }
        t += 1;
    }
    let finished = t >= world.max_steps();
    Ok(Evaluation {
        success_rate: success,
        hole_rate: hole,
        truncation_rate: if finished { alive } else { 0.0 },
        mean_steps: steps,
        mean_risk,
        rollouts: None,
        success_se: None,
        hole_se: None,
        steps_se: None,
        risk_se: None,
        unresolved: if finished { 0.0 } else { alive },
    })
}

/// One episode's summary, without allocation: outcome, steps and the sum of risk levels.
#[inline]
fn run_episode(world: &GridWorld, policy: &[u8], levels: &[u8], rng: &mut ChaCha8Rng) -> (Outcome, u64, u64) {
    let (map, model) = (world.map(), world.model());
    let mut s = map.start();
    let mut level_sum = u64::from(levels[s]);
    for t in 1..=world.max_steps() {
        s = model.sample(s, usize::from(policy[s]), rng.random());
        level_sum += u64::from(levels[s]);
        match map.tile(s) {
            Tile::Goal => return (Outcome::Goal, t as u64, level_sum),
            Tile::Hole => return (Outcome::Hole, t as u64, level_sum),
            _ => {}
        }
    }
    (Outcome::Truncated, world.max_steps() as u64, level_sum)
}

/// One seeded episode of `policy` from the start: per step one uniform draw `u` from a ChaCha8
/// stream seeded with `seed` and `s' = model.sample(s, π(s), u)` — the same draws as
/// [`eirl_gridworld::Env`] after `reset(Some(seed))`, so the two agree step for step.
///
/// # Errors
/// [`Error::PolicyLength`] or [`Error::PolicyAction`].
pub fn rollout(world: &GridWorld, policy: &[u8], seed: u64) -> Result<Trajectory> {
    check_policy(world, policy)?;
    let (map, model) = (world.map(), world.model());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = map.start();
    let mut states = vec![s];
    let mut actions = Vec::new();
    let mut outcome = Outcome::Truncated;
    for _ in 0..world.max_steps() {
        let a = policy[s];
        s = model.sample(s, usize::from(a), rng.random());
        states.push(s);
        actions.push(a);
        match map.tile(s) {
            Tile::Goal => outcome = Outcome::Goal,
            Tile::Hole => outcome = Outcome::Hole,
            _ => continue,
        }
        break;
    }
    Ok(Trajectory { states, actions, outcome })
}

/// Monte-Carlo evaluation over `rollouts ≥ 1` seeded episodes, in parallel with rayon.
///
/// Rollout `i` draws from its own ChaCha8 stream: seeded with `seed`, stream number `i`
/// (`set_stream(i)`). All sums are integers (counts, steps, risk levels), so the result is
/// bit-identical whatever the thread count. Standard errors are `sd / √n` of the per-episode
/// values (the sample standard deviation).
///
/// # Errors
/// [`Error::PolicyLength`], [`Error::PolicyAction`] or [`Error::InvalidParameter`] for
/// `rollouts = 0`.
pub fn evaluate_monte_carlo(
    world: &GridWorld,
    policy: &[u8],
    rollouts: usize,
    seed: u64,
) -> Result<Evaluation> {
    check_policy(world, policy)?;
    crate::error::ensure(rollouts >= 1, "rollouts", rollouts, "at least one rollout is needed")?;
    let levels = world.map().risk_levels();
    #[derive(Default, Clone, Copy)]
    struct Sums {
        goal: u64,
        hole: u64,
        trunc: u64,
        steps: u128,
        steps2: u128,
        level: u128,
        level2: u128,
    }
    let add = |a: Sums, b: Sums| Sums {
        goal: a.goal + b.goal,
        hole: a.hole + b.hole,
        trunc: a.trunc + b.trunc,
        steps: a.steps + b.steps,
        steps2: a.steps2 + b.steps2,
        level: a.level + b.level,
        level2: a.level2 + b.level2,
    };
    let sums = (0..rollouts as u64)
        .into_par_iter()
        .fold(Sums::default, |acc, i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i);
            let (outcome, steps, level) = run_episode(world, policy, &levels, &mut rng);
            let (steps, level) = (u128::from(steps), u128::from(level));
            add(
                acc,
                Sums {
                    goal: u64::from(outcome == Outcome::Goal),
                    hole: u64::from(outcome == Outcome::Hole),
                    trunc: u64::from(outcome == Outcome::Truncated),
                    steps,
                    steps2: steps * steps,
                    level,
                    level2: level * level,
                },
            )
        })
        .reduce(Sums::default, add);
    let n = rollouts as f64;
    let se_rate = |k: u64| {
        let p = k as f64 / n;
        if rollouts > 1 { (p * (1.0 - p) * n / (n - 1.0) / n).sqrt() } else { 0.0 }
    };
    let se_mean = |sum: u128, sum2: u128, scale: f64| {
        let mean = sum as f64 / n;
        if rollouts > 1 {
            let var = ((sum2 as f64) - n * mean * mean).max(0.0) / (n - 1.0);
            scale * (var / n).sqrt()
        } else {
            0.0
        }
    };
    Ok(Evaluation {
        success_rate: sums.goal as f64 / n,
        hole_rate: sums.hole as f64 / n,
        truncation_rate: sums.trunc as f64 / n,
        mean_steps: sums.steps as f64 / n,
        mean_risk: 2.0 * sums.level as f64 / n,
        rollouts: Some(rollouts),
        success_se: Some(se_rate(sums.goal)),
        hole_se: Some(se_rate(sums.hole)),
        steps_se: Some(se_mean(sums.steps, sums.steps2, 1.0)),
        risk_se: Some(se_mean(sums.level, sums.level2, 2.0)),
        unresolved: 0.0,
    })
}
