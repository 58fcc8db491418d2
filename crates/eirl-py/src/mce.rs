//! Bindings of maximum-causal-entropy IRL and the reward-comparison metrics: eirl-rl's
//! `soft_value_iteration` and `state_occupancy`, eirl-irl's `mce_irl`, `evd` and `epic`.
//!
//! Arrays: rewards, values, occupancies and weights are float64; Q and policies float64 of shape
//! `(S, 4)`, or `(H, S, 4)` with a horizon (`V` then `(H, S)`). Every long call runs with the
//! GIL released (`mce_irl` interruptibly: Ctrl-C raises `KeyboardInterrupt`); `state_occupancy`
//! of a contiguous policy of up to 2²⁰ probabilities reads it in place with the GIL held (a few
//! milliseconds at most, and no copy into fresh memory). Errors: bad input
//! → `InvalidInputError` (or its subclasses), a divergent run → `SolverError`, a soft backup that
//! does not converge → `PlanningError`.

use crate::errors::{invalid, irl_err, rl_err};
use crate::gridworld::PyGridWorld;
use crate::irl::{PyDemonstrations, features_from};
use crate::rl::policy_from;
use eirl_irl::{Features, MceParams, MceReport, Policy};
use eirl_rl::{SoftValueIteration, SoftViParams};
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArrayDyn, PyArrayLike1, PyArrayLike2, PyArrayLikeDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn vector(a: &PyArrayLike1<'_, f64, AllowTypeChange>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

/// `(S,)`/`(S, 4)` arrays, or `(H, S)`/`(H, S, 4)` with a horizon.
fn shaped<'py>(py: Python<'py>, data: Vec<f64>, shape: &[usize]) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    ArrayD::from_shape_vec(IxDyn(shape), data).map(|a| a.into_pyarray(py)).map_err(invalid)
}

/// The `(V, Q, pi)` shapes: `(S,)`/`(S, 4)`, or `(H, S)`/`(H, S, 4)` with a horizon.
fn soft_shapes(soft: &SoftValueIteration) -> (Vec<usize>, Vec<usize>) {
    let n = soft.n_states;
    match soft.horizon {
        Some(h) => (vec![h, n], vec![h, n, 4]),
        None => (vec![n], vec![n, 4]),
    }
}

/// `(V, Q, pi)`, the solution's arrays moved into numpy (no copy).
fn soft_arrays(py: Python<'_>, soft: SoftValueIteration) -> PyResult<SoftArrays<'_>> {
    let (v_shape, q_shape) = soft_shapes(&soft);
    Ok((
        shaped(py, soft.values, &v_shape)?,
        shaped(py, soft.q, &q_shape)?,
        shaped(py, soft.policy, &q_shape)?,
    ))
}

/// `(V, Q, pi)` as numpy arrays.
type SoftArrays<'py> =
    (Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>);

/// Soft value iteration at temperature 1 for the entry reward `state_reward` (one float per
/// state): `(V, Q, pi)`, V of shape (S,) and Q, pi (S, 4) discounted (γ < 1, to `tol` on V), or
/// (H, S) and (H, S, 4) over a finite `horizon` H (`V_H = 0`, row t for time t).
#[pyfunction]
#[pyo3(signature = (world, state_reward, gamma = 0.9, horizon = None, tol = 1e-10, max_iter = 100_000))]
fn soft_value_iteration<'py>(
    py: Python<'py>,
    world: PyRef<'_, PyGridWorld>,
    state_reward: PyArrayLike1<'py, f64, AllowTypeChange>,
    gamma: f64,
    horizon: Option<usize>,
    tol: f64,
    max_iter: usize,
) -> PyResult<SoftArrays<'py>> {
    let world = world.world.clone();
    let r = vector(&state_reward);
    let params = SoftViParams { gamma, horizon, tol, max_iter };
    let soft =
        crate::interrupt::run(py, || eirl_rl::soft_value_iteration(&world, &r, &params))?.map_err(rl_err)?;
    soft_arrays(py, soft)
}

/// The state occupancy `D(s) = Σ_t γ^t P(s_t = s)` (float64, S) of the stochastic policy `pi`
/// from the start state, a terminal state counted once at entry: discounted with `pi` of shape
/// (S, 4), or over t = 0 … H with a `horizon` and `pi` of shape (S, 4) or (H, S, 4). A float32
/// `pi` is accepted within float32 rounding (its rows renormalised).
#[pyfunction]
#[pyo3(signature = (world, pi, gamma = 0.9, horizon = None))]
fn state_occupancy<'py>(
    py: Python<'py>,
    world: PyRef<'_, PyGridWorld>,
    pi: &Bound<'py, PyAny>,
    gamma: f64,
    horizon: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    // A float32 (or float16) policy's rows sum to 1 only within its own rounding, above the
    // core's 1e-9: such rows within F32_ROUNDING of 1 are renormalised in float64 (issue 22).
    const F32_ROUNDING: f64 = 1e-6;
    let narrow = pi.getattr("dtype").is_ok_and(|d| {
        d.getattr("kind").and_then(|k| k.extract::<String>()).is_ok_and(|k| k == "f")
            && d.getattr("itemsize").and_then(|k| k.extract::<usize>()).is_ok_and(|n| n < 8)
    });
    let pi: PyArrayLikeDyn<'py, f64, AllowTypeChange> = pi.extract()?;
    let view = pi.as_array();
    let shape = view.shape().to_vec();
    if shape.last() != Some(&4) || !(2..=3).contains(&shape.len()) {
        return Err(invalid(format!("pi must have shape (S, 4) or (H, S, 4), got {shape:?}")));
    }
    let world = world.world.clone();
    // A contiguous policy of up to IN_PLACE entries, summed over up to IN_PLACE_WORK
    // state-steps, is read where it lies, with the GIL held (so no Python thread can change it
    // meanwhile; a few milliseconds at most): copying it into fresh memory would cost more than
    // the computation. A larger or strided one, or a longer sum, is copied and run interruptibly
    // (Ctrl-C stops it), the GIL released.
    const IN_PLACE: usize = 1 << 20;
    const IN_PLACE_WORK: usize = 1 << 22;
    // The steps of the sum: the horizon, or about those a discounted series needs to leave 1e-12
    // of the mass (γ^t · γ/(1−γ) < 1e-12; a bad γ gives 0 here and the core's error).
    let steps = horizon.unwrap_or_else(|| {
        if gamma > 0.0 { ((1e-12 * (1.0 - gamma) / gamma).ln() / gamma.ln()).ceil() as usize } else { 1 }
    });
    let short = steps.saturating_mul(world.n_states()) <= IN_PLACE_WORK;
    let d = match view.as_slice() {
        Some(probs) if probs.len() <= IN_PLACE && short && !narrow => {
            eirl_rl::state_occupancy(&world, probs, gamma, horizon)
        }
        _ => {
            let mut probs: Vec<f64> = view.iter().copied().collect();
            if narrow {
                for row in probs.chunks_exact_mut(4) {
                    let sum: f64 = row.iter().sum();
                    if row.iter().all(|&x| x >= 0.0) && (sum - 1.0).abs() <= F32_ROUNDING {
                        row.iter_mut().for_each(|x| *x /= sum);
                    }
                }
            }
            crate::interrupt::run(py, || eirl_rl::state_occupancy(&world, &probs, gamma, horizon))?
        }
    }
    .map_err(rl_err)?;
    Ok(d.into_pyarray(py))
}

/// The result of `mce_irl`.
#[pyclass(name = "MceResult", module = "eirl", frozen)]
pub(crate) struct PyMce {
    report: MceReport,
    features: Features,
}

#[pymethods]
impl PyMce {
    /// The learned weights w (float64, k).
    #[getter]
    fn w<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.report.w.clone().into_pyarray(py)
    }

    /// `"converged"`, `"max_iterations"` or `"line_search_failed"`.
    #[getter]
    fn status(&self) -> &'static str {
        self.report.status.as_str()
    }

    /// L-BFGS iterations made.
    #[getter]
    fn iterations(&self) -> usize {
        self.report.iterations
    }

    /// ‖μ_E − Φᵀ D − λw‖₂ at the end.
    #[getter]
    fn grad_norm(&self) -> f64 {
        self.report.grad_norm
    }

    /// μ_E − Φᵀ D − λw at the end (float64, k).
    #[getter]
    fn gradient<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.report.gradient.clone().into_pyarray(py)
    }

    /// μ_E (float64, k).
    #[getter]
    fn mu_expert<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.report.mu_expert.clone().into_pyarray(py)
    }

    /// Φᵀ D of the learned policy (float64, k).
    #[getter]
    fn mu_learner<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.report.mu_learner.clone().into_pyarray(py)
    }

    /// Per accepted iterate (the start w = 0 first): `grad_norm`, `objective` (the MCE dual) and
    /// `log_likelihood` (mean over demonstrations of Σ_t log π_t(a_t|s_t)), float64 arrays.
    #[getter]
    fn history<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let h = &self.report.history;
        let d = PyDict::new(py);
        d.set_item("grad_norm", h.iter().map(|x| x.grad_norm).collect::<Vec<f64>>().into_pyarray(py))?;
        d.set_item("objective", h.iter().map(|x| x.objective).collect::<Vec<f64>>().into_pyarray(py))?;
        d.set_item(
            "log_likelihood",
            h.iter().map(|x| x.log_likelihood).collect::<Vec<f64>>().into_pyarray(py),
        )?;
        Ok(d)
    }

    /// Wall time of the run, in seconds.
    #[getter]
    fn total_time(&self) -> f64 {
        self.report.total_time
    }

    /// The learned state reward r(s) = wᵀφ(s) (float64, S).
    fn state_reward<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(self.report.state_reward(&self.features).map_err(irl_err)?.into_pyarray(py))
    }

    /// The learned soft-optimal (stochastic) policy: float64 (S, 4), or (H, S, 4) with a horizon.
    fn policy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        shaped(py, self.report.soft.policy.clone(), &soft_shapes(&self.report.soft).1)
    }

    /// The greedy policy of the soft Q (of Q_0 with a horizon): int64, one action per state.
    fn greedy_policy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        self.report.greedy_policy().iter().map(|&a| i64::from(a)).collect::<Vec<i64>>().into_pyarray(py)
    }

    /// The state occupancy D of the learned policy (float64, S).
    fn occupancy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.report.occupancy.clone().into_pyarray(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "MceResult(status={:?}, iterations={}, grad_norm={:.3e})",
            self.report.status.as_str(),
            self.report.iterations,
            self.report.grad_norm
        )
    }
}

/// Maximum-causal-entropy IRL (Ziebart et al. 2010) of the weights of r(s') = φ(s')ᵀw from
/// `demos` on `world`: L-BFGS on the MCE dual from w = 0 until ‖μ_E − Φᵀ D − λw‖ ≤ `grad_tol`
/// (`l2` = λ), discounted or over a finite `horizon`. `features`: S × k float64 (default the six
/// of `default_features`). A run that stops above the tolerance says so in `status`; a divergent
/// one raises `SolverError`.
#[pyfunction]
#[pyo3(signature = (world, demos, features = None, gamma = 0.9, horizon = None, l2 = 0.0, grad_tol = 1e-6, max_iter = 500))]
#[expect(clippy::too_many_arguments, reason = "the Python signature of the issue's public API")]
fn mce_irl(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    demos: PyRef<'_, PyDemonstrations>,
    features: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    gamma: f64,
    horizon: Option<usize>,
    l2: f64,
    grad_tol: f64,
    max_iter: usize,
) -> PyResult<PyMce> {
    let world = world.world.clone();
    let phi = features_from(&world, features)?;
    let params = MceParams { gamma, horizon, l2, grad_tol, max_iter, ..MceParams::default() };
    let demos = demos.inner.clone();
    let report =
        crate::interrupt::run(py, || eirl_irl::mce_irl(&world, &phi, &demos, &params))?.map_err(irl_err)?;
    Ok(PyMce { report, features: phi })
}

/// A policy as int64 actions per state or float64 (S, 4) probabilities.
enum OwnedPolicy {
    Deterministic(Vec<u8>),
    Stochastic(Vec<f64>),
}

impl OwnedPolicy {
    fn extract(policy: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(p) = policy.extract::<Vec<i64>>() {
            return Ok(Self::Deterministic(policy_from(p)?));
        }
        if let Ok(a) = policy.extract::<PyArrayLike2<'_, f64, AllowTypeChange>>() {
            let view = a.as_array();
            if view.dim().1 == 4 {
                return Ok(Self::Stochastic(view.iter().copied().collect()));
            }
        }
        Err(invalid("policy must be int actions per state (S,) or an (S, 4) probability array"))
    }

    fn view(&self) -> Policy<'_> {
        match self {
            Self::Deterministic(p) => Policy::Deterministic(p),
            Self::Stochastic(p) => Policy::Stochastic(p),
        }
    }
}

/// The expected value difference V*(s₀) − V^π(s₀) ≥ 0 under the per-state entry reward
/// `true_reward`: the optimal value minus that of `policy` (int64 actions per state or float64
/// (S, 4) probabilities), discounted by `gamma`.
#[pyfunction]
#[pyo3(signature = (world, true_reward, policy, gamma = 0.9))]
fn evd(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    true_reward: PyArrayLike1<'_, f64, AllowTypeChange>,
    policy: Bound<'_, PyAny>,
    gamma: f64,
) -> PyResult<f64> {
    let world = world.world.clone();
    let r = vector(&true_reward);
    let policy = OwnedPolicy::extract(&policy)?;
    py.detach(|| eirl_irl::evd(&world, &r, policy.view(), gamma)).map_err(irl_err)
}

/// The EPIC pseudometric (Gleave et al. 2021) in [0, 1] between two per-state entry rewards:
/// EPIC's canonicalisation (uniform state and action distributions), the Pearson distance under
/// the model's transitions from the non-terminal states (uniform state and action).
#[pyfunction]
#[pyo3(signature = (world, r1, r2, gamma = 0.9))]
fn epic(
    py: Python<'_>,
    world: PyRef<'_, PyGridWorld>,
    r1: PyArrayLike1<'_, f64, AllowTypeChange>,
    r2: PyArrayLike1<'_, f64, AllowTypeChange>,
    gamma: f64,
) -> PyResult<f64> {
    let world = world.world.clone();
    let (a, b) = (vector(&r1), vector(&r2));
    py.detach(|| eirl_irl::epic(&world, &a, &b, gamma)).map_err(irl_err)
}

/// Registers these classes and functions on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMce>()?;
    m.add_function(wrap_pyfunction!(soft_value_iteration, m)?)?;
    m.add_function(wrap_pyfunction!(state_occupancy, m)?)?;
    m.add_function(wrap_pyfunction!(mce_irl, m)?)?;
    m.add_function(wrap_pyfunction!(evd, m)?)?;
    m.add_function(wrap_pyfunction!(epic, m)?)?;
    Ok(())
}
