//! Bindings of `eirl-graph`: `Decoder`, `OnlineDecoder` (and its `Decision`), `wnfg` and
//! `graph_conv`.
//!
//! Windows cross as numpy arrays converted to contiguous float32 (any real dtype is accepted);
//! classes come back as int64. Errors: a bad window or batch is a `WindowError`, a bad model file
//! a `ModelFileError` (both `ValueError`s), other bad arguments an `InvalidInputError`.

use std::sync::{Arc, Mutex};

use crate::errors::{DecoderError, WindowError, graph_err, invalid};
use eirl_graph::{Decoder, Domain, Error, OnlineDecoder, Workspace};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};

/// Samples an online push feeds between two interruption checks.
const PUSH_SLICE: usize = 1 << 20;

/// `obj` as a C-contiguous float32 numpy array of `ndim` dimensions (a `WindowError` otherwise).
fn f32_array<'py>(obj: &Bound<'py, PyAny>, ndim: usize, what: &str) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("ascontiguousarray", (obj, "float32"))
        .map_err(|e| WindowError::new_err(format!("{what} is not a real numeric array: {e}")))?;
    let got: usize = arr.getattr("ndim")?.extract()?;
    if got != ndim {
        return Err(WindowError::new_err(format!("{what} has {got} dimensions, expected {ndim}")));
    }
    Ok(arr)
}

fn vec1(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f32>> {
    // fast path: already a contiguous float32 vector
    if let Ok(a) = obj.cast::<PyArray1<f32>>()
        && let Ok(ro) = a.try_readonly()
        && let Ok(slice) = ro.as_slice()
    {
        return Ok(slice.to_vec());
    }
    let arr = f32_array(obj, 1, what)?;
    let arr = arr.cast_into::<PyArray1<f32>>()?;
    Ok(arr.readonly().as_slice()?.to_vec())
}

/// A trained, pruned SSGCNet EEG decoder (`eirl.Decoder`), BatchNorm folded, sparse kernels.
#[pyclass(name = "Decoder", module = "eirl", frozen)]
pub(crate) struct PyDecoder {
    decoder: Arc<Decoder>,
    bytes: Arc<Vec<u8>>,
    /// Scratch for single-window calls (a fresh one when another thread holds it).
    scratch: Mutex<Workspace>,
}

impl PyDecoder {
    /// The decoder, shared (for the decoder channel of `pipeline.rs`).
    pub(crate) fn shared(&self) -> Arc<Decoder> {
        Arc::clone(&self.decoder)
    }

    fn windows(&self, obj: &Bound<'_, PyAny>) -> PyResult<(Vec<f32>, usize)> {
        let arr = f32_array(obj, 2, "windows")?;
        let arr = arr.cast_into::<PyArray2<f32>>()?;
        let shape = arr.shape().to_vec();
        let n = self.decoder.window();
        if shape[1] != n {
            return Err(graph_err(Error::WindowLength { got: shape[1], expected: n }));
        }
        Ok((arr.readonly().as_slice()?.to_vec(), shape[0]))
    }
}

#[pymethods]
impl PyDecoder {
    /// Loads a model file written by `eirl train-decoder` (safetensors).
    #[staticmethod]
    fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        let bytes = eirl_graph::read_model_file(&path).map_err(graph_err)?;
        Self::from_bytes(py, bytes)
    }

    /// Loads a model from the bytes of a model file.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: Vec<u8>) -> PyResult<Self> {
        let decoder = py.detach(|| Decoder::from_bytes(&data)).map_err(graph_err)?;
        let scratch = Mutex::new(decoder.workspace());
        Ok(Self { decoder: Arc::new(decoder), bytes: Arc::new(data), scratch })
    }

    /// The class (int) of one window (1-D, length `window`).
    fn predict(&self, py: Python<'_>, window: &Bound<'_, PyAny>) -> PyResult<usize> {
        let w = vec1(window, "window")?;
        // `try_lock` never waits (ARCHITECTURE.md, "Lock discipline"); decoded detached.
        py.detach(|| match self.scratch.try_lock() {
            Ok(mut ws) => self.decoder.predict_with(&w, &mut ws),
            Err(_) => self.decoder.predict(&w),
        })
        .map_err(graph_err)
    }

    /// The classes (int64 array) of a batch of windows (2-D, B × window), in parallel, GIL released.
    fn predict_batch<'py>(
        &self,
        py: Python<'py>,
        windows: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let (flat, _) = self.windows(windows)?;
        let d = Arc::clone(&self.decoder);
        let classes = py.detach(move || d.predict_batch(&flat)).map_err(graph_err)?;
        Ok(classes.into_iter().map(|c| c as i64).collect::<Vec<_>>().into_pyarray(py))
    }

    /// The logits (float32) of one window (1-D → shape (C,)) or a batch (2-D → shape (B, C)).
    fn logits<'py>(&self, py: Python<'py>, windows: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let ndim: usize = py.import("numpy")?.call_method1("ndim", (windows,))?.extract()?;
        let c = self.decoder.classes();
        if ndim == 1 {
            let w = vec1(windows, "window")?;
            let l = self.decoder.logits(&w).map_err(graph_err)?;
            return Ok(l.into_pyarray(py).into_any());
        }
        let (flat, b) = self.windows(windows)?;
        let d = Arc::clone(&self.decoder);
        let l = py.detach(move || d.logits_batch(&flat)).map_err(graph_err)?;
        let arr = Array2::from_shape_vec((b, c), l).map_err(DecoderError::new_err)?;
        Ok(arr.into_pyarray(py).into_any())
    }

    /// The action of a class (the class → action map).
    fn action(&self, label: usize) -> PyResult<usize> {
        self.decoder.action(label).ok_or_else(|| {
            invalid(if label < self.decoder.classes() {
                format!("class {label} maps to no grid action (null in the model file)")
            } else {
                format!("class {label} is outside 0..{}", self.decoder.classes())
            })
        })
    }

    /// Number of classes C.
    #[getter]
    fn classes(&self) -> usize {
        self.decoder.classes()
    }

    /// One name per class.
    #[getter]
    fn class_names(&self) -> Vec<String> {
        self.decoder.info().class_names.clone()
    }

    /// The task the model was trained on.
    #[getter]
    fn task(&self) -> String {
        self.decoder.info().task.clone()
    }

    /// Window length N.
    #[getter]
    fn window(&self) -> usize {
        self.decoder.window()
    }

    /// Neighbourhood field n of the WNFG.
    #[getter]
    fn n(&self) -> usize {
        self.decoder.info().n
    }

    /// Domain of the graph, "time" or "freq".
    #[getter]
    fn domain(&self) -> &'static str {
        self.decoder.info().domain.as_str()
    }

    /// Input scaling, "raw" or "standardize".
    #[getter]
    fn scaling(&self) -> &'static str {
        self.decoder.info().scaling.as_str()
    }

    /// ADMM pruning rate p (0 for dense).
    #[getter]
    fn pruning_rate(&self) -> f64 {
        self.decoder.info().pruning_rate
    }

    /// Class i → action `class_to_action[i]` (None: the class moves nowhere).
    #[getter]
    fn class_to_action(&self) -> Vec<Option<usize>> {
        self.decoder.info().class_to_action.clone()
    }

    /// (nonzero, total) entries of the pruned weight tensors.
    #[getter]
    fn nonzero_weights(&self) -> (usize, usize) {
        self.decoder.nonzero_weights()
    }

    /// The cross-validation confusion matrix (int64, rows true class), or None.
    #[getter]
    fn confusion<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<i64>>>> {
        let Some(rows) = &self.decoder.info().confusion else { return Ok(None) };
        let c = rows.len();
        let flat: Vec<i64> = rows.iter().flatten().map(|&v| v as i64).collect();
        if flat.len() != c * c {
            return Ok(None);
        }
        let arr = Array2::from_shape_vec((c, c), flat).map_err(DecoderError::new_err)?;
        Ok(Some(arr.into_pyarray(py)))
    }

    /// The stored metrics (cross-validation table, settings) as a dict.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?.call_method1("loads", (self.decoder.info().metrics.to_string(),))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let ctor = py.get_type::<Self>().getattr("from_bytes")?;
        let args = PyTuple::new(py, [PyBytes::new(py, &slf.get().bytes)])?;
        Ok((ctor, args))
    }

    fn __repr__(&self) -> String {
        let i = self.decoder.info();
        format!(
            "Decoder(task={:?}, classes={}, n={}, domain={:?}, pruning_rate={})",
            i.task,
            i.classes,
            i.n,
            i.domain.as_str(),
            i.pruning_rate
        )
    }
}

/// One decision of an `OnlineDecoder` (`eirl.Decision`).
#[pyclass(name = "Decision", module = "eirl", frozen)]
pub(crate) struct PyDecision {
    inner: eirl_graph::Decision,
}

#[pymethods]
impl PyDecision {
    /// The stream index one past the window's last sample (`window`, then `+ hop`, ...).
    #[getter]
    fn end(&self) -> u64 {
        self.inner.end
    }

    /// The decision's number (0, 1, ...).
    #[getter]
    fn index(&self) -> u64 {
        self.inner.index
    }

    /// The decoded class of the window.
    #[getter]
    fn window_class(&self) -> usize {
        self.inner.window_class
    }

    /// The window's logits (float32, shape (C,)).
    #[getter]
    fn logits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.inner.logits.clone().into_pyarray(py)
    }

    /// The plurality class of the run of `votes` windows this decision completes, else None.
    #[getter]
    fn command(&self) -> Option<usize> {
        self.inner.command
    }

    /// Seconds spent decoding and deciding (window copy, forward pass, vote), measured in Rust.
    #[getter]
    fn decode_time(&self) -> f64 {
        self.inner.decode.as_secs_f64()
    }

    fn __repr__(&self) -> String {
        let d = &self.inner;
        format!(
            "Decision(end={}, index={}, window_class={}, command={}, decode_time={:.3e})",
            d.end,
            d.index,
            d.window_class,
            d.command.map_or_else(|| "None".to_string(), |c| c.to_string()),
            d.decode.as_secs_f64()
        )
    }
}

/// The online decoder (`eirl.OnlineDecoder`): samples pushed in chunks, a decision every `hop`.
///
/// Shared between threads, its calls take turns: the state is behind a lock taken only with the
/// interpreter released (ARCHITECTURE.md, "Lock discipline"), and each push is one unit (its
/// samples are not interleaved with another thread's).
#[pyclass(name = "OnlineDecoder", module = "eirl", frozen)]
pub(crate) struct PyOnlineDecoder {
    online: Mutex<OnlineDecoder>,
    /// Reused between pushes (the samples of a chunk as float32); taken with `try_lock` only (a
    /// push that finds it taken uses a fresh buffer).
    buf: Mutex<Vec<f32>>,
}

/// Why a push stopped without decisions to return.
enum PushStop {
    Graph(Error),
    Interrupted,
    Poisoned,
}

impl PyOnlineDecoder {
    /// `f` on the decoder's state, the lock taken with the interpreter released.
    fn with<R: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut OnlineDecoder) -> R + Send) -> PyResult<R> {
        py.detach(|| self.online.lock().map(|mut o| f(&mut o)).map_err(|_| ())).map_err(|()| {
            invalid("the online decoder's state is poisoned by an earlier failure: build a new one")
        })
    }
}

/// The samples of a chunk (a 1-D real array or an (n, 1) column) as float32 into `buf`; any other
/// shape, or a dtype that is not int or float (bool, complex, object, str), is a `WindowError`.
fn chunk_samples(obj: &Bound<'_, PyAny>, buf: &mut Vec<f32>) -> PyResult<()> {
    let py = obj.py();
    if let Ok(a) = obj.cast::<PyArray1<f32>>()
        && let Ok(ro) = a.try_readonly()
        && let Ok(slice) = ro.as_slice()
    {
        buf.clear();
        buf.extend_from_slice(slice);
        return Ok(());
    }
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj,))
        .map_err(|e| WindowError::new_err(format!("samples are not a numeric array: {e}")))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f") {
        let dtype = arr.getattr("dtype")?.str()?.to_string();
        return Err(WindowError::new_err(format!(
            "samples have dtype {dtype}: push real numbers (int or float)"
        )));
    }
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    let arr = match shape.as_slice() {
        [_] => arr,
        [n, 1] => arr.call_method1("reshape", (*n,))?,
        _ => {
            return Err(WindowError::new_err(format!(
                "samples have shape ({}): push one channel, as a 1-D array (or an (n, 1) column)",
                shape.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ")
            )));
        }
    };
    let arr = np.call_method1("ascontiguousarray", (arr, "float32"))?.cast_into::<PyArray1<f32>>()?;
    buf.clear();
    buf.extend_from_slice(arr.readonly().as_slice()?);
    Ok(())
}

#[pymethods]
impl PyOnlineDecoder {
    /// An online decoder of `decoder`: a decision every `hop` samples once `decoder.window` have
    /// arrived, a command every `votes` decisions (their plurality class).
    #[new]
    #[pyo3(signature = (decoder, hop = 64, votes = 1))]
    fn new(decoder: &Bound<'_, PyDecoder>, hop: usize, votes: usize) -> PyResult<Self> {
        let online = OnlineDecoder::new(decoder.get().shared(), hop, votes).map_err(graph_err)?;
        Ok(Self { online: Mutex::new(online), buf: Mutex::new(Vec::new()) })
    }

    /// Feeds samples (1-D, any length, any real dtype) and returns the decisions they complete.
    /// A chunk with a NaN or infinite sample is refused whole (`WindowError`), changing nothing.
    /// Ctrl-C stops a long push (`KeyboardInterrupt`) after the samples decoded so far.
    fn push(&self, py: Python<'_>, samples: &Bound<'_, PyAny>) -> PyResult<Vec<PyDecision>> {
        let mut buf = self.buf.try_lock().map(|mut b| std::mem::take(&mut *b)).unwrap_or_default();
        chunk_samples(samples, &mut buf)?;
        let result = crate::interrupt::run(py, || {
            let Ok(mut online) = self.online.lock() else { return Err(PushStop::Poisoned) };
            // The whole chunk is checked first, then fed in slices with an interruption check
            // between them (the decisions are those of one push: the decoder is a stream).
            if let Some(i) = buf.iter().position(|v| !v.is_finite()) {
                let index = online.samples_seen() + i as u64;
                return Err(PushStop::Graph(Error::NonFiniteSample { index, value: buf[i] }));
            }
            let mut out = Vec::new();
            for slice in buf.chunks(PUSH_SLICE) {
                online
                    .push_with(slice, |d| out.push(PyDecision { inner: d.to_owned() }))
                    .map_err(PushStop::Graph)?;
                if eirl_gridworld::limits::check_interrupt().is_err() {
                    return Err(PushStop::Interrupted);
                }
            }
            Ok(out)
        });
        if let Ok(mut b) = self.buf.try_lock() {
            *b = buf;
        }
        match result? {
            Ok(out) => Ok(out),
            Err(PushStop::Graph(e)) => Err(graph_err(e)),
            Err(PushStop::Interrupted) => Err(crate::interrupt::interrupted()),
            Err(PushStop::Poisoned) => {
                Err(invalid("the online decoder's state is poisoned by an earlier failure: build a new one"))
            }
        }
    }

    /// Forgets every sample and vote (the next decision ends at `window` again).
    fn reset(&self, py: Python<'_>) -> PyResult<()> {
        self.with(py, OnlineDecoder::reset)
    }

    /// Samples between decisions.
    #[getter]
    fn hop(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |o| o.hop())
    }

    /// Windows per command.
    #[getter]
    fn votes(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |o| o.votes())
    }

    /// The decoder's window length N.
    #[getter]
    fn window(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |o| o.window())
    }

    /// Samples pushed so far.
    #[getter]
    fn samples_seen(&self, py: Python<'_>) -> PyResult<u64> {
        self.with(py, |o| o.samples_seen())
    }

    /// Decisions made so far.
    #[getter]
    fn decisions(&self, py: Python<'_>) -> PyResult<u64> {
        self.with(py, |o| o.decisions())
    }

    /// The `end` of the next decision.
    #[getter]
    fn next_end(&self, py: Python<'_>) -> PyResult<u64> {
        self.with(py, |o| o.next_end())
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        self.with(py, |o| {
            format!(
                "OnlineDecoder(hop={}, votes={}, window={}, samples_seen={})",
                o.hop(),
                o.votes(),
                o.window(),
                o.samples_seen()
            )
        })
    }
}

/// CSR pieces as numpy arrays: (indptr, indices, data).
type CsrArrays<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i32>>, Bound<'py, PyArray1<f32>>);

fn domain(name: &str) -> PyResult<Domain> {
    name.parse::<Domain>().map_err(invalid)
}

/// The WNFG of a window as CSR pieces `(indptr int64, indices int32, data float32)`.
#[pyfunction]
#[pyo3(signature = (window, n = 10, domain = "time"))]
fn wnfg<'py>(
    py: Python<'py>,
    window: &Bound<'py, PyAny>,
    n: usize,
    domain: &str,
) -> PyResult<CsrArrays<'py>> {
    let d = self::domain(domain)?;
    let w = vec1(window, "window")?;
    let a = py.detach(move || eirl_graph::wnfg(&w, n, d)).map_err(graph_err)?;
    let indptr: Vec<i64> = a.indptr.iter().map(|&p| p as i64).collect();
    let indices: Vec<i32> = a.indices.iter().map(|&j| j as i32).collect();
    Ok((indptr.into_pyarray(py), indices.into_pyarray(py), a.data.into_pyarray(py)))
}

/// The fused graph convolution h = θᵀA of the WNFG of a window (float32, length N), in O(N·n).
#[pyfunction]
#[pyo3(signature = (window, theta, n = 10, domain = "time"))]
fn graph_conv<'py>(
    py: Python<'py>,
    window: &Bound<'py, PyAny>,
    theta: &Bound<'py, PyAny>,
    n: usize,
    domain: &str,
) -> PyResult<Bound<'py, PyArray1<f32>>> {
    let d = self::domain(domain)?;
    let w = vec1(window, "window")?;
    let t = vec1(theta, "theta")?;
    let h = eirl_graph::graph_conv(&w, &t, n, d).map_err(graph_err)?;
    Ok(h.into_pyarray(py))
}

/// Registers this crate's classes, functions and exceptions on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDecoder>()?;
    m.add_class::<PyOnlineDecoder>()?;
    m.add_class::<PyDecision>()?;
    m.add_function(wrap_pyfunction!(wnfg, m)?)?;
    m.add_function(wrap_pyfunction!(graph_conv, m)?)?;
    Ok(())
}
