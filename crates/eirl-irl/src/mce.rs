//! Maximum-causal-entropy IRL (Ziebart et al. 2010) on the exact model.
//!
//! The learner's reward is `r(s') = φ(s')ᵀw`, paid on entering `s'`; its soft-optimal policy
//! `π_w` comes from [`eirl_rl::soft_value_iteration`] (discounted, or with a horizon `H`) and its
//! state occupancy `D_w` from [`eirl_rl::state_occupancy`], both with the conventions of the
//! crate docs. The demonstrations give `μ_E = Φᵀ d_E`, `d_E(s)` the mean over trajectories of
//! `Σ_t γ^t 1{s_t = s}` (`t = 0` at the start state).
//!
//! The objective is the MCE dual, concave in `w`:
//! `L(w) = wᵀ(μ_E − φ(s₀)) − γ·V_w(s₀) − (λ/2)‖w‖²` with gradient
//! `∇L = μ_E − Φᵀ D_w − λw` (the occupancy-matching condition at `λ = 0`). On a deterministic
//! world `L` is `γ` times the mean discounted log-likelihood `Σ_t γ^t log π_t(a_t|s_t)` of the
//! demonstrations (plus the L2 term). `−L` is minimised by L-BFGS (memory 10, backtracking Armijo
//! line search, see `lbfgs.rs`) from `w = 0` (the uniform policy), until `‖∇L‖₂ ≤ grad_tol`.
//!
//! MaxEnt over paths (Ziebart et al. 2008) weights each path by `exp(Σ r)` including the
//! randomness of the dynamics; on a deterministic world it is this same backup, on a stochastic
//! one it lets the agent "choose" its outcomes and is not a causal model, so only MCE is offered.

use crate::demonstrations::Demonstrations;
use crate::error::{Error, Result};
use crate::features::{Features, dot};
use crate::lbfgs::{Eval, LbfgsStatus, minimize};
use eirl_gridworld::GridWorld;
use eirl_rl::{SoftValueIteration, SoftViParams, greedy_policy, soft_value_iteration_from, state_occupancy};
use std::time::Instant;

/// Weights past this size in the sup norm end a run with [`Error::Diverged`].
pub const MCE_MAX_WEIGHT: f64 = 1e9;

/// Hyperparameters of [`mce_irl`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MceParams {
    /// Discount `γ`: `[0, 1)` discounted, `[0, 1]` with a horizon. Default 0.9 (docs/method.md §10).
    pub gamma: f64,
    /// `None`: discounted, infinite horizon; `Some(H)`: finite horizon `H ≥ 1` (every
    /// demonstration must have at most `H` steps). Default `None`.
    pub horizon: Option<usize>,
    /// L2 regularisation `λ ≥ 0`. Default 0 (our choice).
    pub l2: f64,
    /// Stop when `‖∇L‖₂ ≤ grad_tol`. Default 1e-6 (our choice; μ is of order `1/(1−γ)`).
    pub grad_tol: f64,
    /// At most this many L-BFGS iterations. Default 500 (our choice; the default features need
    /// a few dozen).
    pub max_iter: usize,
    /// L-BFGS memory (curvature pairs kept). Default 10 (our choice, the usual 3–20).
    pub memory: usize,
    /// Tolerance of the discounted soft value iteration. Default 1e-12 (our choice: far below
    /// `grad_tol`).
    pub soft_tol: f64,
}

impl Default for MceParams {
    fn default() -> Self {
        Self {
            gamma: 0.9,
            horizon: None,
            l2: 0.0,
            grad_tol: 1e-6,
            max_iter: 500,
            memory: 10,
            soft_tol: 1e-12,
        }
    }
}

impl MceParams {
    /// Checks every field before any work.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field (a horizon of 0 among them).
    pub fn check(&self) -> Result<()> {
        self.soft_params().check()?;
        let bad = |name: &'static str, value: f64, why: &'static str| Error::InvalidParameter {
            name,
            value: value.to_string(),
            why,
        };
        if !(self.l2 >= 0.0 && self.l2.is_finite()) {
            return Err(bad("l2", self.l2, "the L2 weight must be finite and non-negative"));
        }
        if !(self.grad_tol > 0.0 && self.grad_tol.is_finite()) {
            return Err(bad("grad_tol", self.grad_tol, "the gradient tolerance must be positive"));
        }
        if self.max_iter == 0 {
            return Err(bad("max_iter", 0.0, "at least one iteration is needed"));
        }
        if self.memory == 0 {
            return Err(bad("memory", 0.0, "L-BFGS needs at least one curvature pair"));
        }
        Ok(())
    }

    fn soft_params(&self) -> SoftViParams {
        SoftViParams {
            gamma: self.gamma,
            horizon: self.horizon,
            tol: self.soft_tol,
            ..SoftViParams::default()
        }
    }
}

/// How an MCE run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MceStatus {
    /// `‖∇L‖₂ ≤ grad_tol`.
    Converged,
    /// `max_iter` iterations above `grad_tol`.
    MaxIterations,
    /// The line search found no decrease: the gradient is at the level of round-off but above
    /// `grad_tol` (raise `grad_tol`, or add L2 when `μ_E` is on the edge of what the model can do).
    LineSearchFailed,
}

impl MceStatus {
    /// `"converged"`, `"max_iterations"` or `"line_search_failed"`.
    pub fn as_str(self) -> &'static str {
        match self {
            MceStatus::Converged => "converged",
            MceStatus::MaxIterations => "max_iterations",
            MceStatus::LineSearchFailed => "line_search_failed",
        }
    }
}

/// One accepted iterate of an MCE run (iterate 0 is the start, `w = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MceIterate {
    /// `‖∇L(w)‖₂`.
    pub grad_norm: f64,
    /// The dual objective `L(w)` (see the module docs).
    pub objective: f64,
    /// The mean over demonstrations of `Σ_t log π_t(a_t|s_t)` (undiscounted).
    pub log_likelihood: f64,
}

/// The report of [`mce_irl`].
#[derive(Debug, Clone, PartialEq)]
pub struct MceReport {
    /// The learned weights `w`.
    pub w: Vec<f64>,
    /// How the run ended.
    pub status: MceStatus,
    /// L-BFGS iterations made.
    pub iterations: usize,
    /// `‖∇L(w)‖₂` at the end.
    pub grad_norm: f64,
    /// `∇L(w) = μ_E − Φᵀ D_w − λw` at the end.
    pub gradient: Vec<f64>,
    /// `μ_E`.
    pub mu_expert: Vec<f64>,
    /// `Φᵀ D_w`, the learner's feature expectations at the end.
    pub mu_learner: Vec<f64>,
    /// One entry per accepted iterate, the start first.
    pub history: Vec<MceIterate>,
    /// The soft solution for the final `w` (its stochastic policy, values and Q).
    pub soft: SoftValueIteration,
    /// The state occupancy `D_w` of the final policy.
    pub occupancy: Vec<f64>,
    /// Soft backups plus occupancies computed (line-search trials included).
    pub evaluations: usize,
    /// Wall time of the run in seconds.
    pub total_time: f64,
}

impl MceReport {
    /// The stochastic policy `π` (`S × 4`; with a horizon `H × S × 4`, `π_t` at time `t`).
    pub fn policy(&self) -> &[f64] {
        &self.soft.policy
    }

    /// The greedy policy of the soft `Q` (of `Q_0` with a horizon): one action per state,
    /// lowest action index among exact maxima.
    pub fn greedy_policy(&self) -> Vec<u8> {
        greedy_policy(self.soft.q_at(0))
    }

    /// The learned state reward `r(s) = wᵀφ(s)`.
    ///
    /// # Errors
    /// [`Error::BadFeatures`] when `features` are not the ones the run used.
    pub fn state_reward(&self, features: &Features) -> Result<Vec<f64>> {
        features.state_reward(&self.w)
    }
}

/// `d_E(s)`: the mean over trajectories of `Σ_t γ^t 1{s_t = s}`.
fn empirical_occupancy(demos: &Demonstrations, n: usize, gamma: f64) -> Vec<f64> {
    let mut d = vec![0.0; n];
    for traj in &demos.trajectories {
        let mut g = 1.0;
        for s in traj.states() {
            d[s] += g;
            g *= gamma;
        }
    }
    let scale = 1.0 / demos.len() as f64;
    d.iter_mut().for_each(|x| *x *= scale);
    d
}

/// The mean over trajectories of `Σ_t log π_t(a_t|s_t)`.
fn log_likelihood(demos: &Demonstrations, soft: &SoftValueIteration) -> f64 {
    let slices = soft.steps();
    let total: f64 = demos
        .trajectories
        .iter()
        .map(|traj| {
            traj.steps
                .iter()
                .enumerate()
                .map(|(t, st)| soft.policy_at(t.min(slices - 1))[4 * st.s + usize::from(st.a)].ln())
                .sum::<f64>()
        })
        .sum();
    total / demos.len() as f64
}

/// What one evaluation keeps besides the objective and gradient.
struct Point {
    soft: SoftValueIteration,
    occupancy: Vec<f64>,
    mu: Vec<f64>,
}

/// Maximum-causal-entropy IRL of the weights `w` of `r(s') = φ(s')ᵀw` from `demos` on `world`
/// (see the module docs for the objective and the optimiser).
///
/// The demonstrations are validated against the world (start state, positive model
/// probability of every transition, nothing after a terminal state) and, with a horizon, must
/// have at most `H` steps each.
///
/// # Errors
/// [`Error::InvalidParameter`] from [`MceParams::check`]; [`Error::BadFeatures`] when `features`
/// do not fit the map; [`Error::NoDemonstrations`] or [`Error::InvalidTrajectory`] for
/// demonstrations that do not fit the world or the horizon; [`Error::Diverged`] when the
/// objective or gradient stops being finite or the weights grow past [`MCE_MAX_WEIGHT`]; errors
/// of the soft backup ([`Error::Rl`]); [`Error::GridWorld`] with `Interrupted` when the
/// caller's stop flag is set (checked before every evaluation). A run that ends above `grad_tol` is not an error: its
/// [`MceReport::status`] says so.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_irl::{Demonstrations, Features, MceParams, MceStatus, mce_irl};
/// let world = GridWorld::deterministic(GridMap::builtin("4x4").unwrap()).unwrap();
/// let demos = Demonstrations::from_actions(&world, &["RRDDDR", "DDRRDR"]).unwrap();
/// let phi = Features::default_for(world.map());
/// let params = MceParams { l2: 0.01, ..MceParams::default() };
/// let report = mce_irl(&world, &phi, &demos, &params).unwrap();
/// assert_eq!(report.status, MceStatus::Converged);
/// assert!(report.grad_norm <= 1e-6);
/// ```
pub fn mce_irl(
    world: &GridWorld,
    features: &Features,
    demos: &Demonstrations,
    params: &MceParams,
) -> Result<MceReport> {
    let start = Instant::now();
    params.check()?;
    features.check_map(world.map())?;
    demos.validate(world)?;
    if let Some(h) = params.horizon
        && let Some((i, t)) = demos.trajectories.iter().enumerate().find(|(_, t)| t.steps.len() > h)
    {
        return Err(Error::InvalidTrajectory {
            trajectory: i,
            step: h,
            why: format!("it has {} steps, more than the horizon {h}", t.steps.len()),
        });
    }
    let n = world.n_states();
    let (gamma, l2) = (params.gamma, params.l2);
    let soft_params = params.soft_params();
    let mu_e = features.weighted_sum(&empirical_occupancy(demos, n, gamma));
    let s0 = world.map().start();
    let phi0 = features.row(s0).to_vec();
    let target: Vec<f64> = mu_e.iter().zip(&phi0).map(|(m, p)| m - p).collect();
    let evaluations = std::cell::Cell::new(0usize);
    let accepted = std::cell::Cell::new(0usize);
    let mut history = Vec::new();

    // f(w) = −L(w), ∇f = Φᵀ D_w − μ_E + λw. Each discounted soft backup starts from the values
    // of the previous evaluation (same accuracy, fewer sweeps).
    let mut warm: Option<Vec<f64>> = None;
    let eval = |w: &[f64]| -> Result<Eval<Point>> {
        evaluations.set(evaluations.get() + 1);
        eirl_gridworld::limits::check_interrupt()?;
        if let Some(j) = w.iter().position(|x| x.is_nan() || x.abs() > MCE_MAX_WEIGHT) {
            return Err(Error::Diverged {
                iteration: accepted.get(),
                why: format!(
                    "weight {j} reached {:e}: the demonstrations' feature expectations may lie outside what \
                     the model can produce (add L2 regularisation)",
                    w[j]
                ),
            });
        }
        let r = features.state_reward(w)?;
        let soft = soft_value_iteration_from(world, &r, &soft_params, warm.as_deref())?;
        if params.horizon.is_none() {
            warm = Some(soft.values.clone());
        }
        let occupancy = state_occupancy(world, &soft.policy, gamma, params.horizon)?;
        let mu = features.weighted_sum(&occupancy);
        let v0 = soft.values_at(0)[s0];
        let ww = dot(w, w);
        let f = -(dot(w, &target) - gamma * v0 - 0.5 * l2 * ww);
        let g: Vec<f64> = (0..w.len()).map(|j| mu[j] - mu_e[j] + l2 * w[j]).collect();
        if !f.is_finite() || g.iter().any(|x| !x.is_finite()) {
            return Err(Error::Diverged {
                iteration: accepted.get(),
                why: format!("the objective or its gradient is not finite (objective {f})"),
            });
        }
        Ok(Eval { f, g, extra: Point { soft, occupancy, mu } })
    };
    let on_iterate = |k: usize, _: &[f64], e: &Eval<Point>| -> Result<()> {
        accepted.set(k);
        history.push(MceIterate {
            grad_norm: dot(&e.g, &e.g).sqrt(),
            objective: -e.f,
            log_likelihood: log_likelihood(demos, &e.extra.soft),
        });
        Ok(())
    };
    let result =
        minimize(vec![0.0; features.k()], params.memory, params.grad_tol, params.max_iter, eval, on_iterate)?;
    let status = match result.status {
        LbfgsStatus::Converged => MceStatus::Converged,
        LbfgsStatus::MaxIterations => MceStatus::MaxIterations,
        LbfgsStatus::LineSearchFailed => MceStatus::LineSearchFailed,
    };
    let gradient: Vec<f64> = result.at.g.iter().map(|g| -g).collect();
    let Point { soft, occupancy, mu } = result.at.extra;
    Ok(MceReport {
        w: result.x,
        status,
        iterations: result.iterations,
        grad_norm: dot(&gradient, &gradient).sqrt(),
        gradient,
        mu_expert: mu_e,
        mu_learner: mu,
        history,
        soft,
        occupancy,
        evaluations: evaluations.get(),
        total_time: start.elapsed().as_secs_f64(),
    })
}

/// One map of [`mce_irl_pooled`]: its world, features (the same `k` on every map), the
/// demonstrations made on it, and its weight in the pooled objective.
#[derive(Debug, Clone, Copy)]
pub struct MceMap<'a> {
    /// The world the demonstrations were made in.
    pub world: &'a GridWorld,
    /// Its state features.
    pub features: &'a Features,
    /// The demonstrations on it.
    pub demos: &'a Demonstrations,
    /// Its weight `ω_m > 0` (e.g. its share of the trajectories).
    pub weight: f64,
}

/// The result of [`mce_irl_pooled`].
#[derive(Debug, Clone, PartialEq)]
pub struct PooledMceReport {
    /// The learned weights.
    pub w: Vec<f64>,
    /// How the run ended.
    pub status: MceStatus,
    /// L-BFGS iterations.
    pub iterations: usize,
    /// `‖∇L‖₂` at the end.
    pub grad_norm: f64,
    /// The pooled objective `L(w) = Σ_m ω_m L_m(w)` at the end.
    pub objective: f64,
    /// Objective evaluations made.
    pub evaluations: usize,
}

/// The pooled MCE objective `f(w) = −Σ_m ω_m L_m(w) + (λ/2)‖w‖²` and its gradient; each map's
/// soft values are warm-started from `warm` (the previous call's) when discounted.
fn pooled_objective(
    maps: &[MceMap<'_>],
    targets: &[(Vec<f64>, Vec<f64>)],
    params: &MceParams,
    w: &[f64],
    warm: &mut [Option<Vec<f64>>],
) -> Result<(f64, Vec<f64>)> {
    eirl_gridworld::limits::check_interrupt()?;
    let soft_params = params.soft_params();
    let mut f = 0.5 * params.l2 * dot(w, w);
    let mut g: Vec<f64> = w.iter().map(|x| params.l2 * x).collect();
    for ((m, (mu_e, target)), warm) in maps.iter().zip(targets).zip(warm.iter_mut()) {
        let r = m.features.state_reward(w)?;
        let soft = soft_value_iteration_from(m.world, &r, &soft_params, warm.as_deref())?;
        let occupancy = state_occupancy(m.world, &soft.policy, params.gamma, params.horizon)?;
        let mu = m.features.weighted_sum(&occupancy);
        let v0 = soft.values_at(0)[m.world.map().start()];
        if params.horizon.is_none() {
            *warm = Some(soft.values);
        }
        f -= m.weight * (dot(w, target) - params.gamma * v0);
        g.iter_mut().zip(mu.iter().zip(mu_e)).for_each(|(g, (a, b))| *g += m.weight * (a - b));
    }
    if !f.is_finite() || g.iter().any(|x| !x.is_finite()) {
        return Err(Error::Diverged {
            iteration: 0,
            why: format!("the pooled objective or its gradient is not finite (objective {f})"),
        });
    }
    Ok((f, g))
}

/// Checks the pooled maps and returns each map's `(μ_E, μ_E − φ(s₀))`.
fn pooled_targets(maps: &[MceMap<'_>], params: &MceParams) -> Result<Vec<(Vec<f64>, Vec<f64>)>> {
    params.check()?;
    crate::features::pooled_k(maps.iter().map(|m| (m.features, m.world.map())))?;
    maps.iter()
        .map(|m| {
            if !(m.weight > 0.0 && m.weight.is_finite()) {
                return Err(Error::InvalidParameter {
                    name: "weight",
                    value: m.weight.to_string(),
                    why: "each map's weight must be positive and finite",
                });
            }
            m.demos.validate(m.world)?;
            if let Some(h) = params.horizon
                && let Some((i, t)) = m.demos.trajectories.iter().enumerate().find(|(_, t)| t.steps.len() > h)
            {
                return Err(Error::InvalidTrajectory {
                    trajectory: i,
                    step: h,
                    why: format!("it has {} steps, more than the horizon {h}", t.steps.len()),
                });
            }
            let mu_e =
                m.features.weighted_sum(&empirical_occupancy(m.demos, m.world.n_states(), params.gamma));
            let phi0 = m.features.row(m.world.map().start());
            let target = mu_e.iter().zip(phi0).map(|(a, b)| a - b).collect();
            Ok((mu_e, target))
        })
        .collect()
}

/// Maximum-causal-entropy IRL of one `w` from demonstrations on several maps: the weighted sum
/// of the maps' objectives (each as in [`mce_irl`]) is maximised by the same L-BFGS. With one map
/// of weight 1 it reaches the same optimum as [`mce_irl`].
///
/// # Errors
/// As [`mce_irl`]; [`Error::InvalidParameter`] for no map or a weight that is not positive and
/// finite; [`Error::BadFeatures`] when the maps' `k` differ.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_irl::{Demonstrations, Features, MceMap, MceParams, mce_irl, mce_irl_pooled};
/// let world = GridWorld::deterministic(GridMap::builtin("4x4").unwrap()).unwrap();
/// let demos = Demonstrations::from_actions(&world, &["RRDDDR", "DDRRDR"]).unwrap();
/// let phi = Features::default_for(world.map());
/// let params = MceParams { l2: 0.01, ..MceParams::default() };
/// let one = mce_irl(&world, &phi, &demos, &params).unwrap();
/// let pooled = mce_irl_pooled(&[MceMap { world: &world, features: &phi, demos: &demos, weight: 1.0 }], &params).unwrap();
/// assert!(one.w.iter().zip(&pooled.w).all(|(a, b)| (a - b).abs() < 1e-4));
/// ```
pub fn mce_irl_pooled(maps: &[MceMap<'_>], params: &MceParams) -> Result<PooledMceReport> {
    let targets = pooled_targets(maps, params)?;
    let k = maps[0].features.k();
    let evaluations = std::cell::Cell::new(0usize);
    let mut warm = vec![None; maps.len()];
    let eval = |w: &[f64]| -> Result<Eval<()>> {
        evaluations.set(evaluations.get() + 1);
        if let Some(j) = w.iter().position(|x| x.is_nan() || x.abs() > MCE_MAX_WEIGHT) {
            return Err(Error::Diverged {
                iteration: evaluations.get(),
                why: format!("weight {j} reached {:e} (add L2 regularisation)", w[j]),
            });
        }
        let (f, g) = pooled_objective(maps, &targets, params, w, &mut warm)?;
        Ok(Eval { f, g, extra: () })
    };
    let result =
        minimize(vec![0.0; k], params.memory, params.grad_tol, params.max_iter, eval, |_, _, _| Ok(()))?;
    let status = match result.status {
        LbfgsStatus::Converged => MceStatus::Converged,
        LbfgsStatus::MaxIterations => MceStatus::MaxIterations,
        LbfgsStatus::LineSearchFailed => MceStatus::LineSearchFailed,
    };
    Ok(PooledMceReport {
        grad_norm: dot(&result.at.g, &result.at.g).sqrt(),
        objective: -result.at.f,
        w: result.x,
        status,
        iterations: result.iterations,
        evaluations: evaluations.get(),
    })
}

/// The Hessian of the pooled negative objective `−L` at `w`, by central differences of the
/// exact gradient (step `h · max(1, |w_j|)`): the observed information of the MCE likelihood,
/// for a Laplace interval.
///
/// # Errors
/// As [`mce_irl_pooled`].
pub fn mce_pooled_hessian(
    maps: &[MceMap<'_>],
    params: &MceParams,
    w: &[f64],
    h: f64,
) -> Result<Vec<Vec<f64>>> {
    let targets = pooled_targets(maps, params)?;
    let k = w.len();
    let mut warm = vec![None; maps.len()];
    let mut hess = vec![vec![0.0; k]; k];
    for j in 0..k {
        let step = h * w[j].abs().max(1.0);
        let mut wp = w.to_vec();
        wp[j] += step;
        let (_, gp) = pooled_objective(maps, &targets, params, &wp, &mut warm)?;
        wp[j] -= 2.0 * step;
        let (_, gm) = pooled_objective(maps, &targets, params, &wp, &mut warm)?;
        for i in 0..k {
            hess[i][j] = (gp[i] - gm[i]) / (2.0 * step);
        }
    }
    let sym: Vec<Vec<f64>> =
        (0..k).map(|i| (0..k).map(|j| 0.5 * (hess[i][j] + hess[j][i])).collect()).collect();
    Ok(sym)
}
