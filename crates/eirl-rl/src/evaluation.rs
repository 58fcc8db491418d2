//! Policy evaluation: exact (absorbing Markov chain with the step limit) and Monte-Carlo.

use crate::error::{Error, Result};
use crate::sparse::System;
use eirl_gridworld::{GridWorld, Tile, limits};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The exact evaluation stops once the probability of still being on the ice drops below this
/// (the outcome probabilities are then exact up to it; it is reported as `unresolved`).
pub const MASS_CUTOFF: f64 = 1e-15;

/// How a deterministic policy fares from the start state (docs/method.md §7, §10).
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

/// How long an exact evaluation follows the policy ([`evaluate_exact_with`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Horizon {
    /// The world's step limit ([`GridWorld::max_steps`]; the default, as [`evaluate_exact`]).
    #[default]
    Limit,
    /// Another step limit, at least 1.
    Steps(usize),
    /// No step limit: the absorbing chain itself (an episode ends only in a goal or a hole).
    Infinite,
}

/// The infinite-horizon solve stops once `‖e_start − (I − Qᵀ) n‖∞ ≤ SOLVE_TOL · max(1, ‖n‖∞)`
/// (`n` the expected visits; relative to them once they exceed 1, as rounding bounds it there).
pub const SOLVE_TOL: f64 = 1e-13;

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
    /// Whether the wind pushed the agent after its move at step `t`, one per action (the
    /// sampler's own push, [`eirl_gridworld::Transition::push`]).
    pub pushed: Vec<bool>,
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
    evaluate_exact_with(world, policy, Horizon::Limit)
}

/// The exact evaluation of `policy` under a [`Horizon`]: the world's step limit or another one
/// (the step-by-step propagation of [`evaluate_exact`]), or none.
///
/// [`Horizon::Infinite`] solves the absorbing chain instead of propagating it: the live states
/// reachable from the start under `policy` are split into those from which a goal or hole can
/// be reached and the rest (a trap, closed: mass that enters it stays on the ice forever); the
/// expected visits `n` of the former solve `(I − Qᵀ) n = e_start` (`Q` the policy's chain among
/// them), by BiCGSTAB preconditioned with a symmetric Gauss–Seidel sweep in BFS order from the
/// start, to `‖e_start − (I − Qᵀ) n‖∞ ≤` [`SOLVE_TOL`]` · max(1, ‖n‖∞)`. Then `success_rate = Σ n_s P(s → goal)`,
/// `hole_rate` likewise, `truncation_rate` = the probability of entering the trap (never
/// absorbed), `mean_steps = Σ n_s` and `mean_risk = 2ℓ(start) + Σ n_s E[2ℓ(s')]`; both are
/// `+∞` when `truncation_rate > 0` (the risk stays finite if every trapped cell has risk 0).
/// `unresolved` is `‖e_start − (I − Qᵀ) n‖₁`, a bound on the error of each probability. The
/// cost no longer grows with how long the policy wanders: `O(nnz)` to build, plus the solve
/// (a few iterations for a policy that heads for a goal, more for one that diffuses).
///
/// # Errors
/// [`Error::PolicyLength`] or [`Error::PolicyAction`]; [`Error::InvalidParameter`] for
/// `Steps(0)`; [`Error::NotConverged`] if the solve stalls above its tolerance.
///
/// # Examples
/// ```
/// use eirl_gridworld::{Dynamics, GridMap, GridWorld, WorldParams};
/// use eirl_rl::{Horizon, evaluate_exact_with, astar_policy};
/// let map = GridMap::builtin("8x8").unwrap();
/// let params = WorldParams { dynamics: Dynamics::slippery(0.8, 0.1), ..Default::default() };
/// let world = GridWorld::new(map.clone(), params).unwrap();
/// let ev = evaluate_exact_with(&world, &astar_policy(&map), Horizon::Infinite).unwrap();
/// assert!((ev.success_rate + ev.hole_rate - 1.0).abs() < 1e-9);
/// assert_eq!(ev.truncation_rate, 0.0);
/// ```
pub fn evaluate_exact_with(world: &GridWorld, policy: &[u8], horizon: Horizon) -> Result<Evaluation> {
    check_policy(world, policy)?;
    let max_steps = match horizon {
        Horizon::Limit => world.max_steps(),
        Horizon::Steps(n) => {
            crate::error::ensure(n >= 1, "horizon", n, "a step limit must be at least 1")?;
            n
        }
        Horizon::Infinite => return evaluate_infinite(world, policy),
    };
    let risk = world.map().risk_values();
    let start = world.map().start();
    let (chain, index) = LiveChain::new(world, policy, &risk);
    let p = chain.propagate(index[start], risk[start], max_steps, usize::MAX)?;
    let finished = p.t >= max_steps;
    Ok(Evaluation {
        success_rate: p.success,
        hole_rate: p.hole,
        truncation_rate: if finished { p.alive } else { 0.0 },
        mean_steps: p.steps,
        mean_risk: p.mean_risk,
        rollouts: None,
        success_se: None,
        hole_se: None,
        steps_se: None,
        risk_se: None,
        unresolved: if finished { 0.0 } else { p.alive },
    })
}

/// Where a propagation stopped: the outcome so far and the distribution left on the ice.
struct Propagated {
    success: f64,
    hole: f64,
    steps: f64,
    mean_risk: f64,
    alive: f64,
    t: usize,
    /// `d_t` over the live states.
    cur: Vec<f64>,
}

impl LiveChain {
    /// Pushes the distribution from `start` for up to `max_steps` steps, until the mass on the
    /// ice drops below [`MASS_CUTOFF`] or about `budget` entries have been visited.
    ///
    /// # Errors
    /// `Interrupted` (wrapped) when the caller's Ctrl-C hook fired (checked every
    /// `limits::INTERRUPT_EVERY` entries).
    fn propagate(&self, start: u32, start_risk: f64, max_steps: usize, budget: usize) -> Result<Propagated> {
        let chain = self;
        let l = chain.to_goal.len();
        let dense_from = (l / 16).max(64);
        let mut cur = vec![0.0f64; l];
        let mut nxt = vec![0.0f64; l];
        let mut in_next = vec![false; l];
        let mut support: Vec<u32> = vec![start];
        let mut next_support: Vec<u32> = Vec::new();
        let mut dense = false;
        cur[start as usize] = 1.0;
        let (mut success, mut hole, mut steps, mut mean_risk) = (0.0, 0.0, 0.0, start_risk);
        let mut alive = 1.0;
        let mut t = 0;
        let (mut work, mut since_check) = (0usize, 0usize);
        let step = |i: usize, m: f64, nxt: &mut [f64], acc: &mut [f64; 3]| {
            acc[0] += m * chain.to_goal[i];
            acc[1] += m * chain.to_hole[i];
            acc[2] += m * chain.risk_in[i];
            let (lo, hi) = (chain.offsets[i], chain.offsets[i + 1]);
            for (&j, &p) in chain.next[lo..hi].iter().zip(&chain.prob[lo..hi]) {
                nxt[j as usize] += m * p;
            }
        };
        while t < max_steps && alive >= MASS_CUTOFF && work <= budget {
            steps += alive;
            let mut acc = [0.0; 3];
            if dense {
                work += l + chain.next.len();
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
                    work += 1 + hi - lo;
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
            since_check += if dense { l } else { support.len() + 1 };
            if since_check >= limits::INTERRUPT_EVERY {
                since_check = 0;
                limits::check_interrupt()?;
            }
        }
        Ok(Propagated { success, hole, steps, mean_risk, alive, t, cur })
    }
}

/// [`Horizon::Infinite`]: the absorbing chain solved (see [`evaluate_exact_with`]).
fn evaluate_infinite(world: &GridWorld, policy: &[u8]) -> Result<Evaluation> {
    let risk = world.map().risk_values();
    let start = world.map().start();
    let (chain, index) = LiveChain::new(world, policy, &risk);
    let l = chain.to_goal.len();
    let done = |success, hole, truncation, steps, mean_risk, unresolved| Evaluation {
        success_rate: success,
        hole_rate: hole,
        truncation_rate: truncation,
        mean_steps: steps,
        mean_risk,
        rollouts: None,
        success_se: None,
        hole_se: None,
        steps_se: None,
        risk_se: None,
        unresolved,
    };
    if world.map().is_terminal(start) {
        return Ok(done(
            f64::from(u8::from(world.map().tile(start) == Tile::Goal)),
            0.0,
            0.0,
            0.0,
            risk[start],
            0.0,
        ));
    }
    // First the propagation, with a budget of two passes over the chain: a policy whose
    // episodes end soon is done then (its mass below MASS_CUTOFF, reported as `unresolved`);
    // otherwise the chain is solved for what is left on the ice, `d_t`.
    let prop = chain.propagate(index[start], risk[start], usize::MAX, 2 * (l + chain.next.len()))?;
    if prop.alive < MASS_CUTOFF {
        return Ok(done(prop.success, prop.hole, 0.0, prop.steps, prop.mean_risk, prop.alive));
    }
    // The live states reachable from the support of `d_t`, in BFS order (the solve's order).
    const NONE: u32 = u32::MAX;
    let mut pos = vec![NONE; l];
    let mut order: Vec<u32> = Vec::new();
    for (i, &m) in prop.cur.iter().enumerate() {
        if m > 0.0 {
            pos[i] = order.len() as u32;
            order.push(i as u32);
        }
    }
    let mut head = 0;
    while head < order.len() {
        let i = order[head] as usize;
        head += 1;
        for &j in &chain.next[chain.offsets[i]..chain.offsets[i + 1]] {
            if pos[j as usize] == NONE {
                pos[j as usize] = order.len() as u32;
                order.push(j);
            }
        }
    }
    let m = order.len();
    // Predecessors within the reachable set, in positions (CSR by target).
    let mut count = vec![0usize; m + 1];
    for &i in &order {
        let i = i as usize;
        for &j in &chain.next[chain.offsets[i]..chain.offsets[i + 1]] {
            count[pos[j as usize] as usize + 1] += 1;
        }
    }
    for k in 0..m {
        count[k + 1] += count[k];
    }
    let mut pred = vec![0u32; count[m]];
    let mut pred_p = vec![0.0f64; count[m]];
    let mut fill = count.clone();
    for (pi, &i) in order.iter().enumerate() {
        let i = i as usize;
        let (lo, hi) = (chain.offsets[i], chain.offsets[i + 1]);
        for (&j, &p) in chain.next[lo..hi].iter().zip(&chain.prob[lo..hi]) {
            let pj = pos[j as usize] as usize;
            pred[fill[pj]] = pi as u32;
            pred_p[fill[pj]] = p;
            fill[pj] += 1;
        }
    }
    drop(fill);
    // Those from which a goal or hole can be reached: reverse BFS from the absorbing ones.
    let mut can_end = vec![false; m];
    let mut queue: VecDeque<usize> = VecDeque::new();
    for (k, &i) in order.iter().enumerate() {
        let i = i as usize;
        if chain.to_goal[i] + chain.to_hole[i] > 0.0 {
            can_end[k] = true;
            queue.push_back(k);
        }
    }
    while let Some(k) = queue.pop_front() {
        for &q in &pred[count[k]..count[k + 1]] {
            if !can_end[q as usize] {
                can_end[q as usize] = true;
                queue.push_back(q as usize);
            }
        }
    }
    let trapped_risk = order
        .iter()
        .zip(&can_end)
        .any(|(&i, &c)| !c && (chain.risk_in[i as usize] > 0.0 || (i == index[start] && risk[start] > 0.0)));
    // The system on the states that can end, in BFS order: row k holds the flows into k.
    let mut cpos = vec![NONE; m];
    let mut c = 0u32;
    for k in 0..m {
        if can_end[k] {
            cpos[k] = c;
            c += 1;
        }
    }
    let mut sys = System::default();
    sys.clear();
    for k in (0..m).filter(|&k| can_end[k]) {
        let mut diag = 1.0;
        for (&q, &p) in pred[count[k]..count[k + 1]].iter().zip(&pred_p[count[k]..count[k + 1]]) {
            if q as usize == k {
                diag -= p;
            } else if can_end[q as usize] {
                sys.cols.push(cpos[q as usize]);
                sys.w.push(p);
            }
        }
        sys.diag.push(diag);
        sys.offsets.push(sys.cols.len());
    }
    sys.finish();
    sys.symmetric = true;
    drop((pred, pred_p, count));
    let nc = c as usize;
    // `b = d_t` on the states that can end; the mass already in the trap never leaves.
    let mut b = vec![0.0; nc];
    let mut truncation = 0.0;
    for (k, &i) in order.iter().enumerate() {
        let m = prop.cur[i as usize];
        if can_end[k] {
            b[cpos[k] as usize] = m;
        } else {
            truncation += m;
        }
    }
    let ill = |why: String| Error::IllConditioned {
        what: "the exact infinite-horizon evaluation",
        why: format!(
            "{why}; the policy's chain leaves its cycles with probabilities near float64 resolution (a \
             tiny wind?): evaluate with the world's step limit (horizon=\"limit\") or with rollouts"
        ),
    };
    // Per state that can end (in the solve's positions): what one visit yields,
    // `[goal, hole, step, risk, trap]`; `moves(i)` its moves to the other states that can end.
    let moves = |i: usize| {
        let (lo, hi) = (chain.offsets[i], chain.offsets[i + 1]);
        chain.next[lo..hi].iter().zip(&chain.prob[lo..hi]).map(|(&j, &p)| (pos[j as usize] as usize, p))
    };
    let mut yields = vec![[0.0f64; 5]; nc];
    for (k, &i) in order.iter().enumerate() {
        if can_end[k] {
            let i = i as usize;
            let trap: f64 = moves(i).filter(|&(kj, _)| !can_end[kj]).map(|(_, p)| p).sum();
            yields[cpos[k] as usize] = [chain.to_goal[i], chain.to_hole[i], 1.0, chain.risk_in[i], trap];
        }
    }
    let outcome_sum = |t: &[f64; 5]| prop.success + prop.hole + truncation + t[0] + t[1] + t[4];
    let mut visits = vec![0.0; nc];
    let sol = sys.solve(&b, &mut visits, SOLVE_TOL, 20_000)?;
    let mut totals = [0.0f64; 5];
    // The residual in the 1-norm bounds the error of each probability (their vectors ≤ 1).
    let mut r1 = 0.0;
    if sol.is_some() {
        let mut ax = vec![0.0; nc];
        sys.apply(&visits, &mut ax);
        for (k, &a) in ax.iter().enumerate() {
            r1 += (b[k] - a).abs();
        }
        for (y, &n) in yields.iter().zip(&visits) {
            totals.iter_mut().zip(y).for_each(|(t, y)| *t += n * y);
        }
    }
    // A near-singular chain (a cycle the wind leaves with probability 1e-17) defeats the
    // iterative solve, or leaves outcomes that are not a distribution: solve it by elimination.
    let sum = outcome_sum(&totals);
    if sol.is_none() || sum.is_nan() || (sum - 1.0).abs() > 1e-6 {
        if nc > GTH_MAX {
            return Err(ill(format!(
                "its linear solve is inaccurate (outcomes sum to {sum}) on {nc} states, above the {GTH_MAX} of the \
                 exact elimination"
            )));
        }
        let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nc];
        for (k, &i) in order.iter().enumerate() {
            if can_end[k] {
                let live = moves(i as usize).filter(|&(kj, _)| can_end[kj]);
                rows[cpos[k] as usize] = live.map(|(kj, p)| (cpos[kj] as usize, p)).collect();
            }
        }
        totals = gth_totals(&rows, &yields, &b);
        r1 = 0.0;
    }
    let (mut success, mut hole, mut steps, mut mean_risk) =
        (prop.success + totals[0], prop.hole + totals[1], prop.steps + totals[2], prop.mean_risk + totals[3]);
    truncation += totals[4];
    if truncation > 0.0 {
        steps = f64::INFINITY;
        if trapped_risk {
            mean_risk = f64::INFINITY;
        }
    }
    // The outcomes must make a distribution; a near-singular system breaks that silently.
    let total = success + hole + truncation;
    if total.is_nan() || (total - 1.0).abs() > 1e-6 {
        return Err(ill(format!("its outcomes sum to {total} instead of 1")));
    }
    success = success.max(0.0);
    hole = hole.max(0.0);
    // Rounding can leave a probability a hair below 0 (clamped above).
    Ok(done(success, hole, truncation, steps, mean_risk, r1))
}

/// The most states [`gth_totals`] eliminates (a dense `n × n` matrix: 32 MiB at 2,048).
const GTH_MAX: usize = 2048;

/// What the absorbing chain yields from the mass `b`: `Σ_s b_s v_s` with
/// `v_s = y_s + Σ_t P_st v_t` (`y_s` what one visit yields, `P` the `moves` among the states
/// that can end), by Grassmann–Taksar–Heyman elimination: every pivot `1 − P_ss` is computed as
/// the sum of the state's other exits, never by a subtraction, so exits of 1e-17 (a cycle only
/// a tiny wind leaves) keep their digits. The states are eliminated in the solve's BFS order,
/// whose band keeps the fill-in small; dense storage, at most [`GTH_MAX`] states.
fn gth_totals(moves: &[Vec<(usize, f64)>], yields: &[[f64; 5]], b: &[f64]) -> [f64; 5] {
    let n = moves.len();
    let mut p = vec![0.0f64; n * n];
    for (k, row) in moves.iter().enumerate() {
        for &(j, q) in row {
            p[k * n + j] += q;
        }
    }
    let mut y = yields.to_vec();
    let mut pivot = vec![0.0f64; n];
    for k in 0..n {
        // The exits of k to states not yet eliminated, and to the absorbing outcomes.
        let row: Vec<usize> = (k + 1..n).filter(|&j| p[k * n + j] != 0.0).collect();
        let s = y[k][0] + y[k][1] + y[k][4] + row.iter().map(|&j| p[k * n + j]).sum::<f64>();
        pivot[k] = s;
        if s <= 0.0 {
            continue; // no way out: cannot happen for a state that can end
        }
        for i in k + 1..n {
            let f = p[i * n + k];
            if f == 0.0 {
                continue;
            }
            let f = f / s;
            p[i * n + k] = 0.0;
            for &j in &row {
                p[i * n + j] += f * p[k * n + j];
            }
            let yk = y[k];
            y[i].iter_mut().zip(&yk).for_each(|(a, b)| *a += f * b);
        }
    }
    // Back substitution: v_k = (y_k + Σ_{j>k} P_kj v_j) / S_k.
    let mut v = vec![[0.0f64; 5]; n];
    for k in (0..n).rev() {
        if pivot[k] <= 0.0 {
            continue;
        }
        let mut acc = y[k];
        for j in k + 1..n {
            let q = p[k * n + j];
            if q != 0.0 {
                acc.iter_mut().zip(&v[j]).for_each(|(a, b)| *a += q * b);
            }
        }
        v[k] = acc.map(|a| a / pivot[k]);
    }
    let mut out = [0.0f64; 5];
    for (vk, &bk) in v.iter().zip(b) {
        out.iter_mut().zip(vk).for_each(|(o, x)| *o += bk * x);
    }
    out
}

/// One episode's summary, without allocation: outcome, steps and the sum of risk levels.
///
/// It draws `s'` from the model's row with one uniform per step ([`TransitionModel::sample`]):
/// the law of the world's move-then-push sampler, in one draw, since only `s'` counts here (the
/// push is not needed). The Monte-Carlo figures therefore keep their streams.
///
/// [`TransitionModel::sample`]: eirl_gridworld::TransitionModel::sample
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

/// One seeded episode of `policy` from the start: per step one draw of the world's move-then-push
/// sampler ([`GridWorld::sample_step`]) from a ChaCha8 stream seeded with `seed` — the same draws
/// as [`eirl_gridworld::Env`] after `reset(Some(seed))`, so the two agree step for step.
///
/// # Errors
/// [`Error::PolicyLength`] or [`Error::PolicyAction`].
pub fn rollout(world: &GridWorld, policy: &[u8], seed: u64) -> Result<Trajectory> {
    check_policy(world, policy)?;
    let map = world.map();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = map.start();
    let mut states = vec![s];
    let mut actions = Vec::new();
    let mut pushed = Vec::new();
    let mut outcome = Outcome::Truncated;
    for t in 1..=world.max_steps() {
        if t % limits::INTERRUPT_EVERY == 0 {
            limits::check_interrupt()?;
        }
        // Grown as needed (never reserved from the step limit), up to the size policy.
        limits::try_grow("a rollout's states", &mut states, limits::MAX_TRAJECTORY_STEPS)?;
        limits::try_grow("a rollout's actions", &mut actions, limits::MAX_TRAJECTORY_STEPS)?;
        limits::try_grow("a rollout's pushes", &mut pushed, limits::MAX_TRAJECTORY_STEPS)?;
        let a = policy[s];
        let t = world.sample_step(s, usize::from(a), &mut rng);
        s = t.next;
        states.push(s);
        actions.push(a);
        pushed.push(t.push.is_some());
        match map.tile(s) {
            Tile::Goal => outcome = Outcome::Goal,
            Tile::Hole => outcome = Outcome::Hole,
            _ => continue,
        }
        break;
    }
    Ok(Trajectory { states, actions, pushed, outcome })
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

#[cfg(test)]
mod tests {
    use super::gth_totals;

    /// Two states that swap with probability 1 − ε and leave with ε (A to the hole, B to the
    /// goal): from A, goal and hole are 1/2 each up to ε and the expected steps are 1/ε. At
    /// ε = 1e-17, 1 − ε rounds to 1: only an elimination that never subtracts gets this right.
    #[test]
    fn elimination_keeps_exits_below_float_resolution() {
        for eps in [0.25, 1e-6, 1e-17, 1e-300] {
            let moves = vec![vec![(1, 1.0 - eps)], vec![(0, 1.0 - eps)]];
            let yields = vec![[0.0, eps, 1.0, 0.0, 0.0], [eps, 0.0, 1.0, 0.0, 0.0]];
            let t = gth_totals(&moves, &yields, &[1.0, 0.0]);
            let p = 1.0 - eps;
            let (goal, steps) = (p / (2.0 - eps), (1.0 + p) / (eps * (2.0 - eps)));
            assert!((t[0] - goal).abs() < 1e-12 && (t[0] + t[1] - 1.0).abs() < 1e-12, "eps {eps}: {t:?}");
            assert!(((t[2] - steps) / steps).abs() < 1e-9, "eps {eps}: steps {} vs {steps}", t[2]);
        }
    }

    /// A chain the iterative solve handles: the elimination gives the same totals.
    #[test]
    fn elimination_matches_the_direct_answer_on_a_plain_chain() {
        // 0 → 1 (0.5), 0 → goal (0.5); 1 → 0 (0.3), 1 → 2 (0.3), 1 → hole (0.4); 2 → trap (1).
        let moves = vec![vec![(1, 0.5)], vec![(0, 0.3), (2, 0.3)], vec![]];
        let yields = vec![[0.5, 0.0, 1.0, 2.0, 0.0], [0.0, 0.4, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 4.0, 1.0]];
        let t = gth_totals(&moves, &yields, &[1.0, 0.0, 0.0]);
        // Visits: v0 = 1 + 0.3 v1, v1 = 0.5 v0 → v0 = 1/0.85, v1 = 0.5/0.85, v2 = 0.3 v1.
        let (v0, v1) = (1.0 / 0.85, 0.5 / 0.85);
        let v2 = 0.3 * v1;
        let want = [0.5 * v0, 0.4 * v1, v0 + v1 + v2, 2.0 * v0 + 4.0 * v2, v2];
        for (a, b) in t.iter().zip(&want) {
            assert!((a - b).abs() < 1e-12, "{t:?} vs {want:?}");
        }
    }
}
