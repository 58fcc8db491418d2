//! Feature expectations `μ(π) = E[Σ_t γ^t φ(s_t)]` (docs/method.md §9): exact, Monte-Carlo and
//! empirical.
//!
//! `t = 0` is the start state; a terminal state (hole or goal) is counted once and then its mass
//! leaves (absorbed). Exactly, `μ = Φᵀ d` with the discounted occupancy `d` solving
//! `d = e_start + γ P̃_πᵀ d`, where `P̃_π` is the policy's transition matrix with the rows of
//! terminal states zeroed; it is summed as the power series `d = Σ_n (γ P̃_πᵀ)^n e_start` over the
//! sparse model until the mass left, times `γ/(1 − γ)`, is below [`EXACT_TOL`].

use crate::demonstrations::Trajectory;
use crate::error::{Error, Result, check_gamma};
use crate::features::Features;
use eirl_gridworld::GridWorld;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The bound on the occupancy mass left out of the exact power series.
pub const EXACT_TOL: f64 = 1e-12;

/// The most power-series terms before [`Error::NotConverged`] (reached only for `γ` within
/// about `3·10⁻⁵` of 1).
const MAX_TERMS: usize = 1_000_000;

/// A policy over the four actions.
#[derive(Debug, Clone, Copy)]
pub enum Policy<'a> {
    /// One action per state.
    Deterministic(&'a [u8]),
    /// Row-major `S × 4` action probabilities, each row summing to 1.
    Stochastic(&'a [f64]),
}

impl Policy<'_> {
    /// Checks the policy against a map of `n` states.
    ///
    /// # Errors
    /// [`Error::BadPolicy`] for a wrong length, an action outside `0..4`, or a probability row
    /// that is negative, non-finite or does not sum to 1 (within 1e-9).
    pub fn check(&self, n: usize) -> Result<()> {
        match *self {
            Policy::Deterministic(p) => {
                if p.len() != n {
                    return Err(Error::BadPolicy { why: format!("{} actions for {n} states", p.len()) });
                }
                if let Some(s) = p.iter().position(|&a| a >= 4) {
                    return Err(Error::BadPolicy {
                        why: format!("action {} at state {s} is not in 0..4", p[s]),
                    });
                }
            }
            Policy::Stochastic(p) => {
                if p.len() != 4 * n {
                    return Err(Error::BadPolicy {
                        why: format!("{} probabilities for {n} states (expected {n}x4)", p.len()),
                    });
                }
                for (s, row) in p.chunks_exact(4).enumerate() {
                    let sum: f64 = row.iter().sum();
                    if row.iter().any(|x| !x.is_finite() || *x < 0.0) || (sum - 1.0).abs() > 1e-9 {
                        return Err(Error::BadPolicy {
                            why: format!("the probabilities {row:?} of state {s} are not a distribution"),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// The probability of action `a` in state `s`.
    #[inline]
    pub(crate) fn prob(&self, s: usize, a: usize) -> f64 {
        match *self {
            Policy::Deterministic(p) => f64::from(u8::from(p[s] as usize == a)),
            Policy::Stochastic(p) => p[4 * s + a],
        }
    }

    /// Draws an action for state `s`.
    #[inline]
    fn sample(&self, s: usize, rng: &mut ChaCha8Rng) -> usize {
        match *self {
            Policy::Deterministic(p) => p[s] as usize,
            Policy::Stochastic(p) => {
                let u: f64 = rng.random();
                let mut acc = 0.0;
                for a in 0..3 {
                    acc += p[4 * s + a];
                    if u < acc {
                        return a;
                    }
                }
                3
            }
        }
    }
}

/// The discounted occupancy `d(s) = Σ_t γ^t P(s_t = s)` of `policy` from the start state, a
/// terminal state counted once and then absorbed.
///
/// # Errors
/// [`Error::InvalidParameter`] for `γ ∉ [0, 1)`, [`Error::BadPolicy`], or
/// [`Error::NotConverged`] for `γ` extremely close to 1.
pub fn discounted_occupancy(world: &GridWorld, policy: Policy<'_>, gamma: f64) -> Result<Vec<f64>> {
    check_gamma(gamma)?;
    let n = world.n_states();
    policy.check(n)?;
    let map = world.map();
    let model = world.model();
    let mut d = vec![0.0; n];
    let mut x = vec![0.0; n];
    let mut next = vec![0.0; n];
    x[map.start()] = 1.0;
    let mut active = vec![map.start()];
    let mut next_active = Vec::new();
    let mut in_next = vec![false; n];
    for _ in 0..MAX_TERMS {
        let mut mass = 0.0;
        for &s in &active {
            d[s] += x[s];
            mass += x[s];
        }
        if mass * gamma / (1.0 - gamma) < EXACT_TOL {
            return Ok(d);
        }
        for &s in &active {
            let xs = x[s];
            x[s] = 0.0;
            if map.is_terminal(s) || xs == 0.0 {
                continue;
            }
            for a in 0..4 {
                let pa = policy.prob(s, a);
                if pa == 0.0 {
                    continue;
                }
                let (to, p) = model.row(s, a);
                for (&t, &pt) in to.iter().zip(p) {
                    let t = t as usize;
                    next[t] += gamma * pa * pt * xs;
                    if !in_next[t] {
                        in_next[t] = true;
                        next_active.push(t);
                    }
                }
            }
        }
        std::mem::swap(&mut x, &mut next);
        std::mem::swap(&mut active, &mut next_active);
        next_active.clear();
        for &s in &active {
            in_next[s] = false;
        }
    }
    let left: f64 = active.iter().map(|&s| x[s]).sum();
    Err(Error::NotConverged { what: "the discounted occupancy", iterations: MAX_TERMS, remaining: left })
}

/// `μ(π)` exactly from the model: `Φᵀ d` with `d` from [`discounted_occupancy`].
///
/// # Errors
/// As [`discounted_occupancy`], and [`Error::BadFeatures`] when `features` do not fit the map.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_irl::{Features, Policy, feature_expectations};
/// let world = GridWorld::deterministic(GridMap::from_rows(&["SG"]).unwrap()).unwrap();
/// let phi = Features::default_for(world.map());
/// // RIGHT from S: φ(S) at t = 0, then φ(G)·γ once, then absorbed.
/// let mu = feature_expectations(&world, &phi, Policy::Deterministic(&[2, 0]), 0.9).unwrap();
/// assert!((mu[4] - 0.9).abs() < 1e-12 && (mu[0] - 1.9).abs() < 1e-12);
/// ```
pub fn feature_expectations(
    world: &GridWorld,
    features: &Features,
    policy: Policy<'_>,
    gamma: f64,
) -> Result<Vec<f64>> {
    features.check_map(world.map())?;
    let d = discounted_occupancy(world, policy, gamma)?;
    Ok(features.weighted_sum(&d))
}

/// `μ(π)` by `episodes` seeded Monte-Carlo rollouts of at most `horizon` steps (default: the
/// smallest `H` with `γ^H < 10⁻¹²`), each stopping when a terminal state is entered.
///
/// # Errors
/// As [`feature_expectations`], and [`Error::InvalidParameter`] for `episodes == 0`.
pub fn feature_expectations_mc(
    world: &GridWorld,
    features: &Features,
    policy: Policy<'_>,
    gamma: f64,
    episodes: usize,
    horizon: Option<usize>,
    seed: u64,
) -> Result<Vec<f64>> {
    check_gamma(gamma)?;
    features.check_map(world.map())?;
    policy.check(world.n_states())?;
    if episodes == 0 {
        return Err(Error::InvalidParameter {
            name: "episodes",
            value: "0".into(),
            why: "Monte-Carlo needs at least one episode",
        });
    }
    let horizon = horizon.unwrap_or_else(|| {
        if gamma == 0.0 { 1 } else { (EXACT_TOL.ln() / gamma.ln()).ceil().max(1.0) as usize }
    });
    let (map, model) = (world.map(), world.model());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut d = vec![0.0; world.n_states()];
    for _ in 0..episodes {
        let mut s = map.start();
        let mut g = 1.0;
        d[s] += 1.0;
        for _ in 0..horizon {
            if map.is_terminal(s) {
                break;
            }
            let a = policy.sample(s, &mut rng);
            s = model.sample(s, a, rng.random());
            g *= gamma;
            d[s] += g;
        }
    }
    let scale = 1.0 / episodes as f64;
    d.iter_mut().for_each(|x| *x *= scale);
    Ok(features.weighted_sum(&d))
}

/// The empirical `μ_E`: the mean over trajectories of `Σ_t γ^t φ(s_t)` along each one's states
/// (the start state at `t = 0`, a terminal state counted once where the trajectory ends).
///
/// # Errors
/// [`Error::NoDemonstrations`] for an empty set, [`Error::InvalidParameter`] for a bad `γ`,
/// [`Error::InvalidTrajectory`] for a state outside the features' range.
pub fn empirical_expectations(
    features: &Features,
    trajectories: &[Trajectory],
    gamma: f64,
) -> Result<Vec<f64>> {
    check_gamma(gamma)?;
    if trajectories.is_empty() {
        return Err(Error::NoDemonstrations { why: "the empirical feature expectations need a trajectory" });
    }
    let mut d = vec![0.0; features.n_states()];
    for (i, traj) in trajectories.iter().enumerate() {
        let mut g = 1.0;
        for (t, s) in traj.states().into_iter().enumerate() {
            let slot = d.get_mut(s).ok_or_else(|| Error::InvalidTrajectory {
                trajectory: i,
                step: t.saturating_sub(1),
                why: format!("state {s} is outside the {} states of the features", features.n_states()),
            })?;
            *slot += g;
            g *= gamma;
        }
    }
    let scale = 1.0 / trajectories.len() as f64;
    d.iter_mut().for_each(|x| *x *= scale);
    Ok(features.weighted_sum(&d))
}
