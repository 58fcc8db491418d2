//! The Python exception hierarchy and every converter of a core crate's error to it.
//!
//! The hierarchy is declared once, in Python source below, so that bad-input classes can inherit
//! from both `EirlError` and `ValueError`. Each class has a Rust type of the same name
//! ([`InvalidInputError`], [`WindowError`], …) whose `new_err` raises it, so a binding names the
//! class by type and a misspelt one does not compile; [`register`] fails the import if a type has
//! no class in the hierarchy. The converters ([`gridworld_err`], [`rl_err`], [`irl_err`],
//! [`graph_err`]) map each core error variant to one class; none raises a bare `Exception` or
//! lets a panic through.

use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyModule, PyType};
use std::fmt::Display;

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

/// The class `name` of the hierarchy.
fn class<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyType>> {
    classes(py)?.getattr(name)?.cast_into::<PyType>().map_err(PyErr::from)
}

/// One Rust type per class of [`HIERARCHY`], with `new_err(msg)` as pyo3's own exceptions.
macro_rules! exceptions {
    ($($name:ident),* $(,)?) => {
        $(
            #[doc = concat!("The Python exception `eirl.", stringify!($name), "`.")]
            #[allow(dead_code, reason = "every class has a type; not every one is raised directly")]
            pub(crate) struct $name;

            #[allow(dead_code, reason = "every class has a type; not every one is raised directly")]
            impl $name {
                /// This exception with message `msg`.
                pub(crate) fn new_err(msg: impl Display) -> PyErr {
                    let msg = msg.to_string();
                    Python::attach(|py| match class(py, stringify!($name)) {
                        Ok(cls) => PyErr::from_type(cls, msg),
                        Err(e) => e,
                    })
                }
            }
        )*

        /// The names of the typed classes (each must be in the hierarchy).
        const TYPED: &[&str] = &[$(stringify!($name)),*];
    };
}

exceptions!(
    EirlError,
    InvalidInputError,
    TooLargeError,
    MapError,
    GridWorldError,
    PlanningError,
    DemonstrationError,
    McapError,
    SolverError,
    DecoderError,
    ModelFileError,
    WindowError,
);

/// An [`InvalidInputError`] with message `msg` (the commonest class).
pub(crate) fn invalid(msg: impl Display) -> PyErr {
    InvalidInputError::new_err(msg)
}

/// A grid-world error as `MapError`, `TooLargeError` or `GridWorldError` (an interrupt as
/// `KeyboardInterrupt`).
pub(crate) fn gridworld_err(e: eirl_gridworld::Error) -> PyErr {
    use eirl_gridworld::Error;
    match e {
        Error::Interrupted => crate::interrupt::interrupted(),
        Error::EmptyMap
        | Error::RaggedRow { .. }
        | Error::UnknownTile { .. }
        | Error::StartCount { .. }
        | Error::NoGoal
        | Error::UnknownMap(_)
        | Error::BadMapSpec { .. }
        | Error::MapFile { .. }
        | Error::Unsolvable { .. } => MapError::new_err(e),
        Error::SizeLimit { .. } | Error::OutOfMemory { .. } => TooLargeError::new_err(e),
        _ => GridWorldError::new_err(e),
    }
}

/// An `eirl-rl` error: bad input → `InvalidInputError` (or the grid world's class), no path or no
/// convergence → `PlanningError`.
pub(crate) fn rl_err(e: eirl_rl::Error) -> PyErr {
    use eirl_rl::Error;
    match e {
        Error::GridWorld(g) => gridworld_err(g),
        Error::Unreachable { .. } | Error::NotConverged { .. } | Error::IllConditioned { .. } => {
            PlanningError::new_err(e)
        }
        _ => invalid(e),
    }
}

/// An `eirl-irl` error: bad demonstrations → `DemonstrationError`, bad files → `McapError`, a
/// solver status other than solved → `SolverError`, no convergence → `PlanningError`, a bad EEG
/// window or recording → `WindowError`, other bad input → `InvalidInputError`.
pub(crate) fn irl_err(e: eirl_irl::Error) -> PyErr {
    use eirl_irl::Error;
    match e {
        Error::GridWorld(g) => gridworld_err(g),
        Error::Rl(r) => rl_err(r),
        Error::InvalidTrajectory { .. } | Error::NoDemonstrations { .. } | Error::BadActionLetter { .. } => {
            DemonstrationError::new_err(e)
        }
        Error::Mcap { .. } | Error::Io { .. } => McapError::new_err(e),
        Error::Solver { .. } | Error::SolverSetup { .. } | Error::Diverged { .. } => SolverError::new_err(e),
        Error::NotConverged { .. } => PlanningError::new_err(e),
        Error::BadWindow { .. } => WindowError::new_err(e),
        _ => invalid(e),
    }
}

/// An `eirl-graph` error: a bad window or batch → `WindowError`, a bad argument →
/// `InvalidInputError`, a size over the policy → `TooLargeError`, anything else of a model file →
/// `ModelFileError`.
pub(crate) fn graph_err(e: eirl_graph::Error) -> PyErr {
    use eirl_graph::Error;
    match e {
        Error::WindowLength { .. }
        | Error::BatchLength { .. }
        | Error::NonFinite { .. }
        | Error::NonFiniteSample { .. } => WindowError::new_err(e),
        Error::Field { .. } | Error::ThetaLength { .. } | Error::Domain(_) | Error::Setting { .. } => {
            invalid(e)
        }
        Error::TooLarge { .. } => TooLargeError::new_err(e),
        _ => ModelFileError::new_err(e),
    }
}

/// Registers every class of the hierarchy on the module (failing if a typed class is missing).
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    for name in TYPED {
        class(py, name)?;
    }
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
