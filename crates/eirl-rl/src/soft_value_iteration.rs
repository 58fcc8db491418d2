//! Soft (maximum-causal-entropy) value iteration and the state occupancy of a stochastic policy.
//!
//! Conventions (the same as value iteration's and apprenticeship learning's): the reward is paid
//! on entering a state, `r(s')`; terminal states (holes, goals) are absorbing, pay nothing after
//! entry and have `V = 0`; the dynamics are the world's CSR model `T[s, a, s']`.
//!
//! - Soft backup at temperature 1: `Q(s,a) = Σ_{s'} T[s,a,s'] (r(s') + γ V(s'))`,
//!   `V(s) = log Σ_a exp Q(s,a)` for a non-terminal `s`, `π(a|s) = exp(Q(s,a) − V(s))`.
//!   Discounted (`γ < 1`): iterated to its fixed point. Finite horizon `H`: `V_H = 0`, then
//!   backward for `t = H−1 … 0`, a time-indexed policy `π_t`.
//! - State occupancy from the start state: `D(s) = Σ_t γ^t P(s_t = s)`, `t = 0` at the start
//!   state, a terminal state counted once at entry and then absorbed; with a horizon the sum runs
//!   over `t = 0 … H` (the states `s_0 … s_H` that `π_0 … π_{H−1}` produce).
//!
//! On terminal states `Q = 0` and `π` is uniform (their action changes nothing).

use crate::error::{Error, Result, ensure};
use crate::reward::Reward;
use eirl_gridworld::GridWorld;

/// The bound on the occupancy mass the discounted power series leaves out.
const OCCUPANCY_TOL: f64 = 1e-12;

/// The most power-series terms of a discounted occupancy before [`Error::NotConverged`].
const MAX_TERMS: usize = 10_000_000;

/// Hyperparameters of [`soft_value_iteration`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftViParams {
    /// Discount `γ`: in `[0, 1)` without a horizon, in `[0, 1]` with one. Default 0.9 (the
    /// paper's γ).
    pub gamma: f64,
    /// `None`: discounted, infinite horizon. `Some(H)`, `H ≥ 1`: finite horizon, time-indexed.
    /// Default `None`.
    pub horizon: Option<usize>,
    /// Discounted only: stop once `γ/(1−γ) · max_s |ΔV(s)| < tol`, which bounds the error of
    /// `V` itself in the sup norm. Default 1e-10 (our choice, as value iteration's).
    pub tol: f64,
    /// Discounted only: sweep cap, at least 1. Default 100,000 (our choice).
    pub max_iter: usize,
}

impl Default for SoftViParams {
    fn default() -> Self {
        Self { gamma: 0.9, horizon: None, tol: 1e-10, max_iter: 100_000 }
    }
}

impl SoftViParams {
    /// Checks every field lies in its domain.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field (`γ ≥ 1` without a horizon, a horizon of 0,
    /// a non-positive tolerance, no sweep).
    pub fn check(&self) -> Result<()> {
        check_gamma_horizon(self.gamma, self.horizon)?;
        ensure(self.tol > 0.0 && self.tol.is_finite(), "tol", self.tol, "the tolerance must be positive")?;
        ensure(self.max_iter >= 1, "max_iter", self.max_iter, "at least one sweep is needed")
    }
}

/// Checks `γ` against the horizon: `[0, 1)` discounted, `[0, 1]` finite, and `H ≥ 1`.
pub(crate) fn check_gamma_horizon(gamma: f64, horizon: Option<usize>) -> Result<()> {
    match horizon {
        None => ensure(
            (0.0..1.0).contains(&gamma),
            "gamma",
            gamma,
            "the discount must lie in [0, 1) without a horizon",
        ),
        Some(h) => {
            ensure(h >= 1, "horizon", h, "a finite horizon must be at least 1 step")?;
            ensure((0.0..=1.0).contains(&gamma), "gamma", gamma, "the discount must lie in [0, 1]")
        }
    }
}

/// The outcome of [`soft_value_iteration`]: `T` slices of values, Q and policy, `T = 1`
/// (discounted, stationary) or `T = H` (finite horizon, slice `t` for time `t`).
#[derive(Debug, Clone, PartialEq)]
pub struct SoftValueIteration {
    /// The horizon, `None` for the discounted solution.
    pub horizon: Option<usize>,
    /// Number of states `S`.
    pub n_states: usize,
    /// `V_t(s)`, row-major `T × S` (`values[t * S + s]`), 0 on terminal states.
    pub values: Vec<f64>,
    /// `Q_t(s, a)`, row-major `T × S × 4`, 0 on terminal states.
    pub q: Vec<f64>,
    /// `π_t(a|s) = exp(Q_t(s,a) − V_t(s))`, row-major `T × S × 4`, uniform on terminal states.
    pub policy: Vec<f64>,
    /// Sweeps run (discounted) or backups made (`H`).
    pub iterations: usize,
    /// Discounted: the largest value change of the last sweep; finite horizon: 0.
    pub residual: f64,
}

impl SoftValueIteration {
    /// `T`: 1 for the discounted solution, `H` with a horizon.
    pub fn steps(&self) -> usize {
        self.horizon.unwrap_or(1)
    }

    /// `V_t` (`t = 0` for the discounted solution).
    ///
    /// # Panics
    /// If `t >= self.steps()`.
    pub fn values_at(&self, t: usize) -> &[f64] {
        &self.values[t * self.n_states..(t + 1) * self.n_states]
    }

    /// `Q_t` as a row-major `S × 4` table.
    ///
    /// # Panics
    /// If `t >= self.steps()`.
    pub fn q_at(&self, t: usize) -> &[f64] {
        &self.q[t * 4 * self.n_states..(t + 1) * 4 * self.n_states]
    }

    /// `π_t` as a row-major `S × 4` table.
    ///
    /// # Panics
    /// If `t >= self.steps()`.
    pub fn policy_at(&self, t: usize) -> &[f64] {
        &self.policy[t * 4 * self.n_states..(t + 1) * 4 * self.n_states]
    }
}

/// The model's rows padded to one width `K` (the longest row), laid out `[s][k][a]` so that the
/// four actions of a state are summed side by side, with `Σ_{s'} T[s,a,s'] r(s')` per `(s, a)`
/// (0 on terminal states). Padding entries have probability 0.
struct Ell {
    width: usize,
    to: Vec<u32>,
    p: Vec<f64>,
    rq: Vec<f64>,
}

impl Ell {
    fn new(world: &GridWorld, r: &[f64]) -> Self {
        let (model, map) = (world.model(), world.map());
        let n = world.n_states();
        let width =
            (0..n).flat_map(|s| (0..4).map(move |a| (s, a))).map(|(s, a)| model.row(s, a).0.len()).max();
        let width = width.unwrap_or(1).max(1);
        let mut to = vec![0u32; n * width * 4];
        let mut p = vec![0.0; n * width * 4];
        let mut rq = vec![0.0; 4 * n];
        for s in (0..n).filter(|&s| !map.is_terminal(s)) {
            for a in 0..4 {
                let (next, prob) = model.row(s, a);
                rq[4 * s + a] = next.iter().zip(prob).map(|(&t, &pt)| pt * r[t as usize]).sum();
                for k in 0..width {
                    let o = (s * width + k) * 4 + a;
                    (to[o], p[o]) = if k < next.len() { (next[k], prob[k]) } else { (s as u32, 0.0) };
                }
            }
        }
        Self { width, to, p, rq }
    }

    /// The four `Q(s, a) = Σ_{s'} T[s,a,s'] (r(s') + γ V(s'))` of state `s`.
    #[inline]
    fn q_row(&self, gamma: f64, v_next: &[f64], s: usize) -> [f64; 4] {
        let base = s * self.width * 4;
        let mut acc = [0.0; 4];
        for k in 0..self.width {
            let o = base + 4 * k;
            let (to, p) = (&self.to[o..o + 4], &self.p[o..o + 4]);
            for a in 0..4 {
                acc[a] += p[a] * v_next[to[a] as usize];
            }
        }
        let rq = &self.rq[4 * s..4 * s + 4];
        [rq[0] + gamma * acc[0], rq[1] + gamma * acc[1], rq[2] + gamma * acc[2], rq[3] + gamma * acc[3]]
    }
}

/// `(m, e, Σe)` with `m = max_a Q(s,a)` and `e_a = exp(Q(s,a) − m)` (1 for the maximum, no
/// `exp` spent on it), so that `V = m + ln Σe` and `π_a = e_a / Σe`.
#[inline]
fn shifted_exp(qa: &[f64; 4]) -> (f64, [f64; 4], f64) {
    let m = qa.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let e = qa.map(|x| if x == m { 1.0 } else { (x - m).exp() });
    (m, e, e.iter().sum())
}

/// One soft backup of state `s`: writes `Q(s,·)` and `π(·|s)`, returns `V(s)`.
#[inline]
fn backup_state(ell: &Ell, gamma: f64, v_next: &[f64], s: usize, q: &mut [f64], pi: &mut [f64]) -> f64 {
    let qa = ell.q_row(gamma, v_next, s);
    let (m, e, z) = shifted_exp(&qa);
    let inv = 1.0 / z;
    for a in 0..4 {
        q[a] = qa[a];
        pi[a] = e[a] * inv;
    }
    m + z.ln()
}

/// `V(s)` of one soft backup, without `Q` or `π`.
#[inline]
fn backup_value(ell: &Ell, gamma: f64, v: &[f64], s: usize) -> f64 {
    let (m, _, z) = shifted_exp(&ell.q_row(gamma, v, s));
    m + z.ln()
}

/// Soft value iteration for the per-state entry reward `state_reward` (one finite value per
/// state), discounted to a tolerance or over a finite horizon (see the module docs).
///
/// The discounted solution sweeps the non-terminal states in place (Gauss–Seidel, state order;
/// the same fixed point as Jacobi sweeps, reached in fewer sweeps) from `V = 0`.
///
/// # Errors
/// [`Error::InvalidParameter`] from [`SoftViParams::check`] (a horizon of 0 among them); a reward
/// vector of the wrong length or with a NaN or infinite entry ([`Error::GridWorld`]);
/// [`Error::NotConverged`] when `max_iter` sweeps end above the tolerance.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_rl::{SoftViParams, soft_value_iteration};
/// let world = GridWorld::deterministic(GridMap::from_rows(&["SG"]).unwrap()).unwrap();
/// let r = [0.0, 1.0];
/// let p = SoftViParams { horizon: Some(1), ..SoftViParams::default() };
/// let soft = soft_value_iteration(&world, &r, &p).unwrap();
/// // One step from S: RIGHT enters G (reward 1), the three others bump into walls (reward 0).
/// assert!((soft.values_at(0)[0] - (3.0 + 1f64.exp()).ln()).abs() < 1e-12);
/// ```
pub fn soft_value_iteration(
    world: &GridWorld,
    state_reward: &[f64],
    params: &SoftViParams,
) -> Result<SoftValueIteration> {
    soft_value_iteration_from(world, state_reward, params, None)
}

/// [`soft_value_iteration`] whose discounted sweeps start from `initial` values (one finite value
/// per state; terminal entries are ignored) instead of `V = 0` — for a sequence of nearby rewards,
/// as in MCE IRL, where the previous solution is a close start. The stopping rule, and so the
/// accuracy, is the same; with a horizon `initial` is not used.
///
/// # Errors
/// As [`soft_value_iteration`], and [`Error::GridWorld`] for `initial` of the wrong length or
/// with a NaN or infinite entry.
pub fn soft_value_iteration_from(
    world: &GridWorld,
    state_reward: &[f64],
    params: &SoftViParams,
    initial: Option<&[f64]>,
) -> Result<SoftValueIteration> {
    params.check()?;
    if let Some(v0) = initial {
        world.check_state_vector("initial values", v0)?;
    }
    let reward = Reward::PerState(state_reward);
    let ell = Ell::new(world, &reward.entry_rewards(world)?);
    let map = world.map();
    let n = world.n_states();
    let gamma = params.gamma;
    let live: Vec<usize> = (0..n).filter(|&s| !map.is_terminal(s)).collect();
    let terminal_rows = |q: &mut [f64], pi: &mut [f64]| {
        for s in (0..n).filter(|&s| map.is_terminal(s)) {
            q[4 * s..4 * s + 4].fill(0.0);
            pi[4 * s..4 * s + 4].fill(0.25);
        }
    };
    match params.horizon {
        Some(h) => {
            let mut values = vec![0.0; h * n];
            let mut q = vec![0.0; h * n * 4];
            let mut policy = vec![0.0; h * n * 4];
            let zero = vec![0.0; n];
            for t in (0..h).rev() {
                let (head, tail) = values.split_at_mut((t + 1) * n);
                let v_next: &[f64] = if t + 1 == h { &zero } else { &tail[..n] };
                let v_t = &mut head[t * n..];
                let q_t = &mut q[t * 4 * n..(t + 1) * 4 * n];
                let pi_t = &mut policy[t * 4 * n..(t + 1) * 4 * n];
                for &s in &live {
                    v_t[s] = backup_state(&ell, gamma, v_next, s, &mut q_t[4 * s..], &mut pi_t[4 * s..]);
                }
                terminal_rows(q_t, pi_t);
            }
            Ok(SoftValueIteration {
                horizon: Some(h),
                n_states: n,
                values,
                q,
                policy,
                iterations: h,
                residual: 0.0,
            })
        }
        None => {
            let mut v = vec![0.0; n];
            if let Some(v0) = initial {
                for &s in &live {
                    v[s] = v0[s];
                }
            }
            let mut q = vec![0.0; n * 4];
            let mut policy = vec![0.0; n * 4];
            let factor = if gamma > 0.0 { gamma / (1.0 - gamma) } else { 0.0 };
            let mut iterations = 0;
            let mut residual = f64::INFINITY;
            while iterations < params.max_iter {
                iterations += 1;
                residual = 0.0;
                for &s in &live {
                    let new = backup_value(&ell, gamma, &v, s);
                    residual = f64::max(residual, (new - v[s]).abs());
                    v[s] = new;
                }
                if residual * factor < params.tol {
                    break;
                }
            }
            if residual.is_nan() || residual * factor >= params.tol {
                return Err(Error::NotConverged { iterations, residual, tol: params.tol });
            }
            // Q and π from the final V.
            for &s in &live {
                backup_state(&ell, gamma, &v, s, &mut q[4 * s..], &mut policy[4 * s..]);
            }
            terminal_rows(&mut q, &mut policy);
            Ok(SoftValueIteration { horizon: None, n_states: n, values: v, q, policy, iterations, residual })
        }
    }
}

/// Checks a stochastic policy: `S × 4` (stationary) or, with a horizon, `H × S × 4`
/// (time-indexed); every row a distribution (within 1e-9). Returns the number of slices.
fn check_stochastic(policy: &[f64], n: usize, horizon: Option<usize>) -> Result<usize> {
    let slices = if policy.len() == 4 * n {
        1
    } else if let Some(h) = horizon.filter(|&h| policy.len() == h * 4 * n) {
        h
    } else {
        let expected = match horizon {
            Some(h) => format!("{n}x4 or {h}x{n}x4"),
            None => format!("{n}x4"),
        };
        return Err(Error::InvalidParameter {
            name: "policy",
            value: format!("{} probabilities (expected {expected})", policy.len()),
            why: "give action probabilities per state (and per time step with a horizon)",
        });
    };
    for (i, row) in policy.chunks_exact(4).enumerate() {
        let sum: f64 = row.iter().sum();
        if row.iter().any(|x| !x.is_finite() || *x < 0.0) || (sum - 1.0).abs() > 1e-9 {
            return Err(Error::InvalidParameter {
                name: "policy",
                value: format!("{row:?} at state {} (slice {})", i % n, i / n),
                why: "each row of action probabilities must be a distribution",
            });
        }
    }
    Ok(slices)
}

/// The model's entries from non-terminal states, grouped by target: entry `e` of target `t`
/// (`off[t] ≤ e < off[t + 1]`) comes from row `row[e] = 4s + a` with probability `p[e]`.
struct Incoming {
    off: Vec<usize>,
    row: Vec<u32>,
    p: Vec<f64>,
}

impl Incoming {
    fn new(world: &GridWorld, live: &[usize]) -> Self {
        let (model, n) = (world.model(), world.n_states());
        let mut count = vec![0usize; n + 1];
        for &s in live {
            for a in 0..4 {
                for &t in model.row(s, a).0 {
                    count[t as usize + 1] += 1;
                }
            }
        }
        for t in 0..n {
            count[t + 1] += count[t];
        }
        let off = count.clone();
        let total = off[n];
        let (mut row, mut p) = (vec![0u32; total], vec![0.0; total]);
        for &s in live {
            for a in 0..4 {
                let (to, prob) = model.row(s, a);
                for (&t, &pt) in to.iter().zip(prob) {
                    let slot = &mut count[t as usize];
                    row[*slot] = (4 * s + a) as u32;
                    p[*slot] = pt;
                    *slot += 1;
                }
            }
        }
        Self { off, row, p }
    }

    /// `next = γ P̃_πᵀ x` for policy slice `pi` (`S × 4`), the rows of terminal states left out
    /// (their mass is absorbed); `y` is scratch of length `4S`.
    #[inline]
    fn propagate(&self, live: &[usize], pi: &[f64], gamma: f64, x: &[f64], y: &mut [f64], next: &mut [f64]) {
        for &s in live {
            let xs = gamma * x[s];
            for a in 0..4 {
                y[4 * s + a] = pi[4 * s + a] * xs;
            }
        }
        for (t, out) in next.iter_mut().enumerate() {
            let (lo, hi) = (self.off[t], self.off[t + 1]);
            *out = self.row[lo..hi].iter().zip(&self.p[lo..hi]).map(|(&r, &p)| y[r as usize] * p).sum();
        }
    }
}

/// The state occupancy `D(s) = Σ_t γ^t P(s_t = s)` of a stochastic `policy` from the start
/// state (see the module docs): discounted when `horizon` is `None` (a stationary `S × 4`
/// policy, the power series summed until the mass left times `γ/(1−γ)` is below 1e-12), else
/// over `t = 0 … H` with a stationary `S × 4` or time-indexed `H × S × 4` policy (`π_t` at time
/// `t`). `D · φ` is μ as `eirl_irl::feature_expectations` computes it for the same policy.
///
/// # Errors
/// [`Error::InvalidParameter`] for `γ` out of range, a horizon of 0, or a policy of the wrong
/// shape or with a row that is not a distribution; [`Error::NotConverged`] for `γ` so close to 1
/// that 10⁷ terms do not suffice.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_rl::state_occupancy;
/// let world = GridWorld::deterministic(GridMap::from_rows(&["SG"]).unwrap()).unwrap();
/// // Always RIGHT: S at t = 0, G at t = 1 (counted once), then absorbed.
/// let pi = [0.0, 0.0, 1.0, 0.0, 0.25, 0.25, 0.25, 0.25];
/// let d = state_occupancy(&world, &pi, 0.9, None).unwrap();
/// assert!((d[0] - 1.0).abs() < 1e-12 && (d[1] - 0.9).abs() < 1e-12);
/// ```
pub fn state_occupancy(
    world: &GridWorld,
    policy: &[f64],
    gamma: f64,
    horizon: Option<usize>,
) -> Result<Vec<f64>> {
    check_gamma_horizon(gamma, horizon)?;
    let n = world.n_states();
    let slices = check_stochastic(policy, n, horizon)?;
    let map = world.map();
    let live: Vec<usize> = (0..n).filter(|&s| !map.is_terminal(s)).collect();
    let incoming = Incoming::new(world, &live);
    let mut d = vec![0.0; n];
    let mut x = vec![0.0; n];
    let mut next = vec![0.0; n];
    let mut y = vec![0.0; 4 * n];
    x[map.start()] = 1.0;
    match horizon {
        Some(h) => {
            for t in 0..=h {
                d.iter_mut().zip(&x).for_each(|(d, x)| *d += x);
                if t == h {
                    break;
                }
                let slice = if slices == 1 { 0 } else { t };
                let pi = &policy[slice * 4 * n..(slice + 1) * 4 * n];
                incoming.propagate(&live, pi, gamma, &x, &mut y, &mut next);
                std::mem::swap(&mut x, &mut next);
            }
            Ok(d)
        }
        None => {
            let factor = if gamma > 0.0 { gamma / (1.0 - gamma) } else { 0.0 };
            for _ in 0..MAX_TERMS {
                let mut mass = 0.0;
                for (d, &xs) in d.iter_mut().zip(&x) {
                    *d += xs;
                    mass += xs;
                }
                if mass * factor < OCCUPANCY_TOL {
                    return Ok(d);
                }
                incoming.propagate(&live, policy, gamma, &x, &mut y, &mut next);
                std::mem::swap(&mut x, &mut next);
            }
            let left: f64 = x.iter().sum();
            Err(Error::NotConverged { iterations: MAX_TERMS, residual: left, tol: OCCUPANCY_TOL })
        }
    }
}
