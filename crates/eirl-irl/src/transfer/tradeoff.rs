//! The trade-off benchmark (docs/transfer.md, "the trade-off protocol"): operators who trade
//! path length for risk, IRL that has to recover the trade-off, and a transfer result reported
//! with its spread over source seeds and IRL methods, against the best hand-written guess.
//!
//! # The operators
//!
//! An operator type has a risk aversion `ρ` (reward units per risk level) and a temperature `τ`.
//! Its reward of entering `s'` is `10` at a goal, `−10` in a hole and `−(0.1 + ρ·g(s'))` on any
//! other cell, `g` the risk level (holes among the 4-neighbours) or, for the misspecification
//! control, [`RiskFeature::Near2`]. Its utility is the undiscounted path cost: it plans at
//! `γ = 0.999` (the undiscounted optimum on these maps, kept below 1 only so value iteration
//! contracts) and acts Boltzmann-rationally, `π(a|s) ∝ exp(Q(s,a)/τ)`. `ρ / 0.1` is how many
//! steps of detour one risk level is worth to it.
//!
//! # What is learned, and how the result is planned
//!
//! Goal, hole and step cost are known task semantics, given to every method alike; the IRL learns
//! the per-cell preference. Every method fits `r_w(s) = w₀·task(s) + w₁·(−ℓ(s))` with
//! `task = 10 | −10 | −0.1` and `ℓ` the risk level on non-terminal cells, so that
//! `ρ̂ = w₁ / w₀` (defined for `w₀ > 0`) and the learned reward is the task's with `ρ̂`.
//! A plan on any map is the cheapest goal-reaching path under the cell costs `0.1 + ρ̂·ℓ(s)`
//! (Dijkstra, holes impassable, ties to the lower state index), the undiscounted optimum of that
//! reward; a `ρ̂` that makes some cell's cost ≤ 0 has no such optimum and counts as a failure.
//! Nothing is rescaled between maps: an undiscounted path cost means the same on every size.
//!
//! # Max-margin's optimal face
//!
//! With two features the max-margin program's optimum over the unit circle can be computed
//! exactly: `m(θ) = min_j w(θ)ᵀ(μ_E − μ_j)`, `w(θ) = (cos θ, sin θ)`, over the final learner set.
//! `ρ̂` is `tan` of the midpoint of the arc where `m(θ) ≥ max m − δ` (δ = 10⁻⁶·‖μ_E‖, the solver's
//! tolerance), restricted to `w₀ > 0`; the arc's ends are reported as the range of `ρ` the
//! demonstrations cannot tell apart. A tie below solver tolerance therefore never decides `ρ̂`.
//!
//! # Metrics
//!
//! `regret = (C(path) − C*) / (C(A*) − C*)` under the operator's own cost
//! `C = Σ (0.1 + ρ·g(s'))` over the non-terminal cells entered, `C*` the cheapest goal-reaching
//! path (Dijkstra) and A* the paper's right-first risk-blind path: 0 is the operator's own
//! choice, 1 as bad as A*. Maps where `C(A*) = C*` are reported and left out of the ratio; a
//! path that does not reach the goal is a failure, not a number. EPIC is
//! [`crate::epic`] between the learned and the true reward at `γ = 0.999` on the target.

use super::stats::{Interval, Target};
use super::{all_orders, expand_map_spec, greedy_path, load_map_spec, q_params};
use crate::apprenticeship::{ApprenticeshipParams, Method, PooledMap, apprenticeship_pooled};
use crate::channel::PerfectChannel;
use crate::demonstrations::Demonstrations;
use crate::error::{Error, Result};
use crate::expectations::empirical_expectations;
use crate::features::Features;
use crate::mce::{MceMap, MceParams, mce_irl_pooled, mce_pooled_hessian};
use crate::operators::{ProtocolParams, boltzmann_policy, simulate_policy, soft_policy};
use crate::reward_metrics::epic;
use eirl_gridworld::{Action, GridMap, GridWorld, Tile, limits};
use eirl_rl::{AstarOptions, Reward, ViParams, astar_with, bfs_distance, q_learning, value_iteration};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::{BTreeMap, BinaryHeap};

/// Reward of entering a goal (task semantics, known to every method).
pub const GOAL: f64 = 10.0;
/// Reward of entering a hole.
pub const HOLE: f64 = -10.0;
/// Cost of entering any other cell, the unit of time.
pub const STEP: f64 = 0.1;
/// The planning discount of the operators and of every method's inner solver.
pub const GAMMA: f64 = 0.999;
/// The cost of a risk level assumed by the sign-only reward: one level is worth one step.
pub const SIGN_ONLY: f64 = 0.1;
/// The first seed of the source-map pool (target seeds must stay below it).
pub const SOURCE_SEED_BASE: u64 = 1_000_000_000;

/// The cell property an operator's risk aversion applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RiskFeature {
    /// The risk level: holes among the 4-neighbours (the feature every IRL method has).
    #[default]
    Level,
    /// Holes within Manhattan distance 2 (12 cells): a preference the IRL's features cannot
    /// express, the misspecification control.
    Near2,
}

impl RiskFeature {
    /// `g(s)` on every state, 0 on terminal cells.
    pub fn values(self, map: &GridMap) -> Vec<f64> {
        let (rows, cols) = (map.rows() as i64, map.cols() as i64);
        let reach: i64 = match self {
            RiskFeature::Level => 1,
            RiskFeature::Near2 => 2,
        };
        (0..map.n_states())
            .map(|s| {
                if map.is_terminal(s) {
                    return 0.0;
                }
                let (r, c) = map.coords(s);
                let (r, c) = (r as i64, c as i64);
                let mut n = 0u32;
                for dr in -reach..=reach {
                    for dc in -reach..=reach {
                        let d = dr.abs() + dc.abs();
                        let (rr, cc) = (r + dr, c + dc);
                        if d == 0 || d > reach || rr < 0 || cc < 0 || rr >= rows || cc >= cols {
                            continue;
                        }
                        n += u32::from(map.tile((rr * cols + cc) as usize) == Tile::Hole);
                    }
                }
                f64::from(n)
            })
            .collect()
    }
}

/// One operator type of the family.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatorType {
    /// Its name in the results (`rho=0.3`, `near2:rho=0.3`).
    pub name: String,
    /// `ρ`: reward units per unit of `feature`.
    pub risk_per_level: f64,
    /// Boltzmann temperature `τ`.
    pub temperature: f64,
    /// What its risk aversion applies to.
    #[serde(default)]
    pub feature: RiskFeature,
}

impl OperatorType {
    /// A risk-level operator of aversion `rho`.
    pub fn level(rho: f64, temperature: f64) -> Self {
        Self { name: format!("rho={rho}"), risk_per_level: rho, temperature, feature: RiskFeature::Level }
    }

    /// Checks `ρ ≥ 0` and `τ` finite, non-negative and small against the step cost.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn check(&self) -> Result<()> {
        if !(self.risk_per_level >= 0.0 && self.risk_per_level <= 1e6) {
            return Err(Error::InvalidParameter {
                name: "operator_risk",
                value: self.risk_per_level.to_string(),
                why: "a risk aversion is a number in [0, 1e6] (reward units per risk level)",
            });
        }
        if !(self.temperature >= 0.0 && self.temperature * 4f64.ln() < STEP) {
            return Err(Error::InvalidParameter {
                name: "temperature",
                value: self.temperature.to_string(),
                why: "the temperature must be ≥ 0 and its entropy bonus τ·ln 4 below a step's cost 0.1 \
                      (τ < 0.072), or the soft-optimal operator wanders forever",
            });
        }
        Ok(())
    }

    /// Its cost of entering each cell, `0.1 + ρ·g(s)` (terminal cells 0).
    pub fn cell_costs(&self, map: &GridMap) -> Vec<f64> {
        costs(map, self.risk_per_level, &self.feature.values(map))
    }

    /// Its reward of entering each cell.
    pub fn reward(&self, map: &GridMap) -> Vec<f64> {
        task_reward(map, &self.cell_costs(map))
    }
}

fn costs(map: &GridMap, rho: f64, g: &[f64]) -> Vec<f64> {
    (0..map.n_states()).map(|s| if map.is_terminal(s) { 0.0 } else { STEP + rho * g[s] }).collect()
}

/// The task's reward of entering each cell with non-terminal costs `costs`.
fn task_reward(map: &GridMap, costs: &[f64]) -> Vec<f64> {
    (0..map.n_states())
        .map(|s| match map.tile(s) {
            Tile::Goal => GOAL,
            Tile::Hole => HOLE,
            _ => -costs[s],
        })
        .collect()
}

/// The cheapest goal-reaching path under non-negative entry costs (`cost[goal]` ignored):
/// Dijkstra, holes impassable, ties to the lower state index. `None` when no goal is reachable.
pub fn cheapest_path(map: &GridMap, cost: &[f64]) -> Option<(Vec<usize>, f64)> {
    #[derive(PartialEq)]
    struct Node(f64, usize);
    impl Eq for Node {}
    impl Ord for Node {
        fn cmp(&self, o: &Self) -> Ordering {
            o.0.total_cmp(&self.0).then_with(|| o.1.cmp(&self.1))
        }
    }
    impl PartialOrd for Node {
        fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
            Some(self.cmp(o))
        }
    }
    let n = map.n_states();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut done = vec![false; n];
    let mut heap = BinaryHeap::new();
    dist[map.start()] = 0.0;
    heap.push(Node(0.0, map.start()));
    while let Some(Node(d, s)) = heap.pop() {
        if done[s] {
            continue;
        }
        done[s] = true;
        if map.tile(s) == Tile::Goal {
            let mut path = vec![s];
            let mut t = s;
            while prev[t] != usize::MAX {
                t = prev[t];
                path.push(t);
            }
            path.reverse();
            return Some((path, d));
        }
        for a in Action::ALL {
            let t = map.neighbor(s, a);
            if t == s || done[t] || map.tile(t) == Tile::Hole {
                continue;
            }
            let nd = d + if map.tile(t) == Tile::Goal { 0.0 } else { cost[t] };
            if nd < dist[t] {
                dist[t] = nd;
                prev[t] = s;
                heap.push(Node(nd, t));
            }
        }
    }
    None
}

/// The plan of a trade-off `ρ̂` on `map`: the cheapest path under `0.1 + ρ̂·ℓ`; `None` when a
/// cell's cost is ≤ 0 (no undiscounted optimum) or no goal is reachable.
pub fn plan(map: &GridMap, levels: &[f64], rho_hat: f64) -> Option<Vec<usize>> {
    if !rho_hat.is_finite() {
        return None;
    }
    let c = costs(map, rho_hat, levels);
    if (0..map.n_states()).any(|s| !map.is_terminal(s) && c[s] <= 0.0) {
        return None;
    }
    cheapest_path(map, &c).map(|(p, _)| p)
}

/// `Σ cost(s')` over the non-terminal cells a path enters, `None` unless it ends at a goal.
pub fn path_cost(map: &GridMap, path: &[usize], cost: &[f64]) -> Option<f64> {
    let last = *path.last()?;
    (map.tile(last) == Tile::Goal)
        .then(|| path.iter().skip(1).filter(|&&s| !map.is_terminal(s)).map(|&s| cost[s]).sum())
}

// ---- configuration ---------------------------------------------------------------------------

/// Everything the trade-off benchmark is run with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TradeoffConfig {
    /// The operator family (the first with `ρ = 0` is the risk-neutral control).
    pub operators: Vec<OperatorType>,
    /// Source seeds: each draws its own source maps and trials.
    pub source_seeds: Vec<u64>,
    /// IRL methods: `max-margin`, `projection`, `mce`.
    pub methods: Vec<String>,
    /// The method fixed in advance for the targets.
    pub fixed_method: String,
    /// Target map specifications (held out: never a source map).
    pub maps: Vec<String>,
    /// Explicit source maps (specs) for every seed; empty: each seed draws from the pool.
    pub train_maps: Vec<String>,
    /// Source maps drawn per seed from the pool.
    pub source_maps: usize,
    /// Smallest and largest side of a pool map.
    pub source_sides: (usize, usize),
    /// Frozen fraction of a pool map.
    pub source_ice: f64,
    /// Trials per operator type per source map.
    pub trials: usize,
    /// `all` (every trajectory) or `goal` (those that reached the goal).
    pub expert_set: String,
    /// How the operators act on their reward: `soft` (soft-optimal, maximum causal entropy at
    /// temperature τ) or `boltzmann` (`exp(Q/τ)` of the optimal Q).
    pub operator_model: String,
    /// The grid of hand-written trade-offs the best single guess is chosen from.
    pub guess_grid: Vec<f64>,
    /// Episodes of shaped Q-learning on each target.
    pub episodes: usize,
    /// Stopping margin of apprenticeship learning.
    pub epsilon: f64,
    /// Iteration cap of apprenticeship learning.
    pub max_iter: usize,
    /// Discount of apprenticeship learning's μ and inner value iteration (max-margin, projection).
    /// Default 0.99: a `w` whose cells pay makes the inner policy loop, and value iteration then
    /// needs `log(tol)/log(γ)` sweeps (25,000 at 0.999, 2,300 at 0.99); on the source maps' paths
    /// of at most a few dozen steps, 0.99 weighs the last step ≥ 0.7 of the first.
    pub apprenticeship_gamma: f64,
    /// Also run the paper's protocol on every source seed, as its own row.
    pub paper_protocol: bool,
}

/// The default family: the risk-neutral control, four types over 2.5 orders of magnitude, and
/// the misspecification control.
pub fn default_operators() -> Vec<OperatorType> {
    let mut ops: Vec<OperatorType> =
        [0.0, 0.01, 0.05, 0.3, 1.0].iter().map(|&r| OperatorType::level(r, 0.02)).collect();
    ops.push(OperatorType {
        name: "near2:rho=0.3".into(),
        risk_per_level: 0.3,
        temperature: 0.02,
        feature: RiskFeature::Near2,
    });
    ops
}

impl Default for TradeoffConfig {
    fn default() -> Self {
        Self {
            operators: default_operators(),
            source_seeds: (0..10).collect(),
            methods: vec!["max-margin".into(), "projection".into(), "mce".into()],
            fixed_method: "mce".into(),
            maps: vec!["random:20:0.7:500-507".into(), "random:40:0.7:500-506".into()],
            train_maps: Vec::new(),
            source_maps: 4,
            source_sides: (8, 16),
            source_ice: 0.7,
            trials: 20,
            expert_set: "all".into(),
            operator_model: "soft".into(),
            guess_grid: default_guess_grid(),
            episodes: 60_000,
            epsilon: 1e-4,
            max_iter: 50,
            apprenticeship_gamma: 0.99,
            paper_protocol: true,
        }
    }
}

/// 0 and 41 values log-spaced from 10⁻³ to 10.
pub fn default_guess_grid() -> Vec<f64> {
    std::iter::once(0.0).chain((0..=40).map(|i| 10f64.powf(-3.0 + f64::from(i) * 0.1))).collect()
}

fn bad(name: &'static str, value: String, why: &'static str) -> Error {
    Error::InvalidParameter { name, value, why }
}

impl TradeoffConfig {
    /// Checks every field before any work.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn check(&self) -> Result<()> {
        if self.operators.is_empty() {
            return Err(bad("operator_risk", "[]".into(), "give at least one operator type"));
        }
        self.operators.iter().try_for_each(OperatorType::check)?;
        if self.source_seeds.is_empty() {
            return Err(bad("source_seeds", "[]".into(), "give at least one source seed"));
        }
        for m in &self.methods {
            if !["max-margin", "projection", "mce"].contains(&m.as_str()) {
                return Err(bad("methods", format!("{m:?}"), "use max-margin, projection or mce"));
            }
        }
        if self.methods.is_empty() {
            return Err(bad("methods", "[]".into(), "give at least one IRL method"));
        }
        if !self.methods.contains(&self.fixed_method) {
            return Err(bad(
                "fixed_method",
                format!("{:?}", self.fixed_method),
                "the fixed method must be one of --methods",
            ));
        }
        if self.maps.is_empty() {
            return Err(bad("maps", "[]".into(), "give at least one target map"));
        }
        let (lo, hi) = self.source_sides;
        if !(4 <= lo && lo <= hi && hi <= 64) {
            return Err(bad(
                "source_sides",
                format!("{lo}-{hi}"),
                "source sides must satisfy 4 ≤ lo ≤ hi ≤ 64",
            ));
        }
        if !(self.source_ice > 0.0 && self.source_ice <= 1.0) {
            return Err(bad("source_ice", self.source_ice.to_string(), "the frozen fraction lies in (0, 1]"));
        }
        if self.source_maps == 0 || self.source_maps > 64 {
            return Err(bad(
                "source_maps",
                self.source_maps.to_string(),
                "draw 1 to 64 source maps per seed",
            ));
        }
        if self.trials == 0 || self.trials > 10_000 {
            return Err(bad("trials", self.trials.to_string(), "1 to 10,000 trials per operator and map"));
        }
        if !["soft", "boltzmann"].contains(&self.operator_model.as_str()) {
            return Err(bad("operator_model", format!("{:?}", self.operator_model), "use soft or boltzmann"));
        }
        if self.operator_model == "soft" && self.operators.iter().any(|o| o.temperature == 0.0) {
            return Err(bad(
                "temperature",
                "0".into(),
                "a soft-optimal operator needs a positive temperature",
            ));
        }
        if !["all", "goal"].contains(&self.expert_set.as_str()) {
            return Err(bad("expert_set", format!("{:?}", self.expert_set), "use all or goal"));
        }
        if self.guess_grid.is_empty() || self.guess_grid.iter().any(|g| !(*g >= 0.0 && g.is_finite())) {
            return Err(bad(
                "guess_grid",
                format!("{:?}", self.guess_grid),
                "give finite, non-negative trade-offs",
            ));
        }
        if !(self.apprenticeship_gamma > 0.0 && self.apprenticeship_gamma < 1.0) {
            return Err(bad(
                "apprenticeship_gamma",
                self.apprenticeship_gamma.to_string(),
                "the apprenticeship discount lies in (0, 1)",
            ));
        }
        if self.max_iter == 0 || !(self.epsilon >= 0.0 && self.epsilon.is_finite()) {
            return Err(bad(
                "max_iter",
                self.max_iter.to_string(),
                "at least one iteration and a finite ε ≥ 0",
            ));
        }
        limits::checked_product(
            "source seeds × operator types × methods",
            self.source_seeds.len() * self.operators.len(),
            self.methods.len(),
            1 << 20,
        )?;
        Ok(())
    }
}

fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Whether `map` offers a safe detour: for some `ρ` of `rhos`, the cheapest path is longer than
/// the shortest.
pub fn has_detour(map: &GridMap, rhos: &[f64]) -> bool {
    let Some(shortest) = bfs_distance(map) else { return false };
    let levels = RiskFeature::Level.values(map);
    rhos.iter().any(|&r| plan(map, &levels, r).is_some_and(|p| p.len() - 1 > shortest))
}

/// The source-map specs of `seed`: `cfg.train_maps`, or `cfg.source_maps` maps drawn from the
/// pool `random:N:p:S` (`S = SOURCE_SEED_BASE + 1000·seed + j`, `N` from `cfg.source_sides` by a
/// hash of `S`) that offer a safe detour for some `ρ` of the family.
///
/// # Errors
/// A bad spec; [`Error::InvalidParameter`] when 1000 draws give too few maps with a detour.
pub fn source_specs(cfg: &TradeoffConfig, seed: u64) -> Result<Vec<String>> {
    if !cfg.train_maps.is_empty() {
        let mut out = Vec::new();
        for t in &cfg.train_maps {
            out.extend(expand_map_spec(t)?);
        }
        return Ok(out);
    }
    let rhos: Vec<f64> = cfg.operators.iter().map(|o| o.risk_per_level).filter(|&r| r > 0.0).collect();
    let rhos = if rhos.is_empty() { vec![1.0] } else { rhos };
    let (lo, hi) = cfg.source_sides;
    let mut out = Vec::new();
    for j in 0..1000u64 {
        let s = SOURCE_SEED_BASE.wrapping_add(seed.wrapping_mul(1000)).wrapping_add(j);
        let side = lo + (mix(s) % (hi - lo + 1) as u64) as usize;
        let spec = format!("random:{side}:{}:{s}", cfg.source_ice);
        if has_detour(&load_map_spec(&spec)?, &rhos) {
            out.push(spec);
            if out.len() == cfg.source_maps {
                return Ok(out);
            }
        }
    }
    Err(bad("source_maps", cfg.source_maps.to_string(), "1000 pool maps gave too few with a safe detour"))
}

// ---- learning --------------------------------------------------------------------------------

/// The names of the features every method learns on.
pub const FEATURE_NAMES: [&str; 2] = ["task", "risk"];

/// `[task(s), −ℓ(s)]` on every state of `map`.
pub fn tradeoff_features(map: &GridMap) -> Result<Features> {
    let levels = RiskFeature::Level.values(map);
    let task = task_reward(map, &vec![STEP; map.n_states()]);
    let data = (0..map.n_states()).flat_map(|s| [task[s], -levels[s]]).collect();
    Features::from_matrix(map.n_states(), 2, data)
}

/// One source map with the demonstrations of one operator type.
struct SourceData {
    world: GridWorld,
    features: Features,
    demos: Demonstrations,
}

fn demonstrate(
    cfg: &TradeoffConfig,
    specs: &[String],
    op: &OperatorType,
    seed: u64,
) -> Result<Vec<SourceData>> {
    specs
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let world = GridWorld::deterministic(load_map_spec(spec)?)?;
            let r = op.reward(world.map());
            let policy = if cfg.operator_model == "soft" {
                soft_policy(&world, &r, GAMMA, op.temperature)?
            } else {
                boltzmann_policy(&world, &r, GAMMA, op.temperature)?
            };
            let params = ProtocolParams {
                operators: 1,
                trials: cfg.trials,
                windy_trials: 0,
                wind: 0.0,
                random_wind: 0.0,
                max_steps: None,
                seed: mix(seed.wrapping_mul(0x1_0000).wrapping_add(i as u64)),
            };
            let mut demos = simulate_policy(&world, &policy, &mut PerfectChannel, &params)?;
            if cfg.expert_set == "goal" {
                let map = world.map();
                demos.trajectories.retain(|t| t.reached_goal(map));
            }
            let features = tradeoff_features(world.map())?;
            Ok(SourceData { world, features, demos })
        })
        .filter(|d| !matches!(d, Ok(d) if d.demos.trajectories.is_empty()))
        .collect()
}

/// What one IRL method learned from one operator type on one seed's source maps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Learned {
    /// The weights on [`FEATURE_NAMES`].
    pub w: Vec<f64>,
    /// `ρ̂ = w₁/w₀`, `None` when `w₀ ≤ 0` (the method learned to avoid the goal).
    pub rho_hat: Option<f64>,
    /// How tightly the demonstrations pin `ρ` down: max-margin's optimal face, MCE's 95 %
    /// Laplace interval (`None` for projection, or when undefined).
    pub rho_interval: Option<(f64, f64)>,
    /// The trade-off planned with: `ρ̂`, or 0 when `rho_interval` contains 0 (the
    /// demonstrations do not tell `ρ̂` from indifference, so no preference is planned).
    pub rho_planned: Option<f64>,
    /// MCE only: `2·(ℓ(ŵ) − ℓ(ŵ | w₁ = 0))` over all trajectories, the likelihood-ratio statistic of
    /// indifference to risk; `ρ̂` is planned only when it exceeds χ²₁'s 95 % point (3.84).
    pub lr_zero: Option<f64>,
    /// The method's status.
    pub status: String,
    /// Iterations made.
    pub iterations: usize,
}

/// The max-margin optimal face on the unit circle (module docs): `(θ_mid, θ_lo, θ_hi)`.
pub fn margin_face(mu_e: &[f64], mus: &[Vec<f64>]) -> Option<(f64, f64, f64)> {
    use std::f64::consts::FRAC_PI_2;
    const N: usize = 200_000;
    let diffs: Vec<(f64, f64)> = mus.iter().map(|m| (mu_e[0] - m[0], mu_e[1] - m[1])).collect();
    if diffs.is_empty() {
        return None;
    }
    let margin = |t: f64| diffs.iter().map(|(a, b)| a * t.cos() + b * t.sin()).fold(f64::INFINITY, f64::min);
    let theta = |i: usize| -FRAC_PI_2 + (i as f64 + 0.5) * std::f64::consts::PI / N as f64;
    let values: Vec<f64> = (0..N).map(|i| margin(theta(i))).collect();
    let (best_i, best) = values
        .iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |acc, (i, &v)| if v > acc.1 { (i, v) } else { acc });
    let delta = 1e-6 * (mu_e[0] * mu_e[0] + mu_e[1] * mu_e[1]).sqrt().max(1e-12);
    let (mut lo, mut hi) = (best_i, best_i);
    while lo > 0 && values[lo - 1] >= best - delta {
        lo -= 1;
    }
    while hi + 1 < N && values[hi + 1] >= best - delta {
        hi += 1;
    }
    let (a, b) = (theta(lo), theta(hi));
    Some((0.5 * (a + b), a, b))
}

/// The 95 % point of χ² with one degree of freedom.
pub const CHI2_95: f64 = 3.841_458_820_694_124;

/// MCE's 95 % Laplace interval of `ρ = w₁/w₀` (delta method on the inverse observed information
/// of all `n` trajectories).
fn laplace(maps: &[MceMap<'_>], params: &MceParams, w: &[f64], rho: f64, n: usize) -> Option<(f64, f64)> {
    let h = mce_pooled_hessian(maps, params, w, 1e-4).ok()?;
    let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
    if det.is_nan() || det <= 0.0 {
        return None;
    }
    let n = n as f64;
    let cov = [[h[1][1] / det / n, -h[0][1] / det / n], [-h[1][0] / det / n, h[0][0] / det / n]];
    let g = [-w[1] / (w[0] * w[0]), 1.0 / w[0]];
    let var = g[0] * g[0] * cov[0][0] + 2.0 * g[0] * g[1] * cov[0][1] + g[1] * g[1] * cov[1][1];
    (var >= 0.0).then(|| (rho - 1.96 * var.sqrt(), rho + 1.96 * var.sqrt()))
}

/// `ρ̂ = w₁/w₀`, `None` when `w₀ ≤ 0`.
fn ratio(w: &[f64]) -> Option<f64> {
    (w[0] > 0.0).then(|| w[1] / w[0])
}

impl Learned {
    /// A method's fit, with `ρ̂` and the trade-off it plans ([`Learned::replan`]).
    fn new(
        method: &str,
        w: Vec<f64>,
        rho_interval: Option<(f64, f64)>,
        lr_zero: Option<f64>,
        status: &str,
        iterations: usize,
    ) -> Self {
        let mut l = Self {
            w,
            rho_hat: None,
            rho_interval,
            rho_planned: None,
            lr_zero,
            status: status.into(),
            iterations,
        };
        l.replan(method);
        l
    }

    /// `ρ̂` from `w`, and the significance rules: MCE plans `ρ̂` only when the likelihood-ratio
    /// statistic exceeds χ²₁'s 95 % point (else 0); max-margin plans 0 when its optimal face
    /// contains 0; projection plans `ρ̂`.
    fn replan(&mut self, method: &str) {
        self.rho_hat = ratio(&self.w);
        self.rho_planned = match (self.lr_zero, self.rho_interval) {
            (Some(lr), _) => self.rho_hat.map(|r| if lr > CHI2_95 { r } else { 0.0 }),
            (None, Some((lo, hi))) if method == "max-margin" && lo <= 0.0 && 0.0 <= hi => {
                self.rho_hat.map(|_| 0.0)
            }
            _ => self.rho_hat,
        };
    }
}

/// Value iteration at the benchmark's discount, to a tolerance γ = 0.999 can reach in round-off.
fn vi_params() -> ViParams {
    ViParams { gamma: GAMMA, tol: 1e-8, max_iter: 10_000_000 }
}

fn learn(cfg: &TradeoffConfig, method: &str, sources: &[SourceData], seed: u64) -> Result<Learned> {
    let total: usize = sources.iter().map(|d| d.demos.len()).sum();
    if total == 0 {
        return Err(Error::NoDemonstrations { why: "no trajectory was kept on any source map" });
    }
    let weight = |d: &SourceData| d.demos.len() as f64 / total as f64;
    if method == "mce" {
        let horizon = sources.iter().map(|d| d.world.max_steps()).max().unwrap_or(1);
        let maps: Vec<MceMap<'_>> = sources
            .iter()
            .map(|d| MceMap { world: &d.world, features: &d.features, demos: &d.demos, weight: weight(d) })
            .collect();
        let params = MceParams {
            gamma: 1.0,
            horizon: Some(horizon),
            grad_tol: 1e-5,
            max_iter: 200,
            ..MceParams::default()
        };
        let r = mce_irl_pooled(&maps, &params)?;
        let interval = ratio(&r.w).and_then(|rho| laplace(&maps, &params, &r.w, rho, total));
        // The likelihood-ratio test of indifference: refit with the risk weight fixed at 0.
        let task_only: Vec<Features> = sources
            .iter()
            .map(|d| {
                let col = (0..d.features.n_states()).map(|s| d.features.row(s)[0]).collect();
                Features::from_matrix(d.features.n_states(), 1, col)
            })
            .collect::<Result<_>>()?;
        let maps0: Vec<MceMap<'_>> = sources
            .iter()
            .zip(&task_only)
            .map(|(d, f)| MceMap { world: &d.world, features: f, demos: &d.demos, weight: weight(d) })
            .collect();
        let r0 = mce_irl_pooled(&maps0, &params)?;
        let lr = 2.0 * total as f64 * (r.objective - r0.objective);
        return Ok(Learned::new(method, r.w, interval, Some(lr), r.status.as_str(), r.iterations));
    }
    let mut mu_e = vec![0.0; 2];
    for d in sources {
        let m = empirical_expectations(&d.features, &d.demos.trajectories, cfg.apprenticeship_gamma)?;
        mu_e.iter_mut().zip(&m).for_each(|(a, b)| *a += weight(d) * b);
    }
    let maps: Vec<PooledMap<'_>> = sources
        .iter()
        .map(|d| PooledMap { world: &d.world, features: &d.features, weight: weight(d) })
        .collect();
    let params = ApprenticeshipParams {
        method: method.parse::<Method>()?,
        gamma: cfg.apprenticeship_gamma,
        epsilon: cfg.epsilon,
        max_iter: cfg.max_iter,
        seed,
        inner: crate::apprenticeship::InnerSolver::ValueIteration(ViParams {
            gamma: cfg.apprenticeship_gamma,
            ..vi_params()
        }),
    };
    let r = apprenticeship_pooled(&maps, &mu_e, &params)?;
    if method == "max-margin" {
        let (mid, lo, hi) =
            margin_face(&mu_e, &r.mus).ok_or(Error::NoDemonstrations { why: "no learner policy" })?;
        let w = vec![mid.cos(), mid.sin()];
        let face = Some((lo.tan(), hi.tan()));
        return Ok(Learned::new(method, w, face, None, r.status.as_str(), r.iterations));
    }
    Ok(Learned::new(method, r.w().to_vec(), None, None, r.status.as_str(), r.iterations))
}

// ---- targets ---------------------------------------------------------------------------------

/// A target map with what every run is measured against.
struct TargetCtx {
    spec: String,
    world: GridWorld,
    levels: Vec<f64>,
    /// Per operator type: its cell costs, `C*`, `C(A*)` and its true reward.
    ops: Vec<(Vec<f64>, f64, f64, Vec<f64>)>,
    astar: Vec<usize>,
}

fn target_ctx(spec: &str, ops: &[OperatorType]) -> Result<TargetCtx> {
    let map = load_map_spec(spec)?;
    let world = GridWorld::deterministic(map.clone())?;
    let paper =
        AstarOptions { order: [Action::Right, Action::Down, Action::Left, Action::Up], ..Default::default() };
    let astar = astar_with(&map, map.start(), &paper)?;
    let ops = ops
        .iter()
        .map(|o| {
            let c = o.cell_costs(&map);
            let star = cheapest_path(&map, &c).map_or(f64::NAN, |(_, x)| x);
            let ca = path_cost(&map, &astar, &c).unwrap_or(f64::NAN);
            (c, star, ca, o.reward(&map))
        })
        .collect();
    Ok(TargetCtx { spec: spec.into(), levels: RiskFeature::Level.values(&map), world, ops, astar })
}

fn regret(ctx: &TargetCtx, op: usize, path: Option<&[usize]>) -> Option<f64> {
    let (c, star, ca, _) = &ctx.ops[op];
    let cost = path_cost(ctx.world.map(), path?, c)?;
    (ca - star > 1e-9).then(|| (cost - star) / (ca - star))
}

fn risk_per_cell(ctx: &TargetCtx, path: &[usize]) -> f64 {
    path.iter().map(|&s| 2.0 * ctx.levels[s]).sum::<f64>() / path.len() as f64
}

/// One run's result on one target map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunTarget {
    /// The target's spec.
    pub map: String,
    /// Whether the plan reaches the goal.
    pub reached_goal: bool,
    /// The plan (cell ids, start to goal); empty when there is none.
    pub path: Vec<usize>,
    /// Regret under the operator's own utility (`None`: failure, or A* already optimal).
    pub regret: Option<f64>,
    /// EPIC distance to the operator's true reward.
    pub epic: Option<f64>,
    /// `Σ 2ℓ / len(path)`.
    pub risk_per_cell: Option<f64>,
}

/// The operator type of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOperator {
    /// Its name.
    pub name: String,
    /// `ρ`.
    pub risk_per_level: f64,
    /// `τ`.
    pub temperature: f64,
    /// What `ρ` applies to.
    pub feature: RiskFeature,
}

/// One (operator type, source seed, method).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Run {
    /// The operator type.
    pub operator: RunOperator,
    /// The source seed.
    pub source_seed: u64,
    /// The IRL method.
    pub method: String,
    /// The source maps (specs).
    pub source_maps: Vec<String>,
    /// Trajectories learned from.
    pub trajectories: usize,
    /// Of them, how many reached the goal.
    pub reached_goal: usize,
    /// The feature names of `w`.
    pub features: Vec<String>,
    /// What was learned (`None` with `error` when learning failed).
    pub learned: Option<Learned>,
    /// Why learning failed.
    pub error: Option<String>,
    /// Per target map.
    pub targets: Vec<RunTarget>,
}

/// A hand-written or planner baseline on one target map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// Whether its path reaches the goal.
    pub reached_goal: bool,
    /// Its path.
    pub path: Vec<usize>,
    /// Its trade-off, for the reward baselines.
    pub rho: Option<f64>,
    /// Regret per operator type (by name).
    pub regret: BTreeMap<String, Option<f64>>,
    /// `Σ 2ℓ / len(path)` when it reaches the goal.
    pub risk_per_cell: Option<f64>,
}

/// The baselines of one target map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetReport {
    /// The spec.
    pub map: String,
    /// Its side.
    pub size: usize,
    /// Shortest path length.
    pub shortest: usize,
    /// Operator types for which A* is already optimal (left out of their ratio).
    pub astar_optimal: Vec<String>,
    /// `astar`, `shaped_vi`, `shaped_q`, `sign_only`, `best_guess`, and `oracle:NAME` per type.
    pub baselines: BTreeMap<String, Baseline>,
    /// A*'s risk per cell over all 24 move orders (their mean is the risk-blind reference).
    pub astar_orders_risk_per_cell: Vec<f64>,
}

fn baseline(ctx: &TargetCtx, ops: &[OperatorType], path: Option<Vec<usize>>, rho: Option<f64>) -> Baseline {
    let path = path.unwrap_or_default();
    let reached = path.last().is_some_and(|&s| ctx.world.map().tile(s) == Tile::Goal);
    Baseline {
        reached_goal: reached,
        regret: ops
            .iter()
            .enumerate()
            .map(|(i, o)| (o.name.clone(), regret(ctx, i, reached.then_some(&path[..]))))
            .collect(),
        risk_per_cell: reached.then(|| risk_per_cell(ctx, &path)),
        path,
        rho,
    }
}

fn vi_path(world: &GridWorld, r: &[f64]) -> Result<Vec<usize>> {
    let vi = value_iteration(world, Reward::PerState(r), &vi_params())?;
    Ok(greedy_path(world, &vi.policy, 0).0)
}

fn target_report(ctx: &TargetCtx, ops: &[OperatorType], episodes: usize) -> Result<TargetReport> {
    let map = ctx.world.map();
    let mut b = BTreeMap::new();
    b.insert("astar".to_owned(), baseline(ctx, ops, Some(ctx.astar.clone()), None));
    let shaped: Vec<f64> = (0..map.n_states())
        .map(|s| match map.tile(s) {
            Tile::Goal => 100.0,
            Tile::Hole => -10.0,
            _ => -1.0,
        })
        .collect();
    b.insert("shaped_vi".into(), baseline(ctx, ops, Some(vi_path(&ctx.world, &shaped)?), None));
    let q = q_learning(&ctx.world, Reward::PerState(&shaped), &q_params(GAMMA, episodes, 0), None)?;
    b.insert("shaped_q".into(), baseline(ctx, ops, Some(greedy_path(&ctx.world, &q.policy(), 0).0), None));
    b.insert("sign_only".into(), baseline(ctx, ops, plan(map, &ctx.levels, SIGN_ONLY), Some(SIGN_ONLY)));
    for (i, o) in ops.iter().enumerate() {
        let p = cheapest_path(map, &ctx.ops[i].0).map(|(p, _)| p);
        b.insert(format!("oracle:{}", o.name), baseline(ctx, ops, p, Some(o.risk_per_level)));
    }
    let orders = all_orders()
        .into_iter()
        .map(|order| {
            astar_with(map, map.start(), &AstarOptions { order, ..Default::default() })
                .map(|p| risk_per_cell(ctx, &p))
        })
        .collect::<std::result::Result<Vec<f64>, _>>()?;
    Ok(TargetReport {
        map: ctx.spec.clone(),
        size: map.rows().max(map.cols()),
        shortest: bfs_distance(map).unwrap_or(0),
        astar_optimal: ops
            .iter()
            .enumerate()
            .filter(|(i, _)| {
                (ctx.ops[*i].2 - ctx.ops[*i].1).is_nan() || ctx.ops[*i].2 - ctx.ops[*i].1 <= 1e-9
            })
            .map(|(_, o)| o.name.clone())
            .collect(),
        baselines: b,
        astar_orders_risk_per_cell: orders,
    })
}

fn run_target(ctx: &TargetCtx, op: usize, rho_hat: Option<f64>) -> Result<RunTarget> {
    let path = rho_hat.and_then(|r| plan(ctx.world.map(), &ctx.levels, r));
    let epic = match rho_hat {
        Some(r) => Some(epic(
            &ctx.world,
            &task_reward(ctx.world.map(), &costs(ctx.world.map(), r, &ctx.levels)),
            &ctx.ops[op].3,
            GAMMA,
        )?),
        None => None,
    };
    Ok(RunTarget {
        map: ctx.spec.clone(),
        reached_goal: path.is_some(),
        regret: regret(ctx, op, path.as_deref()),
        epic,
        risk_per_cell: path.as_deref().map(|p| risk_per_cell(ctx, p)),
        path: path.unwrap_or_default(),
    })
}

// ---- the whole benchmark ---------------------------------------------------------------------

/// One statistic over seeds or maps, with its median.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// Mean and 95 % Student-t interval.
    pub interval: Interval,
    /// Median (`None` for an empty sample).
    pub median: Option<f64>,
    /// Smallest and largest.
    pub min: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
}

impl Spread {
    /// The spread of `xs`.
    pub fn of(xs: &[f64]) -> Self {
        let mut v = xs.to_vec();
        v.sort_by(f64::total_cmp);
        let median = (!v.is_empty()).then(|| {
            let n = v.len();
            if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
        });
        Self { interval: Interval::of(xs), median, min: v.first().copied(), max: v.last().copied() }
    }
}

/// One (operator type, method) over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// The operator type.
    pub operator: String,
    /// The method.
    pub method: String,
    /// Per seed: the mean regret over the maps where it is defined.
    pub regret: Spread,
    /// Per seed: the largest EPIC over the maps.
    pub epic_max: Spread,
    /// Per seed: the share of maps whose plan reaches the goal.
    pub reached_goal: Spread,
    /// Per seed: the mean risk per cell over goal-reaching maps.
    pub risk_per_cell: Spread,
    /// `ρ̂` per seed (seeds where it is defined).
    pub rho_hat: Spread,
    /// Seeds where learning failed or `ρ̂` is undefined, with the reason.
    pub failed_seeds: Vec<(u64, String)>,
}

/// One baseline per operator type: the mean regret over maps.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselineSummary {
    /// Baseline name.
    pub baseline: String,
    /// Operator type.
    pub operator: String,
    /// Regret over the maps where it is defined (interval over maps).
    pub regret: Spread,
    /// Share of maps reached.
    pub reached_goal: f64,
}

/// Everything summarised.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TradeoffSummary {
    /// Per (operator, method).
    pub runs: Vec<RunSummary>,
    /// Per (baseline, operator).
    pub baselines: Vec<BaselineSummary>,
    /// The best single guess: its `ρ_g` and its worst regret over the types with `ρ > 0`.
    pub best_guess: (f64, f64),
    /// A*'s mean risk per cell over orders (per map), over maps.
    pub astar_orders_risk_per_cell: Spread,
    /// The targets, checked on this run's numbers.
    pub targets: Vec<Target>,
}

/// The whole trade-off benchmark's result (`results.json`'s `tradeoff`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TradeoffResult {
    /// The configuration run.
    pub settings: TradeoffConfig,
    /// Every (operator, seed, method).
    pub runs: Vec<Run>,
    /// Per target map, its baselines.
    pub maps: Vec<TargetReport>,
    /// The summary.
    pub summary: TradeoffSummary,
    /// The paper's protocol per source seed (empty unless `paper_protocol`).
    pub paper: Vec<PaperRow>,
    /// The perturbation check of the headline.
    pub perturbation: Option<Perturbation>,
}

/// The target specs of `cfg`, expanded, checked disjoint from every seed's source maps.
///
/// # Errors
/// A bad spec; [`Error::BadSpec`] for a target that is also a source map.
pub fn target_specs(cfg: &TradeoffConfig) -> Result<Vec<String>> {
    let mut specs = Vec::new();
    for m in &cfg.maps {
        specs.extend(expand_map_spec(m)?);
    }
    let mut sources = std::collections::BTreeSet::new();
    for &seed in &cfg.source_seeds {
        for s in source_specs(cfg, seed)? {
            sources.insert(load_map_spec(&s)?.to_rows());
        }
    }
    for t in &specs {
        if sources.contains(&load_map_spec(t)?.to_rows()) {
            return Err(Error::BadSpec {
                spec: t.clone(),
                why: "this target is also a source map, so it is not held out: choose other target seeds"
                    .into(),
            });
        }
    }
    Ok(specs)
}

/// Runs `f` on a rayon worker with the calling thread's stop flag (`flag`, from
/// [`limits::stop_flag`]), so that Ctrl-C reaches the loops the work runs on every thread.
fn within<T>(flag: &Option<std::sync::Arc<std::sync::atomic::AtomicBool>>, f: impl FnOnce() -> T) -> T {
    match flag {
        Some(fl) => limits::with_stop_flag(fl.clone(), f),
        None => f(),
    }
}

/// Learns every (operator, seed, method) on the source maps, without targets.
///
/// # Errors
/// A bad configuration or map; errors other than a failed fit (which a run records).
pub fn learn_runs(cfg: &TradeoffConfig) -> Result<Vec<Run>> {
    cfg.check()?;
    let jobs: Vec<(usize, u64)> =
        cfg.source_seeds.iter().flat_map(|&s| (0..cfg.operators.len()).map(move |o| (o, s))).collect();
    let flag = limits::stop_flag();
    let per_job: Vec<Vec<Run>> = jobs
        .par_iter()
        .map(|&(o, seed)| {
            within(&flag, || -> Result<Vec<Run>> {
                limits::check_interrupt()?;
                let op = &cfg.operators[o];
                let specs = source_specs(cfg, seed)?;
                let sources = demonstrate(cfg, &specs, op, seed)?;
                let trajectories = sources.iter().map(|d| d.demos.len()).sum();
                let reached = sources
                    .iter()
                    .map(|d| d.demos.trajectories.iter().filter(|t| t.reached_goal(d.world.map())).count())
                    .sum();
                let runs: Vec<Run> = cfg
                    .methods
                    .iter()
                    .map(|m| {
                        let (learned, error) = match learn(cfg, m, &sources, seed) {
                            Ok(l) => (Some(l), None),
                            Err(e) => (None, Some(e.to_string())),
                        };
                        Run {
                            operator: RunOperator {
                                name: op.name.clone(),
                                risk_per_level: op.risk_per_level,
                                temperature: op.temperature,
                                feature: op.feature,
                            },
                            source_seed: seed,
                            method: m.clone(),
                            source_maps: specs.clone(),
                            trajectories,
                            reached_goal: reached,
                            features: FEATURE_NAMES.iter().map(|s| (*s).to_owned()).collect(),
                            learned,
                            error,
                            targets: Vec::new(),
                        }
                    })
                    .collect();
                // A fit stopped by Ctrl-C is not a failed fit: stop the whole run.
                limits::check_interrupt()?;
                Ok(runs)
            })
        })
        .collect::<Result<_>>()?;
    let mut runs: Vec<Run> = per_job.into_iter().flatten().collect();
    // Order: operator, then seed, then method (the configuration's orders).
    let pos = |r: &Run| {
        (
            cfg.operators.iter().position(|o| o.name == r.operator.name).unwrap_or(0),
            cfg.source_seeds.iter().position(|&s| s == r.source_seed).unwrap_or(0),
            cfg.methods.iter().position(|m| *m == r.method).unwrap_or(0),
        )
    };
    runs.sort_by_key(pos);
    Ok(runs)
}

/// The target maps of `specs`, each with what every run is measured against.
fn target_ctxs(cfg: &TradeoffConfig, specs: &[String]) -> Result<Vec<TargetCtx>> {
    specs.par_iter().map(|s| target_ctx(s, &cfg.operators)).collect()
}

/// `run`'s plan of its planned trade-off on every target, evaluated.
fn plan_targets(cfg: &TradeoffConfig, ctxs: &[TargetCtx], run: &Run) -> Result<Vec<RunTarget>> {
    let op = cfg.operators.iter().position(|o| o.name == run.operator.name).unwrap_or(0);
    let rho = run.learned.as_ref().and_then(|l| l.rho_planned);
    ctxs.iter().map(|c| run_target(c, op, rho)).collect()
}

/// Plans every run on every target and evaluates it, and every baseline.
///
/// # Errors
/// A bad map spec; errors of the planners.
pub fn evaluate_runs(cfg: &TradeoffConfig, runs: &mut [Run], specs: &[String]) -> Result<Vec<TargetReport>> {
    evaluate_on(cfg, runs, &target_ctxs(cfg, specs)?)
}

fn evaluate_on(cfg: &TradeoffConfig, runs: &mut [Run], ctxs: &[TargetCtx]) -> Result<Vec<TargetReport>> {
    let flag = limits::stop_flag();
    let maps: Vec<TargetReport> = ctxs
        .par_iter()
        .map(|c| within(&flag, || target_report(c, &cfg.operators, cfg.episodes)))
        .collect::<Result<_>>()?;
    runs.par_iter_mut().try_for_each(|run| -> Result<()> {
        if limits::stopped(flag.as_ref()) {
            return Err(eirl_gridworld::Error::Interrupted.into());
        }
        run.targets = plan_targets(cfg, ctxs, run)?;
        Ok(())
    })?;
    Ok(maps)
}

fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// The best single guess: the `ρ_g` of `cfg.guess_grid` whose worst mean regret over the
/// risk-level types with `ρ > 0` (those a trade-off can match; not the misspecification control)
/// is smallest (the first on a tie), chosen on `specs` (the most favourable
/// choice a guess can get: it sees the held-out maps, never the operator).
///
/// # Errors
/// A bad map spec.
pub fn best_guess(cfg: &TradeoffConfig, specs: &[String]) -> Result<(f64, f64)> {
    Ok(best_guess_on(cfg, &target_ctxs(cfg, specs)?))
}

fn best_guess_on(cfg: &TradeoffConfig, ctxs: &[TargetCtx]) -> (f64, f64) {
    let worst: Vec<f64> = cfg
        .guess_grid
        .par_iter()
        .map(|&g| {
            let paths: Vec<Option<Vec<usize>>> =
                ctxs.iter().map(|c| plan(c.world.map(), &c.levels, g)).collect();
            cfg.operators
                .iter()
                .enumerate()
                .filter(|(_, o)| o.risk_per_level > 0.0 && o.feature == RiskFeature::Level)
                .map(|(i, _)| {
                    let rs: Vec<f64> =
                        ctxs.iter().zip(&paths).filter_map(|(c, p)| regret(c, i, p.as_deref())).collect();
                    mean(&rs).unwrap_or(f64::INFINITY)
                })
                .fold(0.0, f64::max)
        })
        .collect();
    let i = worst.iter().enumerate().fold(0, |b, (i, &w)| if w < worst[b] { i } else { b });
    (cfg.guess_grid[i], worst[i])
}

/// Runs the whole benchmark: sources, learning, targets, baselines, best guess, summary.
///
/// # Errors
/// As [`learn_runs`], [`target_specs`] and [`evaluate_runs`].
pub fn run_tradeoff(cfg: &TradeoffConfig) -> Result<TradeoffResult> {
    cfg.check()?;
    target_specs(cfg)?;
    let runs = learn_runs(cfg)?;
    finish_tradeoff(cfg, runs)
}

/// The benchmark from runs learned elsewhere (e.g. [`learn_runs`] on each source seed in its own
/// process): targets, baselines, best guess, summary, the paper rows and the perturbation. The
/// runs are put in the configuration's order, so any split gives the bytes of [`run_tradeoff`].
///
/// # Errors
/// As [`run_tradeoff`]; [`Error::InvalidParameter`] when `runs` are not exactly one per
/// (operator type, source seed, method) of `cfg`.
pub fn finish_tradeoff(cfg: &TradeoffConfig, mut runs: Vec<Run>) -> Result<TradeoffResult> {
    cfg.check()?;
    let specs = target_specs(cfg)?;
    let key = |r: &Run| -> Option<(usize, usize, usize)> {
        Some((
            cfg.operators.iter().position(|o| o.name == r.operator.name)?,
            cfg.source_seeds.iter().position(|&s| s == r.source_seed)?,
            cfg.methods.iter().position(|m| *m == r.method)?,
        ))
    };
    let mut keys: Vec<(usize, usize, usize)> = runs
        .iter()
        .map(|r| {
            key(r).ok_or_else(|| {
                bad(
                    "runs",
                    format!("{} / {} / {}", r.operator.name, r.source_seed, r.method),
                    "a run that is not in the settings",
                )
            })
        })
        .collect::<Result<_>>()?;
    keys.sort_unstable();
    keys.dedup();
    if keys.len() != runs.len()
        || runs.len() != cfg.operators.len() * cfg.source_seeds.len() * cfg.methods.len()
    {
        return Err(bad(
            "runs",
            runs.len().to_string(),
            "give exactly one run per operator type, source seed and method",
        ));
    }
    runs.sort_by_key(|r| key(r).unwrap_or_default());
    let ctxs = target_ctxs(cfg, &specs)?;
    let mut maps = evaluate_on(cfg, &mut runs, &ctxs)?;
    let (g, worst) = best_guess_on(cfg, &ctxs);
    for (m, c) in maps.iter_mut().zip(&ctxs) {
        m.baselines.insert(
            "best_guess".into(),
            baseline(c, &cfg.operators, plan(c.world.map(), &c.levels, g), Some(g)),
        );
    }
    let summary = summarize(cfg, &runs, &maps, (g, worst));
    let paper = if cfg.paper_protocol { paper_rows(cfg, &ctxs)? } else { Vec::new() };
    let mut result = TradeoffResult { settings: cfg.clone(), runs, maps, summary, paper, perturbation: None };
    let values = perturbed_on(cfg, &result, &ctxs, PERTURBATION, 10, 0)?;
    let headline = result.summary.targets.iter().find(|t| t.name == "regret").and_then(|t| t.value);
    let max_shift = headline.map(|h| values.iter().map(|v| (v - h).abs()).fold(0.0, f64::max));
    result.perturbation = Some(Perturbation { rel: PERTURBATION, values, max_shift });
    Ok(result)
}

/// The relative noise of the perturbation check.
pub const PERTURBATION: f64 = 1e-6;

/// The headline regret with the fixed method's `w` perturbed (ten draws).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Perturbation {
    /// Relative noise on each weight (uniform in `±rel`).
    pub rel: f64,
    /// The headline regret (the `regret` target's value) of each draw.
    pub values: Vec<f64>,
    /// The largest change from the unperturbed headline.
    pub max_shift: Option<f64>,
}

/// The paper's protocol on one source seed, planned on the same targets.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperRow {
    /// The protocol seed.
    pub seed: u64,
    /// Its learned weights on the default six features.
    pub w: Vec<f64>,
    /// Per target: regret under the paper operators' own utility (`ρ = 0.5`, undiscounted).
    pub regret: Vec<Option<f64>>,
    /// Share of the targets whose plan reaches the goal.
    pub reached_goal: f64,
    /// Mean regret over the maps where it is defined.
    pub mean_regret: Option<f64>,
}

/// The paper's protocol (docs/method.md §10: five operators with risk penalty 0.5 planned at
/// γ 0.9 on the built-in 8×8, qualified trajectories, max-margin on the default six features,
/// the time-scaled planning rule) on every source seed, evaluated by the same regret.
fn paper_rows(cfg: &TradeoffConfig, ctxs: &[TargetCtx]) -> Result<Vec<PaperRow>> {
    use super::{ChannelSpec, FeatureKind, Horizon, SourceConfig, learn_from_operators, scaled_reward};
    let paper_op = OperatorType::level(0.5, 0.05);
    let flag = limits::stop_flag();
    cfg.source_seeds
        .par_iter()
        .map(|&seed| {
            within(&flag, || {
                limits::check_interrupt()?;
                let src = SourceConfig { seed, ..SourceConfig::default() };
                let learned =
                    learn_from_operators("eirl", &src, 0.5, &ChannelSpec::perfect(), FeatureKind::Default)?;
                let outcomes: Vec<(bool, Option<f64>)> = ctxs
                    .iter()
                    .map(|c| -> Result<(bool, Option<f64>)> {
                        let map = c.world.map();
                        let length = bfs_distance(map).unwrap_or(1);
                        let p = Horizon::TimeScaled.planning(src.gamma, learned.source_length, length);
                        let r = scaled_reward(map, &learned.state_reward(map)?, p.scale);
                        let vi = value_iteration(
                            &c.world,
                            Reward::PerState(&r),
                            &ViParams { gamma: p.gamma, ..vi_params() },
                        )?;
                        let path = greedy_path(&c.world, &vi.policy, 0).0;
                        let cost = paper_op.cell_costs(map);
                        let star = cheapest_path(map, &cost).map_or(f64::NAN, |(_, x)| x);
                        let ca = path_cost(map, &c.astar, &cost).unwrap_or(f64::NAN);
                        let got = path_cost(map, &path, &cost);
                        Ok((
                            got.is_some(),
                            got.and_then(|x| (ca - star > 1e-9).then(|| (x - star) / (ca - star))),
                        ))
                    })
                    .collect::<Result<_>>()?;
                let reached = outcomes.iter().filter(|o| o.0).count();
                let regret: Vec<Option<f64>> = outcomes.iter().map(|o| o.1).collect();
                let defined: Vec<f64> = regret.iter().flatten().copied().collect();
                Ok(PaperRow {
                    seed,
                    w: learned.w,
                    reached_goal: reached as f64 / ctxs.len().max(1) as f64,
                    mean_regret: mean(&defined),
                    regret,
                })
            })
        })
        .collect()
}

/// The summary of runs and baselines, with the targets.
pub fn summarize(
    cfg: &TradeoffConfig,
    runs: &[Run],
    maps: &[TargetReport],
    guess: (f64, f64),
) -> TradeoffSummary {
    let mut out = Vec::new();
    for op in &cfg.operators {
        for m in &cfg.methods {
            let rs: Vec<&Run> =
                runs.iter().filter(|r| r.operator.name == op.name && &r.method == m).collect();
            let mut failed = Vec::new();
            let (mut regret, mut epic, mut reached, mut risk, mut rho) =
                (vec![], vec![], vec![], vec![], vec![]);
            for r in &rs {
                match (&r.learned, &r.error) {
                    (_, Some(e)) => failed.push((r.source_seed, e.clone())),
                    (Some(l), _) if l.rho_hat.is_none() => failed
                        .push((r.source_seed, "w₀ ≤ 0: the learned reward does not value the goal".into())),
                    (Some(l), _) => rho.push(l.rho_hat.unwrap_or(f64::NAN)),
                    _ => {}
                }
                let rg: Vec<f64> = r.targets.iter().filter_map(|t| t.regret).collect();
                if let Some(x) = mean(&rg) {
                    regret.push(x);
                }
                let ep: Vec<f64> = r.targets.iter().filter_map(|t| t.epic).collect();
                if !ep.is_empty() {
                    epic.push(ep.iter().copied().fold(0.0, f64::max));
                }
                if !r.targets.is_empty() {
                    reached.push(
                        r.targets.iter().filter(|t| t.reached_goal).count() as f64 / r.targets.len() as f64,
                    );
                }
                let rk: Vec<f64> = r.targets.iter().filter_map(|t| t.risk_per_cell).collect();
                if let Some(x) = mean(&rk) {
                    risk.push(x);
                }
            }
            out.push(RunSummary {
                operator: op.name.clone(),
                method: m.clone(),
                regret: Spread::of(&regret),
                epic_max: Spread::of(&epic),
                reached_goal: Spread::of(&reached),
                risk_per_cell: Spread::of(&risk),
                rho_hat: Spread::of(&rho),
                failed_seeds: failed,
            });
        }
    }
    let mut names: Vec<String> =
        maps.first().map(|m| m.baselines.keys().cloned().collect()).unwrap_or_default();
    names.retain(|n| !n.starts_with("oracle:"));
    names.push("oracle".into());
    let mut baselines = Vec::new();
    for b in &names {
        for op in &cfg.operators {
            let key = if b == "oracle" { format!("oracle:{}", op.name) } else { b.clone() };
            let got: Vec<&Baseline> = maps.iter().filter_map(|m| m.baselines.get(&key)).collect();
            let rs: Vec<f64> = got.iter().filter_map(|x| x.regret.get(&op.name).copied().flatten()).collect();
            baselines.push(BaselineSummary {
                baseline: b.clone(),
                operator: op.name.clone(),
                regret: Spread::of(&rs),
                reached_goal: got.iter().filter(|x| x.reached_goal).count() as f64 / got.len().max(1) as f64,
            });
        }
    }
    let astar_means: Vec<f64> = maps.iter().filter_map(|m| mean(&m.astar_orders_risk_per_cell)).collect();
    let astar = Spread::of(&astar_means);
    let targets = check_targets(cfg, &out, &baselines, guess, &astar, runs);
    TradeoffSummary { runs: out, baselines, best_guess: guess, astar_orders_risk_per_cell: astar, targets }
}

fn check_targets(
    cfg: &TradeoffConfig,
    runs: &[RunSummary],
    baselines: &[BaselineSummary],
    guess: (f64, f64),
    astar: &Spread,
    all: &[Run],
) -> Vec<Target> {
    let fixed = &cfg.fixed_method;
    let averse: Vec<&OperatorType> =
        cfg.operators.iter().filter(|o| o.risk_per_level > 0.0 && o.feature == RiskFeature::Level).collect();
    let of = |op: &str| runs.iter().find(|r| r.operator == op && &r.method == fixed);
    let worst = averse
        .iter()
        .map(|o| of(&o.name).and_then(|r| r.regret.median).unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max);
    let mut t = vec![Target {
        name: "discriminates".into(),
        rule: "the best single guess's worst regret over the family (ρ > 0) is ≥ 0.2".into(),
        value: Some(guess.1),
        met: guess.1 >= 0.2,
    }];
    t.push(Target {
        name: "regret".into(),
        rule: format!(
            "{fixed}: worst over the types with ρ > 0 of the median over seeds of the mean regret ≤ 0.1 and ≤ half \
             the best single guess's"
        ),
        value: Some(worst),
        met: worst <= 0.1 && worst <= 0.5 * guess.1,
    });
    let epic_worst = averse
        .iter()
        .map(|o| of(&o.name).and_then(|r| r.epic_max.max).unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max);
    t.push(Target {
        name: "epic".into(),
        rule: format!("{fixed}: EPIC ≤ 0.15 for every type with ρ > 0 on every seed and map"),
        value: Some(epic_worst),
        met: epic_worst <= 0.15,
    });
    let astar_reach = baselines.iter().find(|b| b.baseline == "astar").map_or(1.0, |b| b.reached_goal);
    let reach_worst = all
        .iter()
        .filter(|r| &r.method == fixed && r.operator.feature == RiskFeature::Level)
        .map(|r| r.targets.iter().filter(|x| x.reached_goal).count() as f64 / r.targets.len().max(1) as f64)
        .fold(1.0, f64::min);
    t.push(Target {
        name: "goal".into(),
        rule: format!(
            "{fixed}: the goal is reached on ≥ 99 % of the maps where A* reaches it, on every seed"
        ),
        value: Some(reach_worst / astar_reach.max(1e-12)),
        met: reach_worst >= 0.99 * astar_reach,
    });
    if let Some(neutral) = cfg.operators.iter().find(|o| o.risk_per_level == 0.0) {
        let rs: Vec<&Run> =
            all.iter().filter(|r| r.operator.name == neutral.name && &r.method == fixed).collect();
        let (lo, hi) = (astar.interval.lo.unwrap_or(f64::NAN), astar.interval.hi.unwrap_or(f64::NAN));
        let risks: Vec<f64> = rs
            .iter()
            .map(|r| {
                let v: Vec<f64> = r.targets.iter().filter_map(|x| x.risk_per_cell).collect();
                if v.len() == r.targets.len() { mean(&v).unwrap_or(f64::NAN) } else { f64::NAN }
            })
            .collect();
        let ok = risks.iter().all(|&x| x >= lo && x <= hi);
        let worst = risks.iter().copied().fold(f64::NAN, |a: f64, b| {
            if (b - 0.5 * (lo + hi)).abs() > (a - 0.5 * (lo + hi)).abs() || a.is_nan() { b } else { a }
        });
        t.push(Target {
            name: "risk_neutral_control".into(),
            rule: format!(
                "{fixed}, ρ = 0: every seed's risk per cell within A*'s interval over orders [{lo:.3}, {hi:.3}], goal reached"
            ),
            value: Some(worst),
            met: ok && !rs.is_empty(),
        });
    }
    t
}

/// The headline of a result with each fixed-method run's `w` perturbed by relative noise `rel`
/// (`draws` draws, seeded): per draw, the `regret` target's value. Used by the perturbation
/// check: no headline may rest on a tie below tolerance.
///
/// # Errors
/// A bad map spec.
pub fn perturbed_headlines(
    cfg: &TradeoffConfig,
    result: &TradeoffResult,
    rel: f64,
    draws: usize,
    seed: u64,
) -> Result<Vec<f64>> {
    let specs: Vec<String> = result.maps.iter().map(|m| m.map.clone()).collect();
    perturbed_on(cfg, result, &target_ctxs(cfg, &specs)?, rel, draws, seed)
}

fn perturbed_on(
    cfg: &TradeoffConfig,
    result: &TradeoffResult,
    ctxs: &[TargetCtx],
    rel: f64,
    draws: usize,
    seed: u64,
) -> Result<Vec<f64>> {
    use rand::{Rng, SeedableRng};
    (0..draws)
        .map(|d| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed.wrapping_add(d as u64));
            let mut runs = result.runs.clone();
            for r in runs.iter_mut().filter(|r| r.method == cfg.fixed_method) {
                if let Some(l) = r.learned.as_mut() {
                    for x in &mut l.w {
                        let z: f64 = rng.random::<f64>() * 2.0 - 1.0;
                        *x *= 1.0 + rel * z;
                    }
                    l.replan(&r.method);
                }
                r.targets = plan_targets(cfg, ctxs, r)?;
            }
            let s = summarize(cfg, &runs, &result.maps, result.summary.best_guess);
            Ok(s.targets.iter().find(|t| t.name == "regret").and_then(|t| t.value).unwrap_or(f64::NAN))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every simple start→goal path of a small map, by depth-first search (the brute force).
    fn all_paths(map: &GridMap) -> Vec<Vec<usize>> {
        fn go(map: &GridMap, path: &mut Vec<usize>, seen: &mut Vec<bool>, out: &mut Vec<Vec<usize>>) {
            let s = *path.last().unwrap_or(&0);
            if map.tile(s) == Tile::Goal {
                out.push(path.clone());
                return;
            }
            for a in Action::ALL {
                let t = map.neighbor(s, a);
                if t != s && !seen[t] && map.tile(t) != Tile::Hole {
                    seen[t] = true;
                    path.push(t);
                    go(map, path, seen, out);
                    path.pop();
                    seen[t] = false;
                }
            }
        }
        let mut seen = vec![false; map.n_states()];
        seen[map.start()] = true;
        let mut out = Vec::new();
        go(map, &mut vec![map.start()], &mut seen, &mut out);
        out
    }

    #[test]
    fn the_cheapest_path_is_the_brute_force_minimum() {
        for seed in 0..12 {
            let map = GridMap::random(4, 0.75, seed).unwrap();
            let levels = RiskFeature::Level.values(&map);
            for rho in [0.0, 0.01, 0.3, 3.0] {
                let c = costs(&map, rho, &levels);
                let brute = all_paths(&map)
                    .iter()
                    .filter_map(|p| path_cost(&map, p, &c))
                    .fold(f64::INFINITY, f64::min);
                let (p, got) = cheapest_path(&map, &c).unwrap();
                assert!((got - brute).abs() < 1e-12, "seed {seed} rho {rho}: {got} vs {brute}");
                assert!((path_cost(&map, &p, &c).unwrap() - got).abs() < 1e-12);
                map.check_path(&p).unwrap();
            }
        }
    }

    #[test]
    fn a_risk_averse_operator_takes_the_safe_detour() {
        // The straight path passes a hole; the detour along the bottom row is six steps longer and safe.
        let map = GridMap::from_rows(&["SFFFG", "FFHFF", "FFFFF", "FFFFF"]).unwrap();
        let levels = RiskFeature::Level.values(&map);
        let short = plan(&map, &levels, 0.0).unwrap();
        assert_eq!(short.len() - 1, bfs_distance(&map).unwrap());
        let safe = plan(&map, &levels, 1.0).unwrap();
        let risk = |p: &[usize]| p.iter().map(|&s| levels[s]).sum::<f64>();
        assert!(risk(&safe) < risk(&short) && safe.len() > short.len());
        assert!(has_detour(&map, &[1.0]) && !has_detour(&map, &[0.0]));
        // A trade-off that makes a cell pay has no undiscounted optimum.
        assert!(plan(&map, &levels, -0.2).is_none());
    }

    #[test]
    fn near2_counts_holes_within_two_steps() {
        let map = GridMap::from_rows(&["SFF", "FFF", "HFG"]).unwrap();
        let g = RiskFeature::Near2.values(&map);
        assert_eq!(g, vec![1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(RiskFeature::Level.values(&map)[3], 1.0);
    }

    #[test]
    fn the_margin_face_resolves_a_tie_by_its_midpoint_not_by_noise() {
        // Two learners whose margins tie along an arc: the face is that arc, ρ̂ its midpoint.
        let mu_e = [1.0, 0.0];
        let mus = vec![vec![0.0, 0.0]];
        let (mid, lo, hi) = margin_face(&mu_e, &mus).unwrap();
        assert!(mid.abs() < 1e-4 && lo < 0.0 && hi > 0.0);
        // A 1e-9 nudge that an interior-point solver would follow moves the midpoint by < 1e-4.
        let nudged = vec![vec![1e-9, -1e-9]];
        let (mid2, _, _) = margin_face(&mu_e, &nudged).unwrap();
        assert!((mid2 - mid).abs() < 1e-4);
        // A clear optimum: μ_E − μ_j = (1, 1) gives θ = π/4, ρ̂ = 1.
        let (mid3, _, _) = margin_face(&[1.0, 1.0], &[vec![0.0, 0.0]]).unwrap();
        assert!((mid3.tan() - 1.0).abs() < 1e-3);
    }

    #[test]
    fn mce_recovers_a_trade_off_and_tells_indifference_apart() {
        let base = TradeoffConfig {
            source_seeds: vec![0],
            methods: vec!["mce".into()],
            fixed_method: "mce".into(),
            source_maps: 2,
            source_sides: (8, 10),
            trials: 20,
            ..TradeoffConfig::default()
        };
        let specs = source_specs(&base, 0).unwrap();
        for (rho, lo, hi) in [(0.3, 0.1, 0.6), (0.0, -0.02, 0.02)] {
            let op = OperatorType::level(rho, 0.02);
            let sources = demonstrate(&base, &specs, &op, 0).unwrap();
            let l = learn(&base, "mce", &sources, 0).unwrap();
            let got = l.rho_hat.unwrap();
            assert!(lo < got && got < hi, "rho {rho}: learned {got}");
            if rho == 0.0 {
                assert_eq!(l.rho_planned, Some(0.0), "indifference is planned as indifference");
            } else {
                assert!(l.lr_zero.unwrap() > CHI2_95);
                assert_eq!(l.rho_planned, l.rho_hat);
            }
        }
    }

    #[test]
    fn a_target_that_is_a_source_map_is_refused() {
        let cfg = TradeoffConfig { source_seeds: vec![0], ..TradeoffConfig::default() };
        let first = source_specs(&cfg, 0).unwrap().remove(0);
        let bad = TradeoffConfig { maps: vec![first], ..cfg.clone() };
        assert!(matches!(target_specs(&bad), Err(Error::BadSpec { .. })));
        assert!(TradeoffConfig { methods: vec!["svm".into()], ..cfg.clone() }.check().is_err());
        let hot = TradeoffConfig { operators: vec![OperatorType::level(0.1, 0.5)], ..cfg };
        assert!(hot.check().is_err(), "τ·ln 4 above the step cost is refused");
    }
}
