//! Where the reward of a transition comes from: the world's schedule or a per-state vector.

use crate::error::Result;
use eirl_gridworld::{GridWorld, limits};
use std::borrow::Cow;

/// The reward `r(s, s')` a planner or learner optimises.
///
/// Both variants pay for the state entered and pay 0 on a terminal state's self-loop (terminal
/// states are absorbing), so `r(s, s') = 1{s ∉ H∪G} · r[s']`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reward<'a> {
    /// The world's schedule: `r(s, s') = world.reward(s, s')`.
    Schedule,
    /// A per-state vector: `r(s, s') = r[s']` for a non-terminal `s` (one finite value per state,
    /// checked with [`GridWorld::check_state_vector`]).
    PerState(&'a [f64]),
}

impl Reward<'_> {
    /// The reward of entering each state, checked against `world`.
    ///
    /// # Errors
    /// [`eirl_gridworld::Error::BadVector`] (wrapped) for a per-state vector of the wrong length or
    /// with non-finite values or values over [`limits::MAX_REWARD`] in magnitude.
    pub fn entry_rewards<'w>(&'w self, world: &'w GridWorld) -> Result<Cow<'w, [f64]>> {
        match *self {
            Reward::Schedule => Ok(Cow::Borrowed(world.state_rewards())),
            Reward::PerState(r) => {
                world.check_state_vector("state_reward", r)?;
                if let Some(i) = r.iter().position(|x| x.abs() > limits::MAX_REWARD) {
                    return Err(eirl_gridworld::Error::BadVector {
                        what: "state_reward",
                        expected: r.len(),
                        got: format!("{} at index {i}, over the magnitude limit 1e100", r[i]),
                    }
                    .into());
                }
                Ok(Cow::Borrowed(r))
            }
        }
    }
}
