//! The sampling environment, mirroring Gymnasium's `reset(seed)` / `step(a)`.

use crate::error::{Error, Result};
use crate::map::Action;
use crate::world::GridWorld;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::ops::Deref;

/// What a step tells beyond observation and reward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// The probability of this transition under the model, `T[s, a, s']`.
    pub prob: f64,
    /// Whether the agent ended elsewhere than the intended move takes it: a wind push, or a
    /// slip on slippery ice (a push into the border, which changes nothing, does not count).
    pub deviated: bool,
    /// The direction the wind pushed the agent, after its move; `None` when no push moved it
    /// (see [`crate::Transition::push`]).
    pub pushed: Option<Action>,
}

/// The outcome of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The new state.
    pub obs: usize,
    /// The reward for the tile entered.
    pub reward: f64,
    /// Whether a hole or goal was entered (or the agent was already on one).
    pub terminated: bool,
    /// Whether the step limit was reached without termination.
    pub truncated: bool,
    /// Extra information.
    pub info: StepInfo,
}

/// A sampling environment over a [`GridWorld`]: it draws every transition with the world's
/// move-then-push sampler [`GridWorld::sample_step`], whose law is the exact model's.
///
/// Randomness is a ChaCha8 stream seeded by `reset(Some(seed))`; `reset(None)` keeps the current
/// stream (as Gymnasium does after the first seeding). Without wind a step takes one uniform draw
/// (the inverse CDF of the model's row); with wind, one more to decide a push and one for its
/// direction.
///
/// `W` is how the environment holds its world: `&GridWorld` (from [`GridWorld::env`]) or an owning
/// handle such as `Arc<GridWorld>`.
#[derive(Debug, Clone)]
pub struct Env<W: Deref<Target = GridWorld>> {
    world: W,
    rng: ChaCha8Rng,
    state: usize,
    steps: usize,
    started: bool,
}

impl<W: Deref<Target = GridWorld>> Env<W> {
    /// An environment over `world`; call [`Env::reset`] before stepping.
    pub fn new(world: W) -> Self {
        let state = world.map().start();
        Self { world, rng: ChaCha8Rng::seed_from_u64(0), state, steps: 0, started: false }
    }

    /// The world.
    pub fn world(&self) -> &GridWorld {
        &self.world
    }

    /// Starts an episode at the start cell; `Some(seed)` reseeds the random stream.
    pub fn reset(&mut self, seed: Option<u64>) -> usize {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        self.state = self.world.map().start();
        self.steps = 0;
        self.started = true;
        self.state
    }

    /// The current state.
    pub fn state(&self) -> usize {
        self.state
    }

    /// Steps taken in this episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Takes action `a` (`0 LEFT, 1 DOWN, 2 RIGHT, 3 UP`).
    ///
    /// # Errors
    /// [`Error::InvalidAction`] outside `0..4`; [`Error::NotReset`] before the first reset.
    #[inline]
    pub fn step(&mut self, a: usize) -> Result<Step> {
        if a >= 4 {
            return Err(Error::InvalidAction(i64::try_from(a).unwrap_or(i64::MAX)));
        }
        if !self.started {
            return Err(Error::NotReset);
        }
        let s = self.state;
        let world = &*self.world;
        let (t, prob) = world.sample_step_with_prob(s, a, &mut self.rng);
        let s_next = t.next;
        let map = world.map();
        self.state = s_next;
        self.steps += 1;
        let terminated = map.is_terminal(s_next);
        Ok(Step {
            obs: s_next,
            reward: world.reward(s, s_next),
            terminated,
            truncated: !terminated && self.steps >= world.max_steps(),
            info: StepInfo { prob, deviated: s_next != world.intended(s, a), pushed: t.push },
        })
    }

    /// Draws the next state of `(s, a)` with this environment's stream, as [`Env::step`] would,
    /// without touching the episode (for rollouts that keep their own state).
    #[inline]
    pub fn sample_next(&mut self, s: usize, a: usize) -> usize {
        self.world.sample_step(s, a, &mut self.rng).next
    }
}
