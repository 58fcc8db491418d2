//! The EIRL planner (docs/method.md §10): Q-learning on `R_IRL(s') = wᵀφ(s')` with expert
//! dependency `λ` — at each step, with probability `λ`, the experts' most frequent action at the
//! current state (where they visited it), otherwise eirl-rl's ε-greedy.

use crate::demonstrations::Demonstrations;
use crate::error::{Error, Result};
use crate::features::Features;
use eirl_gridworld::GridWorld;
use eirl_rl::{Behaviour, QLearning, QParams, Reward, q_learning};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A [`Behaviour`] that follows the experts with probability `λ` where they went.
///
/// The experts' action at a state is the most frequent executed action there over all
/// trajectories; ties go to the lowest action index (`LEFT < DOWN < RIGHT < UP`). A uniform draw
/// is taken only at states the experts visited (`λ = 0` draws nothing: plain Q-learning).
#[derive(Debug, Clone, PartialEq)]
pub struct ExpertGuide {
    actions: Vec<Option<u8>>,
    lambda: f64,
}

impl ExpertGuide {
    /// A guide from demonstrations for a world of `n_states` states.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for `λ ∉ [0, 1]`.
    pub fn new(demos: &Demonstrations, n_states: usize, lambda: f64) -> Result<Self> {
        if !(0.0..=1.0).contains(&lambda) {
            return Err(Error::InvalidParameter {
                name: "lam",
                value: lambda.to_string(),
                why: "the expert dependency λ must lie in [0, 1]",
            });
        }
        Ok(Self { actions: demos.most_frequent_actions(n_states), lambda })
    }

    /// The experts' action at each state (`None` where unvisited).
    pub fn actions(&self) -> &[Option<u8>] {
        &self.actions
    }
}

/// The experts' deterministic policy on `world`: at every state they visited, their most
/// frequent action there ([`Demonstrations::most_frequent_actions`], the action the λ guide
/// follows); elsewhere the closed-loop A* policy ([`eirl_rl::astar_policy`]).
///
/// # Errors
/// [`Error::InvalidTrajectory`] for demonstrations `world` cannot produce (as recorded, wind
/// included).
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_irl::{Demonstrations, expert_policy};
/// let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
/// let demos = Demonstrations::from_actions(&world, &["RRRRRRRDDDDDDD"]).unwrap();
/// let policy = expert_policy(&world, &demos).unwrap();
/// assert_eq!((policy[0], policy[7]), (2, 1)); // RIGHT along the top row, DOWN at its end
/// ```
pub fn expert_policy(world: &GridWorld, demos: &Demonstrations) -> Result<Vec<u8>> {
    demos.validate_as_recorded(world)?;
    let mut policy = eirl_rl::astar_policy(world.map());
    for (p, a) in policy.iter_mut().zip(demos.most_frequent_actions(world.n_states())) {
        if let Some(a) = a {
            *p = a;
        }
    }
    Ok(policy)
}

impl Behaviour for ExpertGuide {
    fn choose(&mut self, state: usize, _q_row: &[f64], rng: &mut ChaCha8Rng) -> Option<usize> {
        let a = self.actions.get(state).copied().flatten()?;
        if self.lambda > 0.0 && rng.random::<f64>() < self.lambda { Some(usize::from(a)) } else { None }
    }
}

/// EIRL planning: Q-learning on `R(s') = wᵀφ(s')` guided by the demonstrations with
/// dependency `λ`.
///
/// # Errors
/// [`Error::BadFeatures`] for `w` or features that do not fit; [`Error::InvalidParameter`] for
/// `λ`; [`Error::InvalidTrajectory`] for demonstrations the world cannot produce; errors of
/// Q-learning.
pub fn eirl_plan(
    world: &GridWorld,
    w: &[f64],
    features: &Features,
    demos: &Demonstrations,
    lambda: f64,
    params: &QParams,
) -> Result<QLearning> {
    features.check_map(world.map())?;
    let reward = features.state_reward(w)?;
    guided_q_learning(world, Reward::PerState(&reward), demos, lambda, params)
}

/// [`eirl_plan`] on any reward: Q-learning on `reward` (the world's schedule or a per-state
/// reward), guided by the demonstrations with dependency `λ` ([`ExpertGuide`]).
///
/// # Errors
/// [`Error::InvalidTrajectory`] for demonstrations the world cannot produce;
/// [`Error::InvalidParameter`] for `λ`; errors of Q-learning.
pub fn guided_q_learning(
    world: &GridWorld,
    reward: Reward<'_>,
    demos: &Demonstrations,
    lambda: f64,
    params: &QParams,
) -> Result<QLearning> {
    demos.validate_as_recorded(world)?;
    let mut guide = ExpertGuide::new(demos, world.n_states(), lambda)?;
    Ok(q_learning(world, reward, params, Some(&mut guide))?)
}
