//! The size policy and the interruption hook, shared by the crates above this one.
//!
//! **Sizes.** Every size a caller gives (a map side, a count of operators, trials, votes, a step
//! limit) is checked with checked arithmetic against the limits below *before* anything is
//! allocated, and buffers sized from outside are reserved with `try_reserve`, so that a request
//! too large for memory is an [`Error::SizeLimit`] or [`Error::OutOfMemory`] naming the size and
//! the limit, never an abort. The limits (ARCHITECTURE.md, "Size policy") are far above every
//! size the project uses and far below what would exhaust a machine's memory.
//!
//! **Interruption.** Long loops (Q-learning steps, rollouts, the exact evaluation's steps) call
//! [`check_interrupt`] every [`INTERRUPT_EVERY`] units of work; it returns [`Error::Interrupted`]
//! once the stop flag installed on this thread with [`with_stop_flag`] is set. The caller runs
//! the work on a helper thread with a flag and sets it when it wants the work stopped (the
//! Python binding does so on Ctrl-C). Without a flag a check is one thread-local read.

use crate::error::{Error, Result};
use std::cell::RefCell;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The largest map, in cells (`rows × cols`): 4,194,304 (for example 2048 × 2048). The exact
/// model reserves up to 20 entries (12 bytes each) per state-action, about 1 GiB at this size;
/// the largest map the project times is 1024 × 1024.
pub const MAX_CELLS: usize = 1 << 22;
/// The largest single buffer sized from a caller's numbers (dense features, a demonstration
/// set's steps): 1 GiB.
pub const MAX_BUFFER_BYTES: usize = 1 << 30;
/// The most trajectories in one demonstration set (simulated or read from a file): 16,777,216.
pub const MAX_TRAJECTORIES: usize = 1 << 24;
/// The most steps one recorded trajectory may hold (a rollout, a demonstration): 67,108,864
/// (about 600 MB of states and actions). A step limit may be larger — evaluations do not store
/// the steps — but a rollout that reaches this length is an error.
pub const MAX_TRAJECTORY_STEPS: usize = 1 << 26;
/// The most decoded windows per command (majority vote): 65,536.
pub const MAX_VOTES: usize = 1 << 16;
/// The largest reward magnitude accepted (a schedule value or a per-state reward): 1e100. A value
/// or Q table then stays finite (|Q| ≤ |r| × steps ≪ f64::MAX) where the learners assume so;
/// rewards near 1e308 overflowed to ±inf and NaN.
pub const MAX_REWARD: f64 = 1e100;
/// How many units of work (steps, episodes) a long loop may do between two interruption checks.
pub const INTERRUPT_EVERY: usize = 1 << 20;

/// `Err(SizeLimit)` unless `size <= limit`.
///
/// # Errors
/// [`Error::SizeLimit`] naming `what`, the size and the limit.
pub fn check_size(what: &'static str, size: u128, limit: usize) -> Result<()> {
    if size <= limit as u128 {
        Ok(())
    } else {
        Err(Error::SizeLimit { what, size: size.to_string(), limit: limit.to_string() })
    }
}

/// `a × b`, checked against `limit` (no wrap-around: the product is computed in 128 bits).
///
/// # Errors
/// [`Error::SizeLimit`] when the product exceeds `limit`.
pub fn checked_product(what: &'static str, a: usize, b: usize, limit: usize) -> Result<usize> {
    let p = a as u128 * b as u128;
    check_size(what, p, limit)?;
    Ok(p as usize)
}

/// An empty vector with room for `len` elements of `T`: checked against [`MAX_BUFFER_BYTES`]
/// and reserved with `try_reserve_exact`, so a size too large is an error, not an abort.
///
/// # Errors
/// [`Error::SizeLimit`] over the byte limit; [`Error::OutOfMemory`] when the allocation fails.
pub fn try_vec<T>(what: &'static str, len: usize) -> Result<Vec<T>> {
    let bytes = len as u128 * std::mem::size_of::<T>() as u128;
    if bytes > MAX_BUFFER_BYTES as u128 {
        return Err(Error::SizeLimit {
            what,
            size: format!("{len} elements ({bytes} bytes)"),
            limit: format!("{MAX_BUFFER_BYTES} bytes"),
        });
    }
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| Error::OutOfMemory { what, bytes: bytes.to_string() })?;
    Ok(v)
}

/// A vector of `len` copies of `value`, allocated as [`try_vec`] does.
///
/// # Errors
/// As [`try_vec`].
pub fn try_filled<T: Clone>(what: &'static str, len: usize, value: T) -> Result<Vec<T>> {
    let mut v = try_vec(what, len)?;
    v.resize(len, value);
    Ok(v)
}

/// Makes room for one more element in `v`, growing it by doubling with `try_reserve`, and fails
/// once it holds `limit` elements. For vectors whose final length is not known in advance.
///
/// # Errors
/// [`Error::SizeLimit`] at `limit` elements; [`Error::OutOfMemory`] when growing fails.
pub fn try_grow<T>(what: &'static str, v: &mut Vec<T>, limit: usize) -> Result<()> {
    if v.len() >= limit {
        return Err(Error::SizeLimit { what, size: format!("more than {limit}"), limit: limit.to_string() });
    }
    if v.len() < v.capacity() {
        return Ok(());
    }
    let extra = v.len().max(16).min(limit - v.len());
    v.try_reserve(extra).map_err(|_| Error::OutOfMemory {
        what,
        bytes: ((v.len() + extra) as u128 * std::mem::size_of::<T>() as u128).to_string(),
    })
}

thread_local! {
    static STOP: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// Runs `f` with `flag` as this thread's stop flag: while `f` runs, [`check_interrupt`] returns
/// [`Error::Interrupted`] once another thread has set the flag. The previous flag is restored
/// afterwards (also when `f` panics). The Python binding runs each long call on a helper thread
/// this way and sets the flag when Ctrl-C arrives.
pub fn with_stop_flag<R>(flag: Arc<AtomicBool>, f: impl FnOnce() -> R) -> R {
    struct Restore(Option<Arc<AtomicBool>>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let old = self.0.take();
            STOP.with(|h| *h.borrow_mut() = old);
        }
    }
    let old = STOP.with(|h| h.borrow_mut().replace(flag));
    let _restore = Restore(old);
    f()
}

/// This thread's stop flag, for work spread over other threads (a parallel loop checks
/// [`stopped`] on it).
pub fn stop_flag() -> Option<Arc<AtomicBool>> {
    STOP.with(|h| h.borrow().clone())
}

/// Whether `flag` (from [`stop_flag`]) is set.
#[inline]
pub fn stopped(flag: Option<&Arc<AtomicBool>>) -> bool {
    flag.is_some_and(|f| f.load(Ordering::Relaxed))
}

/// `Err(Interrupted)` once this thread's stop flag is set; `Ok` without one.
///
/// # Errors
/// [`Error::Interrupted`].
pub fn check_interrupt() -> Result<()> {
    if STOP.with(|h| stopped(h.borrow().as_ref())) { Err(Error::Interrupted) } else { Ok(()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_checked_without_wrapping() {
        assert!(checked_product("map", 1 << 32, 1 << 32, MAX_CELLS).is_err());
        assert_eq!(checked_product("map", 8, 8, MAX_CELLS).unwrap(), 64);
        let e = try_vec::<f64>("features", usize::MAX / 2).unwrap_err();
        assert!(matches!(e, Error::SizeLimit { .. }) && e.to_string().contains("features"), "{e}");
        assert_eq!(try_filled("x", 3, 1u8).unwrap(), vec![1, 1, 1]);
        let mut v: Vec<u8> = Vec::new();
        for _ in 0..40 {
            try_grow("steps", &mut v, 40).unwrap();
            v.push(0);
        }
        assert!(matches!(try_grow("steps", &mut v, 40), Err(Error::SizeLimit { .. })));
    }

    #[test]
    fn the_stop_flag_stops_and_is_restored() {
        assert!(check_interrupt().is_ok() && stop_flag().is_none());
        let flag = Arc::new(AtomicBool::new(false));
        let r = with_stop_flag(flag.clone(), || {
            let before = check_interrupt();
            flag.store(true, Ordering::Relaxed);
            (before, check_interrupt(), stopped(stop_flag().as_ref()))
        });
        assert_eq!(r, (Ok(()), Err(Error::Interrupted), true));
        assert!(check_interrupt().is_ok() && stop_flag().is_none());
    }
}
