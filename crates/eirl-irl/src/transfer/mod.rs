//! The transfer benchmark (docs/method.md §10–§11): learn `w` where the operators demonstrated, plan
//! on maps nobody demonstrated on, and compare with fair baselines and controls there.
//!
//! # The planning rule ([`Horizon::TimeScaled`])
//!
//! A reward learned on a source map whose shortest path has `L₀` steps, at discount `γ₀`, is
//! planned on a target map whose shortest path has `L` steps as if the target's shortest path
//! took as long as the source's: one source step is `τ = L / L₀` target steps, so the target's
//! discount is `γ = γ₀^{1/τ}` and the reward of entering a non-terminal cell is scaled by
//! `1/τ`, while the one-off reward of entering a hole or a goal is kept. This is the
//! discretisation-invariant reading of a per-step reward rate and a discount rate: along the
//! shortest path the discount profile and the summed step reward are those of the source map,
//! so the trade-off between a long walk and an early exit (a hole) is the one the experts showed.
//! A fixed `γ₀ = 0.9` ([`Horizon::Fixed`], the paper's) makes the goal's reward vanish
//! (`0.9^{126}` ≈ 2·10⁻⁶ on a 64 × 64 map) and a hole the cheaper exit. The rule is applied to
//! every reward-planning method alike (EIRL, shaped, oracle, controls), so none gets an unfair
//! horizon. The measurement that chose it is in ARCHITECTURE.md.
//!
//! # Methods on a target map
//!
//! `eirl` (value iteration on `φ(s)ᵀw`), `eirl_q` (the paper's Q-learning on the same reward, no
//! λ guidance since nobody demonstrated there), `eirl_fixed_gamma` (value iteration at the
//! paper's fixed γ₀, unscaled), `astar` (the paper's right-first order `RDLU`, with the spread
//! over all 24 move orders in `orders`), `shaped_q` (Q-learning on (100, −10, −1), seed 0, with
//! the spread over seeds in `seeds`), `shaped_vi`, `oracle` (the operators' own reward: the
//! ceiling), `risk_neutral` (the whole pipeline with risk penalty 0: a control that must not come
//! out safe) and `onehot` (the one-hot state reward of the source map, resampled to the target
//! by nearest cell: it cannot transfer). Every policy is planned wind-free, as the operators
//! plan, and evaluated exactly under each wind.
//!
//! # EVD
//!
//! `EVD = V*(start) − V^π(start)` under the operators' true reward, planned by the same rule on
//! the same wind-free world; `V^π(start)` is [`crate::policy_value`] (from the discounted
//! occupancy of π, entry-reward convention). Normalised:
//! `EVD / (V*(start) − V^uniform(start))`, `V^uniform` the uniformly random policy's value.

mod spec;
mod stats;
pub mod tradeoff;

pub use spec::{MAX_MAPS, MAX_SIDE, expand_map_spec, load_map_spec};
pub use stats::{Interval, MethodSummary, Paired, SizeSummary, Summary, Target, WindSummary, summarize};

use crate::apprenticeship::{ApprenticeshipParams, Method, PooledMap, apprenticeship_pooled};
use crate::channel::{CommandChannel, ConfusionChannel, PerfectChannel};
use crate::demonstrations::Demonstrations;
use crate::error::{Error, Result};
use crate::expectations::{Policy, empirical_expectations};
use crate::experts::{ExpertRule, expert_set};
use crate::features::Features;
use crate::mce::{MceParams, mce_irl};
use crate::operators::{OperatorModel, OperatorReward, ProtocolParams, simulate_operators};
use crate::reward_metrics::policy_value;
use crate::voting::Voting;
use eirl_gridworld::{Action, Dynamics, GridMap, GridWorld, RewardSchedule};
use eirl_rl::{
    AstarOptions, Epsilon, Evaluation, Horizon as EvalHorizon, QParams, Reward, ViParams, astar_policy_with,
    astar_with, bfs_distance, evaluate_exact_with, q_learning, value_iteration,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How a reward learned on one map is planned on another.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Horizon {
    /// `γ = γ₀^{L₀/L}`, non-terminal rewards × `L₀/L` (the module docs). Default.
    #[default]
    TimeScaled,
    /// `γ = γ₀`, rewards as learned (the paper).
    Fixed,
    /// `γ = γ₀^{L₀/L}`, rewards as learned: the ablation that scales the discount alone.
    DiscountOnly,
}

/// The discount and non-terminal reward scale on a target map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Planning {
    /// Discount on the target map.
    pub gamma: f64,
    /// Factor on the reward of entering a non-terminal cell.
    pub scale: f64,
}

impl Horizon {
    /// The planning of a target map with shortest path `target_length`, for a reward learned at
    /// `gamma0` on a source map with shortest path `source_length`.
    ///
    /// # Examples
    /// ```
    /// use eirl_irl::Horizon;
    /// let p = Horizon::TimeScaled.planning(0.9, 14, 28);
    /// assert!((p.gamma - 0.9f64.sqrt()).abs() < 1e-12 && p.scale == 0.5);
    /// assert_eq!(Horizon::Fixed.planning(0.9, 14, 28).gamma, 0.9);
    /// ```
    pub fn planning(self, gamma0: f64, source_length: usize, target_length: usize) -> Planning {
        match self {
            Horizon::Fixed => Planning { gamma: gamma0, scale: 1.0 },
            Horizon::DiscountOnly => {
                let ratio = source_length.max(1) as f64 / target_length.max(1) as f64;
                Planning { gamma: gamma0.powf(ratio), scale: 1.0 }
            }
            Horizon::TimeScaled => {
                let ratio = source_length.max(1) as f64 / target_length.max(1) as f64;
                Planning { gamma: gamma0.powf(ratio), scale: ratio }
            }
        }
    }
}

/// `r` with the reward of every non-terminal cell multiplied by `scale`.
pub fn scaled_reward(map: &GridMap, r: &[f64], scale: f64) -> Vec<f64> {
    r.iter().enumerate().map(|(s, &x)| if map.is_terminal(s) { x } else { x * scale }).collect()
}

// ---- the source: operators, channels and the learned reward -------------------------------

/// A command channel of the source demonstrations.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct ChannelSpec {
    /// Its name in the results (`"perfect"`, `"0.9"`, `"decoder-5"`, …).
    pub name: String,
    /// A confusion matrix mixed toward chance, `α I + (1 − α) J/4` with `α = (4a − 1)/3`, so
    /// that one window is decoded right with probability `a ∈ [0.25, 1]`.
    pub accuracy: Option<f64>,
    /// A measured confusion matrix (rows: true class), e.g. the shipped decoder's.
    pub matrix: Option<Vec<Vec<f64>>>,
    /// Its class → action map (default: the identity for 4 classes).
    pub class_to_action: Option<Vec<u8>>,
    /// Windows decoded per command, the plurality executed (default 1).
    pub votes: Option<usize>,
}

impl ChannelSpec {
    /// The perfect channel.
    pub fn perfect() -> Self {
        Self { name: "perfect".into(), ..Default::default() }
    }

    /// The row-major matrix and class count, `None` for the perfect channel.
    fn matrix(&self) -> Result<Option<(Vec<f64>, usize)>> {
        let bad = |why: String| Error::BadChannel { why: format!("channel {:?}: {why}", self.name) };
        match (&self.accuracy, &self.matrix) {
            (Some(_), Some(_)) => Err(bad("give an accuracy or a matrix, not both".into())),
            (Some(a), None) => {
                if !(0.25..=1.0).contains(a) {
                    return Err(bad(format!(
                        "accuracy {a} is outside [0.25, 1] (0.25 is chance for 4 actions)"
                    )));
                }
                if *a == 1.0 {
                    return Ok(None);
                }
                let alpha = (4.0 * a - 1.0) / 3.0;
                let m = (0..16)
                    .map(|i| if i % 5 == 0 { alpha + (1.0 - alpha) / 4.0 } else { (1.0 - alpha) / 4.0 });
                Ok(Some((m.collect(), 4)))
            }
            (None, Some(rows)) => {
                let c = rows.len();
                if rows.iter().any(|r| r.len() != c) {
                    return Err(bad("the confusion matrix is not square".into()));
                }
                Ok(Some((rows.iter().flatten().copied().collect(), c)))
            }
            (None, None) => Ok(None),
        }
    }

    fn build(&self) -> Result<Voting<Box<dyn CommandChannel + Send>>> {
        let inner: Box<dyn CommandChannel + Send> = match self.matrix()? {
            None => Box::new(PerfectChannel),
            Some((m, c)) => Box::new(ConfusionChannel::new(m, c, self.class_to_action.clone())?),
        };
        Voting::new(inner, self.votes.unwrap_or(1))
    }
}

/// The simulated operators and the reward learning of the source (the demo's defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SourceConfig {
    /// The map they demonstrate on. Default `"8x8"`.
    pub map: String,
    /// More maps they demonstrate on, pooled with `map` (specs; ranges expanded). Default none.
    pub train_maps: Vec<String>,
    /// Operators. Default 5.
    pub operators: usize,
    /// Trials each. Default 10.
    pub trials: usize,
    /// Trials with wind on first. Default 6.
    pub windy_trials: usize,
    /// Wind probability of the trials. Default 0.1.
    pub wind: f64,
    /// Boltzmann temperature. Default 0.05.
    pub temperature: f64,
    /// Penalty per risk level of the operators' reward. Default 0.5.
    pub risk_penalty: f64,
    /// Seed of the trials. Default 0.
    pub seed: u64,
    /// Fewest qualified trajectories before the rule is relaxed ([`expert_set`]). Default 3.
    pub min_qualified: usize,
    /// `"max-margin"`, `"projection"` (apprenticeship learning) or `"mce"` (maximum-causal-entropy
    /// IRL, one source map). Default max-margin.
    pub method: String,
    /// L2 regularisation of MCE IRL. Default 0.
    pub l2: f64,
    /// Discount of the learning, `γ₀`. Default 0.9.
    pub gamma: f64,
    /// Stopping margin. Default 1e-3.
    pub epsilon: f64,
    /// Iteration cap. Default 50.
    pub max_iter: usize,
}

impl Default for SourceConfig {
    fn default() -> Self {
        Self {
            map: "8x8".into(),
            train_maps: Vec::new(),
            operators: 5,
            trials: 10,
            windy_trials: 6,
            wind: 0.1,
            temperature: 0.05,
            risk_penalty: 0.5,
            seed: 0,
            min_qualified: 3,
            method: "max-margin".into(),
            l2: 0.0,
            gamma: 0.9,
            epsilon: 1e-3,
            max_iter: 50,
        }
    }
}

/// Which state features a learned reward uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureKind {
    /// The default six ([`Features::default_for`]): they exist on every map.
    #[default]
    Default,
    /// One-hot state features of the source map.
    OneHot,
}

/// A reward learned on the source, with how it was learned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnedReward {
    /// Its name (`eirl`, `risk_neutral`, `onehot`, or a channel's name).
    pub name: String,
    /// Its features.
    pub features: FeatureKind,
    /// The weights.
    pub w: Vec<f64>,
    /// The (first) source map's rows.
    pub source_map: Vec<String>,
    /// How many source maps the reward was learned on (those with an expert set).
    #[serde(default = "one")]
    pub source_maps: usize,
    /// The first source map's shortest path `L₀`.
    pub source_length: usize,
    /// Discount of the learning `γ₀`.
    pub gamma: f64,
    /// The channel's name (`"file"` for demonstrations read from a file).
    pub channel: String,
    /// The operators' risk penalty (`None` for demonstrations from a file).
    pub risk_penalty: Option<f64>,
    /// Trajectories gathered.
    pub trajectories: usize,
    /// Trajectories in the expert set.
    pub experts: usize,
    /// Of them, how many met the strict rule.
    pub strict: usize,
    /// The rule that chose the expert set.
    pub rule: ExpertRule,
    /// Share of commands whose executed action was the intended one (`None` without intents).
    pub executed_accuracy: Option<f64>,
    /// `μ_E` of the expert set (default features, for every reward, so channels compare).
    pub mu_expert: Vec<f64>,
    /// `‖μ_E − μ_E(perfect channel)‖₂`, filled by [`learn_channels`].
    pub mu_error: Option<f64>,
    /// Apprenticeship status and iterations.
    pub status: String,
    /// Iterations made.
    pub iterations: usize,
}

impl LearnedReward {
    /// The reward `r(s)` of this reward on `map` before scaling: `φ(s)ᵀw`, or for one-hot weights
    /// the source cell nearest in relative position (`⌊r·R₀/R⌋, ⌊c·C₀/C⌋`).
    ///
    /// # Errors
    /// [`Error::BadFeatures`] when `w` does not fit the features.
    pub fn state_reward(&self, map: &GridMap) -> Result<Vec<f64>> {
        match self.features {
            FeatureKind::Default => Features::default_for(map).state_reward(&self.w),
            FeatureKind::OneHot => {
                let r0 = self.source_map.len().max(1);
                let c0 = self.source_map.first().map_or(1, |r| r.chars().count().max(1));
                if self.w.len() != r0 * c0 {
                    return Err(Error::BadFeatures {
                        what: "one-hot weights",
                        why: format!("{} weights for a {r0}x{c0} source map", self.w.len()),
                    });
                }
                Ok((0..map.n_states())
                    .map(|s| {
                        let (r, c) = map.coords(s);
                        self.w[(r * r0 / map.rows()) * c0 + c * c0 / map.cols()]
                    })
                    .collect())
            }
        }
    }
}

/// The share of commands executed as intended, over the demonstrations of every source map
/// (`None` without intents), and the number of trajectories.
fn executed_accuracy(sources: &[(GridWorld, Demonstrations)]) -> (Option<f64>, usize) {
    let trajectories = || sources.iter().flat_map(|(_, d)| &d.trajectories);
    let (mut n, mut ok) = (0usize, 0usize);
    for st in trajectories().flat_map(|t| &t.steps) {
        if let Some(i) = st.intended {
            n += 1;
            ok += usize::from(i == st.a);
        }
    }
    ((n > 0).then(|| ok as f64 / n as f64), trajectories().count())
}

/// Learns a reward from demonstrations on `world` (the expert set chosen by [`expert_set`]).
///
/// # Errors
/// [`Error::NoDemonstrations`] when no trajectory reached the goal; apprenticeship errors.
pub fn learn_from_demos(
    name: &str,
    world: &GridWorld,
    demos: &Demonstrations,
    features: FeatureKind,
    cfg: &SourceConfig,
) -> Result<LearnedReward> {
    learn_pooled(name, &[(world.clone(), demos.clone())], features, cfg)
}

/// Learns one reward from demonstrations on several maps ([`crate::apprenticeship_pooled`]):
/// each map's expert set by [`expert_set`], weighted by its share of the experts; a map whose
/// demonstrations never reach the goal is left out (counted in `trajectories`, not `experts`).
/// One-hot features exist only per map, so a one-hot reward uses the first map alone. The source
/// length `L₀` of the planning rule is the first map's shortest path (the operators' reference
/// map: the same time scale for every method of the benchmark, whatever the training maps).
///
/// # Errors
/// [`Error::NoDemonstrations`] when no map has a trajectory at the goal; apprenticeship errors.
pub fn learn_pooled(
    name: &str,
    sources: &[(GridWorld, Demonstrations)],
    features: FeatureKind,
    cfg: &SourceConfig,
) -> Result<LearnedReward> {
    let mce = cfg.method == "mce";
    let method: Method = if mce { Method::MaxMargin } else { cfg.method.parse()? };
    if mce && sources.len() > 1 {
        return Err(Error::InvalidParameter {
            name: "method",
            value: "\"mce\"".into(),
            why: "maximum-causal-entropy IRL learns on one map: drop the training maps or use max-margin",
        });
    }
    let used = if features == FeatureKind::OneHot { &sources[..sources.len().min(1)] } else { sources };
    let mut sets = Vec::new();
    let mut last_err = None;
    for (world, demos) in used {
        match expert_set(world, demos, cfg.min_qualified) {
            Ok(set) => sets.push((world, set)),
            Err(e @ Error::NoDemonstrations { .. }) => last_err = Some(e),
            Err(e) => return Err(e),
        }
    }
    if sets.is_empty() {
        return Err(last_err.unwrap_or(Error::NoDemonstrations { why: "no source map was given" }));
    }
    let total: usize = sets.iter().map(|(_, s)| s.demos.len()).sum();
    let phis: Vec<Features> = sets
        .iter()
        .map(|(w, _)| match features {
            FeatureKind::Default => Ok(Features::default_for(w.map())),
            FeatureKind::OneHot => Features::one_hot(w.map()),
        })
        .collect::<Result<_>>()?;
    let weights: Vec<f64> = sets.iter().map(|(_, s)| s.demos.len() as f64 / total as f64).collect();
    let pooled_mu = |phis: &[Features]| -> Result<Vec<f64>> {
        let mut mu = vec![0.0; phis[0].k()];
        for ((phi, (_, set)), wt) in phis.iter().zip(&sets).zip(&weights) {
            let m = empirical_expectations(phi, &set.demos.trajectories, cfg.gamma)?;
            mu.iter_mut().zip(&m).for_each(|(a, b)| *a += wt * b);
        }
        Ok(mu)
    };
    let mu_e = pooled_mu(&phis)?;
    let params = ApprenticeshipParams {
        method,
        gamma: cfg.gamma,
        epsilon: cfg.epsilon,
        max_iter: cfg.max_iter,
        seed: cfg.seed,
        ..Default::default()
    };
    let maps: Vec<PooledMap<'_>> = sets
        .iter()
        .zip(&phis)
        .zip(&weights)
        .map(|(((_, set), phi), &weight)| PooledMap { world: &set.world, features: phi, weight })
        .collect();
    let (w, status, iterations) = if mce {
        let (_, set) = &sets[0];
        let p = MceParams { gamma: cfg.gamma, l2: cfg.l2, ..MceParams::default() };
        let r = mce_irl(&set.world, &phis[0], &set.demos, &p)?;
        (r.w.clone(), r.status.as_str().to_owned(), r.iterations)
    } else {
        let r = apprenticeship_pooled(&maps, &mu_e, &params)?;
        (r.w().to_vec(), r.status.as_str().to_owned(), r.iterations)
    };
    let defaults: Vec<Features> = sets.iter().map(|(w, _)| Features::default_for(w.map())).collect();
    let (accuracy, trajectories) = executed_accuracy(used);
    Ok(LearnedReward {
        name: name.into(),
        features,
        w,
        source_map: sets[0].0.map().to_rows(),
        source_maps: sets.len(),
        source_length: bfs_distance(sets[0].0.map()).unwrap_or(1),
        gamma: cfg.gamma,
        channel: "file".into(),
        risk_penalty: None,
        trajectories,
        experts: total,
        strict: sets.iter().map(|(_, s)| s.strict).sum(),
        rule: sets.iter().map(|(_, s)| s.rule).max().unwrap_or(ExpertRule::Strict),
        executed_accuracy: accuracy,
        mu_expert: pooled_mu(&defaults)?,
        mu_error: None,
        status,
        iterations,
    })
}

/// The demonstrations of the simulated operators of `cfg` with risk penalty `risk_penalty`
/// through `channel`, on each source map (`cfg.map`, then `cfg.train_maps`), wind-free worlds;
/// map `i` uses the protocol seed `cfg.seed + i`.
///
/// # Errors
/// A bad map, channel or protocol parameter.
pub fn operator_demos(
    cfg: &SourceConfig,
    risk_penalty: f64,
    channel: &ChannelSpec,
) -> Result<Vec<(GridWorld, Demonstrations)>> {
    let mut specs = vec![cfg.map.clone()];
    for t in &cfg.train_maps {
        specs.extend(expand_map_spec(t)?);
    }
    let model =
        OperatorModel { gamma: cfg.gamma, ..OperatorModel::risk_averse(risk_penalty, cfg.temperature) };
    specs
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let world = GridWorld::deterministic(load_map_spec(spec)?)?;
            let params = ProtocolParams {
                operators: cfg.operators,
                trials: cfg.trials,
                windy_trials: cfg.windy_trials,
                wind: cfg.wind,
                seed: cfg.seed.wrapping_add(i as u64),
                ..Default::default()
            };
            let mut ch = channel.build()?;
            let demos = simulate_operators(&world, &model, &mut ch, &params)?;
            Ok((world, demos))
        })
        .collect()
}

/// Learns a reward from the simulated operators of `cfg` (risk penalty `risk_penalty`) through
/// `channel`, pooled over the source maps.
///
/// # Errors
/// As [`operator_demos`] and [`learn_pooled`].
pub fn learn_from_operators(
    name: &str,
    cfg: &SourceConfig,
    risk_penalty: f64,
    channel: &ChannelSpec,
    features: FeatureKind,
) -> Result<LearnedReward> {
    let sources = operator_demos(cfg, risk_penalty, channel)?;
    let mut r = learn_pooled(name, &sources, features, cfg)?;
    r.channel = channel.name.clone();
    r.risk_penalty = Some(risk_penalty);
    Ok(r)
}

/// The outcome of one channel of the accuracy sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelOutcome {
    /// The channel.
    pub channel: ChannelSpec,
    /// The reward learned through it, `None` when no demonstration reached the goal.
    pub reward: Option<LearnedReward>,
    /// Trajectories gathered.
    pub trajectories: usize,
    /// Share of commands executed as intended.
    pub executed_accuracy: Option<f64>,
    /// Why nothing was learned, when so.
    pub note: Option<String>,
}

/// Learns through each channel (risk-averse operators of `cfg`), with `mu_error` measured
/// against the perfect channel's `μ_E` (same seed).
///
/// # Errors
/// A bad channel; errors other than "no trajectory reached the goal" (which is recorded).
pub fn learn_channels(cfg: &SourceConfig, channels: &[ChannelSpec]) -> Result<Vec<ChannelOutcome>> {
    let perfect = learn_from_operators(
        "perfect",
        cfg,
        cfg.risk_penalty,
        &ChannelSpec::perfect(),
        FeatureKind::Default,
    )?;
    channels
        .iter()
        .map(|ch| {
            let sources = operator_demos(cfg, cfg.risk_penalty, ch)?;
            let (acc, n) = executed_accuracy(&sources);
            match learn_pooled(&ch.name, &sources, FeatureKind::Default, cfg) {
                Ok(mut r) => {
                    r.channel = ch.name.clone();
                    r.risk_penalty = Some(cfg.risk_penalty);
                    let d = r
                        .mu_expert
                        .iter()
                        .zip(&perfect.mu_expert)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>();
                    r.mu_error = Some(d.sqrt());
                    Ok(ChannelOutcome {
                        channel: ch.clone(),
                        reward: Some(r),
                        trajectories: n,
                        executed_accuracy: acc,
                        note: None,
                    })
                }
                Err(e @ Error::NoDemonstrations { .. }) => Ok(ChannelOutcome {
                    channel: ch.clone(),
                    reward: None,
                    trajectories: n,
                    executed_accuracy: acc,
                    note: Some(e.to_string()),
                }),
                Err(e) => Err(e),
            }
        })
        .collect()
}

/// Everything learned on the source: the rewards to transfer and the channel sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceReport {
    /// `eirl` (the demonstrations' reward), `risk_neutral` (operators with risk penalty 0) and
    /// `onehot` (one-hot features), in that order.
    pub rewards: Vec<LearnedReward>,
    /// The channel sweep, in the order given.
    pub channels: Vec<ChannelOutcome>,
}

/// Learns every reward of the benchmark on the source: from `demos` (read from a file, checked
/// against the source world) or else the simulated operators of `cfg` through `channel`, the
/// risk-neutral control (operators of `cfg` with risk penalty 0, perfect channel, or through
/// `channel` when no file is given), the one-hot control (same demonstrations, one-hot
/// features), and the channel sweep.
///
/// # Errors
/// A bad map, channel or parameter; [`Error::NoDemonstrations`] when the demonstrations of the
/// main reward never reach the goal; apprenticeship errors.
pub fn learn_source(
    cfg: &SourceConfig,
    channel: &ChannelSpec,
    demos: Option<&Demonstrations>,
    channels: &[ChannelSpec],
) -> Result<SourceReport> {
    let sources = match demos {
        Some(d) => {
            let world = GridWorld::deterministic(load_map_spec(&cfg.map)?)?;
            let wind = d.trajectories.iter().map(|t| t.meta.wind).fold(0.0, f64::max);
            let check = if wind > 0.0 {
                world.with_dynamics(Dynamics { wind, ..Dynamics::default() })?
            } else {
                world.clone()
            };
            d.validate(&check)?;
            let mut sources = vec![(world, d.clone())];
            if !cfg.train_maps.is_empty() {
                sources.extend(operator_demos(cfg, cfg.risk_penalty, channel)?.into_iter().skip(1));
            }
            sources
        }
        None => operator_demos(cfg, cfg.risk_penalty, channel)?,
    };
    let from_file = channel.name == "file";
    let tag = |mut r: LearnedReward| {
        if !from_file {
            r.channel = channel.name.clone();
            r.risk_penalty = Some(cfg.risk_penalty);
        }
        r
    };
    let eirl = tag(learn_pooled("eirl", &sources, FeatureKind::Default, cfg)?);
    let onehot = tag(learn_pooled("onehot", &sources, FeatureKind::OneHot, cfg)?);
    let neutral_channel = if from_file { ChannelSpec::perfect() } else { channel.clone() };
    let neutral = learn_from_operators("risk_neutral", cfg, 0.0, &neutral_channel, FeatureKind::Default)?;
    let channels = learn_channels(cfg, channels)?;
    Ok(SourceReport { rewards: vec![eirl, neutral, onehot], channels })
}

// ---- one target map ------------------------------------------------------------------------

/// What every target map is evaluated with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapSetup {
    /// The learned rewards: `eirl` is required; `risk_neutral` and `onehot` are planned when given.
    pub rewards: Vec<LearnedReward>,
    /// The channels' rewards (planned by value iteration only), by channel name.
    #[serde(default)]
    pub channels: Vec<LearnedReward>,
    /// The operators' true reward (the oracle's, and the ground truth of EVD).
    pub operator: OperatorRewardSpec,
    /// The planning rule. Default time-scaled.
    #[serde(default)]
    pub horizon: Horizon,
    /// Winds of the exact evaluation. Default 0, 0.1, 0.2, 0.3.
    #[serde(default = "default_winds")]
    pub winds: Vec<f64>,
    /// Seeds of shaped Q-learning. Default 5.
    #[serde(default = "default_seeds")]
    pub shaped_seeds: usize,
    /// Q-learning episodes (docs/method.md §10: 60,000).
    #[serde(default = "default_episodes")]
    pub episodes: usize,
    /// Keep each method's path in the report. Default true.
    #[serde(default = "default_true")]
    pub paths: bool,
}

fn one() -> usize {
    1
}

fn default_winds() -> Vec<f64> {
    vec![0.0, 0.1, 0.2, 0.3]
}
fn default_seeds() -> usize {
    5
}
fn default_episodes() -> usize {
    60_000
}
fn default_true() -> bool {
    true
}

/// The operators' reward as data ([`OperatorReward`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatorRewardSpec {
    /// Entering a goal.
    pub goal: f64,
    /// Entering a hole.
    pub hole: f64,
    /// Entering another cell.
    pub step: f64,
    /// Penalty per risk level.
    pub risk_per_level: f64,
}

impl From<OperatorReward> for OperatorRewardSpec {
    fn from(r: OperatorReward) -> Self {
        Self { goal: r.goal, hole: r.hole, step: r.step, risk_per_level: r.risk_per_level }
    }
}

impl From<OperatorRewardSpec> for OperatorReward {
    fn from(r: OperatorRewardSpec) -> Self {
        Self { goal: r.goal, hole: r.hole, step: r.step, risk_per_level: r.risk_per_level }
    }
}

impl MapSetup {
    /// Checks the setup before any map is planned.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a wind outside `[0, 1)`, no `eirl` reward, zero episodes
    /// or seeds, or a non-finite operator reward.
    pub fn check(&self) -> Result<()> {
        let bad = |name, value: String, why| Err(Error::InvalidParameter { name, value, why });
        if let Some(w) = self.winds.iter().find(|w| !(0.0..1.0).contains(*w)) {
            return bad("winds", w.to_string(), "a wind probability must lie in [0, 1)");
        }
        if !self.rewards.iter().any(|r| r.name == "eirl") {
            return bad("rewards", "[]".into(), "the setup needs the learned reward named \"eirl\"");
        }
        if self.episodes == 0 {
            return bad("episodes", "0".into(), "Q-learning needs at least one episode");
        }
        if self.shaped_seeds == 0 {
            return bad("shaped_seeds", "0".into(), "at least one seed of shaped Q-learning");
        }
        // One report per seed and map (path, winds): checked before anything is reserved.
        eirl_gridworld::limits::checked_product(
            "shaped Q-learning seeds × their reports",
            self.shaped_seeds,
            std::mem::size_of::<MethodReport>() + 4096,
            eirl_gridworld::limits::MAX_BUFFER_BYTES,
        )?;
        OperatorModel { reward: self.operator.into(), ..Default::default() }.check()
    }

    fn reward(&self, name: &str) -> Option<&LearnedReward> {
        self.rewards.iter().find(|r| r.name == name)
    }
}

/// Exact evaluation under one wind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindReport {
    /// Probability of reaching the goal within the step limit.
    pub success: f64,
    /// Probability of a hole.
    pub hole: f64,
    /// Probability of being on the ice at the limit.
    pub truncation: f64,
    /// Expected steps.
    pub mean_steps: f64,
    /// Expected path risk.
    pub mean_risk: f64,
}

/// A spread over A*'s move orders or shaped Q-learning's seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Orders or seeds.
    pub n: usize,
    /// What each one is (`"RDLU"`, or the seed).
    pub labels: Vec<String>,
    /// Path risk of each.
    pub risks: Vec<f64>,
    /// Whether each reached the goal.
    pub reached: Vec<bool>,
    /// Share that reached the goal.
    pub reached_goal: f64,
    /// Least risk among those that reached the goal.
    pub min: Option<f64>,
    /// Mean risk among those that reached the goal.
    pub mean: Option<f64>,
    /// Largest risk among those that reached the goal.
    pub max: Option<f64>,
    /// Mean risk per cell among those that reached the goal.
    pub risk_per_cell_mean: Option<f64>,
    /// Mean steps / shortest among those that reached the goal.
    pub steps_per_shortest_mean: Option<f64>,
    /// Mean EVD (seeds only).
    pub evd_mean: Option<f64>,
    /// Mean normalised EVD (seeds only).
    pub normalized_evd_mean: Option<f64>,
    /// Per wind, the mean over the spread's members (seeds only; empty for orders).
    pub winds_mean: BTreeMap<String, WindReport>,
}

/// One method on one map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodReport {
    /// Whether the greedy wind-free path reached the goal.
    pub reached_goal: bool,
    /// Its moves (the step limit when it never ends).
    pub steps: usize,
    /// Steps / the map's shortest path.
    pub steps_per_shortest: f64,
    /// Path risk `R` of the cells on the path (docs/method.md §7).
    pub risk: f64,
    /// `R` / cells on the path.
    pub risk_per_cell: f64,
    /// `V*(start) − V^π(start)` under the operators' reward (`None` for A*'s order spread).
    pub evd: Option<f64>,
    /// EVD / (V* − V^uniform).
    pub normalized_evd: Option<f64>,
    /// EVD / (V* − V^{A*}), A* the paper's right-first order (`None` where A* is already
    /// optimal): the normaliser the random walk's holes do not dominate.
    #[serde(default)]
    pub normalized_evd_astar: Option<f64>,
    /// `V^π(start)` under the operators' reward.
    pub v_start: Option<f64>,
    /// Exact evaluation per wind (keys as `format!("{w}")`, e.g. `"0.1"`).
    pub winds: BTreeMap<String, WindReport>,
    /// The path's cells (empty when paths are not kept). A path that enters a cycle stops at the
    /// first repeated cell.
    pub path: Vec<usize>,
    /// A* only: the spread over the 24 move orders.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub orders: Option<Spread>,
    /// Shaped Q-learning only: the spread over seeds.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub seeds: Option<Spread>,
}

/// One target map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapReport {
    /// Its specification.
    pub map: String,
    /// Its side (columns).
    pub size: usize,
    /// Its shortest path `L` (moves).
    pub shortest: usize,
    /// The planning rule's discount and scale on it.
    pub gamma: f64,
    /// Non-terminal reward scale.
    pub scale: f64,
    /// `V*(start)` and `V^uniform(start)` under the operators' reward.
    pub v_star: f64,
    /// The uniformly random policy's value.
    pub v_uniform: f64,
    /// `V^{A*}(start)`: the paper's right-first A*, closed loop, under the operators' reward.
    #[serde(default)]
    pub v_astar: f64,
    /// Per method.
    pub methods: BTreeMap<String, MethodReport>,
    /// The channel sweep's rewards on this map (value iteration), by channel name.
    pub channels: BTreeMap<String, MethodReport>,
    /// Wall time per phase (not part of the results: it differs between runs).
    #[serde(default)]
    pub seconds: BTreeMap<String, f64>,
}

/// The wind-free greedy path of a deterministic policy: until a terminal cell, the step limit,
/// or the first repeated cell (a deterministic cycle never ends: its steps are reported as
/// `cycle_steps`, the step limit its evaluation uses).
pub(crate) fn greedy_path(world: &GridWorld, policy: &[u8], cycle_steps: usize) -> (Vec<usize>, usize) {
    let map = world.map();
    let mut seen = vec![false; map.n_states()];
    let mut s = map.start();
    let mut path = vec![s];
    seen[s] = true;
    for steps in 0..world.max_steps() {
        if map.is_terminal(s) {
            return (path, steps);
        }
        s = map.neighbor(s, Action::ALL[usize::from(policy[s]) & 3]);
        if seen[s] {
            return (path, cycle_steps);
        }
        seen[s] = true;
        path.push(s);
    }
    let n = path.len() - 1;
    (path, n)
}

struct MapCtx {
    calm: GridWorld,
    winds: Vec<(String, GridWorld)>,
    shortest: usize,
    planning: Planning,
    truth: Vec<f64>,
    v_star: f64,
    v_uniform: f64,
    v_astar: f64,
    risk: Vec<f64>,
    seconds: std::cell::RefCell<BTreeMap<String, f64>>,
}

impl MapCtx {
    /// Runs `f`, adding its wall time to `phase`.
    fn time<T>(&self, phase: &str, f: impl FnOnce() -> T) -> T {
        let t0 = std::time::Instant::now();
        let out = f();
        *self.seconds.borrow_mut().entry(phase.to_owned()).or_insert(0.0) += t0.elapsed().as_secs_f64();
        out
    }

    /// `V^π(start)` under the operators' (scaled) reward.
    fn value(&self, policy: Policy<'_>) -> Result<f64> {
        policy_value(&self.calm, &self.truth, policy, self.planning.gamma)
    }

    fn report(&self, policy: &[u8], keep_path: bool) -> Result<MethodReport> {
        let limit = (TRAP_LIMIT_FACTOR * self.shortest.max(1)).min(self.calm.max_steps());
        let (path, steps) = greedy_path(&self.calm, policy, limit);
        self.report_path(policy, path, steps, keep_path)
    }

    fn report_path(
        &self,
        policy: &[u8],
        path: Vec<usize>,
        steps: usize,
        keep_path: bool,
    ) -> Result<MethodReport> {
        let map = self.calm.map();
        let reached = path.last().is_some_and(|&s| map.goals().contains(&s));
        let risk: f64 = path.iter().map(|&s| self.risk[s]).sum();
        let v = self.time("evd", || self.value(Policy::Deterministic(policy)))?;
        let evd = self.v_star - v;
        let span = self.v_star - self.v_uniform;
        let span_astar = self.v_star - self.v_astar;
        let mut winds = BTreeMap::new();
        for (key, w) in &self.winds {
            let ev = self.time("wind_evaluation", || wind_evaluation(w, policy, self.shortest))?;
            winds.insert(
                key.clone(),
                WindReport {
                    success: ev.success_rate,
                    hole: ev.hole_rate,
                    truncation: ev.truncation_rate,
                    mean_steps: ev.mean_steps,
                    mean_risk: ev.mean_risk,
                },
            );
        }
        Ok(MethodReport {
            reached_goal: reached,
            steps,
            steps_per_shortest: steps as f64 / self.shortest.max(1) as f64,
            risk,
            risk_per_cell: risk / path.len() as f64,
            evd: Some(evd),
            normalized_evd: (span > 0.0).then(|| evd / span),
            normalized_evd_astar: (span_astar > 1e-9).then(|| evd / span_astar),
            v_start: Some(v),
            winds,
            path: if keep_path { path } else { Vec::new() },
            orders: None,
            seeds: None,
        })
    }
}

/// The exact evaluation of the benchmark. Under wind the absorbing chain is solved without a
/// step limit (the world's limit, `2·S` cells on large maps, only makes a wandering policy cost
/// `O(limit · nnz)` to evaluate and binds on nothing that reaches the goal). A policy whose chain
/// can stay on the ice forever (a deterministic cycle at wind 0, or a trap the wind cannot push
/// it out of) is evaluated with a step limit of [`TRAP_LIMIT_FACTOR`] × the shortest path
/// (at most the world's), so its risk stays finite and its truncation is counted.
fn wind_evaluation(world: &GridWorld, policy: &[u8], shortest: usize) -> eirl_rl::Result<Evaluation> {
    if world.dynamics().wind > 0.0 {
        let ev = evaluate_exact_with(world, policy, EvalHorizon::Infinite)?;
        if ev.truncation_rate == 0.0 && ev.mean_risk.is_finite() && ev.mean_steps.is_finite() {
            return Ok(ev);
        }
    }
    let limit = (TRAP_LIMIT_FACTOR * shortest.max(1)).min(world.max_steps());
    evaluate_exact_with(world, policy, EvalHorizon::Steps(limit))
}

/// The step limit, in shortest paths, of a policy that can stay on the ice forever.
pub const TRAP_LIMIT_FACTOR: usize = 8;

fn vi_policy(world: &GridWorld, r: &[f64], gamma: f64) -> Result<Vec<u8>> {
    let params = ViParams { gamma, max_iter: 1_000_000, ..Default::default() };
    Ok(value_iteration(world, Reward::PerState(r), &params)?.policy)
}

pub(crate) fn q_params(gamma: f64, episodes: usize, seed: u64) -> QParams {
    QParams {
        episodes,
        alpha: 0.1,
        gamma,
        epsilon: Epsilon::Exponential { start: 1.0, end: 0.01 },
        seed,
        max_steps: None,
    }
}

/// All 24 orders of the four moves, `LDRU` letters.
pub(crate) fn all_orders() -> Vec<[Action; 4]> {
    let mut out = Vec::with_capacity(24);
    let a = Action::ALL;
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..4 {
                for l in 0..4 {
                    let mut seen = [false; 4];
                    for x in [i, j, k, l] {
                        seen[x] = true;
                    }
                    if seen.iter().all(|&b| b) {
                        out.push([a[i], a[j], a[k], a[l]]);
                    }
                }
            }
        }
    }
    out
}

fn order_name(o: &[Action; 4]) -> String {
    o.iter().map(|a| a.letter()).collect()
}

fn spread(labels: Vec<String>, members: &[MethodReport], with_values: bool) -> Spread {
    let ok: Vec<&MethodReport> = members.iter().filter(|m| m.reached_goal).collect();
    let risks: Vec<f64> = ok.iter().map(|m| m.risk).collect();
    let mean = |xs: &[f64]| (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64);
    let mut winds_mean = BTreeMap::new();
    if with_values && let Some(first) = members.first() {
        for key in first.winds.keys() {
            let col = |f: fn(&WindReport) -> f64| {
                members.iter().map(|m| f(&m.winds[key])).sum::<f64>() / members.len() as f64
            };
            winds_mean.insert(
                key.clone(),
                WindReport {
                    success: col(|w| w.success),
                    hole: col(|w| w.hole),
                    truncation: col(|w| w.truncation),
                    mean_steps: col(|w| w.mean_steps),
                    mean_risk: col(|w| w.mean_risk),
                },
            );
        }
    }
    let vals = |f: fn(&MethodReport) -> Option<f64>| -> Option<f64> {
        if !with_values {
            return None;
        }
        mean(&members.iter().filter_map(f).collect::<Vec<_>>())
    };
    Spread {
        n: members.len(),
        labels,
        risks: members.iter().map(|m| m.risk).collect(),
        reached: members.iter().map(|m| m.reached_goal).collect(),
        reached_goal: ok.len() as f64 / members.len().max(1) as f64,
        min: risks.iter().copied().reduce(f64::min),
        mean: mean(&risks),
        max: risks.iter().copied().reduce(f64::max),
        risk_per_cell_mean: mean(&ok.iter().map(|m| m.risk_per_cell).collect::<Vec<_>>()),
        steps_per_shortest_mean: mean(&ok.iter().map(|m| m.steps_per_shortest).collect::<Vec<_>>()),
        evd_mean: vals(|m| m.evd),
        normalized_evd_mean: vals(|m| m.normalized_evd),
        winds_mean,
    }
}

/// Plans and evaluates every method on the map of `spec` (a single-map specification).
///
/// # Errors
/// [`Error::BadSpec`] and map errors; [`Error::InvalidParameter`] from [`MapSetup::check`];
/// [`Error::NoDemonstrations`] for a map whose goal cannot be reached; solver errors.
pub fn evaluate_map(spec: &str, setup: &MapSetup) -> Result<MapReport> {
    setup.check()?;
    let t_setup = std::time::Instant::now();
    let map = load_map_spec(spec)?;
    let shortest = bfs_distance(&map)
        .ok_or(Error::NoDemonstrations { why: "the target map's goal cannot be reached" })?;
    let eirl = setup.reward("eirl").ok_or(Error::NoDemonstrations { why: "no eirl reward" })?;
    let planning = setup.horizon.planning(eirl.gamma, eirl.source_length, shortest);
    let calm = GridWorld::deterministic(map.clone())?;
    let winds = setup
        .winds
        .iter()
        .map(|&w| Ok((format!("{w}"), calm.with_dynamics(Dynamics { wind: w, ..Dynamics::default() })?)))
        .collect::<Result<Vec<_>>>()?;
    let truth =
        scaled_reward(&map, &OperatorReward::from(setup.operator).state_rewards(&map), planning.scale);
    let oracle = value_iteration(
        &calm,
        Reward::PerState(&truth),
        &ViParams { gamma: planning.gamma, max_iter: 1_000_000, ..Default::default() },
    )?;
    let uniform = vec![0.25; 4 * map.n_states()];
    let mut ctx = MapCtx {
        calm,
        winds,
        shortest,
        planning,
        v_star: oracle.values[map.start()],
        v_uniform: 0.0,
        v_astar: 0.0,
        risk: map.risk_values(),
        truth,
        seconds: std::cell::RefCell::new(BTreeMap::new()),
    };
    ctx.v_uniform = ctx.value(Policy::Stochastic(&uniform))?;
    let paper_order =
        AstarOptions { order: [Action::Right, Action::Down, Action::Left, Action::Up], ..Default::default() };
    ctx.v_astar = ctx.value(Policy::Deterministic(&astar_policy_with(&map, &paper_order)))?;
    ctx.seconds.borrow_mut().insert("setup".into(), t_setup.elapsed().as_secs_f64());
    let keep = setup.paths;
    let mut methods = BTreeMap::new();
    let plan_learned = |r: &LearnedReward, p: Planning| -> Result<Vec<u8>> {
        let raw = r.state_reward(&map)?;
        ctx.time("value_iteration", || vi_policy(&ctx.calm, &scaled_reward(&map, &raw, p.scale), p.gamma))
    };
    // EIRL, model-based, under the rule and at the paper's fixed γ.
    methods.insert("eirl".into(), ctx.report(&plan_learned(eirl, planning)?, keep)?);
    let fixed = Horizon::Fixed.planning(eirl.gamma, eirl.source_length, shortest);
    methods.insert("eirl_fixed_gamma".into(), ctx.report(&plan_learned(eirl, fixed)?, keep)?);
    // EIRL with the paper's Q-learning (no λ: nobody demonstrated here).
    let r_eirl = scaled_reward(&map, &eirl.state_reward(&map)?, planning.scale);
    let q = ctx.time("q_learning", || {
        q_learning(&ctx.calm, Reward::PerState(&r_eirl), &q_params(planning.gamma, setup.episodes, 0), None)
    })?;
    methods.insert("eirl_q".into(), ctx.report(&q.policy(), keep)?);
    for name in ["risk_neutral", "onehot"] {
        if let Some(r) = setup.reward(name) {
            methods.insert(name.into(), ctx.report(&plan_learned(r, planning)?, keep)?);
        }
    }
    methods.insert("oracle".into(), ctx.report(&oracle.policy, keep)?);
    // Shaped: (100, −10, −1), the step reward scaled by the same rule.
    let shaped_schedule = RewardSchedule::SHAPED;
    let shaped_r = scaled_reward(&map, &shaped_schedule.state_rewards(&map), planning.scale);
    let shaped_vi = ctx.time("value_iteration", || vi_policy(&ctx.calm, &shaped_r, planning.gamma))?;
    methods.insert("shaped_vi".into(), ctx.report(&shaped_vi, keep)?);
    let mut seeds = eirl_gridworld::limits::try_vec("shaped Q-learning's seeds", setup.shaped_seeds)?;
    for seed in 0..setup.shaped_seeds as u64 {
        let q = ctx.time("q_learning", || {
            q_learning(
                &ctx.calm,
                Reward::PerState(&shaped_r),
                &q_params(planning.gamma, setup.episodes, seed),
                None,
            )
        })?;
        seeds.push(ctx.report(&q.policy(), keep && seed == 0)?);
    }
    let labels = (0..setup.shaped_seeds).map(|s| s.to_string()).collect();
    let mut shaped_q = seeds[0].clone();
    shaped_q.seeds = Some(spread(labels, &seeds, true));
    methods.insert("shaped_q".into(), shaped_q);
    // A*: the paper's right-first order, and the spread over all 24 orders (paths only).
    let paper = [Action::Right, Action::Down, Action::Left, Action::Up];
    let mut order_reports = Vec::with_capacity(24);
    let mut labels = Vec::with_capacity(24);
    let map_risk = |path: &[usize]| -> f64 { path.iter().map(|&s| ctx.risk[s]).sum() };
    for order in all_orders() {
        let opts = AstarOptions { order, ..Default::default() };
        let path = ctx.time("astar", || astar_with(&map, map.start(), &opts))?;
        let risk = map_risk(&path);
        labels.push(order_name(&order));
        order_reports.push(MethodReport {
            reached_goal: true,
            steps: path.len() - 1,
            steps_per_shortest: (path.len() - 1) as f64 / shortest.max(1) as f64,
            risk,
            risk_per_cell: risk / path.len() as f64,
            evd: None,
            normalized_evd: None,
            normalized_evd_astar: None,
            v_start: None,
            winds: BTreeMap::new(),
            path: Vec::new(),
            orders: None,
            seeds: None,
        });
    }
    let paper_opts = AstarOptions { order: paper, ..Default::default() };
    let paper_path = astar_with(&map, map.start(), &paper_opts)?;
    let steps = paper_path.len() - 1;
    let astar_policy = ctx.time("astar", || astar_policy_with(&map, &paper_opts));
    let mut astar = ctx.report_path(&astar_policy, paper_path, steps, keep)?;
    astar.orders = Some(spread(labels, &order_reports, false));
    methods.insert("astar".into(), astar);
    // The channel sweep: each channel's reward by value iteration.
    let mut channels = BTreeMap::new();
    for r in &setup.channels {
        channels.insert(r.name.clone(), ctx.report(&plan_learned(r, planning)?, false)?);
    }
    Ok(MapReport {
        map: spec.to_owned(),
        size: map.cols(),
        shortest,
        gamma: planning.gamma,
        scale: planning.scale,
        v_star: ctx.v_star,
        v_uniform: ctx.v_uniform,
        v_astar: ctx.v_astar,
        methods,
        channels,
        seconds: ctx.seconds.take(),
    })
}

/// [`evaluate_map`] over many maps in parallel (rayon; each map's numbers depend on the map
/// alone, so any thread count gives the same report), in the order given.
///
/// # Errors
/// The first map's error, naming its specification.
pub fn evaluate_maps(specs: &[String], setup: &MapSetup) -> Result<Vec<MapReport>> {
    use rayon::prelude::*;
    setup.check()?;
    specs
        .par_iter()
        .map(|s| {
            evaluate_map(s, setup).map_err(|e| match e {
                Error::BadSpec { .. } => e,
                other => Error::BadSpec { spec: s.clone(), why: other.to_string() },
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twenty_four_orders() {
        let o = all_orders();
        assert_eq!(o.len(), 24);
        let mut names: Vec<String> = o.iter().map(order_name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 24);
    }

    #[test]
    fn greedy_path_stops_on_a_cycle() {
        let world = GridWorld::deterministic(GridMap::builtin("4x4").unwrap()).unwrap();
        let (path, steps) = greedy_path(&world, &[0; 16], 48);
        assert_eq!((path, steps), (vec![0], 48));
    }

    #[test]
    fn mixed_channel_has_the_stated_accuracy() {
        let ch = ChannelSpec { name: "0.6".into(), accuracy: Some(0.6), ..Default::default() };
        let (m, c) = ch.matrix().unwrap().unwrap();
        assert_eq!(c, 4);
        for row in m.chunks(4) {
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
        assert!((m[0] - 0.6).abs() < 1e-12);
        assert!(ChannelSpec { accuracy: Some(0.1), ..Default::default() }.matrix().is_err());
    }
}
