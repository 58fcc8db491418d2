//! Value iteration over the exact sparse model.

use crate::error::{Error, Result, ensure};
use crate::policy::greedy_policy;
use crate::reward::Reward;
use crate::sparse::{Operator, System, bicgstab};
use eirl_gridworld::{Action, FactoredModel, GridMap, GridWorld, Tile, limits};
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
    /// [`SweepOrder::Value`] (the default), except on a slippery map of at most 4,096 states on
    /// the ice, where [`SweepOrder::Alternating`] with the policy solves is faster. On slippery
    /// maps the value order runs without policy solves (plain sweeps and its worklist: faster
    /// there, ARCHITECTURE.md); its copy of the model's stages adds about 200 MiB to a
    /// 1024×1024 slippery + wind world's 633 MiB, which peaks under 1 GiB.
    #[default]
    Auto,
    /// Outwards from the goals, then by decreasing value (issue 10): the first sweep visits the
    /// states by BFS distance to the nearest goal (4 moves, holes as walls); the states are then
    /// re-sorted by their values, highest first, after the passes 1, 4 and 16, so that the
    /// likeliest next state of a greedy move is (nearly always) swept before the state itself and
    /// a sweep carries the values from the goals across the whole map. The sweeps run through the
    /// model's two stages ([`eirl_gridworld::FactoredModel`]: the move, then the wind's push),
    /// copied into that order, with each action's self-loop solved exactly in its backup. A full
    /// sweep goes block by block (4,096 states of near-equal value) and sweeps each block up to
    /// four times while it is in cache, which solves the wind's coupling within the band before
    /// the sweep moves on; after the sweeps have brought the largest change down to `10⁵ · tol`,
    /// only the states whose inputs moved are revisited, and a full sweep decides the stop (see
    /// [`value_iteration`]).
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
    /// failed solve. Under [`SweepOrder::Value`] solves run on slippery worlds only, and only
    /// while the passes contract slowly (by less than a factor 0.9 per pass over the last two),
    /// matrix-free through the model's two stages: on a deterministic windy map the ordered
    /// passes alone are cheaper (one BiCGSTAB iteration costs about four passes). With
    /// [`SweepOrder::Auto`] the value order runs without solves on slippery maps too.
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
    /// Sweeps run (each one backup of every live state, `4` rows each; under
    /// [`SweepOrder::Value`], passes, which after the first visit only the states whose inputs
    /// moved: see [`ValueIteration::backups`]).
    pub iterations: usize,
    /// The largest value change of the last sweep.
    pub residual: f64,
    /// Linear solves of a greedy policy's values ([`ViSolver::PolicyIteration`]; 0 for sweeps).
    pub policy_solves: usize,
    /// BiCGSTAB iterations over all those solves; each costs about one Bellman sweep (two
    /// products with the policy's chain and two Gauss–Seidel sweeps over it, each a quarter of
    /// a Bellman sweep's four rows per state).
    pub linear_iterations: usize,
    /// State backups over all sweeps: `iterations × live states` for full sweeps. Under
    /// [`SweepOrder::Value`] a full sweep repeats its blocks (up to 4 backups per state) and the
    /// passes after it revisit only the states whose inputs moved. Divided by the live states,
    /// the sweeps' work in full sweeps.
    pub backups: usize,
}

/// Solves `V(s) = max_a Σ_{s'} T[s, a, s'] · (r(s, s') + γ V(s'))` over the sparse model:
/// forward Gauss–Seidel Bellman sweeps outwards from the goals, then in decreasing order of value
/// ([`SweepOrder::Value`]); on a small slippery map, alternating sweeps with linear solves of the
/// greedy policy's values ([`SweepOrder::Auto`], [`ViSolver::PolicyIteration`]).
///
/// Terminal states are absorbing with reward 0, so `V = 0` there and they are not swept. The
/// iteration stops once a full sweep changes no value by `tol` or more
/// (`max_s |V_new(s) − V_old(s)| < tol`, the stopping rule of the plain state-order sweep it
/// replaces; the value order's sweep solves each action's self-loop exactly, a contraction with
/// the same fixed point, so the values are the same to `tol · γ / (1 − γ)`); then `Q(s, a)` is
/// computed once from the final `V` and the flat model, and the policy is its greedy policy.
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
    let slippery = world.dynamics().slippery;
    let (order, solver) = match options.order {
        // A slippery map within one block: the value order's sweeps are one block's repeats,
        // and the policy solves of the alternating sweeps converge faster (64×64: 12 ms against
        // 21–28 ms; 80×80 and up the value order is faster; ARCHITECTURE.md).
        SweepOrder::Auto if slippery && (0..n).filter(|&s| !map.is_terminal(s)).count() <= BLOCK => {
            (SweepOrder::Alternating, options.solver)
        }
        // Larger slippery maps: the value order's blocked sweeps and worklist, without policy
        // solves, which cost more than they save there (256×256: 95–107 ms against 200 ms with
        // solves and 314 ms for the alternating sweeps with solves).
        SweepOrder::Auto if slippery => (SweepOrder::Value, ViSolver::Sweeps),
        SweepOrder::Auto => (SweepOrder::Value, options.solver),
        order => (order, options.solver),
    };
    if order == SweepOrder::Value {
        return value_ordered(world, &r, v, options.init.is_some(), params, solver);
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
    let policy_iteration = solver == ViSolver::PolicyIteration && gamma < 1.0;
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
    let backups = iterations * live.len();
    Ok(ValueIteration {
        values: v,
        q,
        policy,
        iterations,
        residual,
        policy_solves,
        linear_iterations,
        backups,
    })
}

/// The model's two stages ([`FactoredModel`]) copied in a sweep order, for
/// [`SweepOrder::Value`], with `γ` folded into the wind stage.
///
/// With `Y(u) = Σ_t W[u, t] (r(t) + γ V(t))` held per cell (`V = 0` on terminal states, so a hole
/// or a goal holds `Y = r`), `Q(s, a) = Σ_u M[s, a, u] Y(u)` reads at most 3 cells, and a change
/// `Δ` of `V(s)` adds `γ W[u, s] Δ` to the few cells `u` whose push can end in `s` (at most 5): at
/// most 17 entries per state on a slippery windy map, where the flat model holds up to 44, and 9
/// against 20 without slip. Each action's self-loop `g = γ T[s, a, s]` is solved exactly in the
/// backup, `Q' = (Q − g V(s)) / (1 − g)`: the same fixed point (`V = max_a Q'` there), and the
/// wind's push back to `s` no longer lags a sweep behind. Positions `0..live` are the live states
/// in the sweep order (their rows streamed in turn), then the terminal cells.
struct Stages {
    /// Position → cell, the live states first.
    cells: Vec<u32>,
    live: usize,
    /// Row `4 i + a`: the move stage of position `i`'s action `a`, columns as positions.
    m_off: Vec<u32>,
    m_col: Vec<u32>,
    /// Each entry's probability as an index into `m_table` (the move stage's few distinct
    /// probabilities: a slip rule gives a handful), 2 bytes per entry instead of 8.
    m_p: Vec<u16>,
    m_table: Vec<f64>,
    /// Row `i` (live), `wt_stride` entries from `i · wt_stride`: the live positions `j` whose
    /// push can end in `i`, with `γ W[j, i]`; a row with fewer is padded with `(i, 0)`, so that
    /// every row has the same length (at most 5 on a windy grid) and its loop a fixed count.
    wt_stride: usize,
    wt_from: Vec<u32>,
    wt_w: Vec<u16>,
    /// The distinct weights `γ W[j, i]` that `wt_w` indexes (0 first, for the padding).
    wt_table: Vec<f64>,
    /// Row `j` (live): the live positions whose move stage reads `Y(j)`, each once. Only the
    /// worklist reads them, so they are built when it starts ([`Stages::with_readers`]; empty
    /// before, and a re-sort before then has none to copy).
    rd_off: Vec<u32>,
    readers: Vec<u32>,
    /// `Σ_t W[u, t] r(t)` by position: `Y` at `V = 0`.
    base: Vec<f64>,
    /// Row `4 i + a`: `k = 1 / (1 − g)` for the action's self-loop `g = γ T[s, a, s]` (1 when `g`
    /// is 0 or 1), so that `Q' = k Q − (k − 1) V(s)`.
    solved: Vec<u16>,
    /// The distinct factors `k` that `solved` indexes (1 first).
    k_table: Vec<f64>,
    /// Whether every move row is one cell with probability 1 (no slip): then `m_off` and `m_p`
    /// are not read.
    unit: bool,
}

/// Distinct `f64` values held once, with 2-byte codes for them: the stages' weights take a
/// handful of values (a slip rule's probabilities, the wind's, the self-loop factors), so an
/// entry keeps its code instead of 8 bytes, and a lookup in the table gives the same bits.
#[derive(Default)]
struct Codebook {
    values: Vec<f64>,
    codes: std::collections::HashMap<u64, u16>,
}

impl Codebook {
    /// A codebook whose code 0 is `first` (the fill of an array of codes).
    fn starting_with(first: f64) -> Self {
        let mut book = Self::default();
        book.values.push(first);
        book.codes.insert(first.to_bits(), 0);
        book
    }

    /// The code of `v`, added if new; more than 65,536 distinct values is an error.
    fn code(&mut self, v: f64) -> Result<u16> {
        // The first few values by a scan (a grid world has a handful), the rest by the map.
        if let Some(c) = self.values.iter().take(16).position(|&u| u.to_bits() == v.to_bits()) {
            return Ok(c as u16);
        }
        if let Some(&c) = self.codes.get(&v.to_bits()) {
            return Ok(c);
        }
        let c = u16::try_from(self.values.len()).map_err(|_| Error::InvalidParameter {
            name: "dynamics",
            value: "more than 65,536 distinct transition weights".to_string(),
            why: "the value order holds at most 65,536 distinct move, wind and self-loop weights; use \
                  the alternating order (SweepOrder::Alternating; order=\"alternating\" from Python)",
        })?;
        self.values.push(v);
        self.codes.insert(v.to_bits(), c);
        Ok(c)
    }
}

/// What [`Stages::new`] and [`Stages::permuted`] call their allocations.
const STAGES: &str = "value iteration's copy of the model's stages";

impl Stages {
    /// The stages with the live states in `order` (every live state once). The model is read in
    /// cell order (its rows stream, and a cell's neighbours are near it) and each row written to
    /// its position.
    fn new(world: &GridWorld, f: &FactoredModel, r: &[f64], gamma: f64, order: &[u32]) -> Result<Self> {
        let map = world.map();
        let n = world.n_states();
        let live = order.len();
        let mut pos = limits::try_filled(STAGES, n, u32::MAX)?;
        let mut cells = limits::try_vec::<u32>(STAGES, n)?;
        cells.extend_from_slice(order);
        cells.extend((0..n as u32).filter(|&u| map.is_terminal(u as usize)));
        for (i, &u) in cells.iter().enumerate() {
            pos[u as usize] = i as u32;
        }
        let is_live = |s: usize| (pos[s] as usize) < live;
        // Row lengths by position, then offsets.
        let mut m_off = limits::try_filled(STAGES, 4 * live + 1, 0u32)?;
        for s in (0..n).filter(|&s| is_live(s)) {
            let i = pos[s] as usize;
            for a in 0..4 {
                m_off[4 * i + a + 1] = f.moves(s, a).0.len() as u32;
            }
        }
        for row in 0..4 * live {
            m_off[row + 1] += m_off[row];
        }
        let move_nnz = m_off[4 * live] as usize;
        let mut m_col = limits::try_filled(STAGES, move_nnz, 0u32)?;
        let mut m_p = limits::try_filled(STAGES, move_nnz, 0u16)?;
        let mut m_book = Codebook::default();
        // Code 0 is `k = 1` (no self-loop), the fill.
        let mut k_book = Codebook::starting_with(1.0);
        let mut solved = limits::try_filled(STAGES, 4 * live, 0u16)?;
        for s in (0..n).filter(|&s| is_live(s)) {
            let i = pos[s] as usize;
            for a in 0..4 {
                let (next, prob) = f.moves(s, a);
                let lo = m_off[4 * i + a] as usize;
                let mut stay = 0.0;
                for (k, (&u, &pu)) in next.iter().zip(prob).enumerate() {
                    (m_col[lo + k], m_p[lo + k]) = (pos[u as usize], m_book.code(pu)?);
                    let (to, pw) = f.wind(u as usize);
                    stay += to
                        .iter()
                        .zip(pw)
                        .map(|(&t, &p)| if t as usize == s { pu * p } else { 0.0 })
                        .sum::<f64>();
                }
                let g = gamma * stay;
                if g > 0.0 && g < 1.0 {
                    solved[4 * i + a] = k_book.code(1.0 / (1.0 - g))?;
                }
            }
        }
        let mut base = limits::try_filled(STAGES, n, 0.0f64)?;
        let mut counts = limits::try_filled(STAGES, live, 0u32)?;
        for u in 0..n {
            let (next, prob) = f.wind(u);
            base[pos[u] as usize] = next.iter().zip(prob).map(|(&t, &p)| p * r[t as usize]).sum();
            if is_live(u) {
                for &t in next {
                    if is_live(t as usize) {
                        counts[pos[t as usize] as usize] += 1;
                    }
                }
            }
        }
        let wt_stride = counts.iter().copied().max().unwrap_or(0).max(1) as usize;
        let mut wt_from = limits::try_vec::<u32>(STAGES, live * wt_stride)?;
        wt_from.extend((0..live as u32).flat_map(|i| std::iter::repeat_n(i, wt_stride)));
        // Code 0 is the padding's weight 0.
        let mut wt_book = Codebook::starting_with(0.0);
        let mut wt_w = limits::try_filled(STAGES, live * wt_stride, 0u16)?;
        counts.fill(0);
        let mut fill = counts;
        // The entries of a row come in cell order; their order changes no sum (each is added to
        // its own `Y`).
        for u in (0..n).filter(|&u| is_live(u)) {
            let j = pos[u];
            let (next, prob) = f.wind(u);
            for (&t, &p) in next.iter().zip(prob) {
                if is_live(t as usize) {
                    let i = pos[t as usize] as usize;
                    let k = i * wt_stride + fill[i] as usize;
                    (wt_from[k], wt_w[k]) = (j, wt_book.code(gamma * p)?);
                    fill[i] += 1;
                }
            }
        }
        let mut m_table = m_book.values;
        let unit = m_col.len() == 4 * live && m_table.iter().all(|&p| p == 1.0);
        if unit {
            // One cell per row: the offsets are the row numbers and the probabilities 1.
            (m_off, m_p, m_table) = (Vec::new(), Vec::new(), vec![1.0]);
        }
        let (wt_table, k_table) = (wt_book.values, k_book.values);
        let (rd_off, readers) = (Vec::new(), Vec::new());
        Ok(Self {
            cells,
            live,
            m_off,
            m_col,
            m_p,
            m_table,
            wt_stride,
            wt_from,
            wt_w,
            wt_table,
            rd_off,
            readers,
            base,
            solved,
            k_table,
            unit,
        })
    }

    /// The same stages with the live states re-ordered: new position `k` is old position
    /// `idx[k]` (a permutation of `0..live`; the terminal cells keep their positions). Rows are
    /// copied and their columns renumbered; nothing is recomputed. Each old array is freed once
    /// its copy is made, so the peak is the stages plus their largest array, not two copies.
    fn permuted(mut self, idx: &[u32]) -> Result<Self> {
        use std::mem::take;
        let (live, n) = (self.live, self.cells.len());
        let mut inv = limits::try_vec::<u32>(STAGES, n)?;
        inv.resize(n, 0);
        for (k, &old) in idx.iter().enumerate() {
            inv[old as usize] = k as u32;
        }
        for (j, slot) in inv.iter_mut().enumerate().skip(live) {
            *slot = j as u32;
        }
        // Gathers `per` consecutive entries per position, live positions in the new order, the
        // rest (terminal cells) in place, renumbered by `f`; the old array is dropped here.
        fn gather<T: Copy>(old: Vec<T>, idx: &[u32], per: usize, f: impl Fn(T) -> T) -> Result<Vec<T>> {
            let mut new = limits::try_vec::<T>(STAGES, old.len())?;
            for &o in idx {
                let o = per * o as usize;
                new.extend(old[o..o + per].iter().map(|&e| f(e)));
            }
            new.extend_from_slice(&old[per * idx.len()..]);
            Ok(new)
        }
        self.cells = gather(take(&mut self.cells), idx, 1, |c| c)?;
        self.base = gather(take(&mut self.base), idx, 1, |b| b)?;
        self.solved = gather(take(&mut self.solved), idx, 4, |k| k)?;
        if self.unit {
            self.m_col = gather(take(&mut self.m_col), idx, 4, |j| inv[j as usize])?;
        } else {
            let (m_off, m_col) = permute_rows(idx, &inv, 4, &self.m_off, &take(&mut self.m_col))?;
            let mut m_p = limits::try_vec::<u16>(STAGES, self.m_p.len())?;
            for &o in idx {
                let (lo, hi) =
                    (self.m_off[4 * o as usize] as usize, self.m_off[4 * (o as usize + 1)] as usize);
                m_p.extend_from_slice(&self.m_p[lo..hi]);
            }
            (self.m_off, self.m_col, self.m_p) = (m_off, m_col, m_p);
        }
        let stride = self.wt_stride;
        self.wt_from = gather(take(&mut self.wt_from), idx, stride, |j| inv[j as usize])?;
        self.wt_w = gather(take(&mut self.wt_w), idx, stride, |w| w)?;
        if !self.rd_off.is_empty() {
            (self.rd_off, self.readers) = permute_rows(idx, &inv, 1, &self.rd_off, &take(&mut self.readers))?;
        }
        Ok(self)
    }

    /// Builds the move stage's readers (for the worklist) if they are not built yet.
    fn with_readers(&mut self) -> Result<()> {
        if self.rd_off.is_empty() {
            let m_off = (!self.unit).then_some(&self.m_off[..]);
            (self.rd_off, self.readers) = readers_of(self.live, m_off, &self.m_col)?;
        }
        Ok(())
    }

    /// `Y = base + γ W V` exactly, from the live values `x` by position (the sweeps then keep
    /// it current by increments).
    fn y(&self, x: &[f64], y: &mut Vec<f64>) {
        y.clear();
        y.extend_from_slice(&self.base);
        for (i, &xi) in x.iter().enumerate() {
            if xi != 0.0 {
                self.push_into(i, xi, y);
            }
        }
    }

    /// `Σ_k M[i, a, k] z[k]`: row `4 i + a` of the move stage against `z` (by position).
    #[inline(always)]
    fn moved(&self, row: usize, z: &[f64]) -> f64 {
        if self.unit {
            return z[self.m_col[row] as usize];
        }
        let (cols, codes) = self.move_row(row);
        cols.iter().zip(codes).map(|(&j, &c)| self.m_table[usize::from(c)] * z[j as usize]).sum()
    }

    /// Row `4 i + a` of the move stage: its columns (positions) and probabilities (as indices
    /// into `m_table`).
    #[inline(always)]
    fn move_row(&self, row: usize) -> (&[u32], &[u16]) {
        if self.unit {
            return (&self.m_col[row..=row], &[0]);
        }
        let (lo, hi) = (self.m_off[row] as usize, self.m_off[row + 1] as usize);
        (&self.m_col[lo..hi], &self.m_p[lo..hi])
    }

    /// Adds `z_i · γ W[j, i]` to `t[j]` for every `j` whose push can end in position `i`.
    #[inline(always)]
    fn push_into(&self, i: usize, zi: f64, t: &mut [f64]) {
        let (lo, hi) = (i * self.wt_stride, (i + 1) * self.wt_stride);
        for (&j, &w) in self.wt_from[lo..hi].iter().zip(&self.wt_w[lo..hi]) {
            t[j as usize] += self.wt_table[usize::from(w)] * zi;
        }
    }

    /// The backup of position `i` from `Y`: its value becomes the best action's `Q'` (its
    /// self-loop solved; the first of equal values) and its greedy action that action (`changed`
    /// set when it is another). Returns the change of the value.
    #[inline(always)]
    fn update(&self, i: usize, x: &mut [f64], y: &[f64], greedy: &mut [u8], changed: &mut bool) -> f64 {
        let (mut best, mut arg) = (f64::NEG_INFINITY, 0u8);
        for a in 0..4 {
            let row = 4 * i + a;
            let k = self.k_table[usize::from(self.solved[row])];
            let q = k * self.moved(row, y) - (k - 1.0) * x[i];
            if q > best {
                (best, arg) = (q, a as u8);
            }
        }
        let delta = best - x[i];
        x[i] = best;
        *changed |= greedy[i] != arg;
        greedy[i] = arg;
        delta
    }

    /// A forward Gauss–Seidel sweep over every live position, without a worklist, block by
    /// block: each run of [`BLOCK`] positions is swept again, while its data is in cache, until
    /// its largest change is at most [`BLOCK_SHARE`] of its first sweep's or below `tol` (at
    /// most [`BLOCK_SWEEPS`] times). In value order a block is a band of near-equal values,
    /// whose states the wind couples both ways; the repeats solve that coupling before the sweep
    /// moves on, so stale reads are left at the blocks' edges only. A block whose first sweep
    /// moves no value by `tol` is not repeated, so a sweep whose result is below `tol` is a plain
    /// Gauss–Seidel sweep (the stopping rule's bound holds). Returns the largest change of the
    /// blocks' first sweeps, whether a greedy action changed and the number of state updates.
    fn sweep(&self, x: &mut [f64], y: &mut [f64], greedy: &mut [u8], tol: f64) -> (f64, bool, usize) {
        let (mut residual, mut changed, mut count) = (0.0f64, false, 0usize);
        for lo in (0..self.live).step_by(BLOCK) {
            let hi = (lo + BLOCK).min(self.live);
            let mut first = None;
            for _ in 0..BLOCK_SWEEPS {
                let mut largest = 0.0f64;
                for i in lo..hi {
                    let delta = self.update(i, x, y, greedy, &mut changed);
                    largest = largest.max(delta.abs());
                    if delta != 0.0 {
                        self.push_into(i, delta, y);
                    }
                }
                count += hi - lo;
                let first = *first.get_or_insert(largest);
                // `!(a > b)`, not `a <= b`: a NaN ends the block's repeats.
                if !(largest > BLOCK_SHARE * first && largest >= tol) {
                    break;
                }
            }
            residual = residual.max(first.unwrap_or(0.0));
        }
        (residual, changed, count)
    }

    /// A forward Gauss–Seidel pass over the positions marked in `active` (a bitmap, cleared as
    /// they are visited), in order. An update that has moved some `Y(j)` by `theta` or more in
    /// all since `Y(j)`'s readers were last marked (`pending[j]` accumulates it) marks them
    /// again: a reader after the current position is visited in this pass, one before it in the
    /// next. Returns the largest change, whether a greedy action changed and the number of
    /// states updated.
    fn pass(
        &self,
        x: &mut [f64],
        y: &mut [f64],
        greedy: &mut [u8],
        active: &mut [u64],
        pending: &mut [f64],
        theta: f64,
    ) -> (f64, bool, usize) {
        let (mut residual, mut changed, mut count) = (0.0f64, false, 0usize);
        // `floor`: the bits of the current word at or below the last position visited, which
        // wait for the next pass.
        let (mut word, mut floor) = (0, 0u64);
        while word < active.len() {
            let bits = active[word] & !floor;
            if bits == 0 {
                (word, floor) = (word + 1, 0);
                continue;
            }
            let bit = bits.trailing_zeros();
            let i = word * 64 + bit as usize;
            active[word] &= !(1u64 << bit);
            floor = if bit == 63 { u64::MAX } else { (1u64 << (bit + 1)) - 1 };
            count += 1;
            let delta = self.update(i, x, y, greedy, &mut changed);
            residual = residual.max(delta.abs());
            if delta == 0.0 {
                continue;
            }
            let (lo, hi) = (i * self.wt_stride, (i + 1) * self.wt_stride);
            for (&j, &w) in self.wt_from[lo..hi].iter().zip(&self.wt_w[lo..hi]) {
                let j = j as usize;
                let d = self.wt_table[usize::from(w)] * delta;
                y[j] += d;
                pending[j] += d.abs();
                if pending[j] >= theta {
                    pending[j] = 0.0;
                    let (rlo, rhi) = (self.rd_off[j] as usize, self.rd_off[j + 1] as usize);
                    for &r in &self.readers[rlo..rhi] {
                        active[r as usize / 64] |= 1u64 << (r % 64);
                    }
                }
            }
        }
        (residual, changed, count)
    }
}

/// The transpose pattern of the move stage over the live positions: for each `j < live`, the
/// positions whose rows (any action) read column `j`, each once, ascending.
fn readers_of(live: usize, m_off: Option<&[u32]>, m_col: &[u32]) -> Result<(Vec<u32>, Vec<u32>)> {
    let mut off = limits::try_filled(STAGES, live + 1, 0u32)?;
    // Counted with repeats (at most 3 · 4 per reader), then compacted.
    for &j in m_col {
        if (j as usize) < live {
            off[j as usize + 1] += 1;
        }
    }
    for j in 0..live {
        off[j + 1] += off[j];
    }
    let mut readers = limits::try_filled(STAGES, off[live] as usize, 0u32)?;
    let mut fill: Vec<u32> = off[..live].to_vec();
    for i in 0..live {
        let (lo, hi) = m_off.map_or((4 * i, 4 * i + 4), |m| (m[4 * i] as usize, m[4 * i + 4] as usize));
        for &j in &m_col[lo..hi] {
            let j = j as usize;
            // Rows are visited in order, so a repeat of `i` is the last entry of `j`'s row.
            if j < live && (fill[j] == off[j] || readers[fill[j] as usize - 1] != i as u32) {
                readers[fill[j] as usize] = i as u32;
                fill[j] += 1;
            }
        }
    }
    let mut w = 0usize;
    for j in 0..live {
        let (lo, hi) = (off[j] as usize, fill[j] as usize);
        off[j] = w as u32;
        for k in lo..hi {
            readers[w] = readers[k];
            w += 1;
        }
    }
    off[live] = w as u32;
    readers.truncate(w);
    Ok((off, readers))
}

/// The rows of a CSR matrix over positions (`per` rows per live position) in the order `idx`,
/// with their columns renumbered by `inv` (the caller moves any values along).
fn permute_rows(
    idx: &[u32],
    inv: &[u32],
    per: usize,
    off: &[u32],
    cols: &[u32],
) -> Result<(Vec<u32>, Vec<u32>)> {
    let mut new_off = limits::try_vec::<u32>(STAGES, per * idx.len() + 1)?;
    let mut new_cols = limits::try_vec::<u32>(STAGES, cols.len())?;
    new_off.push(0);
    for &o in idx {
        let (lo, hi) = (off[per * o as usize] as usize, off[per * (o as usize + 1)] as usize);
        // The row's entries move from `lo` to the end of the new columns.
        let shift = new_cols.len() as i64 - lo as i64;
        new_off.extend(
            off[per * o as usize + 1..=per * (o as usize + 1)].iter().map(|&e| (e as i64 + shift) as u32),
        );
        new_cols.extend(cols[lo..hi].iter().map(|&j| inv[j as usize]));
    }
    Ok((new_off, new_cols))
}

/// `A = I − γ P_π` of a greedy policy through the two stages, matrix-free: `A x = x − M_π (γ W x)`,
/// and the forward Gauss–Seidel preconditioner `(D − L)⁻¹` in the sweep order, where `t` holds
/// only the pushes of the positions already solved when a row is read. Nothing is built per
/// solve; `b = r̄_π = M_π base`.
struct PolicyOperator<'a> {
    st: &'a Stages,
    /// The policy by position.
    greedy: &'a [u8],
    /// A scratch vector over every position (live and terminal).
    t: std::cell::RefCell<Vec<f64>>,
}

impl<'a> PolicyOperator<'a> {
    fn new(st: &'a Stages, greedy: &'a [u8]) -> Self {
        Self { st, greedy, t: std::cell::RefCell::new(vec![0.0; st.cells.len()]) }
    }

    /// `r̄_π`: each row's expected entry reward.
    fn rhs(&self) -> Vec<f64> {
        (0..self.st.live).map(|i| self.st.moved(4 * i + usize::from(self.greedy[i]), &self.st.base)).collect()
    }
}

impl Operator for PolicyOperator<'_> {
    fn len(&self) -> usize {
        self.st.live
    }

    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let mut t = self.t.borrow_mut();
        t.fill(0.0);
        for (i, &xi) in x.iter().enumerate() {
            self.st.push_into(i, xi, &mut t);
        }
        for (i, (yi, &xi)) in y.iter_mut().zip(x).enumerate() {
            *yi = xi - self.st.moved(4 * i + usize::from(self.greedy[i]), &t);
        }
    }

    fn precondition(&self, b: &[f64], y: &mut [f64]) {
        let mut t = self.t.borrow_mut();
        t.fill(0.0);
        for i in 0..self.st.live {
            let row = 4 * i + usize::from(self.greedy[i]);
            // `solved[row] = 1 / (1 − γ T[s, a, s])` (policy solves run only for γ < 1).
            let yi = (b[i] + self.st.moved(row, &t)) * self.st.k_table[usize::from(self.st.solved[row])];
            y[i] = yi;
            self.st.push_into(i, yi, &mut t);
        }
    }
}

/// Sorts `items` by decreasing `value` (ties in their present order, exactly: by index).
fn by_value(items: &mut [u32], value: impl Fn(u32) -> f64) {
    // The bits of `total_cmp`'s order, reversed: ascending keys are decreasing values, and the
    // stable sort keeps ties in their present order.
    let key = |v: f64| {
        let b = v.to_bits();
        !(if b >> 63 == 1 { !b } else { b | 1 << 63 })
    };
    let mut keyed: Vec<(u64, u32)> = items.iter().map(|&i| (key(value(i)), i)).collect();
    keyed.sort_by_key(|&(k, _)| k);
    for (slot, &(_, i)) in items.iter_mut().zip(&keyed) {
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
/// The worklist passes a change of `Y(u)` on to `u`'s readers once it reaches this share of
/// `tol` (our choice: smaller changes are left for the confirming full sweep).
const THETA: f64 = 0.25;
/// The worklist starts once a full sweep's largest change is below this many `tol` (before,
/// nearly every state moves in every pass, and marking costs more than it saves: 256×256 det +
/// wind, 104 ms against 148 ms with the worklist from the first pass; ARCHITECTURE.md).
const WORKLIST_BELOW: f64 = 1e5;
/// Positions per block of a full sweep in value order ([`Stages::sweep`]): 4,096 states'
/// stages and values (about 0.5 MB) stay in a core's L2 cache between a block's sweeps. 512×512
/// det + wind, γ = 0.99, best of 5: 2,048 232–266 ms, 4,096 203–206 ms, 8,192 210–221 ms, against
/// 412 ms without blocks (our measurements, ARCHITECTURE.md).
const BLOCK: usize = 4096;
/// At most this many sweeps of a block per full sweep (3: 258 ms, 4: 203 ms, 6: 206 ms at
/// 512×512 with blocks of 4,096).
const BLOCK_SWEEPS: usize = 4;
/// A block is swept again while its last sweep's largest change is above this share of its
/// first sweep's.
const BLOCK_SHARE: f64 = 0.01;
/// The passes after which the value order is refreshed (the states re-sorted by their current
/// values): early values order the states roughly, and a stale order makes the sweeps lag. At
/// 256×256, det + wind, γ = 0.99: 53 sweeps' worth of backups with the one re-sort after pass 1,
/// 16–18 with re-sorts up to pass 16; each re-sort copies the stages once (our measurements,
/// ARCHITECTURE.md).
const RESORTS: [usize; 3] = [1, 4, 16];

/// [`SweepOrder::Value`]: forward Gauss–Seidel passes through the model's two stages
/// ([`Stages`]), first by goal distance, then by value (re-sorted after the passes in [`RESORTS`]). Once a pass's largest change is below
/// [`WORKLIST_BELOW`]` · tol`, only the states whose inputs moved are revisited (a worklist,
/// [`THETA`]); when none are left, `Y` is recomputed from the values and a full sweep
/// on it decides whether to stop (every change below `tol`) or to go on. A policy solve runs when
/// the passes are slow ([`SLOW_RATE`]) and [`ViSolver::PolicyIteration`] is asked for.
fn value_ordered(
    world: &GridWorld,
    r: &[f64],
    mut v: Vec<f64>,
    warm: bool,
    params: &ViParams,
    solver: ViSolver,
) -> Result<ValueIteration> {
    let (model, map) = (world.model(), world.map());
    let f = world.factored()?;
    let gamma = params.gamma;
    let mut order = sweep_order(map, SweepOrder::GoalDistance);
    if warm {
        // A warm start already knows the values: sweep in their order from the start.
        by_value(&mut order, |s| v[s as usize]);
    }
    let mut st = Stages::new(world, f, r, gamma, &order)?;
    let mut x: Vec<f64> = order.iter().map(|&s| v[s as usize]).collect();
    drop(order);
    let (mut y, mut fresh) = (Vec::new(), Vec::new());
    st.y(&x, &mut y);
    let live = x.len();
    let mut greedy = vec![u8::MAX; live];
    // Policy solves pay on slippery worlds only: without slip the ordered passes carry the
    // values in a few sweeps' worth of work, and a solve costs about four of them per iteration.
    let policy_iteration = solver == ViSolver::PolicyIteration && gamma < 1.0 && world.dynamics().slippery;
    let (mut iterations, mut policy_solves, mut linear_iterations, mut failures) = (0, 0, 0, 0);
    let mut backups = 0;
    let (mut residual, mut previous) = (f64::INFINITY, f64::INFINITY);
    let (mut rates, mut unsolved) = ([0.0f64; RATES], true);
    // The worklist: the positions the next pass visits, and per position the change of its `Y`
    // not yet passed on to its readers.
    let mut active = vec![0u64; live.div_ceil(64)];
    let mut pending = vec![0.0f64; live];
    let mark_all = |active: &mut [u64], pending: &mut [f64]| {
        active.fill(u64::MAX);
        if !live.is_multiple_of(64) {
            active[live / 64] = (1u64 << (live % 64)) - 1;
        }
        pending.fill(0.0);
    };
    mark_all(&mut active, &mut pending);
    // Full sweeps without marking while the residual is large (nearly every state moves then),
    // the worklist below `WORKLIST_BELOW · tol`.
    let mut marking = false;
    let theta = THETA * params.tol;
    // Whether the coming pass visits every state, and whether it starts from an exact `Y`.
    let (mut full, mut exact) = (true, true);
    // The policy's values to `0.1 tol`: ‖(I − γP)⁻¹‖∞ ≤ 1 / (1 − γ).
    let solve_tol = 0.1 * params.tol * (1.0 - gamma);
    while iterations < params.max_iter {
        limits::check_interrupt()?;
        iterations += 1;
        let (was_full, was_exact) = (full, exact);
        let (changed, visited);
        (residual, changed, visited) = if marking {
            st.pass(&mut x, &mut y, &mut greedy, &mut active, &mut pending, theta)
        } else {
            // Every position is marked: a plain sweep (the bitmap is marked again below).
            st.sweep(&mut x, &mut y, &mut greedy, params.tol)
        };
        backups += visited;
        (full, exact) = (false, false);
        unsolved |= changed;
        if residual.is_nan() || (was_full && was_exact && residual < params.tol) {
            break;
        }
        if !marking && residual >= WORKLIST_BELOW * params.tol {
            // Unmarked: the next pass is a full sweep again.
            mark_all(&mut active, &mut pending);
            full = true;
        } else if !marking {
            marking = true;
            st.with_readers()?;
            mark_all(&mut active, &mut pending);
            full = true;
        }
        if active.iter().all(|&w| w == 0) {
            // Nothing left to pass on: a full sweep from the recomputed `Y` decides. A full
            // sweep below `tol` stands if its increments left `Y` exactly as recomputed (then it
            // ran on exact values).
            st.y(&x, &mut fresh);
            if was_full && residual < params.tol && fresh == y {
                break;
            }
            std::mem::swap(&mut y, &mut fresh);
            mark_all(&mut active, &mut pending);
            (full, exact) = (true, true);
            continue;
        }
        rates.rotate_left(1);
        rates[RATES - 1] = residual / previous;
        previous = residual;
        let mean_rate = rates.iter().product::<f64>().powf(1.0 / RATES as f64);
        if RESORTS.contains(&iterations) && !(warm && iterations == 1) {
            // Re-sort by value: the likeliest next state of a greedy move comes first.
            let mut idx: Vec<u32> = (0..live as u32).collect();
            by_value(&mut idx, |i| x[i as usize]);
            x = idx.iter().map(|&i| x[i as usize]).collect();
            greedy = idx.iter().map(|&i| greedy[i as usize]).collect();
            st = st.permuted(&idx)?;
            st.y(&x, &mut y);
            mark_all(&mut active, &mut pending);
            (full, exact) = (true, true);
        } else if policy_iteration && unsolved && mean_rate > SLOW_RATE && failures < 3 {
            // The greedy policy changed since the last solve (or was never solved).
            (rates, unsolved) = ([0.0; RATES], false);
            let op = PolicyOperator::new(&st, &greedy);
            let b = op.rhs();
            let mut z = x.clone();
            policy_solves += 1;
            match bicgstab(&op, &b, &mut z, solve_tol.max(0.5 * residual * (1.0 - gamma)), 2_000)? {
                Some(solve) => {
                    linear_iterations += solve.iterations;
                    x = z;
                    st.y(&x, &mut y);
                    mark_all(&mut active, &mut pending);
                    (full, exact) = (true, true);
                }
                None => failures += 1,
            }
        }
    }
    if residual.is_nan() || residual >= params.tol {
        return Err(Error::NotConverged { iterations, residual, tol: params.tol });
    }
    for (&s, &xi) in st.cells.iter().zip(&x) {
        v[s as usize] = xi;
    }
    // The copy of the stages and the sweeps' vectors are freed before `Q` is allocated.
    drop((st, x, y, fresh, active, pending));
    let mut q = vec![0.0; v.len() * 4];
    // In cell order (each `Q(s, a)` is its own sum, so the order changes no bit; the flat rows
    // and the values then stream).
    for s in (0..v.len()).filter(|&s| !map.is_terminal(s)) {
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
    Ok(ValueIteration {
        values: v,
        q,
        policy,
        iterations,
        residual,
        policy_solves,
        linear_iterations,
        backups,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The codebook gives each distinct value one code and the table gives back its bits; the
    /// 65,537th distinct value is a typed error, not a wrapped code.
    #[test]
    fn the_codebook_round_trips_and_refuses_more_than_u16_codes() {
        let mut book = Codebook::starting_with(0.0);
        assert_eq!(book.code(0.0).unwrap(), 0);
        let third = 1.0 / 3.0;
        let c = book.code(third).unwrap();
        assert_eq!((book.code(third).unwrap(), book.values[usize::from(c)].to_bits()), (c, third.to_bits()));
        // -0.0 is another value than 0.0 (other bits).
        assert_ne!(book.code(-0.0).unwrap(), 0);
        for k in book.values.len()..=usize::from(u16::MAX) {
            book.code(k as f64 + 0.5).unwrap();
        }
        assert_eq!(book.values.len(), 65_536);
        let err = book.code(1e9).unwrap_err();
        assert!(matches!(err, Error::InvalidParameter { name: "dynamics", .. }), "{err}");
        assert!(err.to_string().contains("65,536"), "{err}");
    }
    use eirl_gridworld::{Dynamics, WorldParams};

    /// The matrix-free policy operator against `I − γ P_π` built from the flat model: its product,
    /// its right-hand side and its Gauss–Seidel preconditioner (`(D − L) y = b` in the order).
    #[test]
    fn the_policy_operator_is_the_flat_policy_system() {
        for dynamics in
            [Dynamics::windy(0.2), Dynamics::slippery(0.6, 0.3), Dynamics::slippery(1.0 / 3.0, 0.0)]
        {
            let world = GridWorld::new(
                GridMap::random(9, 0.7, 4).expect("a map"),
                WorldParams { dynamics, ..Default::default() },
            )
            .expect("a world");
            let (n, gamma) = (world.n_states(), 0.95);
            let r: Vec<f64> = (0..n).map(|s| (s % 5) as f64 - 1.5).collect();
            let map = world.map();
            // A scrambled order of the live states.
            let mut order: Vec<u32> = (0..n as u32).filter(|&s| !map.is_terminal(s as usize)).collect();
            order.sort_by_key(|&s| (s * 7919) % 101);
            let f = world.factored().expect("the stages");
            let mut st = Stages::new(&world, f, &r, gamma, &order).expect("stages");
            let greedy: Vec<u8> = (0..order.len()).map(|i| ((i * 3) % 4) as u8).collect();
            let op = PolicyOperator::new(&st, &greedy);
            let live = order.len();
            // The flat system by position.
            let mut pos = vec![usize::MAX; n];
            for (i, &s) in order.iter().enumerate() {
                pos[s as usize] = i;
            }
            let mut a = vec![vec![0.0; live]; live];
            let mut b = vec![0.0; live];
            for (i, &s) in order.iter().enumerate() {
                a[i][i] += 1.0;
                let (next, prob) = world.model().row(s as usize, usize::from(greedy[i]));
                for (&t, &p) in next.iter().zip(prob) {
                    b[i] += p * r[t as usize];
                    if !map.is_terminal(t as usize) {
                        a[i][pos[t as usize]] -= gamma * p;
                    }
                }
            }
            let rhs = op.rhs();
            let x: Vec<f64> = (0..live).map(|i| ((i * 37) % 11) as f64 / 3.0 - 1.0).collect();
            let mut ax = vec![0.0; live];
            op.apply(&x, &mut ax);
            let mut y = vec![0.0; live];
            op.precondition(&b, &mut y);
            for i in 0..live {
                assert!((rhs[i] - b[i]).abs() < 1e-12, "{dynamics:?} rhs {i}");
                let want: f64 = (0..live).map(|j| a[i][j] * x[j]).sum();
                assert!((ax[i] - want).abs() < 1e-12, "{dynamics:?} A x at {i}: {} vs {want}", ax[i]);
                // (D − L) y = b: the row up to and including the diagonal.
                let lower: f64 = (0..=i).map(|j| a[i][j] * y[j]).sum();
                assert!((lower - b[i]).abs() < 1e-10, "{dynamics:?} preconditioner row {i}");
            }
            // The re-ordered copy is the stages built in that order (entries within a row may
            // come in another order).
            let idx: Vec<u32> = (0..live as u32).rev().collect();
            let reordered: Vec<u32> = idx.iter().map(|&i| order[i as usize]).collect();
            st.with_readers().expect("readers");
            let p = st.permuted(&idx).expect("permuted");
            let mut q = Stages::new(&world, f, &r, gamma, &reordered).expect("stages");
            q.with_readers().expect("readers");
            assert!(!p.rd_off.is_empty());
            assert_eq!(
                (&p.cells, &p.m_off, p.wt_stride, &p.rd_off, p.unit),
                (&q.cells, &q.m_off, q.wt_stride, &q.rd_off, q.unit)
            );
            let k = |st: &Stages| {
                st.solved.iter().map(|&c| st.k_table[usize::from(c)].to_bits()).collect::<Vec<_>>()
            };
            assert_eq!((&p.base, k(&p)), (&q.base, k(&q)));
            let sorted = |off: &[u32], cols: &[u32], vals: Option<&[f64]>, row: usize| {
                let mut e: Vec<(u32, u64)> = (off[row]..off[row + 1])
                    .map(|k| (cols[k as usize], vals.map_or(0, |v| v[k as usize].to_bits())))
                    .collect();
                e.sort_unstable();
                e
            };
            for row in 0..4 * live {
                let entries = |st: &Stages| {
                    let (cols, codes) = st.move_row(row);
                    let mut e: Vec<(u32, u64)> = cols
                        .iter()
                        .zip(codes)
                        .map(|(&j, &c)| (j, st.m_table[usize::from(c)].to_bits()))
                        .collect();
                    e.sort_unstable();
                    e
                };
                assert_eq!(entries(&p), entries(&q));
            }
            let wt_off: Vec<u32> = (0..=live).map(|i| (i * p.wt_stride) as u32).collect();
            let weights =
                |st: &Stages| st.wt_w.iter().map(|&c| st.wt_table[usize::from(c)]).collect::<Vec<_>>();
            let (p_w, q_w) = (weights(&p), weights(&q));
            for i in 0..live {
                assert_eq!(
                    sorted(&wt_off, &p.wt_from, Some(&p_w), i),
                    sorted(&wt_off, &q.wt_from, Some(&q_w), i)
                );
                assert_eq!(sorted(&p.rd_off, &p.readers, None, i), sorted(&q.rd_off, &q.readers, None, i));
            }
        }
    }
}
