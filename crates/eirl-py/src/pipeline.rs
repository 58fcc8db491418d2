//! Bindings that join crates: the command channel backed by the real EEG decoder
//! (`eirl.DecoderChannel`, method.md §8).
//!
//! `eirl-graph` knows nothing of grids and `eirl-irl` nothing of EEG, so the channel that joins
//! them lives here, in the only crate that depends on both. An intended action `a` picks an EEG
//! window from a pool of held-out windows whose label is a class mapped to `a` (the decoder's
//! class → action map), the decoder classifies the window, and the decoded class's action is
//! executed; the step records the window id and the decoded class.
//!
//! The pick is seeded: it draws one `u64` from the trial's random stream (so trials stay
//! independent and reproducible) and mixes it with the channel's own `seed`. A window's decoded
//! class is computed by the decoder the first time it is picked and remembered for the rest of a
//! run (the decoder is deterministic). Windows cross as float32 `n × N`, labels as int64 `n`.
//!
//! With `votes = k > 1` each command is decided by [`eirl_irl::Voting`]: `k` independent picks,
//! the plurality decoded class executed, ties broken by the largest logit summed over the `k`
//! windows (the step records the first window id, the winning class and `votes = k`).

use std::sync::{Arc, Mutex};

use crate::errors::err;
use crate::graph::PyDecoder;
use crate::gridworld::PyGridWorld;
use crate::irl::PyDemonstrations;
use eirl_graph::{Decoder, Workspace};
use eirl_gridworld::Action;
use eirl_irl::{
    Command, CommandChannel, DemoStep, Demonstrations, Error, Trajectory, TrajectoryMeta, Voting,
};
use numpy::{AllowTypeChange, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The immutable part of a decoder channel: the decoder and its pool of labelled windows.
struct Pool {
    decoder: Arc<Decoder>,
    /// Row-major `n × window` samples.
    windows: Vec<f32>,
    /// Samples per window (the decoder's N).
    window: usize,
    /// The true class of each pool window.
    labels: Vec<usize>,
    /// The id recorded for each pool window.
    ids: Vec<u64>,
    /// For each action, the pool windows whose label is a class mapped to it.
    by_action: [Vec<usize>; 4],
    /// Mixed into every pick.
    seed: u64,
    /// Windows decoded per command (1 = the paper's one window per command).
    votes: usize,
}

/// SplitMix64's finaliser: a well-mixed `u64` from any `u64`.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The decoder channel used by one run: the shared pool plus the decoder's scratch buffers and
/// the decoded class and logits of every window picked so far.
pub(crate) struct DecoderChannel {
    pool: Arc<Pool>,
    workspace: Workspace,
    decoded: Vec<Option<(u8, Vec<f32>)>>,
    /// The pool window of the last `send`.
    last: Option<usize>,
}

impl DecoderChannel {
    fn new(pool: Arc<Pool>) -> Self {
        let workspace = pool.decoder.workspace();
        let decoded = vec![None; pool.labels.len()];
        Self { pool, workspace, decoded, last: None }
    }

    /// The decoded class of pool window `i` (computed once, with its logits).
    fn decode(&mut self, i: usize) -> Result<u8, Error> {
        if let Some((c, _)) = &self.decoded[i] {
            return Ok(*c);
        }
        let p = &self.pool;
        let samples = &p.windows[i * p.window..(i + 1) * p.window];
        let mut logits = vec![0.0f32; p.decoder.classes()];
        p.decoder.logits_with(samples, &mut self.workspace, &mut logits).map_err(|e| Error::BadChannel {
            why: format!("the decoder failed on window {}: {e}", p.ids[i]),
        })?;
        // The first largest logit, as `Decoder::predict`.
        let class = logits.iter().enumerate().fold(0, |b, (j, &x)| if x > logits[b] { j } else { b });
        let class = u8::try_from(class)
            .map_err(|_| Error::BadChannel { why: format!("decoded class {class} does not fit a byte") })?;
        self.decoded[i] = Some((class, logits));
        Ok(class)
    }
}

impl CommandChannel for DecoderChannel {
    fn send(&mut self, intended: u8, rng: &mut ChaCha8Rng) -> Result<Command, Error> {
        let candidates =
            self.pool.by_action.get(usize::from(intended)).ok_or_else(|| Error::BadChannel {
                why: format!("intended action {intended} is not in 0..4"),
            })?;
        // Non-empty: checked when the pool was built.
        let n = candidates.len() as u64;
        let k = usize::try_from(mix(rng.random::<u64>() ^ self.pool.seed) % n.max(1)).unwrap_or(0);
        let i = candidates[k];
        let class = self.decode(i)?;
        self.last = Some(i);
        let executed = self.pool.decoder.action(usize::from(class)).unwrap_or(usize::MAX);
        let executed = u8::try_from(executed).ok().filter(|&a| a < 4).ok_or_else(|| Error::BadChannel {
            why: format!("decoded class {class} maps to no action in 0..4"),
        })?;
        Ok(Command { executed, window: Some(self.pool.ids[i]), decoded: Some(class), votes: 1 })
    }

    fn name(&self) -> &str {
        "decoder"
    }

    fn last_logits(&self) -> Option<&[f32]> {
        self.last.and_then(|i| self.decoded[i].as_ref()).map(|(_, l)| &l[..])
    }
}

/// A command channel through the real EEG decoder (`eirl.DecoderChannel`).
///
/// `DecoderChannel(decoder, windows, labels, seed=0, ids=None, votes=1)`: `windows` float32
/// `n × N` (N the decoder's window length), `labels` their true classes (int, `0..C`), `ids` the
/// id recorded for each window (default `0..n`), `votes` the windows decoded per command
/// (plurality class executed, ties to the largest summed logit). Every action needs at least one window of a class mapped to
/// it. Pass it as `simulate_operators(..., channel=...)`, or drive it with `send`.
#[pyclass(name = "DecoderChannel", module = "eirl", frozen)]
pub(crate) struct PyDecoderChannel {
    pool: Arc<Pool>,
    /// The state of `send` calls made from Python.
    rng: Mutex<ChaCha8Rng>,
    /// The channel state of `send` calls made from Python.
    live: Mutex<Option<Voting<DecoderChannel>>>,
}

impl PyDecoderChannel {
    /// A fresh channel over the pool, for one simulation run, voting over `votes` windows per
    /// command (default: the channel's own `votes`).
    pub(crate) fn channel(&self, votes: Option<usize>) -> Result<Voting<DecoderChannel>, Error> {
        Voting::new(DecoderChannel::new(Arc::clone(&self.pool)), votes.unwrap_or(self.pool.votes))
    }
}

fn invalid(py: Python<'_>, msg: impl std::fmt::Display) -> PyErr {
    err(py, "InvalidInputError", msg)
}

#[pymethods]
impl PyDecoderChannel {
    #[new]
    #[pyo3(signature = (decoder, windows, labels, seed = 0, ids = None, votes = 1))]
    fn new(
        py: Python<'_>,
        decoder: PyRef<'_, PyDecoder>,
        windows: PyArrayLike2<'_, f32, AllowTypeChange>,
        labels: PyArrayLike1<'_, i64, AllowTypeChange>,
        seed: u64,
        ids: Option<PyArrayLike1<'_, i64, AllowTypeChange>>,
        votes: usize,
    ) -> PyResult<Self> {
        if votes == 0 {
            return Err(invalid(py, format!("votes {votes} must be a positive count")));
        }
        eirl_gridworld::limits::check_size(
            "votes per command",
            votes as u128,
            eirl_gridworld::limits::MAX_VOTES,
        )
        .map_err(crate::gridworld::gridworld_err)?;
        let decoder = decoder.shared();
        let view = windows.as_array();
        let (n, width) = view.dim();
        if width != decoder.window() {
            return Err(err(
                py,
                "WindowError",
                format!("windows have {width} samples, the decoder reads {}", decoder.window()),
            ));
        }
        let samples: Vec<f32> = view.iter().copied().collect();
        if let Some(bad) = samples.iter().position(|x| !x.is_finite()) {
            return Err(err(
                py,
                "WindowError",
                format!("window {} has a non-finite sample at {}", bad / width, bad % width),
            ));
        }
        let raw: Vec<i64> = labels.as_array().iter().copied().collect();
        if raw.len() != n {
            return Err(invalid(py, format!("{} labels for {n} windows", raw.len())));
        }
        let classes = decoder.classes();
        let mut labels = Vec::with_capacity(n);
        for (i, &l) in raw.iter().enumerate() {
            match usize::try_from(l) {
                Ok(c) if c < classes => labels.push(c),
                _ => return Err(invalid(py, format!("label {l} of window {i} is outside 0..{classes}"))),
            }
        }
        let ids: Vec<u64> = match ids {
            None => (0..n as u64).collect(),
            Some(a) => {
                let v: Vec<i64> = a.as_array().iter().copied().collect();
                if v.len() != n {
                    return Err(invalid(py, format!("{} ids for {n} windows", v.len())));
                }
                let mut out = Vec::with_capacity(n);
                for &x in &v {
                    out.push(
                        u64::try_from(x).map_err(|_| invalid(py, format!("window id {x} is negative")))?,
                    );
                }
                out
            }
        };
        let mut by_action: [Vec<usize>; 4] = Default::default();
        for (i, &c) in labels.iter().enumerate() {
            if let Some(list) = decoder.action(c).and_then(|a| by_action.get_mut(a)) {
                list.push(i);
            }
        }
        if let Some(a) = by_action.iter().position(Vec::is_empty) {
            return Err(invalid(py, format!("no window of a class mapped to action {a} in the pool")));
        }
        let pool =
            Arc::new(Pool { decoder, windows: samples, window: width, labels, ids, by_action, seed, votes });
        Ok(Self { pool, rng: Mutex::new(ChaCha8Rng::seed_from_u64(seed)), live: Mutex::new(None) })
    }

    /// Sends one intended action (0..4) through the channel, drawing from the channel's own
    /// seeded stream: returns `(executed action, window id, decoded class)` (with votes: the
    /// first window's id and the winning class).
    fn send(&self, py: Python<'_>, intended: i64) -> PyResult<(u8, u64, u8)> {
        let intended = u8::try_from(intended)
            .map_err(|_| invalid(py, format!("intended action {intended} is not in 0..4")))?;
        let mut rng = self.rng.lock().map_err(|_| invalid(py, "the channel's state is poisoned"))?;
        let mut live = self.live.lock().map_err(|_| invalid(py, "the channel's state is poisoned"))?;
        if live.is_none() {
            *live = Some(self.channel(None).map_err(|e| invalid(py, e))?);
        }
        let channel = live.as_mut().ok_or_else(|| invalid(py, "the channel's state is missing"))?;
        let cmd = channel.send(intended, &mut rng).map_err(|e| invalid(py, e))?;
        Ok((cmd.executed, cmd.window.unwrap_or_default(), cmd.decoded.unwrap_or_default()))
    }

    /// Number of windows in the pool.
    fn __len__(&self) -> usize {
        self.pool.labels.len()
    }

    /// Windows decoded per command.
    #[getter]
    fn votes(&self) -> usize {
        self.pool.votes
    }

    /// The seed mixed into every pick.
    #[getter]
    fn seed(&self) -> u64 {
        self.pool.seed
    }

    /// Windows in the pool for each action 0..4.
    #[getter]
    fn windows_per_action(&self) -> Vec<usize> {
        self.pool.by_action.iter().map(Vec::len).collect()
    }

    fn __repr__(&self) -> String {
        let p = &self.pool;
        format!("DecoderChannel(windows={}, seed={}, votes={})", p.labels.len(), p.seed, p.votes)
    }
}

/// The decoder channel `obj` stands for, when it is a `DecoderChannel` (a fresh one per run,
/// voting over `votes` windows, default the channel's own).
pub(crate) fn decoder_channel(
    obj: &Bound<'_, PyAny>,
    votes: Option<usize>,
) -> Option<Result<Voting<DecoderChannel>, Error>> {
    obj.cast::<PyDecoderChannel>().ok().map(|c| c.get().channel(votes))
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
    let trajectories = crate::interrupt::run(py, || {
        let map = world.map();
        let (slippery, wind) = (world.dynamics().slippery, world.dynamics().wind);
        seeds
            .iter()
            .enumerate()
            .map(|(i, &seed)| {
                let t = eirl_rl::rollout(&world, &policy, seed)?;
                let steps = t
                    .actions
                    .iter()
                    .enumerate()
                    .map(|(k, &a)| {
                        let (s, s_next) = (t.states[k], t.states[k + 1]);
                        let mut step = DemoStep::new(s, a, s_next);
                        step.wind_pushed =
                            !slippery && s_next != map.neighbor(s, Action::ALL[usize::from(a) & 3]);
                        step
                    })
                    .collect();
                let meta = TrajectoryMeta {
                    operator: operator.clone(),
                    trial: u32::try_from(i).unwrap_or(u32::MAX),
                    wind,
                    seed: Some(seed),
                };
                Ok(Trajectory { meta, steps })
            })
            .collect::<Result<Vec<_>, eirl_rl::Error>>()
    })?
    .map_err(crate::rl::rl_err)?;
    Ok(PyDemonstrations { inner: Demonstrations::new(trajectories) })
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

/// Registers this file's classes on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDecoderChannel>()?;
    m.add_function(wrap_pyfunction!(rollout_demonstrations, m)?)?;
    m.add_function(wrap_pyfunction!(select_demonstrations, m)?)?;
    Ok(())
}
