//! Cooperative interruption: every long loop of the core polls the caller's stop flag.
//!
//! Functions that can run long take `stop: &dyn Fn() -> bool`. The core calls it from the
//! calling thread (never from a worker thread) once per [`POLL_EVERY`] units of work
//! (states expanded, rows scanned, entries copied, states updated), so that a raised flag
//! ends the call within a few milliseconds at any moment: product construction, the graph
//! analyses, reordering, every sweep (also in the middle of one) and plan extraction.
//! Parallel sections run in blocks, with a poll between blocks. Once the flag has been seen
//! raised, the call returns [`Interrupted`] (as `ModelError::Interrupted` or
//! `SolveError::Interrupted`) and no partial result. A small call may never poll at all.
//!
//! The flag is a closure so that a binding can do its own checks at poll time (the Python
//! binding re-attaches to the interpreter there, at most every 20 ms, and runs the signal
//! handlers); a Rust caller typically loads an atomic:
//!
//! ```
//! use std::sync::atomic::{AtomicBool, Ordering};
//! use apmdp_core::{solve, Mdp, Objective, Options, Problem, SolveError};
//! let n = 300_000usize;
//! let succ: Vec<i64> = (0..n as i64).map(|s| (s + 1) % n as i64).collect();
//! let mdp = Mdp::from_successors(1, &succ, None).unwrap();
//! let mut target = vec![false; n];
//! target[0] = true;
//! let problem = Problem { target: Some(&target), avoid: None, start: None };
//! let flag = AtomicBool::new(true); // raised (by another thread, a signal handler, ...)
//! let stop = || flag.load(Ordering::Relaxed);
//! let err = solve(&mdp, Objective::MinCost, &problem, &Options::default(), &stop).unwrap_err();
//! assert_eq!(err, SolveError::Interrupted);
//! ```

use std::cell::Cell;

use thiserror::Error;

/// Long loops poll the stop flag once per this many units of work.
pub const POLL_EVERY: usize = 1 << 16;

/// The caller's stop flag was raised: the call was abandoned and has no result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
#[error("interrupted: the caller's stop flag was raised")]
pub struct Interrupted;

/// The stop flag of one call with its work counter (used on the calling thread only).
pub(crate) struct Poller<'a> {
    stop: &'a dyn Fn() -> bool,
    left: Cell<usize>,
    raised: Cell<bool>,
    polls: Cell<u64>,
}

impl<'a> Poller<'a> {
    pub(crate) fn new(stop: &'a dyn Fn() -> bool) -> Self {
        Poller {
            stop,
            left: Cell::new(POLL_EVERY),
            raised: Cell::new(false),
            polls: Cell::new(0),
        }
    }

    /// Counts `work` units; polls the flag when [`POLL_EVERY`] units have accumulated.
    #[inline(always)]
    pub(crate) fn tick(&self, work: usize) -> Result<(), Interrupted> {
        let left = self.left.get();
        if left > work {
            self.left.set(left - work);
            Ok(())
        } else {
            self.left.set(POLL_EVERY);
            self.check()
        }
    }

    /// Polls the flag now (sticky: once raised, always raised).
    #[cold]
    #[inline(never)]
    pub(crate) fn check(&self) -> Result<(), Interrupted> {
        if !self.raised.get() {
            self.polls.set(self.polls.get() + 1);
            if (self.stop)() {
                self.raised.set(true);
            }
        }
        if self.raised.get() {
            Err(Interrupted)
        } else {
            Ok(())
        }
    }

    /// Polls once per [`POLL_EVERY`] iterations of a loop over `i = 0, 1, 2, ...`.
    #[inline(always)]
    pub(crate) fn at(&self, i: usize) -> Result<(), Interrupted> {
        if i % POLL_EVERY == 0 {
            self.tick(POLL_EVERY)
        } else {
            Ok(())
        }
    }

    /// How often the flag was polled so far.
    #[cfg(test)]
    pub(crate) fn polls(&self) -> u64 {
        self.polls.get()
    }
}

/// Runs `f` on consecutive blocks of `0..len` (`block` items each), polling between
/// blocks: a sequential frame for parallel work.
pub(crate) fn in_blocks(
    len: usize,
    block: usize,
    p: &Poller<'_>,
    mut f: impl FnMut(usize, usize),
) -> Result<(), Interrupted> {
    let mut a = 0;
    while a < len {
        let b = (a + block).min(len);
        p.tick(b - a)?;
        f(a, b);
        a = b;
    }
    Ok(())
}

/// `(0..len).map(f).collect()`, polling once per block of [`POLL_EVERY`] items.
pub(crate) fn collect<T>(
    len: usize,
    p: &Poller<'_>,
    mut f: impl FnMut(usize) -> T,
) -> Result<Vec<T>, Interrupted> {
    let mut out = Vec::with_capacity(len);
    in_blocks(len, POLL_EVERY, p, |a, b| out.extend((a..b).map(&mut f)))?;
    Ok(out)
}

/// `(0..len).map(f).collect()` polling the caller's stop flag once per block of
/// [`POLL_EVERY`] items: a long conversion of a model's arrays (for a binding) that stops
/// when asked.
///
/// ```
/// use apmdp_core::collect_with_stop;
/// assert_eq!(collect_with_stop(3, |i| i * 2, &|| false), Ok(vec![0, 2, 4]));
/// assert!(collect_with_stop(1 << 20, |i| i, &|| true).is_err());
/// ```
pub fn collect_with_stop<T>(
    len: usize,
    f: impl FnMut(usize) -> T,
    stop: &dyn Fn() -> bool,
) -> Result<Vec<T>, Interrupted> {
    collect(len, &Poller::new(stop), f)
}

/// `vec![value; len]`, written in blocks with a poll between blocks: a large array's pages
/// are first touched here (which can take long on a loaded machine), not at random later.
pub(crate) fn filled<T: Clone>(
    len: usize,
    value: T,
    p: &Poller<'_>,
) -> Result<Vec<T>, Interrupted> {
    let mut out = Vec::with_capacity(len);
    in_blocks(len, POLL_EVERY, p, |_, b| out.resize(b, value.clone()))?;
    Ok(out)
}

/// `src.to_vec()`, copied in blocks with a poll between blocks.
pub(crate) fn copied<T: Copy>(src: &[T], p: &Poller<'_>) -> Result<Vec<T>, Interrupted> {
    let mut out = Vec::with_capacity(src.len());
    in_blocks(src.len(), POLL_EVERY, p, |a, b| {
        out.extend_from_slice(&src[a..b])
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polls_once_per_block_of_work() {
        let calls = Cell::new(0u32);
        let stop = || {
            calls.set(calls.get() + 1);
            false
        };
        let p = Poller::new(&stop);
        for _ in 0..3 * POLL_EVERY {
            p.tick(1).unwrap();
        }
        assert_eq!(calls.get(), 3);
        assert_eq!(p.polls(), 3);
        p.tick(10 * POLL_EVERY).unwrap();
        assert_eq!(calls.get(), 4);
    }

    #[test]
    fn raised_flag_is_sticky() {
        let calls = Cell::new(0u32);
        let stop = || {
            calls.set(calls.get() + 1);
            true
        };
        let p = Poller::new(&stop);
        assert_eq!(p.check(), Err(Interrupted));
        assert_eq!(p.tick(POLL_EVERY), Err(Interrupted));
        assert_eq!(p.check(), Err(Interrupted));
        assert_eq!(calls.get(), 1);
    }
}
