//! Python bindings of EIRL: the `eirl._eirl` extension module.
//!
//! The only crate that knows Python. One binding file per core crate; errors map onto the
//! exception hierarchy of [`errors`].
#![forbid(unsafe_code)]

use pyo3::prelude::*;

mod channel;
mod errors;
mod graph;
mod gridworld;
mod interrupt;
mod irl;
mod mce;
mod rl;
mod stream;
mod transfer;

/// The `eirl._eirl` extension module.
#[pymodule]
fn _eirl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    gridworld::register(m)?;
    rl::register(m)?;
    irl::register(m)?;
    mce::register(m)?;
    graph::register(m)?;
    channel::register(m)?;
    transfer::register(m)?;
    stream::register(m)?;
    Ok(())
}
