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
use eirl_gridworld::limits::{self, INTERRUPT_EVERY};
use eirl_gridworld::{FactoredModel, GridWorld};
use multiversion::multiversion;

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

/// The model's rows of the non-terminal states, grouped by state and target: live state `i`
/// (the `i`-th non-terminal state) reaches the targets `to[j]`, `i·width ≤ j < i·width + len[i]`,
/// each once, with the probabilities `c[j][a] = T[s, a, to[j]]` of the four actions side by side. On a
/// slippery map a state has at most five targets for its twelve entries: the backup reads each
/// target's value once for the four actions, and the occupancy pushes a state's mass to each
/// target once. Every state's row is padded to the same number of targets (probability 0, target
/// `S`: one entry past the states, 0 in the vectors the rows read and the sink of the mass they
/// push), so that the loops over a state's targets run the same count each time.
struct Rows {
    /// Targets per live state after padding: the most any live state has.
    width: usize,
    to: Vec<u32>,
    c: Vec<[f64; 4]>,
}

impl Rows {
    /// The flat model's rows.
    fn new(world: &GridWorld, live: &[usize]) -> Self {
        let model = world.model();
        Self::from_rows(live, world.n_states(), |s, a| model.row(s, a))
    }

    /// The rows of `row(s, a)` (targets and probabilities) for the live states.
    fn from_rows<'m>(
        live: &[usize],
        n: usize,
        row_of: impl Fn(usize, usize) -> (&'m [u32], &'m [f64]),
    ) -> Self {
        let mut grouped: Vec<Vec<(u32, [f64; 4])>> = Vec::with_capacity(live.len());
        for &s in live {
            let mut row: Vec<(u32, [f64; 4])> = Vec::with_capacity(8);
            for a in 0..4 {
                let (next, prob) = row_of(s, a);
                for (&t, &pt) in next.iter().zip(prob) {
                    let j = match row.iter().position(|&(u, _)| u == t) {
                        Some(j) => j,
                        None => {
                            row.push((t, [0.0; 4]));
                            row.len() - 1
                        }
                    };
                    row[j].1[a] += pt;
                }
            }
            grouped.push(row);
        }
        // Every state padded to the same number of targets (probability 0, target 0), so that
        // the loops over a state's targets run the same count each time (no mispredicted exit).
        let width = grouped.iter().map(Vec::len).max().unwrap_or(0);
        let (mut to, mut c) =
            (Vec::with_capacity(width * live.len()), Vec::with_capacity(width * live.len()));
        for row in &grouped {
            for k in 0..width {
                let (t, ck) = row.get(k).copied().unwrap_or((n as u32, [0.0; 4]));
                to.push(t);
                c.push(ck);
            }
        }
        Self { width, to, c }
    }

    /// `Σ_j c[j] w[to[j]]` over live state `i`'s targets: its four `Q(s, a)` for
    /// `w = r + γ V_next` (`S + 1` entries, the last 0).
    #[inline(always)]
    fn q_row(&self, i: usize, w: &[f64]) -> [f64; 4] {
        let (lo, hi) = (i * self.width, (i + 1) * self.width);
        let mut acc = [0.0; 4];
        for (&t, c) in self.to[lo..hi].iter().zip(&self.c[lo..hi]) {
            let wt = w[t as usize];
            for a in 0..4 {
                acc[a] += c[a] * wt;
            }
        }
        acc
    }

    /// `next = γ P̃_πᵀ x` for policy slice `pi` (`S × 4`), the rows of terminal states left out
    /// (their mass is absorbed); states without mass are skipped. `x` and `next` have `S + 1`
    /// entries, the last the padding's sink (it stays 0).
    #[inline]
    fn propagate(&self, live: &[usize], pi: &[f64], gamma: f64, x: &[f64], next: &mut [f64]) {
        next.fill(0.0);
        for (i, &s) in live.iter().enumerate() {
            if x[s] == 0.0 {
                continue;
            }
            let xs = gamma * x[s];
            let ps = &pi[4 * s..4 * s + 4];
            let w = [ps[0] * xs, ps[1] * xs, ps[2] * xs, ps[3] * xs];
            let (lo, hi) = (i * self.width, (i + 1) * self.width);
            for (&t, c) in self.to[lo..hi].iter().zip(&self.c[lo..hi]) {
                next[t as usize] += (c[0] * w[0] + c[1] * w[1]) + (c[2] * w[2] + c[3] * w[3]);
            }
        }
    }
}

/// The wind's stage of [`FactoredModel`] where the wind moves anyone: cell `u`'s row
/// `W[u, ·]` (at most five entries: the cell and its four neighbours), padded to one width with
/// probability 0 (target `u`). With it the finite-horizon backup is `Q = M (W (r + γV))`: `W`
/// applied once per cell, then the move stage's grouped rows (at most four cells per state under
/// slip), where the flat model's rows reach up to thirteen states; the occupancy's step is
/// `Wᵀ (Mᵀ (γ D ⊙ π))`.
struct Push {
    width: usize,
    to: Vec<u32>,
    p: Vec<f64>,
}

impl Push {
    /// The move stage's rows and the wind's stage of `world`, `None` without wind (the flat model
    /// is then the move stage).
    fn new(world: &GridWorld, live: &[usize]) -> Result<Option<(Rows, Self)>> {
        if world.dynamics().wind <= 0.0 {
            return Ok(None);
        }
        let f: &FactoredModel = world.factored()?;
        let n = world.n_states();
        let width = (0..n).map(|u| f.wind(u).0.len()).max().unwrap_or(1);
        let (mut to, mut p) = (Vec::with_capacity(n * width), Vec::with_capacity(n * width));
        for u in 0..n {
            let (next, prob) = f.wind(u);
            for k in 0..width {
                to.push(next.get(k).copied().unwrap_or(u as u32));
                p.push(prob.get(k).copied().unwrap_or(0.0));
            }
        }
        Ok(Some((Rows::from_rows(live, n, |s, a| f.moves(s, a)), Self { width, to, p })))
    }

    /// `y = W w`.
    #[inline(always)]
    fn apply(&self, w: &[f64], y: &mut [f64]) {
        for ((yu, to), p) in
            y.iter_mut().zip(self.to.chunks_exact(self.width)).zip(self.p.chunks_exact(self.width))
        {
            let mut acc = 0.0;
            for (&t, &pt) in to.iter().zip(p) {
                acc += pt * w[t as usize];
            }
            *yu = acc;
        }
    }

    /// `next = Wᵀ z`.
    #[inline]
    fn push(&self, z: &[f64], next: &mut [f64]) {
        next.fill(0.0);
        for ((&zu, to), p) in
            z.iter().zip(self.to.chunks_exact(self.width)).zip(self.p.chunks_exact(self.width))
        {
            if zu == 0.0 {
                continue;
            }
            for (&t, &pt) in to.iter().zip(p) {
                next[t as usize] += pt * zu;
            }
        }
    }
}

/// The discounted sweeps' layout: the model's rows padded to one width `K` (the longest row),
/// laid out `[s][k][a]` so that the four actions of a state are summed side by side, with `Σ_{s'} T[s,a,s'] r(s')` per `(s, a)`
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
    #[inline(always)]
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

/// `(m, e, Σe)` with `m = max_a Q(s,a)` and `e_a = exp(Q(s,a) − m)` (exactly 1 for the
/// maximum), so that `V = m + ln Σe` and `π_a = e_a / Σe`.
#[inline(always)]
fn shifted_exp(qa: &[f64; 4]) -> (f64, [f64; 4], f64) {
    let m = qa.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // Written out: `qa.map(..)` is not inlined (a call per element, no vectorisation).
    let e = [
        fast::exp_nonpositive(qa[0] - m),
        fast::exp_nonpositive(qa[1] - m),
        fast::exp_nonpositive(qa[2] - m),
        fast::exp_nonpositive(qa[3] - m),
    ];
    (m, e, (e[0] + e[1]) + (e[2] + e[3]))
}

/// `V(s)` of one soft backup, without `Q` or `π`.
#[inline(always)]
fn backup_value(ell: &Ell, gamma: f64, v: &[f64], s: usize) -> f64 {
    let (m, _, z) = shifted_exp(&ell.q_row(gamma, v, s));
    m + fast::ln(z)
}

/// `max_a Q(s,a)` by comparisons (one instruction each, where `f64::max` takes three to handle
/// NaN): the same value for any `Q` without NaN, and a NaN `Q` (only after an overflow of finite
/// rewards) makes `V` NaN either way.
#[inline(always)]
fn max4(qa: &[f64; 4]) -> f64 {
    let hi = |a: f64, b: f64| if a > b { a } else { b };
    hi(hi(qa[0], qa[1]), hi(qa[2], qa[3]))
}

/// `e_a = exp(Q(s,a) − m)` for `m = max_a Q(s,a)`: four independent chains
/// side by side, which the compiler vectorises as one (the table reads are four loads; a loop of
/// `exp` over a slice would need a gather, which the loop vectoriser declines on AVX targets).
#[inline(always)]
fn exp_shifted(qa: &[f64; 4], m: f64) -> [f64; 4] {
    [
        fast::exp_nonpositive(qa[0] - m),
        fast::exp_nonpositive(qa[1] - m),
        fast::exp_nonpositive(qa[2] - m),
        fast::exp_nonpositive(qa[3] - m),
    ]
}

/// Scratch of [`backup_all`]: the live states' rows packed together (`L × 4` and `L`).
struct Scratch {
    /// `exp(Q(s,a) − max_a Q(s,a))`.
    e: Vec<f64>,
    /// `max_a Q(s,a)`.
    m: Vec<f64>,
    /// `Σ_a e`.
    z: Vec<f64>,
    /// `ln Σ_a e`.
    lz: Vec<f64>,
}

impl Scratch {
    fn new(live: usize) -> Self {
        Self { e: vec![0.0; 4 * live], m: vec![0.0; live], z: vec![0.0; live], lz: vec![0.0; live] }
    }
}

/// One soft backup of every state from `w = r + γ V_next`, in passes over the live states' rows
/// packed together: `Q` and `e = exp(Q − max_a Q)` two states at a time (their eight actions
/// side by side), then `π = e / Σ_a e` state by state, then `ln Σ_a e` over all states (a loop
/// that vectorises) and `V = max + ln Σ_a e`. Terminal rows get `Q = 0` (left as they are: the
/// caller's arrays start at 0), `π = 1/4` and `V = 0` (left as is too). (Fusing the passes, or
/// moving the divisions into the `ln` pass, measured slower.)
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn backup_all(
    rows: &Rows,
    live: &[usize],
    terminal: &[usize],
    w: &[f64],
    q: &mut [f64],
    pi: &mut [f64],
    v: &mut [f64],
    scratch: &mut Scratch,
) {
    let Scratch { e, m, z, lz } = scratch;
    // Two states at a time: eight independent `exp` chains side by side.
    let mut i = 0;
    for ((pair, es), ms) in live.chunks_exact(2).zip(e.chunks_exact_mut(8)).zip(m.chunks_exact_mut(2)) {
        let (qa, qb) = (rows.q_row(i, w), rows.q_row(i + 1, w));
        q[4 * pair[0]..4 * pair[0] + 4].copy_from_slice(&qa);
        q[4 * pair[1]..4 * pair[1] + 4].copy_from_slice(&qb);
        let (ma, mb) = (max4(&qa), max4(&qb));
        let x =
            [qa[0] - ma, qa[1] - ma, qa[2] - ma, qa[3] - ma, qb[0] - mb, qb[1] - mb, qb[2] - mb, qb[3] - mb];
        let mut ex = [0.0; 8];
        for k in 0..8 {
            ex[k] = fast::exp_nonpositive(x[k]);
        }
        es.copy_from_slice(&ex);
        ms.copy_from_slice(&[ma, mb]);
        i += 2;
    }
    if let Some(&s) = live.get(i) {
        let qa = rows.q_row(i, w);
        q[4 * s..4 * s + 4].copy_from_slice(&qa);
        let mx = max4(&qa);
        e[4 * i..4 * i + 4].copy_from_slice(&exp_shifted(&qa, mx));
        m[i] = mx;
    }
    for ((&s, es), zs) in live.iter().zip(e.chunks_exact(4)).zip(z.iter_mut()) {
        let sum = (es[0] + es[1]) + (es[2] + es[3]);
        let inv = 1.0 / sum;
        let ps = &mut pi[4 * s..4 * s + 4];
        for a in 0..4 {
            ps[a] = es[a] * inv;
        }
        *zs = sum;
    }
    for (l, &zs) in lz.iter_mut().zip(z.iter()) {
        *l = fast::ln(zs);
    }
    for ((&s, &ms), &l) in live.iter().zip(m.iter()).zip(lz.iter()) {
        v[s] = ms + l;
    }
    for &s in terminal {
        pi[4 * s..4 * s + 4].fill(0.25);
    }
}

/// The finite-horizon backward pass: `V_t`, `Q_t` and `π_t` for `t = H−1 … 0` from `V_H = 0`,
/// into `values` (`H × S`), `q` and `policy` (`H × S × 4`; `q` and `values` zero on entry).
///
/// Compiled per instruction set (AVX-512, AVX2, AVX, NEON, baseline) and chosen at run time by
/// `multiversion`, as the decoder's forward pass is: the passes of [`backup_all`] (and its `exp`
/// and `ln`) vectorise four or eight lanes wide where the CPU allows, two in the portable
/// baseline. No floating-point contraction is enabled, so every version returns the same bits.
#[multiversion(targets(
    "x86_64+avx512f+avx512bw+avx512vl+avx512dq+avx2+fma",
    "x86_64+avx2+fma",
    "x86_64+avx",
    "aarch64+neon"
))]
#[allow(clippy::too_many_arguments)]
fn backward(
    rows: &Rows,
    push: Option<&Push>,
    live: &[usize],
    terminal: &[usize],
    r: &[f64],
    gamma: f64,
    values: &mut [f64],
    q: &mut [f64],
    policy: &mut [f64],
) -> Result<()> {
    let n = r.len();
    let mut scratch = Scratch::new(live.len());
    // Work (states backed up) since the last interruption check.
    let mut work = 0usize;
    // w = r + γ V_{t+1}, from V_H = 0; y = W w under wind.
    let mut w = r.to_vec();
    w.push(0.0);
    let mut y = vec![0.0; if push.is_some() { n + 1 } else { 0 }];
    for ((v_t, q_t), pi_t) in
        values.chunks_exact_mut(n).zip(q.chunks_exact_mut(4 * n)).zip(policy.chunks_exact_mut(4 * n)).rev()
    {
        let w_in = match push {
            Some(push) => {
                push.apply(&w, &mut y);
                &y
            }
            None => &w,
        };
        backup_all(rows, live, terminal, w_in, q_t, pi_t, v_t, &mut scratch);
        for ((wt, &rt), &vt) in w.iter_mut().zip(r).zip(v_t.iter()) {
            *wt = rt + gamma * vt;
        }
        work += n;
        if work >= INTERRUPT_EVERY {
            work = 0;
            limits::check_interrupt()?;
        }
    }
    Ok(())
}

/// The discounted Gauss–Seidel sweeps over the live states in place on `v`, until
/// `γ/(1−γ) · max |ΔV| < tol` or `max_iter` sweeps: `(sweeps, last residual)`. Compiled per
/// instruction set as [`backward`] is.
#[multiversion(targets(
    "x86_64+avx512f+avx512bw+avx512vl+avx512dq+avx2+fma",
    "x86_64+avx2+fma",
    "x86_64+avx",
    "aarch64+neon"
))]
fn sweeps(
    ell: &Ell,
    live: &[usize],
    gamma: f64,
    tol: f64,
    max_iter: usize,
    v: &mut [f64],
) -> Result<(usize, f64)> {
    let factor = if gamma > 0.0 { gamma / (1.0 - gamma) } else { 0.0 };
    let mut iterations = 0;
    let mut residual = f64::INFINITY;
    let mut work = 0usize;
    while iterations < max_iter {
        work += live.len().max(1);
        if work >= INTERRUPT_EVERY {
            work = 0;
            limits::check_interrupt()?;
        }
        iterations += 1;
        residual = 0.0;
        for &s in live {
            let new = backup_value(ell, gamma, v, s);
            residual = f64::max(residual, (new - v[s]).abs());
            v[s] = new;
        }
        if residual * factor < tol {
            break;
        }
    }
    Ok((iterations, residual))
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
    let r = reward.entry_rewards(world)?;
    let r: &[f64] = &r;
    let map = world.map();
    let n = world.n_states();
    let gamma = params.gamma;
    let (live, terminal): (Vec<usize>, Vec<usize>) = (0..n).partition(|&s| !map.is_terminal(s));
    match params.horizon {
        Some(h) => {
            // H × S values and H × S × 4 Q and π: sized from the caller's horizon, so checked
            // against the size policy before anything is allocated.
            let hn4 = limits::checked_product(
                "soft value iteration's Q (horizon × states × 4 f64 entries)",
                h,
                4 * n,
                limits::MAX_BUFFER_BYTES / std::mem::size_of::<f64>(),
            )?;
            let hn = hn4 / 4;
            let mut values = limits::try_filled("soft value iteration's values (horizon × states)", hn, 0.0)?;
            let mut q = limits::try_filled("soft value iteration's Q (horizon × states × 4)", hn4, 0.0)?;
            let mut policy =
                limits::try_filled("soft value iteration's policy (horizon × states × 4)", hn4, 0.0)?;
            match Push::new(world, &live)? {
                Some((moves, push)) => backward(
                    &moves,
                    Some(&push),
                    &live,
                    &terminal,
                    r,
                    gamma,
                    &mut values,
                    &mut q,
                    &mut policy,
                )?,
                None => {
                    let rows = Rows::new(world, &live);
                    backward(&rows, None, &live, &terminal, r, gamma, &mut values, &mut q, &mut policy)?;
                }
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
            // Gauss–Seidel reads V as it changes: the padded layout (one entry per model entry,
            // no per-target re-reads) is the faster one on deterministic maps, where the grouped
            // one would do four times the work.
            let ell = Ell::new(world, r);
            let (iterations, residual) = sweeps(&ell, &live, gamma, params.tol, params.max_iter, &mut v)?;
            let factor = if gamma > 0.0 { gamma / (1.0 - gamma) } else { 0.0 };
            if residual.is_nan() || residual * factor >= params.tol {
                return Err(Error::NotConverged { iterations, residual, tol: params.tol });
            }
            // Q and π from the final V (the backup's own V, within the tolerance of it, is
            // dropped).
            let rows = Rows::new(world, &live);
            let mut scratch = Scratch::new(live.len());
            let mut v_last = vec![0.0; n];
            let w: Vec<f64> = r.iter().zip(&v).map(|(&rt, &vt)| rt + gamma * vt).chain([0.0]).collect();
            backup_all(&rows, &live, &terminal, &w, &mut q, &mut policy, &mut v_last, &mut scratch);
            Ok(SoftValueIteration { horizon: None, n_states: n, values: v, q, policy, iterations, residual })
        }
    }
}

/// Checks a stochastic policy: `S × 4` (stationary) or, with a horizon, `H × S × 4`
/// (time-indexed); every row a distribution (within 1e-9). Returns the number of slices.
fn check_stochastic(policy: &[f64], n: usize, horizon: Option<usize>) -> Result<usize> {
    let slices = if policy.len() == 4 * n {
        1
    } else if let Some(h) = horizon.filter(|&h| policy.len() as u128 == h as u128 * 4 * n as u128) {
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
    // A branch-free pass first; the row at fault is looked for only when it fails.
    if all_distributions(policy) {
        return Ok(slices);
    }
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

/// Whether every row of four is a distribution within 1e-9, branch-free (every entry ≥ 0 rules
/// out NaN and −∞, a sum within 1e-9 of 1 rules out +∞). Compiled per instruction set as
/// [`backward`] is.
#[multiversion(targets(
    "x86_64+avx512f+avx512bw+avx512vl+avx512dq+avx2+fma",
    "x86_64+avx2+fma",
    "x86_64+avx",
    "aarch64+neon"
))]
fn all_distributions(policy: &[f64]) -> bool {
    policy.chunks_exact(4).fold(true, |ok, row| {
        let sum: f64 = row.iter().sum();
        ok & (row[0] >= 0.0)
            & (row[1] >= 0.0)
            & (row[2] >= 0.0)
            & (row[3] >= 0.0)
            & ((sum - 1.0).abs() <= 1e-9)
    })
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
    match Push::new(world, &live)? {
        Some((moves, push)) => {
            occupancy_sum(&moves, Some(&push), &live, policy, slices, gamma, horizon, map.start())
        }
        None => {
            occupancy_sum(&Rows::new(world, &live), None, &live, policy, slices, gamma, horizon, map.start())
        }
    }
}

/// The power series of [`state_occupancy`] on checked input (`slices` policy slices of `S × 4`).
/// Not compiled per instruction set: the wider versions of its scattered adds were slower.
#[allow(clippy::too_many_arguments)]
fn occupancy_sum(
    rows: &Rows,
    push: Option<&Push>,
    live: &[usize],
    policy: &[f64],
    slices: usize,
    gamma: f64,
    horizon: Option<usize>,
    start: usize,
) -> Result<Vec<f64>> {
    let n = policy.len() / (4 * slices);
    let mut d = vec![0.0; n];
    // One more entry, the sink of the rows' padding (it stays 0).
    let mut x = vec![0.0; n + 1];
    let mut next = vec![0.0; n + 1];
    let mut moved = vec![0.0; if push.is_some() { n + 1 } else { 0 }];
    let mut step = |pi: &[f64], x: &[f64], next: &mut [f64]| match push {
        Some(push) => {
            rows.propagate(live, pi, gamma, x, &mut moved);
            push.push(&moved, next);
        }
        None => rows.propagate(live, pi, gamma, x, next),
    };
    x[start] = 1.0;
    // Steps between two interruption checks (each step touches every state).
    let check_every = (INTERRUPT_EVERY / n.max(1)).max(1);
    match horizon {
        Some(h) => {
            for t in 0..=h {
                if t % check_every == check_every - 1 {
                    limits::check_interrupt()?;
                }
                d.iter_mut().zip(&x).for_each(|(d, x)| *d += x);
                if t == h {
                    break;
                }
                let slice = if slices == 1 { 0 } else { t };
                let pi = &policy[slice * 4 * n..(slice + 1) * 4 * n];
                step(pi, &x, &mut next);
                std::mem::swap(&mut x, &mut next);
            }
            Ok(d)
        }
        None => {
            let factor = if gamma > 0.0 { gamma / (1.0 - gamma) } else { 0.0 };
            for t in 0..MAX_TERMS {
                if t % check_every == check_every - 1 {
                    limits::check_interrupt()?;
                }
                let mut mass = 0.0;
                for (d, &xs) in d.iter_mut().zip(&x) {
                    *d += xs;
                    mass += xs;
                }
                if mass * factor < OCCUPANCY_TOL {
                    return Ok(d);
                }
                step(policy, &x, &mut next);
                std::mem::swap(&mut x, &mut next);
            }
            let left: f64 = x.iter().sum();
            Err(Error::NotConverged { iterations: MAX_TERMS, residual: left, tol: OCCUPANCY_TOL })
        }
    }
}

/// `exp` and `ln` of the soft backup: written out (no libm call) so that the backup's loops over
/// a step's rows vectorise; as accurate as libm's to about an ulp (checked in the tests below).
mod fast {
    /// `1.5 · 2⁵²`: adding it to an `f64` of magnitude below `2⁵¹` rounds to the nearest integer,
    /// which then sits in the low bits of the sum's representation.
    const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;
    /// `ln 2` split in two (fdlibm's): `k · LN2_HI` is exact for the `|k| < 2¹¹` that occur here.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

    /// The bits of `2^(j/64)`, `j = 0 … 63`, each correctly rounded (computed with 50 digits).
    const EXP2_64THS: [u64; 64] = [
        0x3ff0000000000000,
        0x3ff02c9a3e778061,
        0x3ff059b0d3158574,
        0x3ff0874518759bc8,
        0x3ff0b5586cf9890f,
        0x3ff0e3ec32d3d1a2,
        0x3ff11301d0125b51,
        0x3ff1429aaea92de0,
        0x3ff172b83c7d517b,
        0x3ff1a35beb6fcb75,
        0x3ff1d4873168b9aa,
        0x3ff2063b88628cd6,
        0x3ff2387a6e756238,
        0x3ff26b4565e27cdd,
        0x3ff29e9df51fdee1,
        0x3ff2d285a6e4030b,
        0x3ff306fe0a31b715,
        0x3ff33c08b26416ff,
        0x3ff371a7373aa9cb,
        0x3ff3a7db34e59ff7,
        0x3ff3dea64c123422,
        0x3ff4160a21f72e2a,
        0x3ff44e086061892d,
        0x3ff486a2b5c13cd0,
        0x3ff4bfdad5362a27,
        0x3ff4f9b2769d2ca7,
        0x3ff5342b569d4f82,
        0x3ff56f4736b527da,
        0x3ff5ab07dd485429,
        0x3ff5e76f15ad2148,
        0x3ff6247eb03a5585,
        0x3ff6623882552225,
        0x3ff6a09e667f3bcd,
        0x3ff6dfb23c651a2f,
        0x3ff71f75e8ec5f74,
        0x3ff75feb564267c9,
        0x3ff7a11473eb0187,
        0x3ff7e2f336cf4e62,
        0x3ff82589994cce13,
        0x3ff868d99b4492ed,
        0x3ff8ace5422aa0db,
        0x3ff8f1ae99157736,
        0x3ff93737b0cdc5e5,
        0x3ff97d829fde4e50,
        0x3ff9c49182a3f090,
        0x3ffa0c667b5de565,
        0x3ffa5503b23e255d,
        0x3ffa9e6b5579fdbf,
        0x3ffae89f995ad3ad,
        0x3ffb33a2b84f15fb,
        0x3ffb7f76f2fb5e47,
        0x3ffbcc1e904bc1d2,
        0x3ffc199bdd85529c,
        0x3ffc67f12e57d14b,
        0x3ffcb720dcef9069,
        0x3ffd072d4a07897c,
        0x3ffd5818dcfba487,
        0x3ffda9e603db3285,
        0x3ffdfc97337b9b5f,
        0x3ffe502ee78b3ff6,
        0x3ffea4afa2a490da,
        0x3ffefa1bee615a27,
        0x3fff50765b6e4540,
        0x3fffa7c1819e90d8,
    ];

    /// `eˣ` for `x ≤ 0` to within 1 ulp (2 in the subnormal range), branch-free so that a loop
    /// of it vectorises: `x = (64m + j) ln2/64 + r` with `|r| ≤ ln2/128`, `eˣ = 2^m 2^(j/64) eʳ`,
    /// `2^(j/64)` from a table and `eʳ − 1` by its Taylor polynomial of degree 5 (truncation
    /// below 2⁻⁵⁴ relative). Results that would be subnormal are formed `2⁵¹²` higher and scaled
    /// back by one multiplication (one rounding); below −746 it is 0; NaN stays NaN. The domain
    /// `x ≤ 0` is all the soft backup needs (`Q − max Q`). Checked against `f64::exp` in this
    /// module's tests.
    #[inline(always)]
    pub(crate) fn exp_nonpositive(x: f64) -> f64 {
        debug_assert!(x <= 0.0 || x.is_nan(), "exp_nonpositive({x})");
        // Comparisons (not f64::max/min) keep a NaN.
        let x = if x < -746.0 { -746.0 } else { x };
        let tiny = x < -700.0;
        let t = x * (64.0 * std::f64::consts::LOG2_E) + ROUND_MAGIC;
        let kf = t - ROUND_MAGIC;
        let r = (x - kf * (LN2_HI / 64.0)) - kf * (LN2_LO / 64.0);
        let k = (t.to_bits() as i64).wrapping_sub(ROUND_MAGIC.to_bits() as i64);
        let j = (k & 63) as usize;
        // 2^m 2^(j/64) by adding m = (k − j)/64 to the exponent field ((k − j) << 46 is m << 52),
        // 512 more for a result in the subnormal range.
        let lift = if tiny { 512i64 << 52 } else { 0 };
        let m = (k - j as i64).wrapping_shl(46).wrapping_add(lift);
        let scale = f64::from_bits((EXP2_64THS[j] as i64).wrapping_add(m) as u64);
        let r2 = r * r;
        let p = r + r2 * ((0.5 + r * (1.0 / 6.0)) + r2 * (1.0 / 24.0 + r * (1.0 / 120.0)));
        (scale + scale * p) * if tiny { f64::from_bits((1023 - 512) << 52) } else { 1.0 }
    }

    /// `ln z` for a positive normal `z` to within about 1 ulp, branch-free (fdlibm's scheme
    /// with the series in place of its minimax polynomial): `z = 2ᵏ (1 + f)` with
    /// `1 + f ∈ [√½, √2)`, `s = f/(2 + f)`, `ln(1 + f) = 2 atanh s = f − f²/2 + s (f²/2 + R)`,
    /// `R = Σ_{j≥1} 2 s²ʲ/(2j + 1)` to `s¹⁸` (`|s| ≤ 0.1716`, truncation below 2⁻⁵⁵ relative);
    /// `f` is exact, so the error is that of the small corrections. NaN stays NaN; zero,
    /// negative, subnormal or infinite `z` are outside its domain (the soft backup only takes the
    /// log of a sum in `[1, 4]`).
    #[inline(always)]
    pub(crate) fn ln(z: f64) -> f64 {
        const MANTISSA: u64 = (1 << 52) - 1;
        let bits = z.to_bits();
        // The unbiased exponent as an f64 without an integer conversion (which would not
        // vectorise): 2⁵² + e read from the bits, then 2⁵² + 1023 taken off.
        let mut k = f64::from_bits(0x4330_0000_0000_0000 | ((bits >> 52) & 0x7ff))
            - (4_503_599_627_370_496.0 + 1023.0);
        let mut m = f64::from_bits((bits & MANTISSA) | 1.0f64.to_bits());
        let big = m > std::f64::consts::SQRT_2;
        m = if big { m * 0.5 } else { m };
        k += if big { 1.0 } else { 0.0 };
        let f = m - 1.0;
        let s = f / (2.0 + f);
        let s2 = s * s;
        let mut r = 2.0 / 19.0;
        for c in [2.0 / 17.0, 2.0 / 15.0, 2.0 / 13.0, 2.0 / 11.0, 2.0 / 9.0, 2.0 / 7.0, 2.0 / 5.0, 2.0 / 3.0]
        {
            r = r * s2 + c;
        }
        r *= s2;
        let hfsq = 0.5 * f * f;
        // `z − z` carries a NaN along (0 otherwise).
        #[allow(clippy::eq_op)]
        let nan_carry = z - z;
        (k * LN2_HI - ((hfsq - (s * (hfsq + r) + k * LN2_LO)) - f)) + nan_carry
    }

    #[cfg(test)]
    mod tests {
        /// Distance in units in the last place.
        fn ulps(a: f64, b: f64) -> u64 {
            (a.to_bits() as i64).abs_diff(b.to_bits() as i64)
        }

        #[test]
        fn exp_of_nonpositive_arguments_is_within_an_ulp_of_libm() {
            for i in 0..=2_000_000 {
                let x = -746.0 * f64::from(i) / 2e6;
                let (got, want) = (super::exp_nonpositive(x), x.exp());
                let d = ulps(got, want);
                // One more in the subnormals, where the last scaling rounds once more.
                let tol = if want < f64::MIN_POSITIVE { 2 } else { 1 };
                assert!(d <= tol, "exp({x:e}) = {got:e}, libm {want:e} ({d} ulps)");
            }
            for x in [0.0, -0.0, -1e-300, -1e-17, -0.5, -0.34657359, -700.0, -708.3964185322641, -745.1] {
                assert!(ulps(super::exp_nonpositive(x), x.exp()) <= 1, "exp({x:e})");
            }
            assert_eq!(super::exp_nonpositive(0.0), 1.0);
            assert_eq!(super::exp_nonpositive(-750.0), 0.0);
            assert_eq!(super::exp_nonpositive(f64::NEG_INFINITY), 0.0);
            assert!(super::exp_nonpositive(f64::NAN).is_nan());
        }

        #[test]
        fn ln_is_within_an_ulp_of_libm() {
            for i in 0..=2_000_000 {
                let z = 1.0 + 3.0 * f64::from(i) / 2e6;
                let (got, want) = (super::ln(z), z.ln());
                assert!(ulps(got, want) <= 1, "ln({z}) = {got:e}, libm {want:e}");
            }
            for z in [1.0, 1.0 + f64::EPSILON, 2.0, 4.0, std::f64::consts::SQRT_2, 1e-300, 1e300, 0.3] {
                let (got, want) = (super::ln(z), z.ln());
                assert!(
                    ulps(got, want) <= 1 || (got - want).abs() < 1e-300,
                    "ln({z}) = {got:e}, libm {want:e}"
                );
            }
            assert_eq!(super::ln(1.0), 0.0);
            assert!(super::ln(f64::NAN).is_nan());
        }
    }
}
