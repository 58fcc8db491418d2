//! Simulated operators and the paper's trial protocol (docs/method.md §8).
//!
//! An operator is Boltzmann-rational with temperature `τ` on a risk-averse reward known to the
//! simulator, `r(s') = goal` on a goal, `hole` on a hole, else `step − risk_per_level · ℓ(s')`
//! (`ℓ` the risk level), planned by value iteration on the map **without wind** (operators do not
//! know the wind): `π(a | s) ∝ exp(Q(s, a)/τ)`, greedy for `τ = 0` (ties: lowest action index).
//! Each intended action goes through a [`CommandChannel`]; the executed action moves the agent
//! under the world's slip, then wind pushes it with probability `p_w` when wind is on — one draw
//! of the grid world's move-then-push sampler ([`Dynamics::sample_step`]), which says whether
//! the wind pushed.
//! Protocol (paper §4.2): per operator, `windy_trials` trials with wind on, then the rest with
//! wind switched on with probability `random_wind`.

use crate::channel::CommandChannel;
use crate::demonstrations::{DemoStep, Demonstrations, Trajectory, TrajectoryMeta};
use crate::error::{Error, Result, check_gamma};
use eirl_gridworld::{Dynamics, GridMap, GridWorld, Tile, limits};
use eirl_rl::{Reward, ViParams, value_iteration};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The reward an operator has in mind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorReward {
    /// Reward for entering a goal. Default 10 (our choice).
    pub goal: f64,
    /// Reward for entering a hole. Default −10 (our choice).
    pub hole: f64,
    /// Reward for entering any other cell. Default −0.1 (our choice).
    pub step: f64,
    /// Penalty per risk level of the cell entered. Default 0.5 (our choice: risk-averse).
    pub risk_per_level: f64,
}

impl Default for OperatorReward {
    fn default() -> Self {
        Self { goal: 10.0, hole: -10.0, step: -0.1, risk_per_level: 0.5 }
    }
}

impl OperatorReward {
    /// `r(s')` for every state of `map`.
    pub fn state_rewards(&self, map: &GridMap) -> Vec<f64> {
        let levels = map.risk_levels();
        (0..map.n_states())
            .map(|s| match map.tile(s) {
                Tile::Goal => self.goal,
                Tile::Hole => self.hole,
                _ => self.step - self.risk_per_level * f64::from(levels[s]),
            })
            .collect()
    }
}

/// A simulated operator: its reward, its temperature and its planning discount.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorModel {
    /// The reward it plans with.
    pub reward: OperatorReward,
    /// Boltzmann temperature `τ ≥ 0`. Default 0.05 (our choice: nearly greedy).
    pub temperature: f64,
    /// Planning discount. Default 0.9 (docs/method.md §10).
    pub gamma: f64,
}

impl Default for OperatorModel {
    fn default() -> Self {
        Self { reward: OperatorReward::default(), temperature: 0.05, gamma: 0.9 }
    }
}

impl OperatorModel {
    /// The default reward with risk penalty `risk_per_level` per level and temperature `τ`.
    pub fn risk_averse(risk_per_level: f64, temperature: f64) -> Self {
        Self {
            reward: OperatorReward { risk_per_level, ..Default::default() },
            temperature,
            ..Default::default()
        }
    }

    /// Checks the fields.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn check(&self) -> Result<()> {
        check_gamma(self.gamma)?;
        if !(self.temperature >= 0.0 && self.temperature.is_finite()) {
            return Err(Error::InvalidParameter {
                name: "temperature",
                value: self.temperature.to_string(),
                why: "the Boltzmann temperature must be finite and non-negative",
            });
        }
        let r = &self.reward;
        for (name, v) in
            [("goal", r.goal), ("hole", r.hole), ("step", r.step), ("risk_per_level", r.risk_per_level)]
        {
            if !v.is_finite() {
                return Err(Error::InvalidParameter {
                    name,
                    value: v.to_string(),
                    why: "rewards must be finite",
                });
            }
        }
        Ok(())
    }

    /// The operator's stochastic policy, row-major `S × 4`, planned on `world` without wind.
    ///
    /// # Errors
    /// As [`OperatorModel::check`]; errors of value iteration.
    pub fn policy(&self, world: &GridWorld) -> Result<Vec<f64>> {
        self.check()?;
        boltzmann_policy(world, &self.reward.state_rewards(world.map()), self.gamma, self.temperature)
    }
}

/// The Boltzmann policy `π(a|s) ∝ exp(Q(s, a)/τ)` (greedy, first best, at `τ = 0`) of the optimal
/// `Q` of the state reward `reward` (paid on entering) at discount `gamma`, planned on `world`
/// without wind; row-major `S × 4`. An operator with any preference over cells, not only the
/// risk levels of [`OperatorReward`].
///
/// # Errors
/// [`Error::InvalidParameter`] for a negative or non-finite `temperature`; errors of value
/// iteration (a bad `gamma` or reward).
pub fn boltzmann_policy(world: &GridWorld, reward: &[f64], gamma: f64, temperature: f64) -> Result<Vec<f64>> {
    if !(temperature >= 0.0 && temperature.is_finite()) {
        return Err(Error::InvalidParameter {
            name: "temperature",
            value: temperature.to_string(),
            why: "the Boltzmann temperature must be finite and non-negative",
        });
    }
    let calm = world.with_dynamics(Dynamics { wind: 0.0, ..*world.dynamics() })?;
    let vi = value_iteration(&calm, Reward::PerState(reward), &ViParams { gamma, ..Default::default() })?;
    let mut probs = vec![0.0; vi.q.len()];
    for (q, p) in vi.q.chunks_exact(4).zip(probs.chunks_exact_mut(4)) {
        let best = q.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        if temperature == 0.0 {
            let a = q.iter().position(|&x| x == best).unwrap_or(0);
            p[a] = 1.0;
        } else {
            let mut z = 0.0;
            for (pa, &qa) in p.iter_mut().zip(q) {
                *pa = ((qa - best) / temperature).exp();
                z += *pa;
            }
            p.iter_mut().for_each(|x| *x /= z);
        }
    }
    Ok(probs)
}

/// The trial protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProtocolParams {
    /// Number of operators. Default 5 (the paper).
    pub operators: usize,
    /// Trials per operator. Default 10 (the paper).
    pub trials: usize,
    /// The first trials with wind on. Default 6 (the paper).
    pub windy_trials: usize,
    /// The wind probability `p_w` when wind is on. Default 0.1 (the paper's lowest).
    pub wind: f64,
    /// Probability that wind is on in the remaining trials. Default 0.5 (the paper).
    pub random_wind: f64,
    /// Step limit per trial; `None` gives the world's.
    pub max_steps: Option<usize>,
    /// Seed of everything random. Default 0.
    pub seed: u64,
}

impl Default for ProtocolParams {
    fn default() -> Self {
        Self {
            operators: 5,
            trials: 10,
            windy_trials: 6,
            wind: 0.1,
            random_wind: 0.5,
            max_steps: None,
            seed: 0,
        }
    }
}

impl ProtocolParams {
    /// Checks the fields.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field; a size error (wrapped) when
    /// `operators × trials` is over [`limits::MAX_TRAJECTORIES`].
    pub fn check(&self) -> Result<()> {
        for (name, v) in [("wind", self.wind), ("random_wind", self.random_wind)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::InvalidParameter {
                    name,
                    value: v.to_string(),
                    why: "a probability must lie in [0, 1]",
                });
            }
        }
        for (name, v) in [("operators", self.operators), ("trials", self.trials)] {
            if v == 0 {
                return Err(Error::InvalidParameter {
                    name,
                    value: "0".into(),
                    why: "at least one is needed",
                });
            }
        }
        if self.max_steps == Some(0) {
            return Err(Error::InvalidParameter {
                name: "max_steps",
                value: "0".into(),
                why: "at least one step",
            });
        }
        limits::checked_product("operators × trials", self.operators, self.trials, limits::MAX_TRAJECTORIES)?;
        Ok(())
    }
}

/// A well-mixed seed for `(seed, operator, trial)` (SplitMix64 finaliser).
fn trial_seed(seed: u64, operator: usize, trial: usize) -> u64 {
    let mut z = seed ^ ((operator as u64) << 32 ^ trial as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Runs the protocol: every operator (all with `model`) does its trials through `channel` on
/// `world`'s map and slip, wind as the protocol says. Trajectories are named `sim-<operator>`,
/// with their trial number, the wind probability in force (0 when off) and their seed.
///
/// # Errors
/// As [`ProtocolParams::check`] and [`OperatorModel::policy`]; the channel's errors.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_irl::{OperatorModel, PerfectChannel, ProtocolParams, simulate_operators};
/// let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
/// let demos = simulate_operators(&world, &OperatorModel::default(), &mut PerfectChannel,
///                                &ProtocolParams::default()).unwrap();
/// assert_eq!(demos.len(), 50);
/// ```
pub fn simulate_operators(
    world: &GridWorld,
    model: &OperatorModel,
    channel: &mut dyn CommandChannel,
    params: &ProtocolParams,
) -> Result<Demonstrations> {
    params.check()?;
    simulate_policy(world, &model.policy(world)?, channel, params)
}

/// The soft-optimal (maximum-causal-entropy) policy of the state reward `reward` at temperature
/// `τ > 0` and discount `gamma < 1`: `π(a|s) = exp((Q_soft(s,a) − V_soft(s))/τ)` of the soft
/// Bellman backup of `reward/τ`, planned without wind; row-major `S × 4`. Its entropy bonus is
/// `τ·ln 4` per step at most, so `τ` must stay small against the step cost or it wanders.
///
/// # Errors
/// [`Error::InvalidParameter`] for `τ ≤ 0` or not finite; errors of the soft backup.
pub fn soft_policy(world: &GridWorld, reward: &[f64], gamma: f64, temperature: f64) -> Result<Vec<f64>> {
    if !(temperature > 0.0 && temperature.is_finite()) {
        return Err(Error::InvalidParameter {
            name: "temperature",
            value: temperature.to_string(),
            why: "a soft-optimal operator needs a positive, finite temperature",
        });
    }
    let calm = world.with_dynamics(Dynamics { wind: 0.0, ..*world.dynamics() })?;
    let scaled: Vec<f64> = reward.iter().map(|r| r / temperature).collect();
    let params = eirl_rl::SoftViParams { gamma, horizon: None, tol: 1e-8, max_iter: 10_000_000 };
    Ok(eirl_rl::soft_value_iteration(&calm, &scaled, &params)?.policy)
}

/// Runs the protocol with every operator following the stochastic `policy` (row-major `S × 4`,
/// e.g. from [`boltzmann_policy`]); otherwise as [`simulate_operators`].
///
/// # Errors
/// As [`ProtocolParams::check`]; [`Error::InvalidParameter`] for a policy of the wrong length;
/// the channel's errors.
pub fn simulate_policy(
    world: &GridWorld,
    policy: &[f64],
    channel: &mut dyn CommandChannel,
    params: &ProtocolParams,
) -> Result<Demonstrations> {
    params.check()?;
    let map = world.map();
    if policy.len() != 4 * map.n_states() {
        return Err(Error::InvalidParameter {
            name: "policy",
            value: format!("{} entries", policy.len()),
            why: "a stochastic policy has 4 entries per state",
        });
    }
    let max_steps = params.max_steps.unwrap_or_else(|| world.max_steps());
    let mut trajectories = limits::try_vec("the trajectories", params.operators * params.trials)?;
    for op in 0..params.operators {
        for trial in 0..params.trials {
            limits::check_interrupt()?;
            let seed = trial_seed(params.seed, op, trial);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let wind_on = trial < params.windy_trials || rng.random::<f64>() < params.random_wind;
            let p_w = if wind_on { params.wind } else { 0.0 };
            let dynamics = Dynamics { wind: p_w, ..*world.dynamics() };
            let mut s = map.start();
            let mut steps = Vec::new();
            while steps.len() < max_steps && !map.is_terminal(s) {
                let row = &policy[4 * s..4 * s + 4];
                let u: f64 = rng.random();
                let mut intended = 3u8;
                let mut acc = 0.0;
                for (a, &p) in row.iter().enumerate().take(3) {
                    acc += p;
                    if u < acc {
                        intended = a as u8;
                        break;
                    }
                }
                let cmd = channel.send(intended, &mut rng)?;
                let a = cmd.executed;
                if a >= 4 {
                    return Err(Error::BadChannel {
                        why: format!("the channel executed action {a}, not in 0..4"),
                    });
                }
                let moved = dynamics.sample_step(map, s, usize::from(a), &mut rng);
                if steps.len() % limits::INTERRUPT_EVERY == limits::INTERRUPT_EVERY - 1 {
                    limits::check_interrupt()?;
                }
                limits::try_grow("a trajectory's steps", &mut steps, limits::MAX_TRAJECTORY_STEPS)?;
                steps.push(DemoStep {
                    s,
                    a,
                    s_next: moved.next,
                    intended: Some(intended),
                    window: cmd.window,
                    decoded: cmd.decoded,
                    votes: (cmd.votes > 1).then_some(cmd.votes),
                    wind_pushed: moved.push.is_some(),
                });
                s = moved.next;
            }
            let meta = TrajectoryMeta {
                operator: format!("sim-{op}"),
                trial: u32::try_from(trial).unwrap_or(u32::MAX),
                wind: p_w,
                seed: Some(seed),
            };
            trajectories.push(Trajectory { meta, steps });
        }
    }
    Ok(Demonstrations::new(trajectories))
}

impl Trajectory {
    /// Qualification (docs/method.md §8): reached a goal, no wind push on the way, and as many steps
    /// as the shortest path (`shortest`, e.g. from [`eirl_rl::bfs_distance`]).
    pub fn qualifies(&self, map: &GridMap, shortest: usize) -> bool {
        self.reached_goal(map) && !self.wind_pushed() && self.steps.len() == shortest
    }
}

impl Demonstrations {
    /// The trajectories that qualify on `world`'s map ([`Trajectory::qualifies`]).
    ///
    /// # Errors
    /// [`Error::NoDemonstrations`] when the goal cannot be reached at all.
    pub fn qualified(&self, world: &GridWorld) -> Result<Demonstrations> {
        let shortest = eirl_rl::bfs_distance(world.map())
            .ok_or(Error::NoDemonstrations { why: "no path reaches the goal, so none can qualify" })?;
        Ok(Demonstrations::new(
            self.trajectories.iter().filter(|t| t.qualifies(world.map(), shortest)).cloned().collect(),
        ))
    }
}
