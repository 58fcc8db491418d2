//! Ctrl-C during long native calls.
//!
//! [`run`] runs a call (no Python inside) on a helper thread with the GIL released, with a stop
//! flag the core crates' long loops check ([`eirl_gridworld::limits::check_interrupt`]); the
//! calling thread waits, waking every 50 ms to run Python's signal handlers
//! (`Python::check_signals`, the GIL re-acquired briefly). When one raises (Ctrl-C gives
//! `KeyboardInterrupt`), the flag is set, the call stops at its next check, and the exception is
//! raised in place of the result.

use eirl_gridworld::limits;
use pyo3::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How often the waiting thread looks for signals.
const POLL: Duration = Duration::from_millis(50);

/// Runs `f` interruptibly (see the module docs); its result, or the signal handler's exception.
pub(crate) fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    let flag = Arc::new(AtomicBool::new(false));
    let (result, raised) = py.detach(|| {
        let caller = std::thread::current();
        std::thread::scope(|scope| {
            let worker_flag = Arc::clone(&flag);
            let worker = scope.spawn(move || {
                let r = limits::with_stop_flag(worker_flag, f);
                caller.unpark();
                r
            });
            let mut raised: Option<PyErr> = None;
            while !worker.is_finished() {
                std::thread::park_timeout(POLL);
                if raised.is_none()
                    && !worker.is_finished()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    flag.store(true, Ordering::Relaxed);
                    raised = Some(e);
                }
            }
            match worker.join() {
                Ok(r) => (r, raised),
                Err(panic) => std::panic::resume_unwind(panic),
            }
        })
    });
    match raised {
        Some(e) => Err(e),
        None => Ok(result),
    }
}

/// The exception for an [`eirl_gridworld::Error::Interrupted`] that [`run`] did not replace.
pub(crate) fn interrupted() -> PyErr {
    pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted")
}
