//! Bindings of `eirl-rl`: A*, value iteration, Q-learning and policy evaluation.
//!
//! Arrays: values and Q tables are float64 (Q of shape `S × 4`), policies int64 (one action
//! `0 LEFT, 1 DOWN, 2 RIGHT, 3 UP` per state). Every long call runs with the GIL released.

use crate::errors::{invalid, rl_err};
use crate::gridworld::{PyGridMap, PyGridWorld};
use eirl_gridworld::Action;
use eirl_rl::{
    AstarOptions, Epsilon, Error, Evaluation, Horizon, Outcome, QLearning, QParams, Reward, SweepOrder,
    ValueIteration, ViOptions, ViParams, ViSolver,
};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;

/// A policy given as integers, checked to be actions `0..4` (length is checked by the callee).
pub(crate) fn policy_from(policy: Vec<i64>) -> PyResult<Vec<u8>> {
    policy
        .iter()
        .enumerate()
        .map(|(s, &a)| {
            u8::try_from(a).ok().filter(|&a| a < 4).ok_or(Error::PolicyAction { state: s, action: a })
        })
        .collect::<Result<Vec<u8>, Error>>()
        .map_err(rl_err)
}

fn policy_array<'py>(py: Python<'py>, policy: &[u8]) -> Bound<'py, PyArray1<i64>> {
    policy.iter().map(|&a| i64::from(a)).collect::<Vec<i64>>().into_pyarray(py)
}

/// A move order such as `"LDRU"` (the default): the four letters `L D R U`, each once.
fn order_from(order: &str) -> PyResult<AstarOptions> {
    let actions: Vec<Action> = order.chars().filter_map(Action::from_letter).collect();
    let mut seen = [false; 4];
    for &a in &actions {
        seen[a as usize] = true;
    }
    if order.chars().count() != 4 || actions.len() != 4 || seen.contains(&false) {
        return Err(invalid(format!(
            "invalid move order {order:?}: give the letters L, D, R, U each once, e.g. \"LDRU\""
        )));
    }
    Ok(AstarOptions { order: [actions[0], actions[1], actions[2], actions[3]], ..Default::default() })
}

/// A shortest path of states from `start` (default: the map's start) to the nearest goal, by A*
/// with the Manhattan heuristic, holes as walls; ties by smaller h, then FIFO, neighbours pushed
/// in `order`. Raises `PlanningError` when no goal is reachable.
#[pyfunction]
#[pyo3(signature = (map, start = None, order = "LDRU"))]
fn astar(
    py: Python<'_>,
    map: PyRef<'_, PyGridMap>,
    start: Option<usize>,
    order: &str,
) -> PyResult<Vec<usize>> {
    let opts = order_from(order)?;
    let map = &map.map;
    let from = start.unwrap_or_else(|| map.start());
    py.detach(|| eirl_rl::astar_with(map, from, &opts)).map_err(rl_err)
}

/// The closed-loop A* policy (int64, one action per state): from every cell the first move of its
/// A* path; terminal and cut-off cells get 0 (LEFT).
#[pyfunction]
#[pyo3(signature = (map, order = "LDRU"))]
fn astar_policy<'py>(
    py: Python<'py>,
    map: PyRef<'_, PyGridMap>,
    order: &str,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let opts = order_from(order)?;
    let map = &map.map;
    let policy = py.detach(|| eirl_rl::astar_policy_with(map, &opts));
    Ok(policy_array(py, &policy))
}

/// The number of distinct shortest start→goal paths (saturating at 2**128 − 1).
#[pyfunction]
fn count_shortest_paths(py: Python<'_>, map: PyRef<'_, PyGridMap>) -> u128 {
    let map = &map.map;
    py.detach(|| eirl_rl::count_shortest_paths(map))
}

/// Up to `limit` shortest start→goal paths (lists of states), in lexicographic action order.
#[pyfunction]
#[pyo3(signature = (map, limit = 1000))]
fn enumerate_shortest_paths(
    py: Python<'_>,
    map: PyRef<'_, PyGridMap>,
    limit: usize,
) -> PyResult<Vec<Vec<usize>>> {
    let map = &map.map;
    crate::interrupt::run(py, || eirl_rl::enumerate_shortest_paths(map, limit))?.map_err(rl_err)
}

/// The full result of `value_iteration(..., full=True)`.
#[pyclass(name = "ValueIterationResult", module = "eirl", frozen)]
pub(crate) struct PyValueIteration {
    inner: ValueIteration,
}

#[pymethods]
impl PyValueIteration {
    /// `V*` per state, float64.
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.values.clone().into_pyarray(py)
    }
    /// `Q*`, float64 of shape (S, 4).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.q.len() / 4;
        Array2::from_shape_vec((n, 4), self.inner.q.clone()).map(|a| a.into_pyarray(py)).map_err(invalid)
    }
    /// The greedy policy, int64 (lowest action index on ties).
    #[getter]
    fn policy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        policy_array(py, &self.inner.policy)
    }
    /// Bellman sweeps run (passes under the value order, see `backups`).
    #[getter]
    fn iterations(&self) -> usize {
        self.inner.iterations
    }
    /// The largest value change of the last sweep (below `tol`).
    #[getter]
    fn residual(&self) -> f64 {
        self.inner.residual
    }
    /// Linear solves of a greedy policy's values (policy iteration).
    #[getter]
    fn policy_solves(&self) -> usize {
        self.inner.policy_solves
    }
    /// BiCGSTAB iterations over those solves.
    #[getter]
    fn linear_iterations(&self) -> usize {
        self.inner.linear_iterations
    }
    /// State backups over all sweeps (divided by the live states: the work in full sweeps).
    #[getter]
    fn backups(&self) -> usize {
        self.inner.backups
    }

    fn __repr__(&self) -> String {
        format!(
            "ValueIterationResult(states={}, iterations={}, backups={}, policy_solves={}, linear_iterations={}, residual={:e})",
            self.inner.values.len(),
            self.inner.iterations,
            self.inner.backups,
            self.inner.policy_solves,
            self.inner.linear_iterations,
            self.inner.residual
        )
    }
}

fn vi_options_from<'a>(solver: &str, order: &str, init: Option<&'a [f64]>) -> PyResult<ViOptions<'a>> {
    let solver = match solver {
        "policy_iteration" => ViSolver::PolicyIteration,
        "sweeps" => ViSolver::Sweeps,
        _ => {
            return Err(invalid(format!(
                "invalid solver {solver:?}: use \"policy_iteration\" or \"sweeps\""
            )));
        }
    };
    let order = match order {
        "auto" => SweepOrder::Auto,
        "value" => SweepOrder::Value,
        "alternating" => SweepOrder::Alternating,
        "goal_distance" => SweepOrder::GoalDistance,
        "state" => SweepOrder::State,
        _ => {
            return Err(invalid(format!(
                "invalid order {order:?}: use \"auto\", \"value\", \"alternating\", \"goal_distance\" or \"state\""
            )));
        }
    };
    Ok(ViOptions { order, init, solver })
}

/// Value iteration over the exact model. Returns `(values, policy)`: float64 `V*` per state and
/// the int64 greedy policy (lowest action index on ties); with `full=True` a
/// `ValueIterationResult` (values, Q, policy and the sweep counts). `state_reward` (one float
/// per state, paid on entering it) replaces the world's schedule; `init` (one float per state)
/// starts from those values instead of 0. `solver` (`"policy_iteration"`, the default, or
/// `"sweeps"`) and `order` (`"auto"`, the default: `"value"`, without policy solves on a slippery
/// world, except `"alternating"` on a slippery map of at most 4,096 states on the ice; `"value"`,
/// `"alternating"`, `"goal_distance"` or
/// `"state"`, the solver before 0.2) choose how the fixed point is reached; every choice stops on the same rule.
#[pyfunction]
#[pyo3(signature = (
    world, gamma = 0.9, tol = 1e-10, state_reward = None, max_iter = 100_000, *, init = None,
    full = false, solver = "policy_iteration", order = "auto"
))]
#[expect(clippy::too_many_arguments, reason = "the Python signature of the public API")]
fn value_iteration(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    gamma: f64,
    tol: f64,
    state_reward: Option<Vec<f64>>,
    max_iter: usize,
    init: Option<Vec<f64>>,
    full: bool,
    solver: &str,
    order: &str,
) -> PyResult<Py<PyAny>> {
    let world = world.world.clone();
    let params = ViParams { gamma, tol, max_iter };
    let options = vi_options_from(solver, order, init.as_deref())?;
    let vi = crate::interrupt::run(py, || {
        let reward = state_reward.as_deref().map_or(Reward::Schedule, Reward::PerState);
        eirl_rl::value_iteration_with(&world, reward, &params, &options)
    })?
    .map_err(rl_err)?;
    if full {
        return Ok(Py::new(py, PyValueIteration { inner: vi })?.into_any());
    }
    let policy = policy_array(py, &vi.policy);
    Ok((vi.values.into_pyarray(py), policy).into_pyobject(py)?.into_any().unbind())
}

/// The result of `q_learning`: the Q table and the run's counts.
#[pyclass(name = "QLearningResult", module = "eirl", frozen)]
pub(crate) struct PyQLearning {
    pub(crate) inner: QLearning,
}

#[pymethods]
impl PyQLearning {
    /// The Q table, float64 of shape (S, 4).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.q.len() / 4;
        Array2::from_shape_vec((n, 4), self.inner.q.clone()).map(|a| a.into_pyarray(py)).map_err(invalid)
    }

    /// The greedy policy, int64 (lowest action index on ties).
    fn policy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        policy_array(py, &self.inner.policy())
    }

    /// Episodes run.
    #[getter]
    fn episodes(&self) -> usize {
        self.inner.episodes
    }

    /// Episodes that reached a goal.
    #[getter]
    fn successes(&self) -> usize {
        self.inner.successes
    }

    /// Steps over all episodes.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps
    }

    fn __repr__(&self) -> String {
        format!(
            "QLearningResult(states={}, episodes={}, successes={}, steps={})",
            self.inner.q.len() / 4,
            self.inner.episodes,
            self.inner.successes,
            self.inner.steps
        )
    }
}

/// The exploration schedule from the Python arguments.
pub(crate) fn epsilon_from(
    epsilon: f64,
    epsilon_end: Option<f64>,
    epsilon_decay: Option<&str>,
) -> PyResult<Epsilon> {
    match (epsilon_end, epsilon_decay) {
        (None, None) => Ok(Epsilon::Fixed(epsilon)),
        (None, Some(d)) => Err(invalid(format!("epsilon_decay={d:?} needs epsilon_end, the final rate"))),
        (Some(end), None | Some("exponential")) => Ok(Epsilon::Exponential { start: epsilon, end }),
        (Some(end), Some("linear")) => Ok(Epsilon::Linear { start: epsilon, end }),
        (Some(_), Some(d)) => {
            Err(invalid(format!("invalid epsilon_decay {d:?}: use \"linear\" or \"exponential\"")))
        }
    }
}

/// Tabular Q-learning (α, γ, ε-greedy from the start state, seeded). A float `epsilon` alone is
/// a fixed rate; with `epsilon_end` it decays from `epsilon` to `epsilon_end` over the episodes,
/// `epsilon_decay="exponential"` (the default when `epsilon_end` is given) or `"linear"`.
/// `state_reward` (one float per state, paid on entering it) replaces the world's schedule;
/// `max_steps` overrides the world's step limit per episode. The EIRL planner (guided by
/// demonstrations) is `eirl_plan`.
#[pyfunction]
#[pyo3(signature = (
    world, episodes = 60_000, alpha = 0.1, gamma = 0.9, epsilon = 0.1, seed = 0, state_reward = None,
    epsilon_end = None, epsilon_decay = None, max_steps = None
))]
#[expect(clippy::too_many_arguments, reason = "the Python signature of the issue's public API")]
fn q_learning(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    episodes: usize,
    alpha: f64,
    gamma: f64,
    epsilon: f64,
    seed: u64,
    state_reward: Option<Vec<f64>>,
    epsilon_end: Option<f64>,
    epsilon_decay: Option<&str>,
    max_steps: Option<usize>,
) -> PyResult<PyQLearning> {
    let world = world.world.clone();
    let epsilon = epsilon_from(epsilon, epsilon_end, epsilon_decay)?;
    let params = QParams { episodes, alpha, gamma, epsilon, seed, max_steps };
    let inner = crate::interrupt::run(py, || {
        let reward = state_reward.as_deref().map_or(Reward::Schedule, Reward::PerState);
        eirl_rl::q_learning(&world, reward, &params, None)
    })?
    .map_err(rl_err)?;
    Ok(PyQLearning { inner })
}

/// How a policy fares from the start state: exact (`rollouts` is None) or Monte-Carlo.
#[pyclass(name = "Evaluation", module = "eirl", frozen)]
pub(crate) struct PyEvaluation {
    pub(crate) inner: Evaluation,
}

#[pymethods]
impl PyEvaluation {
    /// Probability of reaching a goal within the step limit.
    #[getter]
    fn success_rate(&self) -> f64 {
        self.inner.success_rate
    }
    /// Probability of falling into a hole.
    #[getter]
    fn hole_rate(&self) -> f64 {
        self.inner.hole_rate
    }
    /// Probability of still being on the ice at the step limit.
    #[getter]
    fn truncation_rate(&self) -> f64 {
        self.inner.truncation_rate
    }
    /// Expected number of steps.
    #[getter]
    fn mean_steps(&self) -> f64 {
        self.inner.mean_steps
    }
    /// Expected path risk (sum of 2 × risk level over the occupied cells).
    #[getter]
    fn mean_risk(&self) -> f64 {
        self.inner.mean_risk
    }
    /// None when exact; else the number of rollouts.
    #[getter]
    fn rollouts(&self) -> Option<usize> {
        self.inner.rollouts
    }
    /// Monte-Carlo standard error of success_rate (None when exact).
    #[getter]
    fn success_se(&self) -> Option<f64> {
        self.inner.success_se
    }
    /// Monte-Carlo standard error of hole_rate (None when exact).
    #[getter]
    fn hole_se(&self) -> Option<f64> {
        self.inner.hole_se
    }
    /// Monte-Carlo standard error of mean_steps (None when exact).
    #[getter]
    fn steps_se(&self) -> Option<f64> {
        self.inner.steps_se
    }
    /// Monte-Carlo standard error of mean_risk (None when exact).
    #[getter]
    fn risk_se(&self) -> Option<f64> {
        self.inner.risk_se
    }
    /// Exact only: probability mass left unresolved by the early stop (below 1e-15).
    #[getter]
    fn unresolved(&self) -> f64 {
        self.inner.unresolved
    }

    fn __repr__(&self) -> String {
        let e = &self.inner;
        format!(
            "Evaluation(success_rate={:.6}, hole_rate={:.6}, truncation_rate={:.6}, mean_steps={:.4}, mean_risk={:.4}, rollouts={})",
            e.success_rate,
            e.hole_rate,
            e.truncation_rate,
            e.mean_steps,
            e.mean_risk,
            e.rollouts.map_or("None".to_owned(), |n| n.to_string())
        )
    }
}

/// The `horizon` argument of `evaluate`: a step limit or the name `"limit"`.
#[derive(FromPyObject)]
enum HorizonArg {
    Steps(i64),
    Name(String),
}

/// Evaluates `policy` (one int action per state) on `world` from its start state: exactly by the
/// absorbing Markov chain when `rollouts` is None, else by `rollouts` seeded Monte-Carlo episodes
/// in parallel (identical for any thread count). `horizon`: `"limit"` (the world's step limit,
/// the default), an int (another step limit, exact only) or None (no limit, exact only: the
/// chain is solved, so a policy that wanders costs no more than one that does not; steps and
/// risk are infinite when mass stays on the ice forever).
#[pyfunction]
#[pyo3(signature = (world, policy, rollouts = None, seed = 0, horizon = Some(HorizonArg::Name("limit".to_owned()))))]
fn evaluate(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    policy: Vec<i64>,
    rollouts: Option<usize>,
    seed: u64,
    horizon: Option<HorizonArg>,
) -> PyResult<PyEvaluation> {
    let world = world.world.clone();
    let policy = policy_from(policy)?;
    let horizon = match horizon {
        None => Horizon::Infinite,
        Some(HorizonArg::Name(name)) if name == "limit" => Horizon::Limit,
        Some(HorizonArg::Name(name)) => {
            return Err(invalid(format!("invalid horizon {name:?}: use \"limit\", a step limit or None")));
        }
        Some(HorizonArg::Steps(n)) => match usize::try_from(n) {
            Ok(n) if n >= 1 => Horizon::Steps(n),
            _ => return Err(invalid(format!("invalid horizon {n}: a step limit must be at least 1"))),
        },
    };
    if rollouts.is_some() && horizon != Horizon::Limit {
        return Err(invalid(
            "a Monte-Carlo evaluation runs to the world's step limit: leave horizon=\"limit\"",
        ));
    }
    let inner = crate::interrupt::run(py, || match rollouts {
        None => eirl_rl::evaluate_exact_with(&world, &policy, horizon),
        Some(n) => eirl_rl::evaluate_monte_carlo(&world, &policy, n, seed),
    })?
    .map_err(rl_err)?;
    Ok(PyEvaluation { inner })
}

/// One seeded episode of `policy`: `(states, actions, outcome)` with outcome "goal", "hole" or
/// "truncated"; the same draws as `GridWorld.reset(seed)` then `step`.
#[pyfunction]
#[pyo3(signature = (world, policy, seed = 0))]
fn rollout(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    policy: Vec<i64>,
    seed: u64,
) -> PyResult<(Vec<usize>, Vec<u8>, &'static str)> {
    let world = world.world.clone();
    let policy = policy_from(policy)?;
    let t = crate::interrupt::run(py, || eirl_rl::rollout(&world, &policy, seed))?.map_err(rl_err)?;
    let outcome = match t.outcome {
        Outcome::Goal => "goal",
        Outcome::Hole => "hole",
        Outcome::Truncated => "truncated",
    };
    Ok((t.states, t.actions, outcome))
}

/// Registers this crate's classes and functions on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyQLearning>()?;
    m.add_class::<PyEvaluation>()?;
    m.add_class::<PyValueIteration>()?;
    m.add_function(wrap_pyfunction!(astar, m)?)?;
    m.add_function(wrap_pyfunction!(astar_policy, m)?)?;
    m.add_function(wrap_pyfunction!(count_shortest_paths, m)?)?;
    m.add_function(wrap_pyfunction!(enumerate_shortest_paths, m)?)?;
    m.add_function(wrap_pyfunction!(value_iteration, m)?)?;
    m.add_function(wrap_pyfunction!(q_learning, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(rollout, m)?)?;
    Ok(())
}
