//! Bindings of `eirl-gridworld`: `GridMap`, `GridWorld` and `path_risk`.

use crate::errors::{GridWorldError, MapError, gridworld_err};
use eirl_gridworld::{Dynamics, Env, Error, GridMap, GridWorld, RenderOptions, RewardSchedule, WorldParams};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::{Arc, Mutex};

/// The sparse model as numpy CSR arrays `(indptr, next_states, probs)`.
type CsrArrays<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>);

/// Largest dense transition matrix `transition_matrix()` builds (512 MiB).
const DENSE_LIMIT: u128 = 512 << 20;

/// A rectangular map of `S F H G` cells (`eirl.GridMap`).
#[pyclass(name = "GridMap", module = "eirl", frozen, eq)]
#[derive(Clone, PartialEq)]
pub(crate) struct PyGridMap {
    pub(crate) map: GridMap,
}

#[pymethods]
impl PyGridMap {
    /// A built-in map, "4x4" or "8x8" (Gymnasium's MAPS).
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Self> {
        GridMap::builtin(name).map(|map| Self { map }).map_err(gridworld_err)
    }

    /// A map from rows of `S F H G`.
    #[staticmethod]
    fn from_rows(rows: Vec<String>) -> PyResult<Self> {
        GridMap::from_rows(&rows).map(|map| Self { map }).map_err(gridworld_err)
    }

    /// A map from a specification: a built-in name, `random:SIZE:P:SEED`, rows joined by `/`,
    /// or the text of a map file (one row per line, `#` comments).
    #[staticmethod]
    fn parse(py: Python<'_>, spec: &str) -> PyResult<Self> {
        crate::interrupt::run(py, || spec.parse::<GridMap>())?.map(|map| Self { map }).map_err(gridworld_err)
    }

    /// The map a command line names: a file of `S F H G` rows when `spec` names an existing file
    /// (`#` comments allowed), else a built-in name or `random:SIZE:P:SEED`. A path-like `spec`
    /// (with `/` or `\\`, or ending in `.txt` / `.map`) that names no file raises `MapError`
    /// ("map file … does not exist"), as does a file that is not text.
    #[staticmethod]
    fn load(py: Python<'_>, spec: &str) -> PyResult<Self> {
        crate::interrupt::run(py, || GridMap::load(spec))?.map(|map| Self { map }).map_err(gridworld_err)
    }

    /// A seeded random size×size map, each cell frozen with probability p, solvable.
    #[staticmethod]
    #[pyo3(signature = (size, p = 0.8, seed = 0))]
    fn random(py: Python<'_>, size: usize, p: f64, seed: u64) -> PyResult<Self> {
        crate::interrupt::run(py, || GridMap::random(size, p, seed))?.map(|map| Self { map }).map_err(|e| {
            match e {
                // A random-map request is a map request: its bad parameters are map errors too.
                Error::InvalidParameter { .. } => MapError::new_err(e),
                e => gridworld_err(e),
            }
        })
    }

    /// Number of rows.
    #[getter]
    fn rows(&self) -> usize {
        self.map.rows()
    }

    /// Number of columns.
    #[getter]
    fn cols(&self) -> usize {
        self.map.cols()
    }

    /// Number of states (rows × cols).
    #[getter]
    fn n_states(&self) -> usize {
        self.map.n_states()
    }

    /// The start state.
    #[getter]
    fn start(&self) -> usize {
        self.map.start()
    }

    /// The goal states.
    #[getter]
    fn goals(&self) -> Vec<usize> {
        self.map.goals().to_vec()
    }

    /// The rows as strings.
    fn to_rows(&self) -> Vec<String> {
        self.map.to_rows()
    }

    /// The risk level of each cell (number of hole 4-neighbours), int64 array rows × cols.
    fn risk_levels<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let levels: Vec<i64> = self.map.risk_levels().into_iter().map(i64::from).collect();
        Array2::from_shape_vec((self.map.rows(), self.map.cols()), levels)
            .unwrap_or_else(|_| Array2::zeros((0, 0)))
            .into_pyarray(py)
    }

    /// The risk R of the cells a trajectory occupied (2 × risk level each, repeats counted),
    /// without asking that each step be a 4-move (a wind push can take the agent diagonally).
    fn occupancy_risk(&self, states: Vec<usize>) -> PyResult<f64> {
        self.map.occupancy_risk(&states).map_err(gridworld_err)
    }

    /// `(row, col)` of a state.
    fn coords(&self, state: usize) -> PyResult<(usize, usize)> {
        self.check_state(state)?;
        Ok(self.map.coords(state))
    }

    /// The tile character of a state.
    fn tile(&self, state: usize) -> PyResult<char> {
        self.check_state(state)?;
        Ok(self.map.tile(state).as_char())
    }

    /// The map as text; `path` (states) drawn as `*`, `agent` highlighted; ANSI colours if `color`.
    #[pyo3(signature = (path = None, agent = None, color = false))]
    fn render(&self, path: Option<Vec<usize>>, agent: Option<usize>, color: bool) -> String {
        let path = path.unwrap_or_default();
        self.map.render(&RenderOptions { agent, path: &path, color })
    }

    fn __str__(&self) -> String {
        self.map.to_string()
    }

    fn __repr__(&self) -> String {
        format!("GridMap.from_rows({:?})", self.map.to_rows())
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let ctor = py.get_type::<Self>().getattr("from_rows")?;
        let args = PyTuple::new(py, [slf.get().map.to_rows()])?;
        Ok((ctor, args))
    }
}

impl PyGridMap {
    fn check_state(&self, state: usize) -> PyResult<()> {
        if state >= self.map.n_states() {
            return Err(gridworld_err(Error::InvalidState {
                state: state as i64,
                n_states: self.map.n_states(),
            }));
        }
        Ok(())
    }
}

/// A grid world: map, slip and wind dynamics, reward schedule, step limit (`eirl.GridWorld`).
///
/// Frozen: the built-in episode (`reset`, `step`, `state`) is behind a lock taken only with the
/// interpreter released (ARCHITECTURE.md, "Lock discipline"), so threads may share a world, and a
/// long solve holding it never makes another thread's `step` fail as "already borrowed".
#[pyclass(name = "GridWorld", module = "eirl", frozen)]
pub(crate) struct PyGridWorld {
    pub(crate) world: Arc<GridWorld>,
    env: Mutex<Env<Arc<GridWorld>>>,
}

impl PyGridWorld {
    pub(crate) fn from_world(world: GridWorld) -> Self {
        let world = Arc::new(world);
        Self { env: Mutex::new(Env::new(world.clone())), world }
    }

    /// `f` on the episode, the lock taken with the interpreter released.
    fn with_env<R: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut Env<Arc<GridWorld>>) -> R + Send) -> R {
        // A panic in `f` is not expected (the env's calls return errors); should one happen, the
        // episode's state is a state index and a step count, valid whatever it was doing.
        py.detach(|| f(&mut self.env.lock().unwrap_or_else(std::sync::PoisonError::into_inner)))
    }
}

/// The info dict: `prob`, and after a step `deviated` and `pushed` (the push direction or None).
fn info_dict<'py>(
    py: Python<'py>,
    prob: f64,
    step: Option<(bool, Option<u8>)>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("prob", prob)?;
    if let Some((deviated, pushed)) = step {
        d.set_item("deviated", deviated)?;
        d.set_item("pushed", pushed)?;
    }
    Ok(d)
}

#[pymethods]
impl PyGridWorld {
    #[new]
    #[pyo3(signature = (map, is_slippery = false, success_rate = 1.0 / 3.0, wind = 0.0, reward = (1.0, 0.0, 0.0), max_steps = None))]
    fn new(
        map: PyRef<'_, PyGridMap>,
        is_slippery: bool,
        success_rate: f64,
        wind: f64,
        reward: (f64, f64, f64),
        max_steps: Option<usize>,
    ) -> PyResult<Self> {
        let params = WorldParams {
            dynamics: Dynamics { slippery: is_slippery, success_rate, wind },
            reward: RewardSchedule { goal: reward.0, hole: reward.1, frozen: reward.2 },
            max_steps,
        };
        GridWorld::new(map.map.clone(), params).map(Self::from_world).map_err(gridworld_err)
    }

    /// The map.
    #[getter]
    fn map(&self) -> PyGridMap {
        PyGridMap { map: self.world.map().clone() }
    }

    /// Number of states.
    #[getter]
    fn n_states(&self) -> usize {
        self.world.n_states()
    }

    /// Number of actions (4).
    #[getter]
    fn n_actions(&self) -> usize {
        4
    }

    /// Whether moves slip.
    #[getter]
    fn is_slippery(&self) -> bool {
        self.world.dynamics().slippery
    }

    /// Probability of the intended move when slippery.
    #[getter]
    fn success_rate(&self) -> f64 {
        self.world.dynamics().success_rate
    }

    /// Wind probability.
    #[getter]
    fn wind(&self) -> f64 {
        self.world.dynamics().wind
    }

    /// The reward schedule (goal, hole, frozen).
    #[getter]
    fn reward(&self) -> (f64, f64, f64) {
        let r = self.world.params().reward;
        (r.goal, r.hole, r.frozen)
    }

    /// The step limit in force.
    #[getter]
    fn max_steps(&self) -> usize {
        self.world.max_steps()
    }

    /// The current state of the built-in environment.
    #[getter]
    fn state(&self, py: Python<'_>) -> usize {
        self.with_env(py, |e| e.state())
    }

    /// Starts an episode; returns `(obs, info)` as Gymnasium does.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&self, py: Python<'py>, seed: Option<u64>) -> PyResult<(usize, Bound<'py, PyDict>)> {
        let s = self.with_env(py, |e| e.reset(seed));
        Ok((s, info_dict(py, 1.0, None)?))
    }

    /// Takes an action; returns `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: i64,
    ) -> PyResult<(usize, f64, bool, bool, Bound<'py, PyDict>)> {
        let a = usize::try_from(action).map_err(|_| gridworld_err(Error::InvalidAction(action)))?;
        let st = self.with_env(py, |e| e.step(a)).map_err(gridworld_err)?;
        Ok((
            st.obs,
            st.reward,
            st.terminated,
            st.truncated,
            info_dict(py, st.info.prob, Some((st.info.deviated, st.info.pushed.map(|e| e as u8))))?,
        ))
    }

    /// One move-then-push draw of `(state, action)` from a ChaCha8 stream seeded with `seed`,
    /// without touching the episode: `(next, moved, pushed)`, the cell reached, the cell the move
    /// (with slip) reached before the wind, and the wind's push direction (None when no push
    /// moved the agent). The same sampler as `step`.
    fn sample_step(&self, state: usize, action: i64, seed: u64) -> PyResult<(usize, usize, Option<u8>)> {
        let n_states = self.world.n_states();
        if state >= n_states {
            return Err(gridworld_err(Error::InvalidState { state: state as i64, n_states }));
        }
        let a = usize::try_from(action)
            .ok()
            .filter(|&a| a < 4)
            .ok_or_else(|| gridworld_err(Error::InvalidAction(action)))?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let t = self.world.sample_step(state, a, &mut rng);
        Ok((t.next, t.moved, t.push.map(|e| e as u8)))
    }

    /// The dense transition matrix, float64 of shape (S, 4, S); an error for maps too large.
    fn transition_matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let n = self.world.n_states();
        let dense = self.world.model().to_dense(DENSE_LIMIT).map_err(gridworld_err)?;
        Array3::from_shape_vec((n, 4, n), dense).map(|a| a.into_pyarray(py)).map_err(GridWorldError::new_err)
    }

    /// The sparse model as CSR arrays `(indptr, next_states, probs)`, rows indexed by `s*4 + a`.
    fn transition_model<'py>(&self, py: Python<'py>) -> CsrArrays<'py> {
        let m = self.world.model();
        let n = m.n_states();
        let mut indptr = Vec::with_capacity(n * 4 + 1);
        let mut next = Vec::with_capacity(m.nnz());
        let mut prob = Vec::with_capacity(m.nnz());
        indptr.push(0i64);
        for s in 0..n {
            for a in 0..4 {
                let (t, p) = m.row(s, a);
                next.extend(t.iter().map(|&x| i64::from(x)));
                prob.extend_from_slice(p);
                indptr.push(next.len() as i64);
            }
        }
        (indptr.into_pyarray(py), next.into_pyarray(py), prob.into_pyarray(py))
    }

    /// The reward for entering each state under the schedule, float64 of length S.
    fn state_rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.world.state_rewards().to_vec().into_pyarray(py)
    }

    /// The map as text with the agent highlighted.
    #[pyo3(signature = (color = false))]
    fn render(&self, py: Python<'_>, color: bool) -> String {
        let agent = self.with_env(py, |e| e.state());
        self.world.map().render(&RenderOptions { agent: Some(agent), path: &[], color })
    }

    /// A copy of this world with another wind probability.
    fn with_wind(&self, wind: f64) -> PyResult<Self> {
        let d = Dynamics { wind, ..*self.world.dynamics() };
        self.world.with_dynamics(d).map(Self::from_world).map_err(gridworld_err)
    }

    fn __repr__(&self) -> String {
        let d = self.world.dynamics();
        format!(
            "GridWorld({}x{} map, is_slippery={}, success_rate={:.4}, wind={}, reward={:?}, max_steps={})",
            self.world.map().rows(),
            self.world.map().cols(),
            if d.slippery { "True" } else { "False" },
            d.success_rate,
            d.wind,
            self.reward(),
            self.world.max_steps()
        )
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let me = slf.borrow();
        let d = *me.world.dynamics();
        let map = Bound::new(py, me.map())?;
        let args = (map, d.slippery, d.success_rate, d.wind, me.reward(), me.world.params().max_steps)
            .into_pyobject(py)?;
        Ok((py.get_type::<Self>().into_any(), args))
    }
}

/// The risk R of a path of states (sum of 2 × risk level over every occupied cell).
#[pyfunction]
fn path_risk(map: PyRef<'_, PyGridMap>, states: Vec<usize>) -> PyResult<f64> {
    map.map.path_risk(&states).map(|r| r.total).map_err(gridworld_err)
}

/// Registers this crate's classes and functions on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGridMap>()?;
    m.add_class::<PyGridWorld>()?;
    m.add_function(wrap_pyfunction!(path_risk, m)?)?;
    Ok(())
}
