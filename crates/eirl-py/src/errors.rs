//! The Python exception hierarchy: `EirlError` and one subclass per crate error; bad input
//! raises subclasses that are also `ValueError`s.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(_eirl, EirlError, PyException, "Base class of every error raised by EIRL.");

/// Registers the exception classes on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("EirlError", py.get_type::<EirlError>())?;
    Ok(())
}
