//! Bindings of the streamed-session MCAP of `eirl-irl` (issue 12): `save_stream_session` and
//! `load_stream_session`, used by `eirl stream` (python/eirl/stream.py). The file is written by
//! the Rust writer (`eirl_irl::write_session_mcap`), atomically; trials and decisions cross as
//! JSON (their serde forms), the EEG as a float32 array.

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::errors::{McapError, invalid, irl_err};
use crate::gridworld::PyGridWorld;
use eirl_irl::{DecisionRecord, Demonstrations, StreamSession, Trajectory};
use numpy::{IntoPyArray, PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Validates the trials against `world` and writes the session to `path` atomically (nothing is
/// written on any error). `trials_json`: `[{"meta": {...}, "steps": [...]}, ...]` in the fields
/// of the demonstration set; `decisions_json`: a list of decision records.
#[pyfunction]
#[pyo3(signature = (path, world, trials_json, eeg, rate, decisions_json, meta = None))]
#[expect(clippy::too_many_arguments, reason = "one flat call from Python, every argument named there")]
fn save_stream_session(
    py: Python<'_>,
    path: PathBuf,
    world: &Bound<'_, PyGridWorld>,
    trials_json: &str,
    eeg: &Bound<'_, PyAny>,
    rate: f64,
    decisions_json: &str,
    meta: Option<BTreeMap<String, String>>,
) -> PyResult<()> {
    let bad = |what: &str, e: serde_json::Error| invalid(format!("{what}: {e}"));
    let trajectories: Vec<Trajectory> =
        serde_json::from_str(trials_json).map_err(|e| bad("trials_json", e))?;
    let decisions: Vec<DecisionRecord> =
        serde_json::from_str(decisions_json).map_err(|e| bad("decisions_json", e))?;
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("ascontiguousarray", (eeg, "float32"))
        .map_err(|e| invalid(format!("eeg is not a real numeric array: {e}")))?;
    let arr =
        arr.cast_into::<PyArray1<f32>>().map_err(|_| invalid("eeg must be a 1-D array (one channel)"))?;
    let eeg = arr.readonly().as_slice()?.to_vec();
    let demos = Demonstrations { trajectories };
    let w = std::sync::Arc::clone(&world.borrow().world);
    let session = StreamSession { demos, rate, eeg, decisions, meta: meta.unwrap_or_default() };
    py.detach(move || {
        if !session.demos.trajectories.is_empty() {
            session.demos.validate(&w)?;
        }
        eirl_irl::write_session_mcap(&session, &path)
    })
    .map_err(irl_err)
}

/// Reads a session written by `save_stream_session`: a dict with `rate`, `eeg` (float32),
/// `decisions` (list of dicts), `meta` and `trials` (the number of trials; read them with
/// `eirl.Demonstrations.load`).
#[pyfunction]
fn load_stream_session<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let s = py.detach(move || eirl_irl::read_session_mcap(&path)).map_err(irl_err)?;
    let out = PyDict::new(py);
    out.set_item("rate", s.rate)?;
    out.set_item("eeg", s.eeg.into_pyarray(py))?;
    let decisions = serde_json::to_string(&s.decisions).map_err(|e| McapError::new_err(e.to_string()))?;
    out.set_item("decisions", py.import("json")?.call_method1("loads", (decisions,))?)?;
    out.set_item("meta", s.meta)?;
    out.set_item("trials", s.demos.trajectories.len())?;
    Ok(out)
}

/// Registers the functions on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(save_stream_session, m)?)?;
    m.add_function(wrap_pyfunction!(load_stream_session, m)?)?;
    Ok(())
}
