//! Value iteration over the exact sparse model.

use crate::error::{Error, Result, ensure};
use crate::policy::greedy_policy;
use crate::reward::Reward;
use eirl_gridworld::GridWorld;

/// Hyperparameters of [`value_iteration`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViParams {
    /// Discount `γ ∈ [0, 1]`. Default 0.9 (the paper's γ).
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

/// The outcome of [`value_iteration`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValueIteration {
    /// `V*(s)`, one per state (0 on terminal states).
    pub values: Vec<f64>,
    /// `Q*(s, a)`, row-major `S × 4` (`q[s * 4 + a]`), from the final values.
    pub q: Vec<f64>,
    /// The greedy policy of `q` ([`greedy_policy`]: lowest action index among exact maxima).
    pub policy: Vec<u8>,
    /// Sweeps run.
    pub iterations: usize,
    /// The largest value change of the last sweep.
    pub residual: f64,
}

/// Solves `V(s) = max_a Σ_{s'} T[s, a, s'] · (r(s, s') + γ V(s'))` by in-place (Gauss–Seidel)
/// sweeps over the sparse model, in state order.
///
/// Terminal states are absorbing with reward 0, so `V = 0` there and they are not swept. The
/// sweep stops once the largest change `max_s |V_new(s) − V_old(s)|` drops below `tol`; then
/// `Q(s, a)` is computed once from the final `V`, and the policy is its greedy policy.
///
/// # Errors
/// [`Error::InvalidParameter`] from [`ViParams::check`]; a bad per-state reward
/// ([`Error::GridWorld`]); [`Error::NotConverged`] when `max_iter` sweeps end above `tol` (for
/// example with `γ = 1` and a reward that pays for wandering forever).
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_rl::{Reward, ViParams, value_iteration};
/// let world = GridWorld::deterministic(GridMap::builtin("4x4").unwrap()).unwrap();
/// let vi = value_iteration(&world, Reward::Schedule, &ViParams::default()).unwrap();
/// // Six moves to the goal: V(start) = γ⁵ · 1.
/// assert!((vi.values[0] - 0.9f64.powi(5)).abs() < 1e-9);
/// ```
pub fn value_iteration(world: &GridWorld, reward: Reward<'_>, params: &ViParams) -> Result<ValueIteration> {
    params.check()?;
    let r = reward.entry_rewards(world)?;
    let (model, map) = (world.model(), world.map());
    let n = world.n_states();
    let gamma = params.gamma;
    let live: Vec<usize> = (0..n).filter(|&s| !map.is_terminal(s)).collect();
    let mut v = vec![0.0; n];
    let backup = |v: &[f64], s: usize, a: usize| {
        let (next, prob) = model.row(s, a);
        next.iter().zip(prob).map(|(&t, &p)| p * (r[t as usize] + gamma * v[t as usize])).sum::<f64>()
    };
    let mut iterations = 0;
    let mut residual = f64::INFINITY;
    while iterations < params.max_iter {
        iterations += 1;
        residual = 0.0;
        for &s in &live {
            let best = (0..4).map(|a| backup(&v, s, a)).fold(f64::NEG_INFINITY, f64::max);
            residual = f64::max(residual, (best - v[s]).abs());
            v[s] = best;
        }
        if residual < params.tol {
            break;
        }
    }
    if residual.is_nan() || residual >= params.tol {
        return Err(Error::NotConverged { iterations, residual, tol: params.tol });
    }
    let mut q = vec![0.0; n * 4];
    for &s in &live {
        for a in 0..4 {
            q[s * 4 + a] = backup(&v, s, a);
        }
    }
    let policy = greedy_policy(&q);
    Ok(ValueIteration { values: v, q, policy, iterations, residual })
}
