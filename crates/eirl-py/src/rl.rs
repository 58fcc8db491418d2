//! Bindings of `eirl-rl`.

use pyo3::prelude::*;

/// Registers this crate's classes, functions and exceptions on the module.
pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
