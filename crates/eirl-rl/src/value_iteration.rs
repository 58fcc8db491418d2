//! Value iteration over the exact sparse model.

use crate::error::{Error, Result, ensure};
use crate::policy::greedy_policy;
use crate::reward::Reward;
use crate::sparse::System;
use eirl_gridworld::{Action, GridMap, GridWorld, Tile, limits};
use std::collections::VecDeque;

/// Hyperparameters of [`value_iteration`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViParams {
    /// Discount `γ ∈ [0, 1]`. Default 0.9 (the paper's γ). `γ = 1` is accepted only when no
    /// state on the ice pays a positive entry reward (see [`value_iteration`]).
    pub gamma: f64,
    /// Stop when the largest change of a value in one sweep is below `tol > 0`. Default 1e-10
    /// (our choice: far below any difference a greedy policy can see).
    pub tol: f64,
    /// Sweep cap, at least 1. Default 100,000 (our choice; γ = 0.9 needs a few hundred).
    pub max_iter: usize,
}

impl Default for ViParams {
    fn default() -> Self {
        Self { gamma: 0.9, tol: 1e-10, max_iter: 100_000 }
    }
}

impl ViParams {
    /// Checks every field lies in its domain.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn check(&self) -> Result<()> {
        ensure((0.0..=1.0).contains(&self.gamma), "gamma", self.gamma, "the discount must lie in [0, 1]")?;
        ensure(self.tol > 0.0 && self.tol.is_finite(), "tol", self.tol, "the tolerance must be positive")?;
        ensure(self.max_iter >= 1, "max_iter", self.max_iter, "at least one sweep is needed")
    }
}

/// The order in which a Bellman sweep visits the states. Every order has the same fixed point;
/// the order only decides how many sweeps reach it and what each costs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SweepOrder {
    /// [`SweepOrder::Value`] on a deterministic world, [`SweepOrder::Alternating`] on a slippery
    /// one (the default). On slippery worlds the value order's copy of the model's rows costs
    /// its memory again (1,021 MB peak against 639 MB for a 1024×1024 slippery + wind world,
    /// over the 1 GiB budget) and more sweeps on small maps (64×64: 78 sweeps + 31 linear
    /// iterations against 8 + 45), while its gain there is small (256×256: 471 against 546 ms).
    #[default]
    Auto,
    /// Outwards from the goals, then by decreasing value (issue 10): the first sweep
    /// visits the states by BFS distance to the nearest goal (4 moves, holes as walls), and the
    /// states are then re-sorted by their values, highest first, so that the likeliest next
    /// state of a greedy move is (nearly always) swept before the state itself and a sweep
    /// carries the values from the goals across the whole map. The model's rows are copied
    /// once into that order (with `γ` and the expected entry reward folded in, terminal next
    /// states dropped), so each sweep streams through memory.
    Value,
    /// State order, forwards and backwards on alternate sweeps (symmetric Gauss–Seidel): values
    /// flow both ways across the map in two sweeps, and each sweep streams through the model in
    /// memory order (the default before issue 10's second part).
    Alternating,
    /// Outwards from the goals: states by increasing BFS distance to the nearest goal (4 moves,
    /// holes as walls), then the states no goal can be reached from. Fewest sweeps on a world
    /// whose values flow out of its goals, but each visits the model's rows out of memory order
    /// (about 3× the cost per sweep at 256×256 in our measurements).
    GoalDistance,
    /// State order `0, 1, …, S − 1` (the solver before issue 10; kept as the reference).
    State,
}

/// Options of [`value_iteration_with`] beyond [`ViParams`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ViOptions<'a> {
    /// The Bellman sweep order. Default [`SweepOrder::Auto`].
    pub order: SweepOrder,
    /// Initial values (a warm start, e.g. the previous solve of a nearby reward), one finite
    /// value per state; terminal entries are ignored (held at 0). `None`: start from 0.
    pub init: Option<&'a [f64]>,
    /// How the fixed point is reached. Default [`ViSolver::PolicyIteration`].
    pub solver: ViSolver,
}

/// How [`value_iteration_with`] reaches the fixed point; both end on the same stopping rule (a
/// full Bellman sweep that changes no value by `tol` or more), so both return the same values to
/// `tol`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ViSolver {
    /// After each Bellman sweep whose greedy policy changed, the policy's values are solved for
    /// (`(I − γP_π) v = r̄_π` by BiCGSTAB preconditioned with a Gauss–Seidel sweep outwards from the
    /// goals, to `max(0.1 · tol, 0.5 · residual) · (1 − γ)`, the values to within that), so a
    /// few policy improvements replace the hundreds of sweeps a slippery world needs at
    /// `γ = 0.99`. Plain sweeps for `γ = 1` (the policy's system may be singular) and after a
    /// failed solve. Under [`SweepOrder::Value`] a solve follows a sweep only while the sweeps
    /// contract slowly (by less than a factor 0.9 per sweep over the last two): on a
    /// deterministic windy map the ordered sweeps alone are cheaper.
    #[default]
    PolicyIteration,
    /// Gauss–Seidel Bellman sweeps only.
    Sweeps,
}

/// The outcome of [`value_iteration`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValueIteration {
    /// `V*(s)`, one per state (0 on terminal states).
    pub values: Vec<f64>,
    /// `Q*(s, a)`, row-major `S × 4` (`q[s * 4 + a]`), from the final values.
    pub q: Vec<f64>,
    /// The greedy policy of `q` ([`greedy_policy`]: lowest action index among exact maxima).
    pub policy: Vec<u8>,
    /// Sweeps run (each one backup of every live state, `4` rows each).
    pub iterations: usize,
    /// The largest value change of the last sweep.
    pub residual: f64,
    /// Linear solves of a greedy policy's values ([`ViSolver::PolicyIteration`]; 0 for sweeps).
    pub policy_solves: usize,
    /// BiCGSTAB iterations over all those solves; each costs about one Bellman sweep (two
    /// products with the policy's chain and two Gauss–Seidel sweeps over it, each a quarter of
    /// a Bellman sweep's four rows per state).
    pub linear_iterations: usize,
}

/// Solves `V(s) = max_a Σ_{s'} T[s, a, s'] · (r(s, s') + γ V(s'))` over the sparse model:
/// forward Gauss–Seidel Bellman sweeps outwards from the goals, then in decreasing order of value
/// ([`SweepOrder::Value`]), with a linear solve of the greedy policy's values once the sweeps
/// contract slowly (a slippery world; [`ViSolver::PolicyIteration`]).
///
/// Terminal states are absorbing with reward 0, so `V = 0` there and they are not swept. The
/// iteration stops once a Bellman sweep changes no value by `tol` or more
/// (`max_s |V_new(s) − V_old(s)| < tol`, the stopping rule of the plain state-order sweep it
/// replaces, so the fixed point is the same to `tol`); then `Q(s, a)` is computed once from the
/// final `V`, and the policy is its greedy policy.
///
/// `γ = 1` is accepted only when every non-terminal state's entry reward is `≤ 0`: then
/// wandering never pays and the values stay bounded above; otherwise it is an
/// [`Error::InvalidParameter`] saying so (a positive reward on the ice could be collected
/// forever, and the iteration need not terminate).
///
/// # Errors
/// [`Error::InvalidParameter`] from [`ViParams::check`] or for `γ = 1` as above; a bad per-state
/// reward ([`Error::GridWorld`]); [`Error::NotConverged`] when `max_iter` sweeps end above `tol`.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_rl::{Reward, ViParams, value_iteration};
/// let world = GridWorld::deterministic(GridMap::builtin("4x4").unwrap()).unwrap();
/// let vi = value_iteration(&world, Reward::Schedule, &ViParams::default()).unwrap();
/// // Six moves to the goal: V(start) = γ⁵ · 1.
/// assert!((vi.values[0] - 0.9f64.powi(5)).abs() < 1e-9);
/// assert!(vi.iterations < 5); // sweeps: the deterministic values flow in a few
/// ```
pub fn value_iteration(world: &GridWorld, reward: Reward<'_>, params: &ViParams) -> Result<ValueIteration> {
    value_iteration_with(world, reward, params, &ViOptions::default())
}

/// Builds `A = I − γ P_π` over the live states in the order `live` (`pos[s]` the position of
/// `s`), with `b = r̄_π` (terminal next states pay their entry reward and hold value 0).
fn policy_system(
    world: &GridWorld,
    r: &[f64],
    policy: &[u8],
    (live, pos): (&[u32], &[u32]),
    gamma: f64,
    sys: &mut System,
    b: &mut Vec<f64>,
) {
    let (model, map) = (world.model(), world.map());
    sys.clear();
    b.clear();
    for &s in live {
        let su = s as usize;
        let (next, prob) = model.row(su, usize::from(policy[su]));
        let (mut rb, mut diag) = (0.0, 0.0);
        for (&t, &p) in next.iter().zip(prob) {
            rb += p * r[t as usize];
            if t == s {
                diag += p;
            } else if !map.is_terminal(t as usize) {
                sys.cols.push(pos[t as usize]);
                sys.w.push(gamma * p);
            }
        }
        b.push(rb);
        sys.diag.push(1.0 - gamma * diag);
        sys.offsets.push(sys.cols.len());
    }
    sys.finish();
}

/// The live (non-terminal) states in sweep order.
fn sweep_order(map: &GridMap, order: SweepOrder) -> Vec<u32> {
    let n = map.n_states();
    match order {
        SweepOrder::State | SweepOrder::Alternating | SweepOrder::Auto => {
            (0..n as u32).filter(|&s| !map.is_terminal(s as usize)).collect()
        }
        SweepOrder::GoalDistance | SweepOrder::Value => {
            const UNSEEN: u32 = u32::MAX;
            let mut dist = vec![UNSEEN; n];
            let mut queue: VecDeque<usize> = map.goals().iter().copied().collect();
            for &g in map.goals() {
                dist[g] = 0;
            }
            while let Some(s) = queue.pop_front() {
                for a in Action::ALL {
                    let t = map.neighbor(s, a);
                    if dist[t] == UNSEEN && map.tile(t) != Tile::Hole {
                        dist[t] = dist[s] + 1;
                        queue.push_back(t);
                    }
                }
            }
            let mut out: Vec<u32> = (0..n as u32).filter(|&s| !map.is_terminal(s as usize)).collect();
            out.sort_by_key(|&s| dist[s as usize]);
            out
        }
    }
}

/// As [`value_iteration`], with a sweep order and an optional warm start ([`ViOptions`]).
///
/// # Errors
/// As [`value_iteration`]; a bad `init` vector ([`Error::GridWorld`]).
///
/// # Examples
/// ```
/// use eirl_gridworld::{Dynamics, GridMap, GridWorld, WorldParams};
/// use eirl_rl::{Reward, SweepOrder, ViOptions, ViParams, value_iteration_with};
/// let params = WorldParams { dynamics: Dynamics::slippery(0.8, 0.1), ..Default::default() };
/// let world = GridWorld::new(GridMap::builtin("8x8").unwrap(), params).unwrap();
/// let p = ViParams::default();
/// let old = value_iteration_with(&world, Reward::Schedule, &p, &ViOptions { order: SweepOrder::State, ..Default::default() }).unwrap();
/// let warm = ViOptions { init: Some(&old.values), ..Default::default() };
/// let new = value_iteration_with(&world, Reward::Schedule, &p, &warm).unwrap();
/// assert!(new.iterations < old.iterations);
/// assert!((new.values[0] - old.values[0]).abs() < 1e-8);
/// ```
pub fn value_iteration_with(
    world: &GridWorld,
    reward: Reward<'_>,
    params: &ViParams,
    options: &ViOptions<'_>,
) -> Result<ValueIteration> {
    params.check()?;
    let r = reward.entry_rewards(world)?;
    let (model, map) = (world.model(), world.map());
    let n = world.n_states();
    let gamma = params.gamma;
    if gamma >= 1.0
        && let Some(s) = (0..n).find(|&s| !map.is_terminal(s) && r[s] > 0.0)
    {
        return Err(Error::InvalidParameter {
            name: "gamma",
            value: format!("{gamma} (state {s} pays {} on entry)", r[s]),
            why: "gamma = 1 is only allowed when no state on the ice pays a positive entry reward: \
                  otherwise a policy can collect it forever and value iteration need not terminate; \
                  use gamma < 1",
        });
    }
    let mut v = vec![0.0; n];
    if let Some(init) = options.init {
        world.check_state_vector("init", init)?;
        for s in (0..n).filter(|&s| !map.is_terminal(s)) {
            v[s] = init[s];
        }
    }
    let order = match options.order {
        SweepOrder::Auto if world.dynamics().slippery => SweepOrder::Alternating,
        SweepOrder::Auto => SweepOrder::Value,
        order => order,
    };
    if order == SweepOrder::Value {
        return value_ordered(world, &r, v, options.init.is_some(), params, options.solver);
    }
    let live = sweep_order(map, order);
    let backup = |v: &[f64], s: usize, a: usize| {
        let (next, prob) = model.row(s, a);
        next.iter().zip(prob).map(|(&t, &p)| p * (r[t as usize] + gamma * v[t as usize])).sum::<f64>()
    };
    let mut iterations = 0;
    let (mut policy_solves, mut linear_iterations) = (0, 0);
    let mut residual = f64::INFINITY;
    let mut greedy = vec![u8::MAX; n];
    let policy_iteration = options.solver == ViSolver::PolicyIteration && gamma < 1.0;
    let mut pos = Vec::new();
    let flow = if policy_iteration { sweep_order(map, SweepOrder::GoalDistance) } else { Vec::new() };
    if policy_iteration {
        pos = vec![u32::MAX; n];
        for (i, &s) in flow.iter().enumerate() {
            pos[s as usize] = i as u32;
        }
    }
    let (mut sys, mut b, mut x) = (System::default(), Vec::new(), Vec::new());
    // The policy's values to `0.1 tol`: ‖(I − γP)⁻¹‖∞ ≤ 1 / (1 − γ).
    let solve_tol = 0.1 * params.tol * (1.0 - gamma);
    let mut failures = 0;
    while iterations < params.max_iter {
        limits::check_interrupt()?;
        iterations += 1;
        residual = 0.0;
        let mut changed = false;
        let mut update = |s: usize| {
            let (mut best, mut arg) = (f64::NEG_INFINITY, 0u8);
            for a in 0..4 {
                let x = backup(&v, s, a);
                if x > best {
                    (best, arg) = (x, a as u8);
                }
            }
            residual = f64::max(residual, (best - v[s]).abs());
            v[s] = best;
            changed |= greedy[s] != arg;
            greedy[s] = arg;
        };
        if order == SweepOrder::Alternating && iterations % 2 == 0 {
            live.iter().rev().for_each(|&s| update(s as usize));
        } else {
            live.iter().for_each(|&s| update(s as usize));
        }
        if residual < params.tol || residual.is_nan() {
            break;
        }
        if policy_iteration && changed && failures < 3 {
            // Policy iteration: solve for the greedy policy's values (the same fixed point is
            // then reached in a few Bellman sweeps); a failed solve is discarded.
            policy_system(world, &r, &greedy, (&flow, &pos), gamma, &mut sys, &mut b);
            x.clear();
            x.extend(flow.iter().map(|&s| v[s as usize]));
            policy_solves += 1;
            match sys.solve(&b, &mut x, solve_tol.max(0.5 * residual * (1.0 - gamma)), 2_000)? {
                Some(solve) => {
                    linear_iterations += solve.iterations;
                    for (&s, &xi) in flow.iter().zip(&x) {
                        v[s as usize] = xi;
                    }
                }
                None => failures += 1,
            }
        }
    }
    if residual.is_nan() || residual >= params.tol {
        return Err(Error::NotConverged { iterations, residual, tol: params.tol });
    }
    let mut q = vec![0.0; n * 4];
    for &s in &live {
        let s = s as usize;
        for a in 0..4 {
            q[s * 4 + a] = backup(&v, s, a);
        }
    }
    let policy = greedy_policy(&q);
    Ok(ValueIteration { values: v, q, policy, iterations, residual, policy_solves, linear_iterations })
}

/// The live states' Bellman rows copied in one order ([`SweepOrder::Value`]): row `4 i + a` is
/// action `a` of the state at position `i`, with its live next states as positions, `γ · p` per
/// entry and the row's expected entry reward `c = Σ_{s'} p · r[s']` (terminal next states hold
/// value 0, so only their reward enters).
struct Ordered {
    /// Position → state.
    states: Vec<u32>,
    offsets: Vec<u32>,
    cols: Vec<u32>,
    w: Vec<f64>,
    c: Vec<f64>,
}

impl Ordered {
    fn new(world: &GridWorld, r: &[f64], gamma: f64, states: Vec<u32>, pos: &mut [u32]) -> Self {
        let (model, map) = (world.model(), world.map());
        for (i, &s) in states.iter().enumerate() {
            pos[s as usize] = i as u32;
        }
        let rows = states.len() * 4;
        let (mut offsets, mut c) = (Vec::with_capacity(rows + 1), Vec::with_capacity(rows));
        let (mut cols, mut w) = (Vec::with_capacity(model.nnz()), Vec::with_capacity(model.nnz()));
        offsets.push(0u32);
        for &s in &states {
            for a in 0..4 {
                let (next, prob) = model.row(s as usize, a);
                let mut ci = 0.0;
                for (&t, &p) in next.iter().zip(prob) {
                    ci += p * r[t as usize];
                    if !map.is_terminal(t as usize) {
                        cols.push(pos[t as usize]);
                        w.push(gamma * p);
                    }
                }
                c.push(ci);
                offsets.push(cols.len() as u32);
            }
        }
        Self { states, offsets, cols, w, c }
    }

    /// Frees the rows (the states stay).
    fn release(&mut self) {
        (self.offsets, self.cols, self.w, self.c) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    }

    /// `Q(i, a)` from the values `x` (by position).
    #[inline]
    fn q(&self, x: &[f64], row: usize) -> f64 {
        let (lo, hi) = (self.offsets[row] as usize, self.offsets[row + 1] as usize);
        let mut acc = self.c[row];
        for (&j, &w) in self.cols[lo..hi].iter().zip(&self.w[lo..hi]) {
            acc += w * x[j as usize];
        }
        acc
    }

    /// One forward Gauss–Seidel Bellman sweep; the largest change and whether a greedy action
    /// changed.
    fn sweep(&self, x: &mut [f64], greedy: &mut [u8]) -> (f64, bool) {
        let (mut residual, mut changed) = (0.0f64, false);
        for i in 0..x.len() {
            let (mut best, mut arg) = (f64::NEG_INFINITY, 0u8);
            for a in 0..4 {
                let q = self.q(x, 4 * i + a);
                if q > best {
                    (best, arg) = (q, a as u8);
                }
            }
            residual = residual.max((best - x[i]).abs());
            x[i] = best;
            changed |= greedy[i] != arg;
            greedy[i] = arg;
        }
        (residual, changed)
    }

    /// `A = I − γ P_π`, `b = r̄_π` of the greedy policy, rows in this order.
    fn policy_system(&self, greedy: &[u8], sys: &mut System, b: &mut Vec<f64>) {
        sys.clear();
        b.clear();
        for (i, &g) in greedy.iter().enumerate() {
            let row = 4 * i + usize::from(g);
            let (lo, hi) = (self.offsets[row] as usize, self.offsets[row + 1] as usize);
            let mut diag = 1.0;
            for (&j, &w) in self.cols[lo..hi].iter().zip(&self.w[lo..hi]) {
                if j as usize == i {
                    diag -= w;
                } else {
                    sys.cols.push(j);
                    sys.w.push(w);
                }
            }
            b.push(self.c[row]);
            sys.diag.push(diag);
            sys.offsets.push(sys.cols.len());
        }
        sys.finish();
    }
}

/// Sorts `items` by decreasing `value` (ties in their present order, exactly: by index).
fn by_value(items: &mut [u32], value: impl Fn(u32) -> f64) {
    let mut keyed: Vec<(f64, u32, u32)> =
        items.iter().enumerate().map(|(k, &i)| (value(i), k as u32, i)).collect();
    keyed.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    for (slot, &(_, _, i)) in items.iter_mut().zip(&keyed) {
        *slot = i;
    }
}

/// A policy solve is worth its cost once the sweeps contract slower than this per sweep
/// (the geometric mean of the last two ratios of successive residuals): a slippery world's
/// sweeps contract at about 0.94 at γ = 0.99, a deterministic windy world's at 0.6–0.9, where
/// the greedy policy still changes after each solve and the sweeps alone are cheaper (our
/// measurements, ARCHITECTURE.md).
const SLOW_RATE: f64 = 0.9;
/// How many successive residual ratios [`SLOW_RATE`] is compared with (their geometric mean).
const RATES: usize = 2;

/// [`SweepOrder::Value`]: forward Gauss–Seidel sweeps over the [`Ordered`] rows, first by goal
/// distance, re-sorted by value after the first sweep; a policy solve when the sweeps are slow
/// ([`SLOW_RATE`]) and [`ViSolver::PolicyIteration`] is asked for.
fn value_ordered(
    world: &GridWorld,
    r: &[f64],
    mut v: Vec<f64>,
    warm: bool,
    params: &ViParams,
    solver: ViSolver,
) -> Result<ValueIteration> {
    let (model, map) = (world.model(), world.map());
    let gamma = params.gamma;
    let mut pos = vec![u32::MAX; world.n_states()];
    let mut states = sweep_order(map, SweepOrder::GoalDistance);
    if warm {
        // A warm start already knows the values: sweep in their order from the start.
        by_value(&mut states, |s| v[s as usize]);
    }
    let mut ord = Ordered::new(world, r, gamma, states, &mut pos);
    let mut x: Vec<f64> = ord.states.iter().map(|&s| v[s as usize]).collect();
    let mut greedy = vec![u8::MAX; x.len()];
    let policy_iteration = solver == ViSolver::PolicyIteration && gamma < 1.0;
    let (mut iterations, mut policy_solves, mut linear_iterations, mut failures) = (0, 0, 0, 0);
    let (mut residual, mut previous) = (f64::INFINITY, f64::INFINITY);
    let (mut rates, mut unsolved) = ([0.0f64; RATES], true);
    let (mut sys, mut b) = (System::default(), Vec::new());
    // The policy's values to `0.1 tol`: ‖(I − γP)⁻¹‖∞ ≤ 1 / (1 − γ).
    let solve_tol = 0.1 * params.tol * (1.0 - gamma);
    while iterations < params.max_iter {
        limits::check_interrupt()?;
        iterations += 1;
        let changed;
        (residual, changed) = ord.sweep(&mut x, &mut greedy);
        unsolved |= changed;
        if residual < params.tol || residual.is_nan() {
            break;
        }
        rates.rotate_left(1);
        rates[RATES - 1] = residual / previous;
        previous = residual;
        let mean_rate = rates.iter().product::<f64>().powf(1.0 / RATES as f64);
        if iterations == 1 && !warm {
            // Re-sort by value: the likeliest next state of a greedy move comes first.
            let mut idx: Vec<u32> = (0..x.len() as u32).collect();
            by_value(&mut idx, |i| x[i as usize]);
            let states = idx.iter().map(|&i| ord.states[i as usize]).collect();
            x = idx.iter().map(|&i| x[i as usize]).collect();
            greedy = idx.iter().map(|&i| greedy[i as usize]).collect();
            // Free the old copy first: one copy of the rows at a time.
            ord.release();
            ord = Ordered::new(world, r, gamma, states, &mut pos);
        } else if policy_iteration && unsolved && mean_rate > SLOW_RATE && failures < 3 {
            // The greedy policy changed since the last solve (or was never solved).
            (rates, unsolved) = ([0.0; RATES], false);
            ord.policy_system(&greedy, &mut sys, &mut b);
            let mut y = x.clone();
            policy_solves += 1;
            match sys.solve(&b, &mut y, solve_tol.max(0.5 * residual * (1.0 - gamma)), 2_000)? {
                Some(solve) => {
                    linear_iterations += solve.iterations;
                    x = y;
                }
                None => failures += 1,
            }
        }
    }
    if residual.is_nan() || residual >= params.tol {
        return Err(Error::NotConverged { iterations, residual, tol: params.tol });
    }
    for (&s, &xi) in ord.states.iter().zip(&x) {
        v[s as usize] = xi;
    }
    let mut q = vec![0.0; v.len() * 4];
    for &s in &ord.states {
        let s = s as usize;
        for a in 0..4 {
            let (next, prob) = model.row(s, a);
            q[s * 4 + a] = next
                .iter()
                .zip(prob)
                .map(|(&t, &p)| p * (r[t as usize] + gamma * v[t as usize]))
                .sum::<f64>();
        }
    }
    let policy = greedy_policy(&q);
    Ok(ValueIteration { values: v, q, policy, iterations, residual, policy_solves, linear_iterations })
}
