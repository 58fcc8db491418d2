//! Tabular Q-learning with ε-greedy exploration and a behaviour hook.

use crate::error::{Result, ensure};
use crate::policy::greedy_policy;
use crate::reward::Reward;
use eirl_gridworld::{GridWorld, Tile, limits};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The exploration rate over the episodes `e = 0 .. E−1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Epsilon {
    /// A fixed rate `ε ∈ [0, 1]`.
    Fixed(f64),
    /// `ε_e = start + (end − start) · e / (E − 1)`, both in `[0, 1]`.
    Linear {
        /// ε of the first episode.
        start: f64,
        /// ε of the last episode.
        end: f64,
    },
    /// `ε_e = start · (end / start)^(e / (E − 1))`, both in `(0, 1]` (docs/method.md §10: 1.0 → 0.01).
    Exponential {
        /// ε of the first episode.
        start: f64,
        /// ε of the last episode.
        end: f64,
    },
}

impl Epsilon {
    /// ε of episode `e` out of `episodes`.
    pub fn at(&self, e: usize, episodes: usize) -> f64 {
        let x = if episodes > 1 { e as f64 / (episodes - 1) as f64 } else { 0.0 };
        match *self {
            Epsilon::Fixed(eps) => eps,
            Epsilon::Linear { start, end } => start + (end - start) * x,
            Epsilon::Exponential { start, end } => start * (end / start).powf(x),
        }
    }

    fn check(&self) -> Result<()> {
        let unit = |v: f64| (0.0..=1.0).contains(&v);
        match *self {
            Epsilon::Fixed(e) => ensure(unit(e), "epsilon", e, "an exploration rate must lie in [0, 1]"),
            Epsilon::Linear { start, end } => {
                ensure(unit(start), "epsilon", start, "an exploration rate must lie in [0, 1]")?;
                ensure(unit(end), "epsilon_end", end, "an exploration rate must lie in [0, 1]")
            }
            Epsilon::Exponential { start, end } => {
                let pos = |v: f64| v > 0.0 && v <= 1.0;
                ensure(pos(start), "epsilon", start, "exponential decay needs a rate in (0, 1]")?;
                ensure(pos(end), "epsilon_end", end, "exponential decay needs a rate in (0, 1]")
            }
        }
    }
}

/// Hyperparameters of [`q_learning`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QParams {
    /// Episodes, at least 1. Default 60,000 (docs/method.md §10).
    pub episodes: usize,
    /// Learning rate `α ∈ (0, 1]`. Default 0.1 (docs/method.md §10).
    pub alpha: f64,
    /// Discount `γ ∈ [0, 1]`. Default 0.9 (docs/method.md §10).
    pub gamma: f64,
    /// Exploration. Default `Fixed(0.1)` (docs/method.md §10's fixed alternative).
    pub epsilon: Epsilon,
    /// Seed of the ChaCha8 stream. Default 0.
    pub seed: u64,
    /// Step limit per episode, at least 1; `None` (default) uses the world's `max_steps()`.
    pub max_steps: Option<usize>,
}

impl Default for QParams {
    fn default() -> Self {
        Self {
            episodes: 60_000,
            alpha: 0.1,
            gamma: 0.9,
            epsilon: Epsilon::Fixed(0.1),
            seed: 0,
            max_steps: None,
        }
    }
}

impl QParams {
    /// Checks every field lies in its domain.
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] naming the field.
    pub fn check(&self) -> Result<()> {
        ensure(self.episodes >= 1, "episodes", self.episodes, "at least one episode is needed")?;
        ensure(
            self.alpha > 0.0 && self.alpha <= 1.0,
            "alpha",
            self.alpha,
            "the learning rate must lie in (0, 1]",
        )?;
        ensure((0.0..=1.0).contains(&self.gamma), "gamma", self.gamma, "the discount must lie in [0, 1]")?;
        if let Some(m) = self.max_steps {
            ensure(m >= 1, "max_steps", m, "the step limit must be at least 1")?;
        }
        self.epsilon.check()
    }
}

/// A hook that may override the ε-greedy choice at each step (for example, with probability λ,
/// the experts' action — docs/method.md §10).
pub trait Behaviour {
    /// `Some(a)` (`a < 4`) takes action `a` instead of the ε-greedy choice; `None` keeps ε-greedy.
    /// `q_row` is the current `Q(state, ·)`; `rng` is the learner's stream, so a seeded run stays
    /// reproducible. An `a ≥ 4` is treated as `None`.
    fn choose(&mut self, state: usize, q_row: &[f64], rng: &mut ChaCha8Rng) -> Option<usize>;
}

/// The outcome of [`q_learning`].
#[derive(Debug, Clone, PartialEq)]
pub struct QLearning {
    /// `Q(s, a)`, row-major `S × 4`.
    pub q: Vec<f64>,
    /// Episodes run.
    pub episodes: usize,
    /// Episodes that reached a goal.
    pub successes: usize,
    /// Steps taken over all episodes.
    pub steps: usize,
    /// Per state, a bit mask of the actions taken there at least once (bit `a` for action `a`).
    pub tried: Vec<u8>,
}

impl QLearning {
    /// The greedy policy: per state the action of largest `Q(s, a)` **among the actions tried
    /// there** (an untried action's `Q = 0` is its initial value, not an estimate), lowest index
    /// on ties; a state where nothing was tried falls back to [`greedy_policy`] over all four.
    ///
    /// This matters when a behaviour hook narrows exploration: with full expert reliance (λ = 1)
    /// only the experts' action is ever tried at the states they visited, and its learned value
    /// may well be below the untouched zeros of the other actions.
    pub fn policy(&self) -> Vec<u8> {
        let mut policy = greedy_policy(&self.q);
        for (s, (row, &mask)) in self.q.chunks_exact(4).zip(&self.tried).enumerate() {
            if mask != 0 && mask != 0b1111 {
                let mut best: Option<(usize, f64)> = None;
                for (a, &v) in row.iter().enumerate() {
                    if mask & (1 << a) != 0 && best.is_none_or(|(_, b)| v > b) {
                        best = Some((a, v));
                    }
                }
                if let Some((a, _)) = best {
                    policy[s] = a as u8;
                }
            }
        }
        policy
    }
}

/// Tabular Q-learning from the start state: per step, action `a` from the behaviour hook or
/// ε-greedy on `Q(s, ·)` (greedy ties: lowest index), `s' ~ T[s, a, ·]`, then
///
/// ```text
/// Q(s, a) ← Q(s, a) + α (y − Q(s, a)),   y = r(s, s')                     if s' ∈ H∪G,
///                                          y = r(s, s') + γ max_b Q(s', b)  otherwise.
/// ```
///
/// An episode ends on a hole or goal or after the step limit (a truncation bootstraps as
/// usual). `Q` starts at 0. Flat arrays, no allocation per step. Randomness: one ChaCha8 stream
/// seeded with `seed`; per ε-greedy step one 32-bit draw `x` explores iff `x < thr`, with
/// `thr = ⌊ε·2³²⌋` rounded down to a multiple of 4 (ε quantised to ~1e-9), and then takes
/// action `x mod 4` (exactly uniform); a transition row with a single next state draws nothing,
/// a stochastic one draws one uniform `f64` for the model's inverse CDF.
///
/// # Errors
/// [`crate::Error::InvalidParameter`] from [`QParams::check`]; a bad per-state reward.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld, RewardSchedule};
/// use eirl_rl::{QParams, Reward, q_learning};
/// let world = GridWorld::deterministic(GridMap::builtin("4x4").unwrap()).unwrap()
///     .with_reward(RewardSchedule::SHAPED).unwrap();
/// let params = QParams { episodes: 2_000, ..Default::default() };
/// let ql = q_learning(&world, Reward::Schedule, &params, None).unwrap();
/// assert!(ql.successes > 1_000);
/// ```
pub fn q_learning(
    world: &GridWorld,
    reward: Reward<'_>,
    params: &QParams,
    mut behaviour: Option<&mut dyn Behaviour>,
) -> Result<QLearning> {
    params.check()?;
    let r = reward.entry_rewards(world)?;
    let (model, map) = (world.model(), world.map());
    let n = world.n_states();
    let max_steps = params.max_steps.unwrap_or_else(|| world.max_steps());
    // Per state: the reward for entering it and its kind (0 ice, 1 hole, 2 goal).
    let enter: Vec<(f64, u8)> = map
        .tiles()
        .iter()
        .zip(r.iter())
        .map(|(t, &r)| {
            let kind = match t {
                Tile::Hole => 1,
                Tile::Goal => 2,
                _ => 0,
            };
            (r, kind)
        })
        .collect();
    // Per (s, a): when the row has a single entry, its next state with that state's reward and
    // kind (one load on the critical path); else `STOCHASTIC` and the draw decides.
    const STOCHASTIC: u32 = u32::MAX;
    let single: Vec<[Edge; 4]> = (0..n)
        .map(|s| {
            std::array::from_fn(|a| {
                let (next, _) = model.row(s, a);
                if next.len() == 1 {
                    let (reward, kind) = enter[next[0] as usize];
                    Edge { next: next[0], kind, reward }
                } else {
                    Edge { next: STOCHASTIC, kind: 0, reward: 0.0 }
                }
            })
        })
        .collect();
    let (alpha, gamma) = (params.alpha, params.gamma);
    let mut q = vec![[0.0f64; 4]; n];
    // `greedy[s] = argmax_row(&q[s])`, kept up to date after each update of row `s`, so that the
    // next step's action does not wait on four loads and a comparison tree (same actions, same
    // numbers: it is the same argmax, computed earlier).
    let mut greedy = vec![0u8; n];
    let mut tried = vec![0u8; n];
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let start = map.start();
    let (mut successes, mut steps) = (0usize, 0usize);
    for e in 0..params.episodes {
        // Explore iff a 32-bit draw x < thr; thr is a multiple of 4, so then x & 3 is uniform.
        let thr = ((params.epsilon.at(e, params.episodes) * 4_294_967_296.0) as u64) & !3;
        let mut s = start;
        for _ in 0..max_steps {
            let row = &q[s];
            let hooked = match behaviour.as_mut() {
                Some(b) => b.choose(s, row, &mut rng).filter(|&a| a < 4),
                None => None,
            };
            let a = match hooked {
                Some(a) => a,
                None => {
                    let x = u64::from(rng.next_u32());
                    if x < thr { (x & 3) as usize } else { usize::from(greedy[s]) }
                }
            };
            let edge = single[s][a];
            let (s_next, reward, kind) = if edge.next != STOCHASTIC {
                (edge.next as usize, edge.reward, edge.kind)
            } else {
                let s_next = model.sample(s, a, rng.random());
                let (reward, kind) = enter[s_next];
                (s_next, reward, kind)
            };
            let target = if kind == 0 {
                let nr = &q[s_next];
                reward + gamma * max4(nr)
            } else {
                reward
            };
            let qa = &mut q[s][a];
            *qa += alpha * (target - *qa);
            greedy[s] = argmax_row(&q[s]) as u8;
            tried[s] |= 1 << a;
            steps += 1;
            if steps % limits::INTERRUPT_EVERY == 0 {
                limits::check_interrupt()?;
            }
            s = s_next;
            if kind != 0 {
                successes += usize::from(kind == 2);
                break;
            }
        }
    }
    let q: Vec<f64> = q.into_iter().flatten().collect();
    Ok(QLearning { q, episodes: params.episodes, successes, steps, tried })
}

/// The first index of the largest of four Q values (NaN-free: Q stays finite), as a two-level
/// tournament in which a strict `>` keeps the lower index on ties.
#[inline]
fn argmax_row(r: &[f64; 4]) -> usize {
    let w01 = usize::from(r[1] > r[0]);
    let w23 = 2 + usize::from(r[3] > r[2]);
    if r[w23] > r[w01] { w23 } else { w01 }
}

/// The largest of four Q values as a plain `maxsd` tree: Q stays finite, so `f64::max`'s NaN
/// handling (three extra instructions per comparison on the loop's critical path) is not needed.
#[inline]
fn max4(r: &[f64; 4]) -> f64 {
    let m = |a: f64, b: f64| if a > b { a } else { b };
    m(m(r[0], r[1]), m(r[2], r[3]))
}

/// A deterministic transition, precomputed.
#[derive(Clone, Copy)]
struct Edge {
    next: u32,
    kind: u8,
    reward: f64,
}
