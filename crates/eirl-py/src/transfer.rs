//! Bindings of `eirl_irl::transfer`, the transfer benchmark. Configurations and reports cross
//! as JSON (the Rust structs' serde form); `python/eirl/transfer.py` turns them into typed
//! dataclasses and runs the command line.

use crate::errors::{InvalidInputError, irl_err};
use crate::irl::PyDemonstrations;
use eirl_irl::transfer::{self, ChannelSpec, MapReport, MapSetup, SourceConfig};
use pyo3::prelude::*;

fn json_err(what: &str, e: serde_json::Error) -> PyErr {
    InvalidInputError::new_err(format!("bad {what}: {e}"))
}

fn from_json<T: serde::de::DeserializeOwned>(what: &str, text: &str) -> PyResult<T> {
    serde_json::from_str(text).map_err(|e| json_err(what, e))
}

fn to_json<T: serde::Serialize>(value: &T) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| json_err("report", e))
}

/// `run` on a rayon pool of `threads` threads (0: rayon's default pool).
fn on_threads<T: Send>(threads: usize, run: impl FnOnce() -> T + Send) -> T {
    match threads {
        0 => run(),
        n => match rayon::ThreadPoolBuilder::new().num_threads(n).build() {
            Ok(pool) => pool.install(run),
            Err(_) => run(),
        },
    }
}

/// The single-map specifications of a specification (`random:N:p:A-B` expanded).
#[pyfunction]
fn transfer_expand(spec: &str) -> PyResult<Vec<String>> {
    transfer::expand_map_spec(spec).map_err(irl_err)
}

/// Every reward of the benchmark learned on the source (JSON of `SourceReport`).
#[pyfunction]
#[pyo3(signature = (source, channel, channels, demos=None))]
fn transfer_learn(
    py: Python<'_>,
    source: &str,
    channel: &str,
    channels: &str,
    demos: Option<PyRef<'_, PyDemonstrations>>,
) -> PyResult<String> {
    let cfg: SourceConfig = from_json("source settings", source)?;
    let ch: ChannelSpec = from_json("channel", channel)?;
    let sweep: Vec<ChannelSpec> = from_json("channel list", channels)?;
    let demos = demos.map(|d| d.inner.clone());
    let report = crate::interrupt::run(py, || transfer::learn_source(&cfg, &ch, demos.as_ref(), &sweep))?
        .map_err(irl_err)?;
    to_json(&report)
}

/// The reports of the maps `specs` (JSON list of `MapReport`), on `threads` threads (0: rayon's
/// default); the same numbers for any thread count. Ctrl-C raises `KeyboardInterrupt` once the
/// maps in flight are done (Python calls this a few maps at a time).
#[pyfunction]
#[pyo3(signature = (setup, specs, threads=0))]
fn transfer_maps(py: Python<'_>, setup: &str, specs: Vec<String>, threads: usize) -> PyResult<String> {
    let setup: MapSetup = from_json("map setup", setup)?;
    let run = || transfer::evaluate_maps(&specs, &setup);
    let maps = crate::interrupt::run(py, || on_threads(threads, run))?.map_err(irl_err)?;
    to_json(&maps)
}

/// The summary of map reports (JSON of `Summary`).
#[pyfunction]
fn transfer_summary(py: Python<'_>, maps: &str) -> PyResult<String> {
    let maps: Vec<MapReport> = from_json("map reports", maps)?;
    let summary = py.detach(|| transfer::summarize(&maps));
    to_json(&summary)
}

/// The trade-off benchmark (JSON of `TradeoffConfig` in, of `TradeoffResult` out), on
/// `threads` threads (0: rayon's default); the same bytes for any thread count.
#[pyfunction]
#[pyo3(signature = (config, threads=0))]
fn tradeoff_run(py: Python<'_>, config: &str, threads: usize) -> PyResult<String> {
    let cfg: transfer::tradeoff::TradeoffConfig = from_json("trade-off settings", config)?;
    let run = || transfer::tradeoff::run_tradeoff(&cfg);
    let result = crate::interrupt::run(py, || on_threads(threads, run))?.map_err(irl_err)?;
    to_json(&result)
}

/// The trade-off runs of `config` learned on its source seeds only (JSON list of `Run`), for an
/// executor that splits the seeds over processes; [`tradeoff_finish`] completes them.
#[pyfunction]
#[pyo3(signature = (config, threads=0))]
fn tradeoff_learn(py: Python<'_>, config: &str, threads: usize) -> PyResult<String> {
    let cfg: transfer::tradeoff::TradeoffConfig = from_json("trade-off settings", config)?;
    let run = || transfer::tradeoff::learn_runs(&cfg);
    let runs = crate::interrupt::run(py, || on_threads(threads, run))?.map_err(irl_err)?;
    to_json(&runs)
}

/// The whole trade-off result from runs learned by [`tradeoff_learn`] (any split of the seeds).
#[pyfunction]
#[pyo3(signature = (config, runs, threads=0))]
fn tradeoff_finish(py: Python<'_>, config: &str, runs: &str, threads: usize) -> PyResult<String> {
    let cfg: transfer::tradeoff::TradeoffConfig = from_json("trade-off settings", config)?;
    let runs: Vec<transfer::tradeoff::Run> = from_json("trade-off runs", runs)?;
    let run = || transfer::tradeoff::finish_tradeoff(&cfg, runs);
    let result = crate::interrupt::run(py, || on_threads(threads, run))?.map_err(irl_err)?;
    to_json(&result)
}

/// The default trade-off settings (JSON of `TradeoffConfig::default()`).
#[pyfunction]
fn tradeoff_defaults() -> PyResult<String> {
    to_json(&transfer::tradeoff::TradeoffConfig::default())
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(transfer_expand, m)?)?;
    m.add_function(wrap_pyfunction!(transfer_learn, m)?)?;
    m.add_function(wrap_pyfunction!(transfer_maps, m)?)?;
    m.add_function(wrap_pyfunction!(transfer_summary, m)?)?;
    m.add_function(wrap_pyfunction!(tradeoff_run, m)?)?;
    m.add_function(wrap_pyfunction!(tradeoff_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(tradeoff_learn, m)?)?;
    m.add_function(wrap_pyfunction!(tradeoff_finish, m)?)?;
    Ok(())
}
