//! The one helper through which every long call into the core runs: it releases the GIL
//! and turns Ctrl-C (any exception a signal handler raises) into that exception.
//!
//! The core polls its stop flag from the calling thread once per `POLL_EVERY` units of
//! work (see `apmdp_core::stop`). At a poll, [`detached`]'s flag re-attaches to the
//! interpreter at most every [`CHECK_EVERY`] and runs the signal handlers
//! (`check_signals`); an exception they raise is kept, the flag reads raised from then
//! on, the core abandons the call, and the exception is raised in the caller. So Ctrl-C
//! ends a call within about `CHECK_EVERY` plus one poll interval (a few milliseconds of
//! work), at any moment of it.
//!
//! For tests there is a poll hook (`_core._set_poll_hook`): while one is set, every poll
//! re-attaches (no rate limit) and calls `hook(n)` with the poll's number in the call
//! (1, 2, ...) before running the signal handlers; an exception from the hook is treated
//! as one from a signal handler. A test can so raise `KeyboardInterrupt` (for instance
//! with `signal.raise_signal(signal.SIGINT)`) at an exact poll, with no timing involved.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use pyo3::prelude::*;

/// Signal handlers run at most this often during a call.
pub const CHECK_EVERY: Duration = Duration::from_millis(20);

static HOOK_SET: AtomicBool = AtomicBool::new(false);
static HOOK: Mutex<Option<Py<PyAny>>> = Mutex::new(None);

/// Runs `f` with the GIL released, handing it the stop flag to pass to the core.
///
/// Returns `f`'s result, or the exception a signal handler (or the test hook) raised
/// during the call; then `f`'s own result (the core's `Interrupted` error) is dropped.
pub fn detached<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: Send + FnOnce(&dyn Fn() -> bool) -> T,
    T: Send,
{
    let watch = SignalWatch::new();
    let out = py.detach(|| f(&|| watch.should_stop()));
    match watch.take_error() {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

/// The stop flag of one call.
struct SignalWatch {
    start: Instant,
    /// Nanoseconds since `start` at the latest check.
    last: AtomicU64,
    polls: AtomicU64,
    raised: AtomicBool,
    error: Mutex<Option<PyErr>>,
}

impl SignalWatch {
    fn new() -> Self {
        SignalWatch {
            start: Instant::now(),
            last: AtomicU64::new(0),
            polls: AtomicU64::new(0),
            raised: AtomicBool::new(false),
            error: Mutex::new(None),
        }
    }

    /// Polled by the core (from the thread that called into Rust, GIL released).
    fn should_stop(&self) -> bool {
        if self.raised.load(Ordering::Relaxed) {
            return true;
        }
        let hook = HOOK_SET.load(Ordering::Relaxed);
        let now = u64::try_from(self.start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        let last = self.last.load(Ordering::Relaxed);
        if !hook && now.saturating_sub(last) < CHECK_EVERY.as_nanos() as u64 {
            return false;
        }
        self.last.store(now, Ordering::Relaxed);
        let n = self.polls.fetch_add(1, Ordering::Relaxed) + 1;
        let checked = Python::attach(|py| {
            if hook {
                let h = HOOK
                    .lock()
                    .ok()
                    .and_then(|g| g.as_ref().map(|h| h.clone_ref(py)));
                if let Some(h) = h {
                    h.call1(py, (n,))?;
                }
            }
            py.check_signals()
        });
        match checked {
            Ok(()) => false,
            Err(e) => {
                if let Ok(mut slot) = self.error.lock() {
                    *slot = Some(e);
                }
                self.raised.store(true, Ordering::Relaxed);
                true
            }
        }
    }

    fn take_error(&self) -> Option<PyErr> {
        self.error.lock().ok().and_then(|mut e| e.take())
    }
}

/// Test hook: `hook(n)` is called at every poll of the core (n = 1, 2, ... within a call)
/// while it is set; `None` removes it.
#[pyfunction]
#[pyo3(name = "_set_poll_hook")]
pub fn set_poll_hook(hook: Option<Py<PyAny>>) -> PyResult<()> {
    let mut slot = HOOK
        .lock()
        .map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("poll hook lock poisoned"))?;
    HOOK_SET.store(hook.is_some(), Ordering::Relaxed);
    *slot = hook;
    Ok(())
}
