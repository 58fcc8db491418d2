//! How close a learned reward is to the true one: the expected value difference (EVD) and the
//! EPIC pseudometric (Gleave et al. 2021), both for per-state entry rewards `r(s')`.
//!
//! A per-state reward is the transition reward `R(s,a,s') = ℓ(s)·r(s')` with `ℓ(s) = 1{s ∉ H∪G}`
//! (terminal states pay nothing after entry), as everywhere in EIRL.
//!
//! - **EVD**: `V*_r(s₀) − V^π_r(s₀)` for the true reward `r`: the optimal value (value
//!   iteration) minus the value of the given policy (`Σ_{s live} D_π(s) Σ_a π(a|s) Σ_{s'}
//!   T[s,a,s'] r(s')`, `D_π` the state occupancy), both discounted from the start state `s₀`.
//! - **EPIC**: `D_EPIC(R₁, R₂) = √((1 − ρ(C(R₁), C(R₂)))/2)` with `ρ` the Pearson correlation under
//!   the coverage distribution of the model's transitions — `s` uniform over the non-terminal
//!   states, `a` uniform over the four actions, `s' ~ T[s, a, ·]` — and `C` EPIC's
//!   canonicalisation `C(R)(s,a,s') = R(s,a,s') + E[γR(s',A,S') − R(s,A,S') − γR(S,A,S')]` with
//!   `S, S'` independent and uniform over all states and `A` uniform (Gleave et al.'s `D_S`, `D_A`,
//!   independent of the model, which is what makes `C` remove potential shaping exactly). For
//!   `R = ℓ(s) r(s')` this is `C = ℓ(s) r(s') + γ ℓ(s') r̄ − ℓ(s) r̄ − γ ℓ̄ r̄` with `r̄` the mean of
//!   `r` over states and `ℓ̄` the share of non-terminal states. Everything is an exact expectation
//!   over the model (no sampling). `D_EPIC ∈ [0, 1]`: 0 for rewards equal up to a positive scale,
//!   1 for opposite ones.

use crate::error::{Error, Result, check_gamma};
use crate::expectations::{Policy, discounted_occupancy};
use eirl_gridworld::GridWorld;
use eirl_rl::{Reward, ViParams, value_iteration};

/// The expected value difference `V*_r(s₀) − V^π_r(s₀) ≥ 0` of `policy` under the true per-state
/// entry reward `true_reward`, discounted by `γ ∈ [0, 1)` (see the module docs). The optimal
/// value comes from value iteration to 1e-13, the policy's from its exact state occupancy.
///
/// # Errors
/// [`Error::InvalidParameter`] for `γ ∉ [0, 1)`; a reward of the wrong length or with a NaN or
/// infinite entry ([`Error::GridWorld`]); [`Error::BadPolicy`] for a policy that does not fit.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_irl::{Policy, evd};
/// let world = GridWorld::deterministic(GridMap::from_rows(&["SFG"]).unwrap()).unwrap();
/// let r = [0.0, 0.0, 1.0];
/// // Always RIGHT is optimal: EVD 0. Always LEFT never reaches G: EVD = V*(S) = γ.
/// assert!(evd(&world, &r, Policy::Deterministic(&[2, 2, 0]), 0.9).unwrap().abs() < 1e-9);
/// assert!((evd(&world, &r, Policy::Deterministic(&[0, 0, 0]), 0.9).unwrap() - 0.9).abs() < 1e-9);
/// ```
pub fn evd(world: &GridWorld, true_reward: &[f64], policy: Policy<'_>, gamma: f64) -> Result<f64> {
    check_gamma(gamma)?;
    world.check_state_vector("true_reward", true_reward)?;
    let n = world.n_states();
    policy.check(n)?;
    let vi = value_iteration(
        world,
        Reward::PerState(true_reward),
        &ViParams { gamma, tol: 1e-13, ..ViParams::default() },
    )?;
    let s0 = world.map().start();
    Ok(vi.values[s0] - policy_value(world, true_reward, policy, gamma)?)
}

/// `V^π_r(s₀)`: the discounted value of `policy` from the start state under the per-state entry
/// reward `reward`, exactly from its state occupancy.
///
/// # Errors
/// As [`evd`].
pub fn policy_value(world: &GridWorld, reward: &[f64], policy: Policy<'_>, gamma: f64) -> Result<f64> {
    check_gamma(gamma)?;
    world.check_state_vector("reward", reward)?;
    let n = world.n_states();
    policy.check(n)?;
    // The sparse power series over the policy's support (cheap for a deterministic policy on
    // a large map), not the dense occupancy MCE needs for its stochastic policies.
    let d = discounted_occupancy(world, policy, gamma)?;
    let (map, model) = (world.map(), world.model());
    let mut value = 0.0;
    for s in (0..n).filter(|&s| !map.is_terminal(s) && d[s] != 0.0) {
        for a in 0..4 {
            let pa = policy.prob(s, a);
            if pa == 0.0 {
                continue;
            }
            let (next, p) = model.row(s, a);
            let step: f64 = next.iter().zip(p).map(|(&t, &pt)| pt * reward[t as usize]).sum();
            value += d[s] * pa * step;
        }
    }
    Ok(value)
}

/// The EPIC pseudometric between two per-state entry rewards on `world` with discount
/// `γ ∈ [0, 1)` (see the module docs for the canonicalisation and the coverage distribution).
///
/// # Errors
/// [`Error::InvalidParameter`] for `γ ∉ [0, 1)`, a map without a non-terminal state, or a reward
/// whose canonicalisation is constant over the model's transitions (the Pearson correlation is
/// then undefined); a reward of the wrong length or with a NaN or infinite entry
/// ([`Error::GridWorld`]).
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_irl::epic;
/// let world = GridWorld::deterministic(GridMap::builtin("4x4").unwrap()).unwrap();
/// let r: Vec<f64> = (0..16).map(|s| f64::from(s) / 15.0).collect();
/// let scaled: Vec<f64> = r.iter().map(|x| 3.0 * x).collect();
/// let opposite: Vec<f64> = r.iter().map(|x| -x).collect();
/// assert!(epic(&world, &r, &scaled, 0.9).unwrap() < 1e-7);
/// assert!((epic(&world, &r, &opposite, 0.9).unwrap() - 1.0).abs() < 1e-12);
/// ```
pub fn epic(world: &GridWorld, r1: &[f64], r2: &[f64], gamma: f64) -> Result<f64> {
    check_gamma(gamma)?;
    world.check_state_vector("r1", r1)?;
    world.check_state_vector("r2", r2)?;
    let (map, model) = (world.map(), world.model());
    let n = world.n_states();
    let live: Vec<usize> = (0..n).filter(|&s| !map.is_terminal(s)).collect();
    if live.is_empty() {
        return Err(Error::InvalidParameter {
            name: "world",
            value: "a map of terminal states only".into(),
            why: "EPIC needs at least one non-terminal state to compare transitions from",
        });
    }
    let ell = |s: usize| f64::from(u8::from(!map.is_terminal(s)));
    let ell_bar = live.len() as f64 / n as f64;
    let (bar1, bar2) = (r1.iter().sum::<f64>() / n as f64, r2.iter().sum::<f64>() / n as f64);
    let canon = |r: &[f64], r_bar: f64, s: usize, t: usize| {
        ell(s) * r[t] + gamma * ell(t) * r_bar - ell(s) * r_bar - gamma * ell_bar * r_bar
    };
    let c1 = |s: usize, t: usize| canon(r1, bar1, s, t);
    let c2 = |s: usize, t: usize| canon(r2, bar2, s, t);
    // Exact moments under the coverage distribution.
    let scale = 1.0 / (4.0 * live.len() as f64);
    let (mut m1, mut m2) = (0.0, 0.0);
    for &s in &live {
        for a in 0..4 {
            let (next, p) = model.row(s, a);
            for (&t, &pt) in next.iter().zip(p) {
                let w = scale * pt;
                m1 += w * c1(s, t as usize);
                m2 += w * c2(s, t as usize);
            }
        }
    }
    let (mut v1, mut v2, mut cov) = (0.0, 0.0, 0.0);
    for &s in &live {
        for a in 0..4 {
            let (next, p) = model.row(s, a);
            for (&t, &pt) in next.iter().zip(p) {
                let w = scale * pt;
                let (x, y) = (c1(s, t as usize) - m1, c2(s, t as usize) - m2);
                v1 += w * x * x;
                v2 += w * y * y;
                cov += w * x * y;
            }
        }
    }
    for (name, v, m) in [("r1", v1, m1), ("r2", v2, m2)] {
        if v <= 1e-24 * (1.0 + m * m) {
            return Err(Error::InvalidParameter {
                name,
                value: "a reward constant over the model's transitions".into(),
                why: "EPIC's Pearson correlation needs a reward that varies from transition to transition",
            });
        }
    }
    let rho = (cov / (v1.sqrt() * v2.sqrt())).clamp(-1.0, 1.0);
    Ok(((1.0 - rho) / 2.0).sqrt())
}
