//! Apprenticeship learning via inverse reinforcement learning (Abbeel & Ng 2004), docs/method.md §9.
//!
//! Start from `π_0`, optimal for a seeded random `w_0` on the unit sphere. Then, at iteration
//! `i = 1, 2, …`:
//!
//! - **max-margin**: `(w_i, t_i)` solves `max t` s.t. `w_iᵀ(μ_E − μ_j) ≥ t` for `j < i`,
//!   `‖w_i‖₂ ≤ 1` ([`crate::max_margin`]);
//! - **projection**: `w_i = μ_E − μ̄_{i−1}`, `t_i = ‖w_i‖₂`, with `μ̄_0 = μ_0` and
//!   `μ̄_i = μ̄_{i−1} + ((μ_i − μ̄_{i−1})ᵀ(μ_E − μ̄_{i−1}) / ‖μ_i − μ̄_{i−1}‖²)(μ_i − μ̄_{i−1})`;
//!
//! stop when `t_i ≤ ε` (converged) or after `K` iterations; otherwise `π_i` is optimal for the
//! state reward `R(s') = w_iᵀφ(s')` (value iteration, or Q-learning) and `μ_i = μ(π_i)` exactly.
//! The final policy is the learned `π_j` nearest `μ_E`; the mixture of the `π_j` nearest `μ_E`
//! is reported too ([`crate::nearest_mixture`]).

use crate::error::{Error, Result, check_gamma};
use crate::expectations::{Policy, feature_expectations};
use crate::features::{Features, distance};
use crate::max_margin::max_margin;
use crate::mixture::{Mixture, nearest_mixture};
use eirl_gridworld::GridWorld;
use eirl_rl::{QParams, Reward, ViOptions, ViParams, q_learning, value_iteration_with};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Which variant of Abbeel & Ng.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The max-margin SOCP (their eq. 10–12).
    MaxMargin,
    /// The projection method (their §3.1).
    Projection,
}

impl std::str::FromStr for Method {
    type Err = Error;

    /// `"max-margin"` or `"projection"` (underscores accepted).
    fn from_str(s: &str) -> Result<Self> {
        match s.replace('_', "-").as_str() {
            "max-margin" => Ok(Method::MaxMargin),
            "projection" => Ok(Method::Projection),
            _ => Err(Error::InvalidParameter {
                name: "method",
                value: format!("{s:?}"),
                why: "use \"max-margin\" or \"projection\"",
            }),
        }
    }
}

/// The inner reinforcement-learning solver run on `R = wᵀφ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InnerSolver {
    /// Value iteration; its `gamma` is replaced by [`ApprenticeshipParams::gamma`].
    ValueIteration(ViParams),
    /// Q-learning (greedy policy of the learned `Q`); its `gamma` is replaced likewise.
    QLearning(QParams),
}

impl InnerSolver {
    /// The inner Q-learning solver of `episodes` episodes, seeded: [`QParams::default`]'s
    /// α = 0.1 and fixed ε = 0.1 (the exploration rate of docs/method.md §10's Q-learning; `γ` is
    /// the apprenticeship's).
    pub fn q_learning(episodes: usize, seed: u64) -> Self {
        Self::QLearning(QParams { episodes, seed, ..QParams::default() })
    }
}

/// Hyperparameters of [`apprenticeship`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApprenticeshipParams {
    /// Max-margin or projection. Default max-margin (docs/method.md §9).
    pub method: Method,
    /// Discount `γ` of μ and of the inner solver. Default 0.9 (docs/method.md §10).
    pub gamma: f64,
    /// Stop when `t ≤ ε`. Default `1e-3` (our choice, the issue's Python default).
    pub epsilon: f64,
    /// At most `K` iterations. Default 50 (our choice).
    pub max_iter: usize,
    /// The inner solver. Default value iteration with eirl-rl's defaults.
    pub inner: InnerSolver,
    /// Seed of the random `w_0`. Default 0.
    pub seed: u64,
}

impl Default for ApprenticeshipParams {
    fn default() -> Self {
        Self {
            method: Method::MaxMargin,
            gamma: 0.9,
            epsilon: 1e-3,
            max_iter: 50,
            inner: InnerSolver::ValueIteration(ViParams::default()),
            seed: 0,
        }
    }
}

impl ApprenticeshipParams {
    /// Checks every field before any work.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field; the inner solver's own check.
    pub fn check(&self) -> Result<()> {
        check_gamma(self.gamma)?;
        if !(self.epsilon >= 0.0 && self.epsilon.is_finite()) {
            return Err(Error::InvalidParameter {
                name: "epsilon",
                value: self.epsilon.to_string(),
                why: "the stopping margin must be finite and non-negative",
            });
        }
        if self.max_iter == 0 {
            return Err(Error::InvalidParameter {
                name: "max_iter",
                value: "0".into(),
                why: "at least one iteration is needed",
            });
        }
        match self.inner {
            InnerSolver::ValueIteration(p) => ViParams { gamma: self.gamma, ..p }.check()?,
            InnerSolver::QLearning(p) => QParams { gamma: self.gamma, ..p }.check()?,
        }
        Ok(())
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// `t ≤ ε`.
    Converged,
    /// `K` iterations without `t ≤ ε`.
    MaxIterations,
    /// Projection only: the new `μ_i` equalled `μ̄` so no further progress was possible.
    Stalled,
}

impl Status {
    /// `"converged"`, `"max_iterations"` or `"stalled"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::MaxIterations => "max_iterations",
            Status::Stalled => "stalled",
        }
    }
}

/// The report of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct ApprenticeshipReport {
    /// How it ended.
    pub status: Status,
    /// Iterations made (margins computed).
    pub iterations: usize,
    /// `μ_E`.
    pub mu_expert: Vec<f64>,
    /// The margins `t_1, t_2, …`.
    pub margins: Vec<f64>,
    /// The weights `w_1, w_2, …` of each iteration.
    pub weights: Vec<Vec<f64>>,
    /// The policies `π_0, π_1, …` (one action per state).
    pub policies: Vec<Vec<u8>>,
    /// The weights that produced each policy (`w_0` the random start).
    pub policy_weights: Vec<Vec<f64>>,
    /// `μ_0, μ_1, …`.
    pub mus: Vec<Vec<f64>>,
    /// Index of the policy nearest `μ_E`.
    pub best: usize,
    /// `‖μ_E − μ_best‖₂`.
    pub best_distance: f64,
    /// The mixture of the policies nearest `μ_E` (the simplex QP).
    pub mixture: Mixture,
    /// Clarabel's solve time of each max-margin SOCP in seconds (empty for projection).
    pub solver_times: Vec<f64>,
    /// Wall time of each inner RL solve in seconds.
    pub inner_times: Vec<f64>,
    /// Wall time of each exact μ of a learned policy in seconds.
    pub mu_times: Vec<f64>,
    /// Wall time of the whole run in seconds.
    pub total_time: f64,
}

impl ApprenticeshipReport {
    /// The final policy (the one nearest `μ_E`).
    pub fn policy(&self) -> &[u8] {
        &self.policies[self.best]
    }

    /// The weights whose optimal policy is the final one.
    pub fn w(&self) -> &[f64] {
        &self.policy_weights[self.best]
    }
}

/// The inner solve on `reward`; value iteration starts from `values` (the previous solve's
/// values, a warm start: the rewards of consecutive iterations are often close) and leaves its
/// own there.
fn solve_inner(
    world: &GridWorld,
    reward: &[f64],
    params: &ApprenticeshipParams,
    values: &mut Option<Vec<f64>>,
) -> Result<Vec<u8>> {
    Ok(match params.inner {
        InnerSolver::ValueIteration(p) => {
            let options = ViOptions { init: values.as_deref(), ..Default::default() };
            let vi = value_iteration_with(
                world,
                Reward::PerState(reward),
                &ViParams { gamma: params.gamma, ..p },
                &options,
            )?;
            *values = Some(vi.values);
            vi.policy
        }
        InnerSolver::QLearning(p) => {
            q_learning(world, Reward::PerState(reward), &QParams { gamma: params.gamma, ..p }, None)?.policy()
        }
    })
}

/// Runs apprenticeship learning on `world` against the expert's `μ_E` (e.g. from
/// [`crate::empirical_expectations`]).
///
/// # Errors
/// [`Error::InvalidParameter`] from [`ApprenticeshipParams::check`]; [`Error::BadFeatures`] when
/// `features` or `mu_expert` do not fit; [`Error::Solver`] when Clarabel does not solve a
/// program; errors of the inner solver.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_irl::{ApprenticeshipParams, Demonstrations, Features, Status, apprenticeship, empirical_expectations};
/// let world = GridWorld::deterministic(GridMap::builtin("4x4").unwrap()).unwrap();
/// let demos = Demonstrations::from_actions(&world, &["RRDDDR"]).unwrap();
/// let phi = Features::default_for(world.map());
/// let mu_e = empirical_expectations(&phi, &demos.trajectories, 0.9).unwrap();
/// let report = apprenticeship(&world, &phi, &mu_e, &ApprenticeshipParams::default()).unwrap();
/// assert_eq!(report.status, Status::Converged);
/// ```
pub fn apprenticeship(
    world: &GridWorld,
    features: &Features,
    mu_expert: &[f64],
    params: &ApprenticeshipParams,
) -> Result<ApprenticeshipReport> {
    apprenticeship_pooled(&[PooledMap { world, features, weight: 1.0 }], mu_expert, params)
}

/// One map of [`apprenticeship_pooled`]: its world, its features (the same `k` on every map) and
/// its weight in the pooled `μ`.
#[derive(Debug, Clone, Copy)]
pub struct PooledMap<'a> {
    /// The world.
    pub world: &'a GridWorld,
    /// Its state features.
    pub features: &'a Features,
    /// Its weight `ω_m ≥ 0` (e.g. its share of the expert trajectories).
    pub weight: f64,
}

/// Apprenticeship learning over several maps at once: one `w` for all, the learner's
/// `μ(w) = Σ_m ω_m μ_m(π_m)` with `π_m` optimal for `wᵀφ` on map `m`, against the pooled
/// `μ_E = Σ_m ω_m μ_{E,m}`. With one map of weight 1 it is [`apprenticeship`]. Each policy of the
/// report is the concatenation of the maps' policies, in order.
///
/// # Errors
/// As [`apprenticeship`]; [`Error::InvalidParameter`] for no map, or a negative, non-finite or
/// all-zero weight; [`Error::BadFeatures`] when the maps' `k` differ.
pub fn apprenticeship_pooled(
    maps: &[PooledMap<'_>],
    mu_expert: &[f64],
    params: &ApprenticeshipParams,
) -> Result<ApprenticeshipReport> {
    let start = Instant::now();
    params.check()?;
    let k = crate::features::pooled_k(maps.iter().map(|m| (m.features, m.world.map())))?;
    let first = &maps[0];
    for m in maps {
        if !(m.weight >= 0.0 && m.weight.is_finite()) {
            return Err(Error::InvalidParameter {
                name: "weight",
                value: m.weight.to_string(),
                why: "a map's weight must be finite and non-negative",
            });
        }
    }
    if maps.iter().all(|m| m.weight == 0.0) {
        return Err(Error::InvalidParameter {
            name: "weight",
            value: "0".into(),
            why: "some map needs a positive weight",
        });
    }
    first.features.check_vector("expert feature expectations", mu_expert)?;
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut w0: Vec<f64> = (0..k).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect();
    let norm = w0.iter().map(|x| x * x).sum::<f64>().sqrt().max(f64::MIN_POSITIVE);
    w0.iter_mut().for_each(|x| *x /= norm);

    let (mut inner_times, mut mu_times) = (Vec::new(), Vec::new());
    let mut values: Vec<Option<Vec<f64>>> = vec![None; maps.len()];
    let mut step = |w: &[f64], inner_times: &mut Vec<f64>| -> Result<(Vec<u8>, Vec<f64>)> {
        let (mut pi, mut mu) = (Vec::new(), vec![0.0; k]);
        let (mut t_inner, mut t_mu) = (0.0, 0.0);
        for (m, v) in maps.iter().zip(values.iter_mut()) {
            let t0 = Instant::now();
            let reward = m.features.state_reward(w)?;
            let p = solve_inner(m.world, &reward, params, v)?;
            t_inner += t0.elapsed().as_secs_f64();
            let t1 = Instant::now();
            let mu_m = feature_expectations(m.world, m.features, Policy::Deterministic(&p), params.gamma)?;
            t_mu += t1.elapsed().as_secs_f64();
            mu.iter_mut().zip(&mu_m).for_each(|(a, b)| *a += m.weight * b);
            pi.extend_from_slice(&p);
        }
        inner_times.push(t_inner);
        mu_times.push(t_mu);
        Ok((pi, mu))
    };
    let (pi0, mu0) = step(&w0, &mut inner_times)?;
    let mut policies = vec![pi0];
    let mut mus = vec![mu0.clone()];
    let mut policy_weights = vec![w0];
    let (mut margins, mut weights, mut solver_times) = (Vec::new(), Vec::new(), Vec::new());
    let mut status = Status::MaxIterations;
    let mut mu_bar = mu0;
    for _ in 0..params.max_iter {
        let (w, t) = match params.method {
            Method::MaxMargin => {
                let sol = max_margin(mu_expert, &mus)?;
                solver_times.push(sol.solver_time);
                (sol.w, sol.t)
            }
            Method::Projection => {
                let w: Vec<f64> = mu_expert.iter().zip(&mu_bar).map(|(e, b)| e - b).collect();
                let t = w.iter().map(|x| x * x).sum::<f64>().sqrt();
                (w, t)
            }
        };
        margins.push(t);
        weights.push(w.clone());
        if t <= params.epsilon {
            status = Status::Converged;
            break;
        }
        let (pi, mu) = step(&w, &mut inner_times)?;
        if params.method == Method::Projection {
            let dir: Vec<f64> = mu.iter().zip(&mu_bar).map(|(m, b)| m - b).collect();
            let den: f64 = dir.iter().map(|x| x * x).sum();
            if den <= f64::EPSILON * f64::EPSILON {
                policies.push(pi);
                mus.push(mu);
                policy_weights.push(w);
                status = Status::Stalled;
                break;
            }
            let num: f64 = dir.iter().zip(mu_expert.iter().zip(&mu_bar)).map(|(d, (e, b))| d * (e - b)).sum();
            let step = num / den;
            mu_bar.iter_mut().zip(&dir).for_each(|(b, d)| *b += step * d);
        }
        policies.push(pi);
        mus.push(mu);
        policy_weights.push(w);
    }
    let dists: Vec<f64> = mus.iter().map(|mu| distance(mu_expert, mu)).collect();
    let mut best = 0;
    for (j, &d) in dists.iter().enumerate() {
        if d < dists[best] {
            best = j;
        }
    }
    let mixture = nearest_mixture(mu_expert, &mus)?;
    Ok(ApprenticeshipReport {
        status,
        iterations: margins.len(),
        mu_expert: mu_expert.to_vec(),
        margins,
        weights,
        policies,
        policy_weights,
        mus,
        best,
        best_distance: dists[best],
        mixture,
        solver_times,
        inner_times,
        mu_times,
        total_time: start.elapsed().as_secs_f64(),
    })
}
