//! Bindings of `eirl_irl::channel::decoder`: `eirl.DecoderChannel` (the command channel through
//! the real EEG decoder, over a pool of windows or of whole recordings) and `eirl.VoteAccuracy`.
//!
//! The science is in the core crate (docs/method.md §8, issue 12): the picks, the votes, the cache and
//! the exact accuracy. Here: the numpy conversions and the error classes. Windows cross as float32
//! `n × N`, recordings as a float32 `R × L` array or a list of 1-D arrays, labels and ids as
//! int64.

use std::sync::{Arc, Mutex};

use crate::errors::{WindowError, invalid, irl_err};
use crate::graph::PyDecoder;
use eirl_irl::channel::decoder::{DecoderChannel, DecoderPool, split_window_id};
use eirl_irl::{CommandChannel, VoteAccuracy, VoteMode};
use numpy::{AllowTypeChange, PyArrayLike1, PyArrayLike2, PyReadonlyArray1};
use pyo3::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A command channel through the real EEG decoder (`eirl.DecoderChannel`).
///
/// `DecoderChannel(decoder, windows, labels, seed=0, ids=None, votes=1)`: a pool of windows,
/// `windows` float32 `n × N` (N the decoder's window length), `labels` their true classes,
/// `ids` the id recorded for each (default `0..n`); with `votes > 1` each vote picks its own
/// window (vote mode "independent"). `DecoderChannel.from_recordings(...)`: a pool of whole
/// recordings, voting over consecutive windows by default. Every action needs a window (or
/// recording) of a class mapped to it. Pass it as `simulate_operators(..., channel=...)`, or
/// drive it with `send`.
#[pyclass(name = "DecoderChannel", module = "eirl", frozen)]
pub(crate) struct PyDecoderChannel {
    pool: Arc<DecoderPool>,
    votes: usize,
    mode: VoteMode,
    /// The random stream of `send` calls made from Python.
    rng: Mutex<ChaCha8Rng>,
    /// The channel of `send` and `accuracy` calls made from Python (its cache of decoded windows).
    live: Mutex<DecoderChannel>,
}

impl PyDecoderChannel {
    fn build(pool: DecoderPool, votes: usize, mode: VoteMode) -> PyResult<Self> {
        let pool = Arc::new(pool);
        let live = DecoderChannel::new(Arc::clone(&pool), votes, mode).map_err(irl_err)?;
        let rng = Mutex::new(ChaCha8Rng::seed_from_u64(pool.seed()));
        Ok(Self { pool, votes, mode, rng, live: Mutex::new(live) })
    }

    /// A fresh channel over the pool, for one simulation run, voting over `votes` windows per
    /// command (default: the channel's own `votes`).
    pub(crate) fn channel(&self, votes: Option<usize>) -> Result<DecoderChannel, eirl_irl::Error> {
        DecoderChannel::new(Arc::clone(&self.pool), votes.unwrap_or(self.votes), self.mode)
    }
}

/// A lock of the channel was poisoned (a panic while it was held, which the core does not do).
struct Poisoned;

fn poisoned(_: Poisoned) -> PyErr {
    invalid("the channel's state is poisoned by an earlier failure: build a new DecoderChannel")
}

fn labels_from(labels: PyArrayLike1<'_, i64, AllowTypeChange>) -> PyResult<Vec<usize>> {
    // A negative label is out of range like any other: the core names it.
    Ok(labels.as_array().iter().map(|&l| usize::try_from(l).unwrap_or(usize::MAX)).collect())
}

fn ids_from(ids: PyArrayLike1<'_, i64, AllowTypeChange>, what: &str) -> PyResult<Vec<u64>> {
    ids.as_array()
        .iter()
        .map(|&x| u64::try_from(x).map_err(|_| invalid(format!("{what} id {x} is negative"))))
        .collect()
}

fn mode_from(mode: &str) -> PyResult<VoteMode> {
    mode.parse().map_err(irl_err)
}

#[pymethods]
impl PyDecoderChannel {
    #[new]
    #[pyo3(signature = (decoder, windows, labels, seed = 0, ids = None, votes = 1))]
    fn new(
        decoder: PyRef<'_, PyDecoder>,
        windows: PyArrayLike2<'_, f32, AllowTypeChange>,
        labels: PyArrayLike1<'_, i64, AllowTypeChange>,
        seed: u64,
        ids: Option<PyArrayLike1<'_, i64, AllowTypeChange>>,
        votes: usize,
    ) -> PyResult<Self> {
        let decoder = decoder.shared();
        let view = windows.as_array();
        let width = view.dim().1;
        if width != decoder.window() {
            return Err(WindowError::new_err(format!(
                "windows have {width} samples, the decoder reads {}",
                decoder.window()
            )));
        }
        let samples: Vec<f32> = view.iter().copied().collect();
        let labels = labels_from(labels)?;
        let ids = ids.map(|a| ids_from(a, "window")).transpose()?;
        let pool = DecoderPool::from_windows(decoder, samples, &labels, ids, seed).map_err(irl_err)?;
        Self::build(pool, votes, VoteMode::Independent)
    }

    /// A channel over whole recordings: `recordings` a float32 `R × L` array or a list of 1-D
    /// arrays (lengths may differ, each at least one decoder window), `labels` their classes,
    /// `ids` their recording ids (below 2**32). An intended action picks a recording of a class
    /// mapped to it and a start `t = j * hop`; `vote_mode="consecutive"` decodes the `votes`
    /// windows at `t, t + hop, ...` of that recording, `"independent"` lets each vote pick its
    /// own recording and start. Steps record the first window as `id * 2**32 + t`
    /// (`DecoderChannel.window_of` splits it).
    #[staticmethod]
    #[pyo3(signature = (decoder, recordings, labels, ids, seed = 0, votes = 1, hop = 64, vote_mode = "consecutive"))]
    #[expect(clippy::too_many_arguments, reason = "the Python signature of issue 12's API")]
    fn from_recordings(
        decoder: PyRef<'_, PyDecoder>,
        recordings: Bound<'_, PyAny>,
        labels: PyArrayLike1<'_, i64, AllowTypeChange>,
        ids: PyArrayLike1<'_, i64, AllowTypeChange>,
        seed: u64,
        votes: usize,
        hop: usize,
        vote_mode: &str,
    ) -> PyResult<Self> {
        let mode = mode_from(vote_mode)?;
        let recs: Vec<Vec<f32>> =
            if let Ok(a) = recordings.extract::<PyArrayLike2<'_, f32, AllowTypeChange>>() {
                a.as_array().rows().into_iter().map(|r| r.to_vec()).collect()
            } else {
                let list: Vec<Bound<'_, PyAny>> = recordings.extract().map_err(|_| {
                    invalid("recordings must be a 2-D float array or a list of 1-D float arrays")
                })?;
                list.iter()
                    .enumerate()
                    .map(|(i, r)| {
                        let np = r.py().import("numpy")?;
                        let a = np.call_method1("ascontiguousarray", (r, "float32"))?;
                        let a: PyReadonlyArray1<'_, f32> = a
                            .extract()
                            .map_err(|_| invalid(format!("recording {i} is not a 1-D float array")))?;
                        Ok(a.as_array().to_vec())
                    })
                    .collect::<PyResult<_>>()?
            };
        let labels = labels_from(labels)?;
        let ids = ids_from(ids, "recording")?;
        let pool =
            DecoderPool::from_recordings(decoder.shared(), recs, &labels, ids, seed, hop).map_err(irl_err)?;
        Self::build(pool, votes, mode)
    }

    /// The (recording id, start sample) of a window id recorded by a channel over recordings.
    #[staticmethod]
    fn window_of(window: u64) -> (u64, usize) {
        split_window_id(window)
    }

    /// Sends one intended action (0..4) through the channel, drawing from the channel's own
    /// seeded stream: returns `(executed action, window id, decoded class)` (with votes: the
    /// first window's id and the winning class).
    fn send(&self, py: Python<'_>, intended: i64) -> PyResult<(u8, u64, u8)> {
        let intended = u8::try_from(intended)
            .map_err(|_| invalid(format!("intended action {intended} is not in 0..4")))?;
        // The locks are taken detached (ARCHITECTURE.md, "Lock discipline"): a thread waiting
        // for them must not hold the interpreter the holder needs back.
        let cmd = py
            .detach(|| {
                let (Ok(mut rng), Ok(mut live)) = (self.rng.lock(), self.live.lock()) else {
                    return Err(Poisoned);
                };
                let (ch, rng): (&mut DecoderChannel, &mut ChaCha8Rng) = (&mut live, &mut rng);
                Ok(ch.send(intended, rng))
            })
            .map_err(poisoned)?
            .map_err(irl_err)?;
        Ok((cmd.executed, cmd.window.unwrap_or_default(), cmd.decoded.unwrap_or_default()))
    }

    /// The channel's command accuracy with `votes` windows per command (default its own): exact
    /// for consecutive votes (every recording and start enumerated), for independent votes from
    /// the pooled confusion by the multinomial plurality rule with ties split evenly, with the
    /// bounds the logit tie rule lies in (see `VoteAccuracy`).
    #[pyo3(signature = (votes = None))]
    fn accuracy(&self, py: Python<'_>, votes: Option<usize>) -> PyResult<PyVoteAccuracy> {
        let inner = crate::interrupt::run(py, || {
            self.live.lock().map(|mut ch| ch.accuracy(votes)).map_err(|_| Poisoned)
        })?
        .map_err(poisoned)?
        .map_err(irl_err)?;
        Ok(PyVoteAccuracy { inner })
    }

    /// The pooled confusion of one pick (4 × C): row `a` the probability that a window picked
    /// for intended action `a` decodes as each class.
    fn pooled_confusion(&self, py: Python<'_>) -> PyResult<Vec<Vec<f64>>> {
        let c = self.pool.decoder().classes();
        let flat = crate::interrupt::run(py, || {
            self.live.lock().map(|mut ch| ch.pooled_confusion()).map_err(|_| Poisoned)
        })?
        .map_err(poisoned)?
        .map_err(irl_err)?;
        Ok(flat.chunks(c).map(<[f64]>::to_vec).collect())
    }

    /// Number of windows (or recordings) in the pool.
    fn __len__(&self) -> usize {
        self.pool.len()
    }

    /// Windows decoded per command.
    #[getter]
    fn votes(&self) -> usize {
        self.votes
    }

    /// How a command's windows are drawn: "consecutive" or "independent".
    #[getter]
    fn vote_mode(&self) -> &'static str {
        self.mode.as_str()
    }

    /// Samples between window starts in a recording (None for a pool of windows).
    #[getter]
    fn hop(&self) -> Option<usize> {
        self.pool.has_recordings().then(|| self.pool.hop())
    }

    /// The seed mixed into every pick.
    #[getter]
    fn seed(&self) -> u64 {
        self.pool.seed()
    }

    /// Windows (or recordings) in the pool for each action 0..4.
    #[getter]
    fn windows_per_action(&self) -> Vec<usize> {
        self.pool.per_action().to_vec()
    }

    fn __repr__(&self) -> String {
        let what = if self.pool.has_recordings() { "recordings" } else { "windows" };
        format!(
            "DecoderChannel({what}={}, seed={}, votes={}, vote_mode={:?})",
            self.pool.len(),
            self.pool.seed(),
            self.votes,
            self.mode.as_str()
        )
    }
}

/// The command accuracy of a channel (`DecoderChannel.accuracy`, `vote_accuracy`): per intended
/// action 0..4 and overall (their mean); `lower`/`upper` bound the accuracy when ties are broken by
/// logits (equal to `per_action` when `exact`).
#[pyclass(name = "VoteAccuracy", module = "eirl", frozen)]
pub(crate) struct PyVoteAccuracy {
    inner: VoteAccuracy,
}

#[pymethods]
impl PyVoteAccuracy {
    /// Windows decoded per command.
    #[getter]
    fn votes(&self) -> usize {
        self.inner.votes
    }

    /// "consecutive" or "independent".
    #[getter]
    fn vote_mode(&self) -> &'static str {
        self.inner.mode.as_str()
    }

    /// Accuracy per intended action 0..4.
    #[getter]
    fn per_action(&self) -> Vec<f64> {
        self.inner.per_action.to_vec()
    }

    /// A lower bound per action (every tie lost).
    #[getter]
    fn lower(&self) -> Vec<f64> {
        self.inner.lower.to_vec()
    }

    /// An upper bound per action (every tie won).
    #[getter]
    fn upper(&self) -> Vec<f64> {
        self.inner.upper.to_vec()
    }

    /// The mean over the four actions.
    #[getter]
    fn overall(&self) -> f64 {
        self.inner.overall
    }

    /// Whether `per_action` is the channel's exact accuracy.
    #[getter]
    fn exact(&self) -> bool {
        self.inner.exact
    }

    fn __repr__(&self) -> String {
        format!(
            "VoteAccuracy(votes={}, vote_mode={:?}, overall={:.4}, exact={})",
            self.inner.votes,
            self.inner.mode.as_str(),
            self.inner.overall,
            if self.inner.exact { "True" } else { "False" }
        )
    }
}

/// The exact command accuracy of the confusion channel (`simulate_operators(channel=matrix)`)
/// with `votes` windows per command: `matrix` C × C row-stochastic, `class_map` each class's
/// action (default the identity for C = 4); ties go to the earliest-decoded class, so the
/// multinomial plurality rule is exact.
#[pyfunction]
#[pyo3(signature = (matrix, votes = 1, class_map = None))]
fn vote_accuracy(
    matrix: PyArrayLike2<'_, f64, AllowTypeChange>,
    votes: usize,
    class_map: Option<Vec<u8>>,
) -> PyResult<PyVoteAccuracy> {
    let view = matrix.as_array();
    let (r, c) = view.dim();
    if r != c {
        return Err(invalid(format!("the confusion matrix is {r}x{c}: it must be square")));
    }
    let ch =
        eirl_irl::ConfusionChannel::new(view.iter().copied().collect(), r, class_map).map_err(irl_err)?;
    Ok(PyVoteAccuracy { inner: ch.accuracy(votes).map_err(irl_err)? })
}

/// The decoder channel `obj` stands for, when it is a `DecoderChannel` (a fresh one per run,
/// voting over `votes` windows, default the channel's own).
pub(crate) fn decoder_channel(
    obj: &Bound<'_, PyAny>,
    votes: Option<usize>,
) -> Option<Result<DecoderChannel, eirl_irl::Error>> {
    obj.cast::<PyDecoderChannel>().ok().map(|c| c.get().channel(votes))
}

/// Registers this file's classes on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDecoderChannel>()?;
    m.add_class::<PyVoteAccuracy>()?;
    m.add_function(wrap_pyfunction!(vote_accuracy, m)?)?;
    Ok(())
}
