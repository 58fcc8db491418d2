//! # eirl-gridworld — the windy FrozenLake grid world
//!
//! A map is a `rows × cols` grid of tiles `S F H G`; state `s = row·cols + col`; actions
//! `0 LEFT, 1 DOWN, 2 RIGHT, 3 UP` (Gymnasium's order). A move into the border stays put.
//!
//! **Dynamics** (docs/method.md §6). With slip, the intended move happens with probability `q`
//! (`success_rate`) and each perpendicular move with `(1 − q)/2`. Then, unless the agent is on a
//! hole or goal, wind pushes it with probability `p_w` one cell in a uniformly chosen direction.
//! The exact model
//!
//! ```text
//! T[s, a, s'] = Σ_b P(b | a) · ( 1{s₁ = s'}·(1 − p_w·1{s₁ ∉ H∪G}) + 1{s₁ ∉ H∪G}·(p_w/4)·Σ_e 1{move(s₁, e) = s'} ),
//! s₁ = move(s, b)
//! ```
//!
//! is built once as a sparse [`TransitionModel`]. The move-then-push sampler
//! [`GridWorld::sample_step`] (and [`Dynamics::sample_step`]) draws the same law in two stages and
//! says whether and where the wind pushed; the sampling [`Env`], the operators' trials and
//! `eirl_rl::rollout` step through it (Q-learning and Monte-Carlo evaluation draw `s'` from the
//! model's rows: the same law in one draw). Slip and wind are written once, in the code that builds the model
//! and that the sampler shares, and a test checks the sampler's frequencies against the model.
//! Holes and goals are absorbing (self-loops, reward 0).
//!
//! **Reward** for the tile entered, `(goal, hole, frozen)`: Gymnasium's default `(1, 0, 0)` or
//! the paper's shaped `(100, −10, −1)` ([`RewardSchedule::SHAPED`]).
//!
//! **Risk** (docs/method.md §7): level `ℓ(s)` = number of 4-neighbours that are holes; value `2ℓ(s)`;
//! path risk `R = Σ_t 2ℓ(s_t)` over every occupied cell.
//!
//! # Examples
//! ```
//! use eirl_gridworld::{GridMap, GridWorld};
//! let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
//! let mut env = world.env();
//! env.reset(Some(0));
//! let step = env.step(2).unwrap(); // RIGHT
//! assert_eq!((step.obs, step.reward, step.terminated), (1, 0.0, false));
//! ```
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod dynamics;
mod env;
mod error;
pub mod limits;
mod map;
mod model;
mod render;
mod risk;
mod world;

pub use dynamics::{Dynamics, RewardSchedule};
pub use env::{Env, Step, StepInfo};
pub use error::{Error, Result};
pub use map::{Action, BUILTIN_MAPS, GridMap, Tile};
pub use model::{FactoredModel, Transition, TransitionModel};
pub use render::RenderOptions;
pub use risk::PathRisk;
pub use world::{GridWorld, WorldParams, default_max_steps};
