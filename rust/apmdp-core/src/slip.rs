//! The slip model of a grid world as CSR rows, from its deterministic successor table.
//!
//! Row `s * k + a` (state `s`, action `a` of `k`) reaches the successor of `a` with
//! probability `1 - slip` and the successor of each of `a`'s alternatives (the moves it
//! can slip into) with probability `slip / (number of alternatives)`. Outcomes that land
//! in the same state are merged, zero-probability outcomes are dropped and the successors
//! of a row are sorted. A merged probability is the first outcome's (in the order intended
//! move, then the alternatives in their order) plus the sum of the others, left to right:
//! the rounding of the numpy construction this replaced, so the rows are the same to the
//! bit.

use thiserror::Error;

use crate::stop::{Interrupted, Poller};

/// The most alternatives an action may have (a row has at most this many + 1 outcomes).
pub const MAX_ALTERNATIVES: usize = 15;

/// The rows of [`slip_csr`].
#[derive(Debug, Clone, PartialEq)]
pub struct SlipCsr {
    /// Entries of row `r`: `indptr[r]..indptr[r + 1]` (length `n * k + 1`).
    pub indptr: Vec<i64>,
    /// Successor of each entry (ascending within a row).
    pub indices: Vec<i32>,
    /// Probability of each entry.
    pub probs: Vec<f64>,
}

/// A bad argument of [`slip_csr`]; messages name the field, the index and the value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SlipError {
    /// The slip is not a probability.
    #[error("slip is {0}, expected a number in [0, 1]")]
    Slip(f64),
    /// The table's length is not a multiple of the number of actions, or there is no
    /// action.
    #[error("succ has length {len}, not a multiple of the {actions} actions (at least 1)")]
    Shape {
        /// The table's length.
        len: usize,
        /// The number of actions.
        actions: usize,
    },
    /// `alternatives` does not have one list per action, or a list is too long.
    #[error("alternatives[{index}] {what}")]
    Alternatives {
        /// The action (or the number of lists, for a wrong count).
        index: usize,
        /// What is wrong.
        what: String,
    },
    /// A successor is not a state.
    #[error("succ[{index}] is {value}, out of range [0, {n_states})")]
    Successor {
        /// The position in the table.
        index: usize,
        /// Its value.
        value: i64,
        /// The number of states.
        n_states: usize,
    },
    /// The caller's stop flag was raised.
    #[error("interrupted")]
    Interrupted,
}

impl From<Interrupted> for SlipError {
    fn from(_: Interrupted) -> Self {
        SlipError::Interrupted
    }
}

/// The slip model's rows (see the module documentation) of the successor table `succ`
/// (row-major, `n` states times `alternatives.len()` actions).
///
/// ```
/// use apmdp_core::slip_csr;
/// // Two cells side by side, actions west/east, each slipping into the other.
/// let csr = slip_csr(&[0, 1, 0, 1], &[vec![1], vec![0]], 0.25, &|| false).unwrap();
/// assert_eq!(csr.indptr, vec![0, 2, 4, 6, 8]);
/// assert_eq!(csr.indices, vec![0, 1, 0, 1, 0, 1, 0, 1]);
/// assert_eq!(csr.probs[..2], [0.75, 0.25]);
/// // with slip 0 every row is its intended move
/// let det = slip_csr(&[0, 1, 0, 1], &[vec![1], vec![0]], 0.0, &|| false).unwrap();
/// assert_eq!(det.indices, vec![0, 1, 0, 1]);
/// ```
pub fn slip_csr(
    succ: &[i32],
    alternatives: &[Vec<usize>],
    slip: f64,
    stop: &dyn Fn() -> bool,
) -> Result<SlipCsr, SlipError> {
    if !(0.0..=1.0).contains(&slip) {
        return Err(SlipError::Slip(slip));
    }
    let k = alternatives.len();
    if k == 0 || succ.len() % k != 0 {
        return Err(SlipError::Shape {
            len: succ.len(),
            actions: k,
        });
    }
    for (a, alts) in alternatives.iter().enumerate() {
        if alts.is_empty() {
            return Err(SlipError::Alternatives {
                index: a,
                what: "is empty: no move to slip into".into(),
            });
        }
        if alts.len() > MAX_ALTERNATIVES {
            return Err(SlipError::Alternatives {
                index: a,
                what: format!("has {} actions, at most {MAX_ALTERNATIVES}", alts.len()),
            });
        }
        if let Some(&b) = alts.iter().find(|&&b| b >= k) {
            return Err(SlipError::Alternatives {
                index: a,
                what: format!("names action {b}, out of range [0, {k})"),
            });
        }
    }
    let n = succ.len() / k;
    if let Some((index, &value)) = succ
        .iter()
        .enumerate()
        .find(|(_, &t)| t < 0 || t as usize >= n)
    {
        return Err(SlipError::Successor {
            index,
            value: value as i64,
            n_states: n,
        });
    }
    let poll = Poller::new(stop);
    let stay = 1.0 - slip;
    let each: Vec<f64> = alternatives
        .iter()
        .map(|alts| slip / alts.len() as f64)
        .collect();
    let width = alternatives.iter().map(Vec::len).max().unwrap_or(0) + 1;
    let mut indptr = Vec::with_capacity(succ.len() + 1);
    let mut indices = Vec::with_capacity(succ.len() * width.min(4));
    let mut probs = Vec::with_capacity(succ.len() * width.min(4));
    indptr.push(0i64);
    // one row's outcomes: (target, position, probability), sorted by (target, position)
    let mut out: Vec<(i32, usize, f64)> = Vec::with_capacity(width);
    for s in 0..n {
        poll.tick(k * width)?;
        let row = &succ[s * k..(s + 1) * k];
        for (a, alts) in alternatives.iter().enumerate() {
            out.clear();
            out.push((row[a], 0, stay));
            if slip > 0.0 {
                for (pos, &b) in alts.iter().enumerate() {
                    out.push((row[b], pos + 1, each[a]));
                }
            }
            out.sort_unstable_by_key(|&(t, pos, _)| (t, pos));
            let mut i = 0;
            while i < out.len() {
                let t = out[i].0;
                let first = out[i].2;
                let mut rest = 0.0;
                i += 1;
                while i < out.len() && out[i].0 == t {
                    rest += out[i].2;
                    i += 1;
                }
                let sum = first + rest;
                if sum > 0.0 {
                    indices.push(t);
                    probs.push(sum);
                }
            }
            indptr.push(indices.len() as i64);
        }
    }
    Ok(SlipCsr {
        indptr,
        indices,
        probs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merges_sorts_and_drops() {
        // cell 0's actions: 0 -> 2, 1 -> 0, 2 -> 2 (action 0 slips into 1 and 2)
        let succ = [2, 0, 2, 1, 1, 1, 2, 2, 2];
        let alts = vec![vec![1, 2], vec![0], vec![0]];
        let csr = slip_csr(&succ, &alts, 0.2, &|| false).unwrap();
        assert_eq!(&csr.indptr[..4], &[0, 2, 4, 5]);
        // row 0: intended 2 (0.8), slips to 0 (0.1) and 2 (0.1): {0: 0.1, 2: 0.8 + 0.1}
        // (three outcomes in one state: the first plus the sum of the others)
        assert_eq!(&csr.indices[..2], &[0, 2]);
        assert_eq!(csr.probs[0], 0.1);
        assert_eq!(csr.probs[1], 0.8 + 0.1);
        // row 1: intended 0 (0.8), slip to 2 (0.2)
        assert_eq!(&csr.indices[2..4], &[0, 2]);
        assert_eq!(&csr.probs[2..4], &[0.8, 0.2]);
        // row 2: intended 2 (0.8), slip to 2 (action 0's successor): merged
        assert_eq!(
            (csr.indptr[3], csr.indices[4], csr.probs[4]),
            (5, 2, 0.8 + 0.2)
        );
        // slip 1: the intended move's zero probability is dropped
        let all = slip_csr(&succ, &alts, 1.0, &|| false).unwrap();
        assert_eq!(&all.indices[..all.indptr[1] as usize], &[0, 2]);
        assert_eq!(&all.probs[..2], &[0.5, 0.5]);
    }

    #[test]
    fn merged_probability_is_the_first_plus_the_sum_of_the_others() {
        // action 0 of state 0 stays (0.95) and slips into actions 1, 1 (staying too) and
        // 2, 2 (to state 1), 0.0125 each
        let succ = [0, 0, 1, 1, 1, 1];
        let alts = vec![vec![1, 1, 2, 2], vec![0], vec![0]];
        let csr = slip_csr(&succ, &alts, 0.05, &|| false).unwrap();
        let (a, b) = (1.0 - 0.05, 0.05 / 4.0);
        assert_eq!(&csr.indices[..2], &[0, 1]);
        assert_eq!(csr.probs[0], a + (b + b));
        assert_ne!(a + (b + b), (a + b) + b);
    }

    #[test]
    fn errors_name_the_value() {
        let alts = vec![vec![1], vec![0]];
        let e = slip_csr(&[0, 1, 0], &alts, 0.1, &|| false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "succ has length 3, not a multiple of the 2 actions (at least 1)"
        );
        let e = slip_csr(&[0, 1, 0, 2], &alts, 0.1, &|| false).unwrap_err();
        assert_eq!(e.to_string(), "succ[3] is 2, out of range [0, 2)");
        let e = slip_csr(&[0, 1, 0, 1], &alts, 1.5, &|| false).unwrap_err();
        assert_eq!(e.to_string(), "slip is 1.5, expected a number in [0, 1]");
        let e = slip_csr(&[0, 1, 0, 1], &[vec![1], vec![2]], 0.1, &|| false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "alternatives[1] names action 2, out of range [0, 2)"
        );
        let e = slip_csr(&[0, 0], &[vec![1], vec![]], 0.1, &|| false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "alternatives[1] is empty: no move to slip into"
        );
        let e = slip_csr(&[0, 0], &alts, f64::NAN, &|| false).unwrap_err();
        assert!(e.to_string().starts_with("slip is NaN"));
    }

    #[test]
    fn stop_flag_interrupts() {
        let succ: Vec<i32> = (0..200_000).map(|i| i / 2).collect();
        let alts = vec![vec![1], vec![0]];
        let e = slip_csr(&succ, &alts, 0.1, &|| true).unwrap_err();
        assert_eq!(e, SlipError::Interrupted);
    }
}
