//! Policy evaluation: exact (absorbing Markov chain with the step limit) and Monte-Carlo.

use crate::error::{Error, Result};
use eirl_gridworld::{GridWorld, Tile, limits};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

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

/// The chain of a policy on the ice: live states compacted to `0..L`, each with its transitions
/// to live states and its one-step flows into goals, into holes and of risk.
struct LiveChain {
    offsets: Vec<usize>,
    next: Vec<u32>,
    prob: Vec<f64>,
    to_goal: Vec<f64>,
    to_hole: Vec<f64>,
    risk_in: Vec<f64>,
}

impl LiveChain {
    fn new(world: &GridWorld, policy: &[u8], risk: &[f64]) -> (Self, Vec<u32>) {
        let (map, model) = (world.map(), world.model());
        let n = world.n_states();
        let mut index = vec![u32::MAX; n];
        let mut live = 0u32;
        for (s, slot) in index.iter_mut().enumerate() {
            if !map.is_terminal(s) {
                *slot = live;
                live += 1;
            }
        }
        let l = live as usize;
        let mut chain = LiveChain {
            offsets: Vec::with_capacity(l + 1),
            next: Vec::with_capacity(l * 5),
            prob: Vec::with_capacity(l * 5),
            to_goal: vec![0.0; l],
            to_hole: vec![0.0; l],
            risk_in: vec![0.0; l],
        };
        chain.offsets.push(0);
        for s in (0..n).filter(|&s| !map.is_terminal(s)) {
            let i = index[s] as usize;
            let (next, prob) = model.row(s, usize::from(policy[s]));
            for (&t, &p) in next.iter().zip(prob) {
                let t = t as usize;
                chain.risk_in[i] += p * risk[t];
                match map.tile(t) {
                    Tile::Goal => chain.to_goal[i] += p,
                    Tile::Hole => chain.to_hole[i] += p,
                    _ => {
                        chain.next.push(index[t]);
                        chain.prob.push(p);
                    }
                }
            }
            chain.offsets.push(chain.next.len());
        }
        (chain, index)
    }
}

/// The exact evaluation of `policy`: the state distribution `d_t` of the chain on the ice is
/// pushed through the sparse model `T[s, π(s), ·]` for `t = 1 … max_steps`; mass entering a goal
/// or hole is absorbed (and counted), mass left on the ice after `max_steps` is the truncation
/// probability. `E[steps] = Σ_{t<max_steps} P(on ice at t)`, `E[R] = Σ_t Σ_s P(s_t = s) 2ℓ(s)`
/// over the occupied cells.
///
/// Cost: `O(max_steps · nnz(support of d_t))`. Only the support is visited while it is small
/// (a deterministic world costs `O(max_steps)`), all live states once it is large. Propagation
/// stops early once the mass on the ice is below [`MASS_CUTOFF`] (reported in `unresolved`), so
/// policies that end episodes are fast on any map; a policy that keeps its mass wandering over a
/// large map for the whole limit (default `2·S` on large maps) pays the full `O(S · nnz)`.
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
    let risk = world.map().risk_values();
    let start = world.map().start();
    let (chain, index) = LiveChain::new(world, policy, &risk);
    let l = chain.to_goal.len();
    let dense_from = (l / 16).max(64);
    let mut cur = vec![0.0f64; l];
    let mut nxt = vec![0.0f64; l];
    let mut in_next = vec![false; l];
    let mut support: Vec<u32> = vec![index[start]];
    let mut next_support: Vec<u32> = Vec::new();
    let mut dense = false;
    cur[index[start] as usize] = 1.0;
    let (mut success, mut hole, mut steps, mut mean_risk) = (0.0, 0.0, 0.0, risk[start]);
    let mut alive = 1.0;
    let (mut t, mut work) = (0, 0);
    let step = |i: usize, m: f64, nxt: &mut [f64], acc: &mut [f64; 3]| {
        acc[0] += m * chain.to_goal[i];
        acc[1] += m * chain.to_hole[i];
        acc[2] += m * chain.risk_in[i];
        let (lo, hi) = (chain.offsets[i], chain.offsets[i + 1]);
        for (&j, &p) in chain.next[lo..hi].iter().zip(&chain.prob[lo..hi]) {
            nxt[j as usize] += m * p;
        }
    };
    while t < world.max_steps() && alive >= MASS_CUTOFF {
        steps += alive;
        let mut acc = [0.0; 3];
        if dense {
            for (i, &m) in cur.iter().enumerate() {
                if m != 0.0 {
                    step(i, m, &mut nxt, &mut acc);
                }
            }
            cur.fill(0.0);
            std::mem::swap(&mut cur, &mut nxt);
            alive = cur.iter().sum();
        } else {
            for &i in &support {
                let i = i as usize;
                let m = cur[i];
                cur[i] = 0.0;
                let (lo, hi) = (chain.offsets[i], chain.offsets[i + 1]);
                for &j in &chain.next[lo..hi] {
                    if !in_next[j as usize] {
                        in_next[j as usize] = true;
                        next_support.push(j);
                    }
                }
                step(i, m, &mut nxt, &mut acc);
            }
            support.clear();
            std::mem::swap(&mut support, &mut next_support);
            std::mem::swap(&mut cur, &mut nxt);
            alive = 0.0;
            for &i in &support {
                in_next[i as usize] = false;
                alive += cur[i as usize];
            }
            dense = support.len() >= dense_from;
        }
        success += acc[0];
        hole += acc[1];
        mean_risk += acc[2];
        t += 1;
        work += if dense { l } else { support.len() + 1 };
        if work >= limits::INTERRUPT_EVERY {
            work = 0;
            limits::check_interrupt()?;
        }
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
fn run_episode(
    world: &GridWorld,
    policy: &[u8],
    levels: &[u8],
    rng: &mut ChaCha8Rng,
    stop: Option<&Arc<AtomicBool>>,
) -> (Outcome, u64, u64) {
    let (map, model) = (world.map(), world.model());
    let mut s = map.start();
    let mut level_sum = u64::from(levels[s]);
    for t in 1..=world.max_steps() {
        if t % limits::INTERRUPT_EVERY == 0 && limits::stopped(stop) {
            break; // the caller returns `Interrupted`
        }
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
    for t in 1..=world.max_steps() {
        if t % limits::INTERRUPT_EVERY == 0 {
            limits::check_interrupt()?;
        }
        // Grown as needed (never reserved from the step limit), up to the size policy.
        limits::try_grow("a rollout's states", &mut states, limits::MAX_TRAJECTORY_STEPS)?;
        limits::try_grow("a rollout's actions", &mut actions, limits::MAX_TRAJECTORY_STEPS)?;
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
    let stop = limits::stop_flag();
    // `try_fold` ends the whole run early once the stop flag is set (`None` short-circuits).
    let sums = (0..rollouts as u64)
        .into_par_iter()
        .try_fold(Sums::default, |acc, i| {
            if limits::stopped(stop.as_ref()) {
                return None;
            }
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i);
            let (outcome, steps, level) = run_episode(world, policy, &levels, &mut rng, stop.as_ref());
            let (steps, level) = (u128::from(steps), u128::from(level));
            Some(add(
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
            ))
        })
        .try_reduce(Sums::default, |a, b| Some(add(a, b)));
    limits::check_interrupt()?;
    let sums = sums.ok_or(eirl_gridworld::Error::Interrupted)?;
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
