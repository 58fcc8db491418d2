//! Bindings of `eirl-irl`: demonstrations (MCAP), simulated operators, features, feature
//! expectations and apprenticeship learning.
//!
//! Arrays: features and μ are float64 (features of shape `S × k`), policies int64 (one action
//! per state) or float64 `S × 4` action probabilities. Every long call runs with the GIL
//! released. Errors: bad demonstrations → `DemonstrationError`, bad files → `McapError`, a
//! solver status other than solved → `SolverError`, other bad input → `InvalidInputError`.

use std::sync::Arc;

use crate::errors::{invalid, irl_err};
use crate::gridworld::{PyGridMap, PyGridWorld};
use crate::rl::{PyQLearning, epsilon_from};
use eirl_irl::{
    ApprenticeshipParams, ApprenticeshipReport, CommandChannel, ConfusionChannel, DemoStep, Demonstrations,
    Features, InnerSolver, Method, OperatorModel, PerfectChannel, Policy, ProtocolParams, Trajectory,
    TrajectoryMeta, Voting,
};
use eirl_rl::{QParams, ViParams};
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn matrix<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    data: Vec<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Array2::from_shape_vec((rows, cols), data).map(|a| a.into_pyarray(py)).map_err(invalid)
}

/// Features from an optional `S × k` array (default: the six of docs/method.md §9).
pub(crate) fn features_from(
    world: &eirl_gridworld::GridWorld,
    features: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
) -> PyResult<Features> {
    match features {
        None => Ok(Features::default_for(world.map())),
        Some(a) => {
            let view = a.as_array();
            let (n, k) = view.dim();
            let data: Vec<f64> = view.iter().copied().collect();
            let f = Features::from_matrix(n, k, data).map_err(irl_err)?;
            f.check_map(world.map()).map_err(irl_err)?;
            Ok(f)
        }
    }
}

fn meta_dict<'py>(py: Python<'py>, t: &Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("operator", &t.meta.operator)?;
    d.set_item("trial", t.meta.trial)?;
    d.set_item("wind", t.meta.wind)?;
    d.set_item("seed", t.meta.seed)?;
    d.set_item("n_steps", t.steps.len())?;
    d.set_item("wind_pushed", t.wind_pushed())?;
    Ok(d)
}

/// `d[key]` extracted as `T` (`None` when absent or None); a mistyped value is an error naming
/// `what` and the key.
fn opt<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<Option<T>> {
    match d.get_item(key)? {
        Some(v) if !v.is_none() => match v.extract::<T>() {
            Ok(x) => Ok(Some(x)),
            Err(e) => {
                let e: PyErr = e.into();
                Err(invalid(format!("{what}: `{key}` = {v} does not fit ({e})")))
            }
        },
        _ => Ok(None),
    }
}

/// As [`opt`], a missing key an error too.
fn req<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<T> {
    opt(d, key, what)?.ok_or_else(|| invalid(format!("{what} lacks `{key}`")))
}

/// A trajectory from its metadata dict and step dicts (the keys of `metadata` and `steps`).
fn trajectory_from(i: usize, meta: &Bound<'_, PyDict>, steps: &[Bound<'_, PyDict>]) -> PyResult<Trajectory> {
    let what = format!("trajectory {i}");
    let meta = TrajectoryMeta {
        operator: req(meta, "operator", &what)?,
        trial: req(meta, "trial", &what)?,
        wind: req(meta, "wind", &what)?,
        seed: opt(meta, "seed", &what)?,
    };
    let steps = steps
        .iter()
        .enumerate()
        .map(|(t, d)| {
            let what = format!("trajectory {i} step {t}");
            Ok(DemoStep {
                s: req(d, "s", &what)?,
                a: req(d, "a", &what)?,
                s_next: req(d, "s_next", &what)?,
                intended: opt(d, "intended", &what)?,
                window: opt(d, "window", &what)?,
                decoded: opt(d, "decoded", &what)?,
                votes: opt(d, "votes", &what)?,
                wind_pushed: req(d, "wind_pushed", &what)?,
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    Ok(Trajectory { meta, steps })
}

/// A set of expert trajectories (`eirl.Demonstrations`), stored as MCAP.
#[pyclass(name = "Demonstrations", module = "eirl", frozen)]
#[derive(Clone)]
pub(crate) struct PyDemonstrations {
    pub(crate) inner: Demonstrations,
}

impl PyDemonstrations {
    fn get(&self, i: isize) -> PyResult<&Trajectory> {
        let n = self.inner.len() as isize;
        let j = if i < 0 { i + n } else { i };
        if j < 0 || j >= n {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "trajectory index {i} out of range for {n} trajectories"
            )));
        }
        Ok(&self.inner.trajectories[j as usize])
    }
}

#[pymethods]
impl PyDemonstrations {
    /// One trajectory per action string (letters L D R U) from the start of `world`.
    #[staticmethod]
    fn from_actions(world: PyRef<'_, PyGridWorld>, actions: Vec<String>) -> PyResult<Self> {
        Demonstrations::from_actions(&world.world, &actions).map(|inner| Self { inner }).map_err(irl_err)
    }

    /// A set from recorded trials: `(metadata, steps)` pairs, metadata with `operator`, `trial`,
    /// `wind` and optional `seed`, each step with `s`, `a`, `s_next`, `wind_pushed` and optional
    /// `intended`, `window`, `decoded`, `votes` (the keys `metadata` and `steps` return). Checked
    /// against `world` (raises `DemonstrationError` naming the trajectory and step, or
    /// `InvalidInputError` for a missing or mistyped key).
    #[staticmethod]
    fn from_steps(
        world: PyRef<'_, PyGridWorld>,
        trials: Vec<(Bound<'_, PyDict>, Vec<Bound<'_, PyDict>>)>,
    ) -> PyResult<Self> {
        let trajectories = trials
            .iter()
            .enumerate()
            .map(|(i, (meta, steps))| trajectory_from(i, meta, steps))
            .collect::<PyResult<Vec<_>>>()?;
        Demonstrations::from_steps(&world.world, trajectories).map(|inner| Self { inner }).map_err(irl_err)
    }

    /// Reads an MCAP file written by `save` (raises `McapError` for a missing, truncated or
    /// corrupt file).
    #[staticmethod]
    fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        py.detach(|| eirl_irl::read_mcap(&path)).map(|inner| Self { inner }).map_err(irl_err)
    }

    /// Writes the set as MCAP (zstd, JSON-schema'd `/eirl/episode` and `/eirl/step`), atomically.
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        let inner = &self.inner;
        py.detach(|| eirl_irl::write_mcap(inner, &path)).map_err(irl_err)
    }

    /// Checks every trajectory against `world` (raises `DemonstrationError` naming the
    /// trajectory and the step).
    fn validate(&self, world: PyRef<'_, PyGridWorld>) -> PyResult<()> {
        self.inner.validate(&world.world).map_err(irl_err)
    }

    /// The trajectories that reached the goal with no wind push in a shortest number of steps.
    fn qualified(&self, world: PyRef<'_, PyGridWorld>) -> PyResult<Self> {
        self.inner.qualified(&world.world).map(|inner| Self { inner }).map_err(irl_err)
    }

    /// The states visited by trajectory `i` (one more than its steps).
    fn states(&self, i: isize) -> PyResult<Vec<usize>> {
        Ok(self.get(i)?.states())
    }

    /// The executed actions of trajectory `i`.
    fn actions(&self, i: isize) -> PyResult<Vec<i64>> {
        Ok(self.get(i)?.actions().into_iter().map(i64::from).collect())
    }

    /// The actions of trajectory `i` as a string of L D R U.
    fn action_string(&self, i: isize) -> PyResult<String> {
        Ok(self.get(i)?.action_string())
    }

    /// Operator, trial, wind, seed, n_steps and wind_pushed of trajectory `i`.
    fn metadata<'py>(&self, py: Python<'py>, i: isize) -> PyResult<Bound<'py, PyDict>> {
        meta_dict(py, self.get(i)?)
    }

    /// The steps of trajectory `i` as dicts (s, a, s_next, intended, window, decoded, wind_pushed).
    fn steps<'py>(&self, py: Python<'py>, i: isize) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.get(i)?
            .steps
            .iter()
            .map(|st| {
                let d = PyDict::new(py);
                d.set_item("s", st.s)?;
                d.set_item("a", st.a)?;
                d.set_item("s_next", st.s_next)?;
                d.set_item("intended", st.intended)?;
                d.set_item("window", st.window)?;
                d.set_item("decoded", st.decoded)?;
                d.set_item("votes", st.votes)?;
                d.set_item("wind_pushed", st.wind_pushed)?;
                Ok(d)
            })
            .collect()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Trajectory `i` as a dict: its metadata plus `states` and `actions`.
    fn __getitem__<'py>(&self, py: Python<'py>, i: isize) -> PyResult<Bound<'py, PyDict>> {
        let t = self.get(i)?;
        let d = meta_dict(py, t)?;
        d.set_item("states", t.states())?;
        d.set_item("actions", t.actions().into_iter().map(i64::from).collect::<Vec<i64>>())?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let steps: usize = self.inner.trajectories.iter().map(|t| t.steps.len()).sum();
        format!("Demonstrations(trajectories={}, steps={steps})", self.inner.len())
    }

    /// Pickling: the class's `_from_bytes` with the MCAP bytes.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Vec<u8>,))> {
        let bytes = eirl_irl::to_mcap_bytes(&slf.get().inner).map_err(irl_err)?;
        let ctor = slf.get_type().getattr("_from_bytes")?;
        Ok((ctor, (bytes,)))
    }

    /// Parses MCAP bytes (used by pickle).
    #[staticmethod]
    fn _from_bytes(bytes: Vec<u8>) -> PyResult<Self> {
        eirl_irl::from_mcap_bytes(&bytes, "<bytes>").map(|inner| Self { inner }).map_err(irl_err)
    }
}

/// Simulated operators (Boltzmann-rational on a risk-averse reward, planned without wind) running
/// the paper's protocol: per operator, `windy_trials` trials with wind `wind`, the rest with wind
/// on with probability 0.5. `channel` is `"perfect"` or a row-stochastic confusion matrix
/// (C × C; `class_map` gives each class's action, default the identity for C = 4), or an
/// `eirl.DecoderChannel` (real EEG windows through the real decoder). `votes` decides each
/// command by plurality over that many windows (`eirl_irl::Voting`; default 1, or a
/// `DecoderChannel`'s own `votes`).
#[pyfunction]
#[pyo3(signature = (
    world, operators = 5, trials = 10, channel = None, seed = 0, temperature = 0.05, risk_penalty = 0.5,
    wind = 0.1, windy_trials = 6, class_map = None, votes = None
))]
#[expect(clippy::too_many_arguments, reason = "the Python signature of the issue's public API")]
fn simulate_operators(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    operators: usize,
    trials: usize,
    channel: Option<Bound<'_, PyAny>>,
    seed: u64,
    temperature: f64,
    risk_penalty: f64,
    wind: f64,
    windy_trials: usize,
    class_map: Option<Vec<u8>>,
    votes: Option<usize>,
) -> PyResult<PyDemonstrations> {
    if votes == Some(0) {
        return Err(invalid("votes 0 must be a positive count"));
    }
    let world = world.world.clone();
    let model = OperatorModel::risk_averse(risk_penalty, temperature);
    let params = ProtocolParams { operators, trials, windy_trials, wind, seed, ..Default::default() };
    // A DecoderChannel votes itself (it breaks ties by logits); the others are wrapped below.
    let mut outer_votes = votes.unwrap_or(1);
    let confusion = match channel {
        None => None,
        Some(c) => {
            if let Some(decoder) = crate::channel::decoder_channel(&c, votes) {
                outer_votes = 1;
                Some(Box::new(decoder.map_err(irl_err)?) as Box<dyn CommandChannel + Send>)
            } else if let Ok(name) = c.extract::<String>() {
                match name.as_str() {
                    "perfect" => None,
                    other => {
                        return Err(invalid(format!(
                            "unknown channel {other:?}: use \"perfect\" or a confusion matrix (numpy array)"
                        )));
                    }
                }
            } else {
                let m: PyArrayLike2<'_, f64, AllowTypeChange> = c.extract().map_err(|_| {
                    invalid("channel must be \"perfect\" or a 2-D confusion matrix of floats")
                })?;
                let view = m.as_array();
                let (r, cols) = view.dim();
                if r != cols {
                    return Err(invalid(format!("the confusion matrix is {r}x{cols}: it must be square")));
                }
                let data: Vec<f64> = view.iter().copied().collect();
                Some(Box::new(ConfusionChannel::new(data, r, class_map).map_err(irl_err)?)
                    as Box<dyn CommandChannel + Send>)
            }
        }
    };
    let mut ch =
        Voting::new(confusion.unwrap_or_else(|| Box::new(PerfectChannel)), outer_votes).map_err(irl_err)?;
    let inner = crate::interrupt::run(py, || eirl_irl::simulate_operators(&world, &model, &mut ch, &params))?
        .map_err(irl_err)?;
    Ok(PyDemonstrations { inner })
}

/// The default six state features of docs/method.md §9 (float64, S × 6): level 0, level 1, level ≥ 2,
/// hole, goal, normalised Manhattan distance to the nearest goal.
#[pyfunction]
fn default_features<'py>(py: Python<'py>, map: PyRef<'_, PyGridMap>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let f = Features::default_for(&map.map);
    matrix(py, f.n_states(), f.k(), f.as_slice().to_vec())
}

/// One-hot state features (float64, S × S).
/// R(s) = wᵀφ(s) on `map` for the default features (one float per state); `w` must hold one
/// finite weight per feature (raises `InvalidInputError` otherwise).
#[pyfunction]
fn state_reward<'py>(
    py: Python<'py>,
    map: PyRef<'_, PyGridMap>,
    w: Vec<f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(Features::default_for(&map.map).state_reward(&w).map_err(irl_err)?.into_pyarray(py))
}

/// The experts' policy (int64, one action per state): their most frequent action at every state
/// they visited (the action the λ guide follows), the A* policy elsewhere.
#[pyfunction]
fn expert_policy<'py>(
    py: Python<'py>,
    world: PyRef<'_, PyGridWorld>,
    demos: PyRef<'_, PyDemonstrations>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let policy = eirl_irl::expert_policy(&world.world, &demos.inner).map_err(irl_err)?;
    Ok(policy.into_iter().map(i64::from).collect::<Vec<_>>().into_pyarray(py))
}

#[pyfunction]
fn one_hot_features<'py>(py: Python<'py>, map: PyRef<'_, PyGridMap>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let f = Features::one_hot(&map.map).map_err(irl_err)?;
    matrix(py, f.n_states(), f.k(), f.as_slice().to_vec())
}

/// μ = E[Σ_t γ^t φ(s_t)] (float64, k): of a policy exactly from the model (int64 actions per
/// state, or float64 S × 4 probabilities), or the empirical μ_E of `Demonstrations`.
#[pyfunction]
#[pyo3(signature = (world, policy_or_demos, gamma = 0.9, features = None))]
fn feature_expectations<'py>(
    py: Python<'py>,
    world: PyRef<'_, PyGridWorld>,
    policy_or_demos: Bound<'py, PyAny>,
    gamma: f64,
    features: Option<PyArrayLike2<'py, f64, AllowTypeChange>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let world = world.world.clone();
    let phi = features_from(&world, features)?;
    let mu = if let Ok(d) = policy_or_demos.cast::<PyDemonstrations>() {
        let demos = d.get().inner.clone();
        py.detach(|| eirl_irl::empirical_expectations(&phi, &demos.trajectories, gamma))
    } else if let Ok(p) = policy_or_demos.extract::<Vec<i64>>() {
        let policy = crate::rl::policy_from(p)?;
        py.detach(|| eirl_irl::feature_expectations(&world, &phi, Policy::Deterministic(&policy), gamma))
    } else if let Ok(a) = policy_or_demos.extract::<PyArrayLike2<'py, f64, AllowTypeChange>>() {
        let view = a.as_array();
        if view.dim().1 != 4 {
            return Err(invalid(format!("a stochastic policy must have shape (S, 4), got {:?}", view.dim())));
        }
        let probs: Vec<f64> = view.iter().copied().collect();
        py.detach(|| eirl_irl::feature_expectations(&world, &phi, Policy::Stochastic(&probs), gamma))
    } else {
        return Err(invalid(
            "policy_or_demos must be Demonstrations, int actions per state, or an (S, 4) probability array",
        ));
    }
    .map_err(irl_err)?;
    Ok(mu.into_pyarray(py))
}

/// The result of `apprenticeship`.
#[pyclass(name = "ApprenticeshipResult", module = "eirl", frozen)]
pub(crate) struct PyApprenticeship {
    report: ApprenticeshipReport,
    features: Features,
}

#[pymethods]
impl PyApprenticeship {
    /// The weights (float64, k) whose optimal policy is the final one.
    #[getter]
    fn w<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.report.w().to_vec().into_pyarray(py)
    }

    /// The margins t_1, t_2, … (max-margin: the SOCP optimum; projection: ‖μ_E − μ̄‖).
    #[getter]
    fn margins(&self) -> Vec<f64> {
        self.report.margins.clone()
    }

    /// `"converged"`, `"max_iterations"` or `"stalled"`.
    #[getter]
    fn status(&self) -> &'static str {
        self.report.status.as_str()
    }

    /// Iterations made.
    #[getter]
    fn iterations(&self) -> usize {
        self.report.iterations
    }

    /// μ_0, μ_1, … of the learned policies (float64, m × k).
    #[getter]
    fn mus<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let k = self.features.k();
        matrix(py, self.report.mus.len(), k, self.report.mus.concat())
    }

    /// The weights w_1, w_2, … of each iteration (float64, iterations × k).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, self.report.weights.len(), self.features.k(), self.report.weights.concat())
    }

    /// μ_E (float64, k).
    #[getter]
    fn mu_expert<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.report.mu_expert.clone().into_pyarray(py)
    }

    /// ‖μ_E − μ‖ of the final policy.
    #[getter]
    fn distance(&self) -> f64 {
        self.report.best_distance
    }

    /// The mixture weights λ over the learned policies nearest μ_E (simplex QP).
    #[getter]
    fn mixture(&self) -> Vec<f64> {
        self.report.mixture.lambda.clone()
    }

    /// ‖μ_E − Σ λ_j μ_j‖ of the mixture.
    #[getter]
    fn mixture_distance(&self) -> f64 {
        self.report.mixture.distance
    }

    /// Clarabel's solve time of each SOCP, in seconds.
    #[getter]
    fn solver_times(&self) -> Vec<f64> {
        self.report.solver_times.clone()
    }

    /// Wall time of each inner RL solve, in seconds.
    #[getter]
    fn inner_times(&self) -> Vec<f64> {
        self.report.inner_times.clone()
    }

    /// Wall time of each exact μ of a learned policy in seconds.
    #[getter]
    fn mu_times(&self) -> Vec<f64> {
        self.report.mu_times.clone()
    }

    /// Wall time of the run, in seconds.
    #[getter]
    fn total_time(&self) -> f64 {
        self.report.total_time
    }

    /// The final policy (int64, one action per state): the learned policy nearest μ_E.
    fn policy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        self.report.policy().iter().map(|&a| i64::from(a)).collect::<Vec<i64>>().into_pyarray(py)
    }

    /// The learned state reward R(s) = wᵀφ(s) (float64, S), for `q_learning(state_reward=…)`.
    fn state_reward<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(self.features.state_reward(self.report.w()).map_err(irl_err)?.into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "ApprenticeshipResult(status={:?}, iterations={}, margin={:.3e}, distance={:.3e})",
            self.report.status.as_str(),
            self.report.iterations,
            self.report.margins.last().copied().unwrap_or(f64::NAN),
            self.report.best_distance
        )
    }
}

/// Apprenticeship learning (Abbeel & Ng 2004) from `demos`: `method="max-margin"` (the Clarabel
/// SOCP) or `"projection"`; `inner="value_iteration"` or `"q_learning"` (`q_episodes` episodes,
/// seeded); stop at t ≤ `epsilon` or after `max_iter` iterations. `features`: S × k float64
/// (default the six of `default_features`). Raises `SolverError` on a non-solved status.
#[pyfunction]
#[pyo3(signature = (
    world, demos, method = "max-margin", gamma = 0.9, epsilon = 1e-3, max_iter = 50, features = None,
    inner = "value_iteration", q_episodes = 60_000, seed = 0
))]
#[expect(clippy::too_many_arguments, reason = "the Python signature of the issue's public API")]
fn apprenticeship(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    demos: PyRef<'_, PyDemonstrations>,
    method: &str,
    gamma: f64,
    epsilon: f64,
    max_iter: usize,
    features: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    inner: &str,
    q_episodes: usize,
    seed: u64,
) -> PyResult<PyApprenticeship> {
    let world = world.world.clone();
    let phi = features_from(&world, features)?;
    let method: Method = method.parse().map_err(irl_err)?;
    let inner = match inner {
        "value_iteration" | "vi" => InnerSolver::ValueIteration(ViParams::default()),
        "q_learning" | "q" => InnerSolver::q_learning(q_episodes, seed),
        other => {
            return Err(invalid(format!(
                "unknown inner solver {other:?}: use \"value_iteration\" or \"q_learning\""
            )));
        }
    };
    let params = ApprenticeshipParams { method, gamma, epsilon, max_iter, inner, seed };
    let demos = demos.inner.clone();
    let report = crate::interrupt::run(py, || {
        demos.validate(&world)?;
        let mu_e = eirl_irl::empirical_expectations(&phi, &demos.trajectories, gamma)?;
        eirl_irl::apprenticeship(&world, &phi, &mu_e, &params)
    })?
    .map_err(irl_err)?;
    Ok(PyApprenticeship { report, features: phi })
}

/// The expert set of `demos` on `world` (`eirl_irl::expert_set`): the qualified trajectories,
/// or when fewer than `min_qualified` qualify the shortest observed among those that reached the
/// goal unpushed, then among those that reached it; with the rule's name, how many met the strict
/// rule, the world to learn on (with the trials' wind for the last rule), and how many reached the
/// goal and how many reached it unpushed.
#[pyfunction]
#[pyo3(signature = (world, demos, min_qualified = 3))]
fn expert_set(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    demos: PyRef<'_, PyDemonstrations>,
    min_qualified: usize,
) -> PyResult<(PyDemonstrations, String, usize, PyGridWorld, usize, usize)> {
    let world = world.world.clone();
    let inner = demos.inner.clone();
    let set = py.detach(|| eirl_irl::expert_set(&world, &inner, min_qualified)).map_err(irl_err)?;
    let rule =
        serde_json::to_value(set.rule).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default();
    let (at_goal, calm) = (set.at_goal, set.calm);
    Ok((
        PyDemonstrations { inner: set.demos },
        rule,
        set.strict,
        PyGridWorld::from_world(set.world),
        at_goal,
        calm,
    ))
}

/// Seeded rollouts of a deterministic policy as a demonstration set (for MCAP export): rollout
/// `i` is `eirl.rollout(world, policy, seeds[i])`, named `operator`, with trial `i`, the
/// world's wind and its seed. On a non-slippery world a step whose next state differs from the
/// executed move's cell is marked `wind_pushed`.
#[pyfunction]
#[pyo3(signature = (world, policy, seeds, operator = "policy"))]
fn rollout_demonstrations(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    policy: Vec<i64>,
    seeds: Vec<u64>,
    operator: &str,
) -> PyResult<PyDemonstrations> {
    let world = Arc::clone(&world.world);
    let policy = crate::rl::policy_from(policy)?;
    let operator = operator.to_owned();
    // The rollouts' pushes are recorded exactly (eirl_rl::Trajectory::pushed), not guessed.
    let inner =
        crate::interrupt::run(py, || Demonstrations::from_rollouts(&world, &policy, &seeds, &operator))?
            .map_err(irl_err)?;
    Ok(PyDemonstrations { inner })
}

/// The trajectories `indices` (in that order; negative indices count from the end) of `demos`,
/// as a new set: for qualification rules other than `Demonstrations.qualified`.
#[pyfunction]
fn select_demonstrations(
    demos: PyRef<'_, PyDemonstrations>,
    indices: Vec<isize>,
) -> PyResult<PyDemonstrations> {
    let all = &demos.inner.trajectories;
    let n = all.len() as isize;
    let mut picked = Vec::with_capacity(indices.len());
    for i in indices {
        let j = if i < 0 { i + n } else { i };
        if j < 0 || j >= n {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "trajectory index {i} out of range for {n} trajectories"
            )));
        }
        picked.push(all[j as usize].clone());
    }
    Ok(PyDemonstrations { inner: Demonstrations::new(picked) })
}

/// The EIRL planner (`eirl_irl::eirl_plan`, docs/method.md §10): Q-learning guided by `demos` with
/// expert dependency `lam` (with probability `lam` the experts' most frequent action where they
/// visited, else ε-greedy). The reward is `w`ᵀφ (`features` S × k, default the six of
/// `default_features`) when `w` is given, else `state_reward` (one float per state), else the
/// world's schedule. The other arguments are `q_learning`'s.
#[pyfunction]
#[pyo3(signature = (
    world, demos, lam = 0.5, w = None, features = None, state_reward = None, episodes = 60_000,
    alpha = 0.1, gamma = 0.9, epsilon = 0.1, seed = 0, epsilon_end = None, epsilon_decay = None,
    max_steps = None
))]
#[expect(clippy::too_many_arguments, reason = "the Python signature of q_learning plus the planner's")]
fn eirl_plan(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    demos: PyRef<'_, PyDemonstrations>,
    lam: f64,
    w: Option<Vec<f64>>,
    features: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    state_reward: Option<Vec<f64>>,
    episodes: usize,
    alpha: f64,
    gamma: f64,
    epsilon: f64,
    seed: u64,
    epsilon_end: Option<f64>,
    epsilon_decay: Option<&str>,
    max_steps: Option<usize>,
) -> PyResult<PyQLearning> {
    let world = world.world.clone();
    let epsilon = epsilon_from(epsilon, epsilon_end, epsilon_decay)?;
    let params = QParams { episodes, alpha, gamma, epsilon, seed, max_steps };
    if w.is_some() && state_reward.is_some() {
        return Err(invalid("give the reward as w (with features) or as state_reward, not both"));
    }
    let phi = match (&w, features) {
        (Some(_), f) => Some(features_from(&world, f)?),
        (None, Some(_)) => return Err(invalid("features are only used with w")),
        (None, None) => None,
    };
    let demos = demos.inner.clone();
    let inner = crate::interrupt::run(py, || match (&w, &phi) {
        (Some(w), Some(phi)) => eirl_irl::eirl_plan(&world, w, phi, &demos, lam, &params),
        _ => {
            let reward = state_reward.as_deref().map_or(eirl_rl::Reward::Schedule, eirl_rl::Reward::PerState);
            eirl_irl::guided_q_learning(&world, reward, &demos, lam, &params)
        }
    })?
    .map_err(irl_err)?;
    Ok(PyQLearning { inner })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(eirl_plan, m)?)?;
    m.add_function(wrap_pyfunction!(rollout_demonstrations, m)?)?;
    m.add_function(wrap_pyfunction!(select_demonstrations, m)?)?;
    m.add_function(wrap_pyfunction!(expert_set, m)?)?;
    m.add_class::<PyDemonstrations>()?;
    m.add_class::<PyApprenticeship>()?;
    m.add_function(wrap_pyfunction!(simulate_operators, m)?)?;
    m.add_function(wrap_pyfunction!(default_features, m)?)?;
    m.add_function(wrap_pyfunction!(one_hot_features, m)?)?;
    m.add_function(wrap_pyfunction!(state_reward, m)?)?;
    m.add_function(wrap_pyfunction!(expert_policy, m)?)?;
    m.add_function(wrap_pyfunction!(feature_expectations, m)?)?;
    m.add_function(wrap_pyfunction!(apprenticeship, m)?)?;
    Ok(())
}
