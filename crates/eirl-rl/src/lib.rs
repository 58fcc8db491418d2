//! # eirl-rl — planning, learning and evaluation on the grid world
//!
//! Notation: states `s ∈ {0 … S−1}`, actions `a ∈ {0 LEFT, 1 DOWN, 2 RIGHT, 3 UP}`, the exact
//! sparse model `T[s, a, s']` of [`eirl_gridworld::TransitionModel`], holes `H` and goals `G`
//! absorbing, a reward `r(s, s') = 1{s ∉ H∪G} · r[s']` for the state entered ([`Reward`]),
//! discount `γ`, risk value `2ℓ(s)` with `ℓ(s)` the number of hole neighbours (docs/method.md §7).
//!
//! - [`value_iteration`]: `V(s) = max_a Σ_{s'} T[s, a, s'] (r(s, s') + γ V(s'))`, Gauss–Seidel
//!   sweeps until `max |ΔV| < tol`; `Q` and the greedy policy from the final `V`.
//! - [`q_learning`]: tabular Q-learning, `Q(s,a) += α (y − Q(s,a))` with `y = r` on entering a
//!   terminal state and `y = r + γ max_b Q(s', b)` otherwise; ε-greedy with fixed, linear or
//!   exponential decay ([`Epsilon`]) and a [`Behaviour`] hook (docs/method.md §10's expert guidance).
//! - [`astar`]: A* with the Manhattan heuristic to the nearest goal, 4 moves, holes as walls,
//!   unit cost, fixed tie-breaking ([`AstarOptions`]); [`astar_policy`] acts closed-loop;
//!   [`count_shortest_paths`] and [`enumerate_shortest_paths`] list the alternatives.
//! - [`evaluate_exact`]: success, hole and truncation probabilities, `E[steps]` and `E[R]` of a
//!   deterministic policy from the absorbing chain with the step limit honoured exactly;
//!   [`evaluate_monte_carlo`]: the same by seeded parallel rollouts, identical for any thread
//!   count; [`rollout`]: one seeded episode.
//!
//! - [`soft_value_iteration`]: the soft (maximum-causal-entropy) backup at temperature 1,
//!   `Q(s,a) = Σ_{s'} T[s,a,s'] (r[s'] + γ V(s'))`, `V(s) = log Σ_a exp Q(s,a)` (0 on terminal
//!   states), `π(a|s) = exp(Q(s,a) − V(s))`; discounted to a tolerance, or over a finite horizon
//!   `H` from `V_H = 0` with a time-indexed policy. [`state_occupancy`]: `D(s) = Σ_t γ^t P(s_t = s)`
//!   of a stochastic policy from the start state, a terminal state counted once at entry.
//!
//! Greedy policies break ties by the lowest action index ([`greedy_policy`]).
//!
//! # Examples
//! ```
//! use eirl_gridworld::{GridMap, GridWorld};
//! use eirl_rl::{Reward, ViParams, evaluate_exact, value_iteration};
//! let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
//! let vi = value_iteration(&world, Reward::Schedule, &ViParams::default()).unwrap();
//! let ev = evaluate_exact(&world, &vi.policy).unwrap();
//! assert_eq!((ev.success_rate, ev.mean_steps), (1.0, 14.0));
//! ```
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod astar;
mod error;
mod evaluation;
mod policy;
mod q_learning;
mod reward;
mod shortest_paths;
mod soft_value_iteration;
mod sparse;
mod value_iteration;

pub use astar::{
    Astar, AstarOptions, TieBreak, astar, astar_from, astar_policy, astar_policy_with, astar_with,
};
pub use error::{Error, Result};
pub use evaluation::{
    Evaluation, Horizon, MASS_CUTOFF, Outcome, SOLVE_TOL, Trajectory, check_policy, evaluate_exact,
    evaluate_exact_with, evaluate_monte_carlo, rollout,
};
pub use policy::greedy_policy;
pub use q_learning::{Behaviour, Epsilon, QLearning, QParams, q_learning};
pub use reward::Reward;
pub use shortest_paths::{bfs_distance, count_shortest_paths, enumerate_shortest_paths};
pub use soft_value_iteration::{
    SoftValueIteration, SoftViParams, soft_value_iteration, soft_value_iteration_from, state_occupancy,
};
pub use value_iteration::{
    SweepOrder, ValueIteration, ViOptions, ViParams, ViSolver, value_iteration, value_iteration_with,
};
