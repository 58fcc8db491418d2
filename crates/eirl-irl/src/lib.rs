//! # eirl-irl — apprenticeship learning and expert demonstrations
//!
//! Method.md §8–§10. Symbols: a grid world with states `s ∈ 0..S`, state features
//! `φ(s) ∈ R^k` ([`Features`]), discount `γ ∈ [0, 1)`.
//!
//! - **Feature expectations** `μ(π) = E[Σ_t γ^t φ(s_t)]`, `t = 0` at the start state, a terminal
//!   state counted once and then absorbed: exactly as `Φᵀ d` with the discounted occupancy
//!   `d = (I − γ P̃_πᵀ)⁻¹ e_start` ([`feature_expectations`]), by Monte-Carlo
//!   ([`feature_expectations_mc`]), and empirically over trajectories, `μ_E`
//!   ([`empirical_expectations`]).
//! - **Max-margin** (Abbeel & Ng 2004): `max_{t, ‖w‖₂ ≤ 1} t` s.t. `wᵀμ_E ≥ wᵀμ_j + t` for the
//!   policies found so far — an SOCP solved with Clarabel ([`max_margin`]); then `π_i` is optimal
//!   for `R(s') = wᵀφ(s')`; stop when `t ≤ ε` ([`apprenticeship`]).
//! - **Projection**: `w_{i+1} = μ_E − μ̄_i` with `μ̄_i` the projection of `μ_E` onto the line
//!   through `μ̄_{i−1}` and `μ_i`, keeping the best iterate.
//! - **Mixture**: `min ‖μ_E − Σ λ_j μ_j‖₂` over the simplex, a QP ([`nearest_mixture`]).
//! - **Maximum-causal-entropy IRL** (Ziebart et al. 2010, [`mce_irl`]): the same conventions —
//!   reward on entering a state `r(s') = φ(s')ᵀw`, terminal states absorbing and paying nothing
//!   after entry, the world's CSR model. Soft backup at temperature 1 ([`eirl_rl::soft_value_iteration`]):
//!   `Q(s,a) = Σ_{s'} T[s,a,s'] (r(s') + γ V(s'))`, `V(s) = log Σ_a exp Q(s,a)` on non-terminal
//!   states, `V = 0` on terminal ones, `π(a|s) = exp(Q(s,a) − V(s))`; discounted to a tolerance,
//!   or over a horizon `H` from `V_H = 0` backward with a time-indexed `π_t`. State occupancy
//!   ([`eirl_rl::state_occupancy`]) `D(s) = Σ_t γ^t P(s_t = s)` from the start state (`t = 0 … H`
//!   with a horizon), a terminal state counted once at entry, so that `Φᵀ D` is
//!   [`feature_expectations`]' μ for the same policy. Gradient `μ_E − Φᵀ D − λw`, maximised by
//!   L-BFGS until its norm is below a tolerance ([`MceParams`], [`MceReport`]).
//! - **Reward comparison**: the expected value difference [`evd`] and the EPIC pseudometric
//!   [`epic`] (Gleave et al. 2021) for per-state rewards, canonicalised as documented there.
//! - **Demonstrations** ([`Demonstrations`]) validated against the model, stored as MCAP
//!   ([`write_mcap`], [`read_mcap`]); simulated operators ([`simulate_operators`]).
//!
//! # Examples
//! ```
//! use eirl_gridworld::{GridMap, GridWorld};
//! use eirl_irl::{Demonstrations, Features, empirical_expectations};
//! let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
//! let demos = Demonstrations::from_actions(&world, &["RRRRRRRDDDDDDD"]).unwrap();
//! let phi = Features::default_for(world.map());
//! let mu_e = empirical_expectations(&phi, &demos.trajectories, 0.9).unwrap();
//! assert_eq!(mu_e.len(), 6);
//! ```
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod apprenticeship;
pub mod channel;
mod demonstrations;
mod error;
mod expectations;
mod experts;
mod features;
mod lbfgs;
mod max_margin;
mod mcap_io;
mod mce;
mod mixture;
mod operators;
mod planner;
mod reward_metrics;
pub mod transfer;
mod voting;

pub use apprenticeship::{
    ApprenticeshipParams, ApprenticeshipReport, InnerSolver, Method, PooledMap, Status, apprenticeship,
    apprenticeship_pooled,
};
#[cfg(feature = "decoder")]
pub use channel::decoder::{DecoderChannel, DecoderPool};
pub use channel::{Command, CommandChannel, ConfusionChannel, PerfectChannel};
pub use demonstrations::{DemoStep, Demonstrations, Trajectory, TrajectoryMeta};
pub use error::{Error, Result};
pub use expectations::{
    EXACT_TOL, Policy, discounted_occupancy, empirical_expectations, feature_expectations,
    feature_expectations_mc,
};
pub use experts::{ExpertRule, ExpertSet, expert_set};
pub use features::Features;
pub use max_margin::{MarginSolution, max_margin};
pub use mcap_io::{
    DECISION_TOPIC, DecisionRecord, EEG_TOPIC, EPISODE_TOPIC, STEP_TOPIC, STREAM_METADATA, StreamSession,
    from_mcap_bytes, read_mcap, read_session_mcap, session_from_mcap_bytes, session_to_mcap_bytes,
    to_mcap_bytes, write_mcap, write_session_mcap,
};
pub use mce::{
    MCE_MAX_WEIGHT, MceIterate, MceMap, MceParams, MceReport, MceStatus, PooledMceReport, mce_irl,
    mce_irl_pooled, mce_pooled_hessian,
};
pub use mixture::{Mixture, nearest_mixture};
pub use operators::{
    OperatorModel, OperatorReward, ProtocolParams, boltzmann_policy, simulate_operators, simulate_policy,
    soft_policy,
};
pub use planner::{ExpertGuide, eirl_plan, expert_policy, guided_q_learning};
pub use reward_metrics::{epic, evd, policy_value};
pub use transfer::{Horizon, expand_map_spec, load_map_spec};
pub use voting::{MAX_ACCURACY_TERMS, VoteAccuracy, VoteMode, Voting, plurality_accuracy};
