//! A grid world: a map, its dynamics, its reward schedule, its step limit and its exact model.

use crate::dynamics::{Dynamics, RewardSchedule};
use crate::env::Env;
use crate::error::{Error, Result};
use crate::map::{Action, GridMap};
use crate::model::{self, FactoredModel, Transition, TransitionModel};
use rand::Rng;
use std::sync::OnceLock;

/// The default step limit of a map: 100 for maps of at most 16 cells (Gymnasium
/// `FrozenLake-v1`), 200 for at most 64 cells (`FrozenLake8x8-v1`), else `2 · cells` (our choice:
/// room for exploration on large maps).
pub fn default_max_steps(map: &GridMap) -> usize {
    match map.n_states() {
        0..=16 => 100,
        17..=64 => 200,
        n => 2 * n,
    }
}

/// Settings of a [`GridWorld`] beyond its map.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WorldParams {
    /// Slip and wind.
    pub dynamics: Dynamics,
    /// Reward for the tile entered.
    pub reward: RewardSchedule,
    /// Step limit for truncation; `None` gives [`default_max_steps`].
    pub max_steps: Option<usize>,
}

/// A map with its dynamics, reward schedule, step limit and exact transition model.
///
/// # Examples
/// ```
/// use eirl_gridworld::{Dynamics, GridMap, GridWorld, WorldParams};
/// let world = GridWorld::new(
///     GridMap::builtin("8x8").unwrap(),
///     WorldParams { dynamics: Dynamics::windy(0.1), ..Default::default() },
/// ).unwrap();
/// assert_eq!(world.max_steps(), 200);
/// let mut env = world.env();
/// let s0 = env.reset(Some(42));
/// let step = env.step(2).unwrap();
/// assert!(step.obs == s0 + 1 || step.info.deviated);
/// ```
#[derive(Debug, Clone)]
pub struct GridWorld {
    map: GridMap,
    params: WorldParams,
    max_steps: usize,
    model: TransitionModel,
    rewards: Vec<f64>,
    /// `intended[s * 4 + a]`: the cell the intended move leads to (`s` itself on a terminal), so
    /// that [`Env::step`] needs no division to tell a deviation.
    intended: Vec<u32>,
    /// The model's two stages, built on first use ([`GridWorld::factored`]).
    factored: OnceLock<FactoredModel>,
}

impl GridWorld {
    /// Builds the world and its exact model.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for probabilities outside `[0, 1]`, non-finite rewards or a
    /// step limit of 0.
    pub fn new(map: GridMap, params: WorldParams) -> Result<Self> {
        params.reward.check()?;
        if params.max_steps == Some(0) {
            return Err(Error::InvalidParameter {
                name: "max_steps",
                value: "0".into(),
                why: "the step limit must be at least 1",
            });
        }
        let model = TransitionModel::new(&map, &params.dynamics)?;
        let max_steps = params.max_steps.unwrap_or_else(|| default_max_steps(&map));
        let rewards = params.reward.state_rewards(&map);
        let intended = (0..map.n_states())
            .flat_map(|s| {
                let terminal = map.is_terminal(s);
                let map = &map;
                Action::ALL.map(move |a| if terminal { s as u32 } else { map.neighbor(s, a) as u32 })
            })
            .collect();
        Ok(Self { map, params, max_steps, model, rewards, intended, factored: OnceLock::new() })
    }

    /// A deterministic, wind-free world with the default reward.
    ///
    /// # Errors
    /// None in practice; kept fallible for symmetry with [`GridWorld::new`].
    pub fn deterministic(map: GridMap) -> Result<Self> {
        Self::new(map, WorldParams::default())
    }

    /// The same map and step limit with other dynamics (the model is rebuilt).
    ///
    /// # Errors
    /// As [`GridWorld::new`].
    pub fn with_dynamics(&self, dynamics: Dynamics) -> Result<Self> {
        Self::new(self.map.clone(), WorldParams { dynamics, ..self.params })
    }

    /// The same world with another reward schedule.
    ///
    /// # Errors
    /// As [`GridWorld::new`].
    pub fn with_reward(&self, reward: RewardSchedule) -> Result<Self> {
        Self::new(self.map.clone(), WorldParams { reward, ..self.params })
    }

    /// The map.
    pub fn map(&self) -> &GridMap {
        &self.map
    }

    /// The settings.
    pub fn params(&self) -> &WorldParams {
        &self.params
    }

    /// The dynamics.
    pub fn dynamics(&self) -> &Dynamics {
        &self.params.dynamics
    }

    /// The step limit in force.
    pub fn max_steps(&self) -> usize {
        self.max_steps
    }

    /// The exact transition model.
    pub fn model(&self) -> &TransitionModel {
        &self.model
    }

    /// The exact model in its two stages, the move then the wind's push ([`FactoredModel`]),
    /// built on the first call and kept (solvers that sweep the model many times read it: fewer
    /// entries than [`GridWorld::model`] under wind).
    ///
    /// # Errors
    /// As [`FactoredModel::new`] (on the first call).
    pub fn factored(&self) -> Result<&FactoredModel> {
        if let Some(f) = self.factored.get() {
            return Ok(f);
        }
        let f = FactoredModel::new(&self.map, &self.params.dynamics)?;
        Ok(self.factored.get_or_init(|| f))
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.map.n_states()
    }

    /// The schedule reward for entering each state (`r[s']`).
    pub fn state_rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// The reward of the transition `s → s'`: 0 for a terminal state's self-loop, otherwise
    /// the schedule's reward for the tile of `s'` (Gymnasium's `env.P` rewards).
    #[inline]
    pub fn reward(&self, s: usize, s_next: usize) -> f64 {
        if self.map.is_terminal(s) { 0.0 } else { self.rewards[s_next] }
    }

    /// The cell the intended move `a` leads to from `s`: the neighbour in direction `a`
    /// (clipped at the border), or `s` itself when `s` is terminal. Panics if `s >= n_states()`
    /// or `a >= 4`.
    #[inline]
    pub fn intended(&self, s: usize, a: usize) -> usize {
        self.intended[s * 4 + a] as usize
    }

    /// Draws one step of `(s, a)`: the move (with slip), then the wind's push, with the push that
    /// happened — [`Dynamics::sample_step`] with this world's dynamics. Its law is the model's row
    /// `T[s, a, ·]`. Panics if `s >= n_states()` or `a >= 4`.
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::{Dynamics, GridMap, GridWorld, WorldParams};
    /// use rand::SeedableRng;
    /// let world = GridWorld::new(
    ///     GridMap::builtin("8x8").unwrap(),
    ///     WorldParams { dynamics: Dynamics::windy(0.3), ..Default::default() },
    /// ).unwrap();
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    /// let t = world.sample_step(9, 2, &mut rng);
    /// assert!(world.model().prob(9, 2, t.next) > 0.0);
    /// ```
    #[inline]
    pub fn sample_step<R: Rng>(&self, s: usize, a: usize, rng: &mut R) -> Transition {
        self.sample_step_with_prob(s, a, rng).0
    }

    /// As [`GridWorld::sample_step`], with the model probability `T[s, a, next]` of the state
    /// drawn (for [`Env::step`]'s `info.prob`).
    #[inline]
    pub(crate) fn sample_step_with_prob<R: Rng>(&self, s: usize, a: usize, rng: &mut R) -> (Transition, f64) {
        let world = Some((&self.model, self.intended(s, a)));
        let (t, p) = model::draw(&self.params.dynamics, &self.map, s, a, rng, world);
        (t, p.unwrap_or_else(|| self.model.prob(s, a, t.next)))
    }

    /// A sampling environment over this world.
    pub fn env(&self) -> Env<&GridWorld> {
        Env::new(self)
    }

    /// Checks that `v` has one finite value per state.
    ///
    /// # Errors
    /// [`Error::BadVector`] naming `what`.
    pub fn check_state_vector(&self, what: &'static str, v: &[f64]) -> Result<()> {
        let n = self.n_states();
        if v.len() != n {
            return Err(Error::BadVector { what, expected: n, got: v.len().to_string() });
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::BadVector {
                what,
                expected: n,
                got: format!("a non-finite value at index {i}"),
            });
        }
        Ok(())
    }
}
