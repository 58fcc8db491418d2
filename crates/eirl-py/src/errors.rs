//! The Python exception hierarchy.
//!
//! Declared once, in Python source below, so that bad-input classes can inherit from both
//! `EirlError` and `ValueError`; the classes are created when the module is initialised and
//! looked up by name when a Rust error is converted ([`err`]). Binding files map each Rust error
//! variant to one of these names; none raises a bare `Exception` or lets a panic through.

use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyModule, PyType};

/// The hierarchy. Add a class with one line; keep the docstrings short.
const HIERARCHY: &std::ffi::CStr = cr#"
class EirlError(Exception):
    """Base class of every error raised by EIRL."""

class InvalidInputError(EirlError, ValueError):
    """An argument EIRL cannot use (wrong shape, range, type or value)."""

class TooLargeError(InvalidInputError, MemoryError):
    """A size over EIRL's size policy, or more than the memory available; names size and limit."""

class MapError(InvalidInputError):
    """A malformed or unknown map, or an impossible random-map request."""

class GridWorldError(InvalidInputError):
    """Bad grid-world input: an action, state, path or parameter out of range."""

class PlanningError(EirlError):
    """A planner or learner could not produce a result (for example no path to the goal)."""

class DemonstrationError(InvalidInputError):
    """A demonstration that the map or the dynamics cannot produce."""

class McapError(InvalidInputError):
    """A missing, truncated or corrupt MCAP demonstration file."""

class SolverError(EirlError):
    """The convex solver did not reach a solved status (infeasible, numerical trouble...)."""

class DecoderError(EirlError):
    """Base class of EEG-decoder errors."""

class ModelFileError(DecoderError, ValueError):
    """A missing, corrupt or mis-shaped decoder model file."""

class WindowError(DecoderError, ValueError):
    """An EEG window of the wrong length or with non-finite samples."""
"#;

static CLASSES: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

fn classes(py: Python<'_>) -> PyResult<&Bound<'_, PyModule>> {
    CLASSES
        .get_or_try_init(py, || {
            PyModule::from_code(py, HIERARCHY, c"eirl/_errors.py", c"eirl._errors").map(Bound::unbind)
        })
        .map(|m| m.bind(py))
}

/// An exception of class `name` (one of [`HIERARCHY`]) with message `msg`.
pub fn err(py: Python<'_>, name: &str, msg: impl std::fmt::Display) -> PyErr {
    let msg = msg.to_string();
    match classes(py).and_then(|m| m.getattr(name)).and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from))
    {
        Ok(cls) => PyErr::from_type(cls, msg),
        Err(e) => e,
    }
}

/// Registers every class of the hierarchy on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let module = classes(py)?;
    for (name, value) in module.dict().iter() {
        let name: String = name.extract()?;
        if value.is_instance_of::<PyType>() && !name.starts_with('_') {
            value.setattr("__module__", "eirl")?;
            m.add(name.as_str(), value)?;
        }
    }
    Ok(())
}
