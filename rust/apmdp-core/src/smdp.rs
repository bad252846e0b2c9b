//! The hybrid semi-MDP of one automaton edge over a world MDP, assembled in one call.
//!
//! AP-MDP on a slippery world (`apmdp.plan.slippery` in the Python package) solves each
//! automaton edge on a model whose states are
//!
//! * state [`TARGET`] (a goal cell reached) and state [`FAILURE`], one self-loop each;
//! * states `2..base`: abstract states (a pure room), whose rows are *options*: one row
//!   per option, its cost the option's mean steps, its successors the states of the
//!   option's exit cells with their probabilities (exit cell `-1`: the failure); an
//!   abstract state without any option gets one row to the failure;
//! * states `base..base + expanded.len()`: world states (cells), each with all its world
//!   rows, or only the one it follows.
//!
//! A world state's successor `c` becomes the state `state_of[c]`; the entries keep the
//! world's order (duplicates are not merged; zero-probability exits are dropped).
//! [`semi_mdp`] builds this model directly (the world's rows are valid already) and checks
//! what it adds: the options' exits (probabilities in `[0, 1]` summing to 1 within
//! [`ROW_SUM_TOL`]) and costs (finite).

use thiserror::Error;

use crate::mdp::{Mdp, Transitions, MAX_IDS, ROW_SUM_TOL};
use crate::stop::{Interrupted, Poller};

/// The semi-MDP's target state (a goal reached).
pub const TARGET: usize = 0;
/// The semi-MDP's failure state.
pub const FAILURE: usize = 1;

/// What the semi-MDP is made of (see the module documentation).
#[derive(Debug, Clone, Copy)]
pub struct SemiMdpSpec<'a> {
    /// Per world state, the semi-MDP state it becomes when a row reaches it.
    pub state_of: &'a [i32],
    /// The first expanded state (`2 + ` the number of abstract states).
    pub base: usize,
    /// The options that are rows of abstract states, in the order of their states.
    pub options: &'a [i64],
    /// The abstract state of each of `options` (non-decreasing, in `[2, base)`).
    pub option_state: &'a [i64],
    /// Option `o`'s exits are `exit_cells[exit_ptr[o]..exit_ptr[o + 1]]`.
    pub exit_ptr: &'a [i64],
    /// World states where an option ends; `-1` for the failure.
    pub exit_cells: &'a [i64],
    /// Their probabilities.
    pub exit_probs: &'a [f64],
    /// Per option, its cost (expected steps).
    pub mean_steps: &'a [f64],
    /// The world states of states `base..`, in order.
    pub expanded: &'a [i64],
    /// Per expanded state, `-1` (all its world rows) or the index of the one row it keeps.
    pub follows: &'a [i8],
}

/// A bad argument of [`semi_mdp`]; messages name the field, the index and the value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SemiMdpError {
    /// An array does not have the length it must have.
    #[error("{field} has length {got}, expected {expected}")]
    Length {
        /// The array.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The expected length.
        expected: usize,
    },
    /// An index or a state is out of its range.
    #[error("{field}[{index}] is {value}, out of range [{low}, {high})")]
    OutOfRange {
        /// The array.
        field: &'static str,
        /// The position in it.
        index: usize,
        /// The value.
        value: i64,
        /// The lowest allowed value.
        low: i64,
        /// One past the highest allowed value.
        high: i64,
    },
    /// `option_state` decreases.
    #[error("option_state[{index}] is {value}, below option_state[{prev}] = {before}")]
    Unordered {
        /// The position.
        index: usize,
        /// Its value.
        value: i64,
        /// The position before.
        prev: usize,
        /// The value before.
        before: i64,
    },
    /// An option's exit probability is not a probability.
    #[error("exit_probs[{index}] is {value} (option {option}), expected a number in [0, 1]")]
    BadExit {
        /// The option.
        option: usize,
        /// The position in `exit_probs`.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An option's exit probabilities do not sum to 1.
    #[error("option {option}'s exit probabilities sum to {sum}, expected 1 (within 1e-9)")]
    ExitSum {
        /// The option.
        option: usize,
        /// Their sum.
        sum: f64,
    },
    /// An option's cost is not a finite number.
    #[error("mean_steps[{option}] is {value}, expected a finite number")]
    BadCost {
        /// The option.
        option: usize,
        /// The value.
        value: f64,
    },
    /// The model would have more states, rows or entries than 32-bit ids hold.
    #[error("the semi-MDP would have {value} {field}, more than {max}")]
    TooLarge {
        /// What.
        field: &'static str,
        /// How many.
        value: usize,
        /// The most.
        max: usize,
    },
    /// The caller's stop flag was raised.
    #[error("interrupted")]
    Interrupted,
}

impl From<Interrupted> for SemiMdpError {
    fn from(_: Interrupted) -> Self {
        SemiMdpError::Interrupted
    }
}

fn check_range(
    field: &'static str,
    values: impl Iterator<Item = i64>,
    low: i64,
    high: i64,
) -> Result<(), SemiMdpError> {
    for (index, value) in values.enumerate() {
        if value < low || value >= high {
            return Err(SemiMdpError::OutOfRange {
                field,
                index,
                value,
                low,
                high,
            });
        }
    }
    Ok(())
}

fn check_len(field: &'static str, got: usize, expected: usize) -> Result<(), SemiMdpError> {
    if got == expected {
        Ok(())
    } else {
        Err(SemiMdpError::Length {
            field,
            got,
            expected,
        })
    }
}

/// The semi-MDP of `spec` over the world MDP `world` (see the module documentation).
///
/// The model has a cost per row (options: their mean steps, other rows 1) when there are
/// abstract states, and none (unit costs) otherwise.
///
/// ```
/// use apmdp_core::{semi_mdp, Mdp, SemiMdpSpec};
/// // A corridor 0 - 1 - 2 (left/right); cell 2 is the goal, cells 0 and 1 expanded.
/// let succ: Vec<i64> = (0..3i64).flat_map(|s| [(s - 1).max(0), (s + 1).min(2)]).collect();
/// let world = Mdp::from_successors(2, &succ, None).unwrap();
/// let spec = SemiMdpSpec {
///     state_of: &[2, 3, 0],
///     base: 2,
///     options: &[],
///     option_state: &[],
///     exit_ptr: &[0],
///     exit_cells: &[],
///     exit_probs: &[],
///     mean_steps: &[],
///     expanded: &[0, 1],
///     follows: &[-1, 1],
/// };
/// let m = semi_mdp(&world, &spec, &|| false).unwrap();
/// // target, failure, cell 0 (two rows), cell 1 (its row "right" only)
/// assert_eq!((m.n_states(), m.n_rows()), (4, 5));
/// let mut to = vec![];
/// m.for_each_successor(4, |t, _| to.push(t));
/// assert_eq!(to, vec![0]);
/// ```
pub fn semi_mdp(
    world: &Mdp,
    spec: &SemiMdpSpec<'_>,
    stop: &dyn Fn() -> bool,
) -> Result<Mdp, SemiMdpError> {
    let poll = Poller::new(stop);
    let n_world = world.n_states();
    let n_states = spec.base + spec.expanded.len();
    let n_opts = spec.mean_steps.len();
    check_len("state_of", spec.state_of.len(), n_world)?;
    check_len("option_state", spec.option_state.len(), spec.options.len())?;
    check_len("exit_ptr", spec.exit_ptr.len(), n_opts + 1)?;
    check_len("exit_probs", spec.exit_probs.len(), spec.exit_cells.len())?;
    check_len("follows", spec.follows.len(), spec.expanded.len())?;
    if spec.base < 2 {
        return Err(SemiMdpError::OutOfRange {
            field: "base",
            index: 0,
            value: spec.base as i64,
            low: 2,
            high: i64::MAX,
        });
    }
    let ns = n_states as i64;
    check_range("state_of", spec.state_of.iter().map(|&v| v as i64), 0, ns)?;
    check_range("options", spec.options.iter().copied(), 0, n_opts as i64)?;
    check_range(
        "option_state",
        spec.option_state.iter().copied(),
        2,
        spec.base as i64,
    )?;
    check_range("expanded", spec.expanded.iter().copied(), 0, n_world as i64)?;
    let n_exits = spec.exit_cells.len() as i64;
    check_range("exit_ptr", spec.exit_ptr.iter().copied(), 0, n_exits + 1)?;
    for o in 0..n_opts {
        if spec.exit_ptr[o + 1] < spec.exit_ptr[o] {
            return Err(SemiMdpError::OutOfRange {
                field: "exit_ptr",
                index: o + 1,
                value: spec.exit_ptr[o + 1],
                low: spec.exit_ptr[o],
                high: n_exits + 1,
            });
        }
    }
    check_range(
        "exit_cells",
        spec.exit_cells.iter().copied(),
        -1,
        n_world as i64,
    )?;
    for i in 1..spec.option_state.len() {
        if spec.option_state[i] < spec.option_state[i - 1] {
            return Err(SemiMdpError::Unordered {
                index: i,
                value: spec.option_state[i],
                prev: i - 1,
                before: spec.option_state[i - 1],
            });
        }
    }
    for (i, (&c, &a)) in spec.expanded.iter().zip(spec.follows).enumerate() {
        let n_rows = world.rows(c as usize).len() as i64;
        if a < -1 || a as i64 >= n_rows {
            return Err(SemiMdpError::OutOfRange {
                field: "follows",
                index: i,
                value: a as i64,
                low: -1,
                high: n_rows,
            });
        }
    }
    for &o in spec.options {
        let o = o as usize;
        let (lo, hi) = (spec.exit_ptr[o] as usize, spec.exit_ptr[o + 1] as usize);
        let mut sum = 0.0;
        for e in lo..hi {
            let p = spec.exit_probs[e];
            if !(0.0..=1.0).contains(&p) {
                return Err(SemiMdpError::BadExit {
                    option: o,
                    index: e,
                    value: p,
                });
            }
            sum += p;
        }
        if (sum - 1.0).abs() > ROW_SUM_TOL {
            return Err(SemiMdpError::ExitSum { option: o, sum });
        }
        let c = spec.mean_steps[o];
        if !c.is_finite() {
            return Err(SemiMdpError::BadCost {
                option: o,
                value: c,
            });
        }
    }
    if n_states > MAX_IDS {
        return Err(SemiMdpError::TooLarge {
            field: "states",
            value: n_states,
            max: MAX_IDS,
        });
    }
    let abstract_costs = spec.base > 2;
    // capacities: the options' rows and exits, the expanded states' rows (entries: an
    // estimate, a world row has a handful)
    let (mut n_rows, mut n_entries) = (spec.base + spec.options.len(), spec.base);
    for &o in spec.options {
        n_entries += (spec.exit_ptr[o as usize + 1] - spec.exit_ptr[o as usize]) as usize;
    }
    for (&c, &a) in spec.expanded.iter().zip(spec.follows) {
        let rows = if a < 0 {
            world.rows(c as usize).len()
        } else {
            1
        };
        n_rows += rows;
        n_entries += 4 * rows;
    }
    let mut state_ptr: Vec<usize> = Vec::with_capacity(n_states + 1);
    let mut row_ptr: Vec<usize> = Vec::with_capacity(n_rows + 1);
    row_ptr.push(0);
    let mut col: Vec<u32> = Vec::with_capacity(n_entries);
    let mut prob: Vec<f64> = Vec::with_capacity(n_entries);
    let mut cost: Vec<f64> = Vec::with_capacity(if abstract_costs { n_rows } else { 0 });
    let end_row = |col: &mut Vec<u32>, row_ptr: &mut Vec<usize>, cost: &mut Vec<f64>, c| {
        row_ptr.push(col.len());
        if abstract_costs {
            cost.push(c);
        }
    };
    // the target and the failure: a self-loop each
    for s in [TARGET, FAILURE] {
        state_ptr.push(row_ptr.len() - 1);
        col.push(s as u32);
        prob.push(1.0);
        end_row(&mut col, &mut row_ptr, &mut cost, 1.0);
    }
    // abstract states: their options, or one row to the failure
    let mut k = 0;
    for s in 2..spec.base {
        state_ptr.push(row_ptr.len() - 1);
        let before = k;
        while k < spec.options.len() && spec.option_state[k] as usize == s {
            let o = spec.options[k] as usize;
            let (lo, hi) = (spec.exit_ptr[o] as usize, spec.exit_ptr[o + 1] as usize);
            poll.tick(hi - lo + 1)?;
            for e in lo..hi {
                let p = spec.exit_probs[e];
                if p > 0.0 {
                    let c = spec.exit_cells[e];
                    col.push(if c < 0 {
                        FAILURE as u32
                    } else {
                        spec.state_of[c as usize] as u32
                    });
                    prob.push(p);
                }
            }
            end_row(&mut col, &mut row_ptr, &mut cost, spec.mean_steps[o]);
            k += 1;
        }
        if k == before {
            col.push(FAILURE as u32);
            prob.push(1.0);
            end_row(&mut col, &mut row_ptr, &mut cost, 1.0);
        }
    }
    // expanded world states: all their rows, or the one they follow
    for (&c, &a) in spec.expanded.iter().zip(spec.follows) {
        state_ptr.push(row_ptr.len() - 1);
        let rows = world.rows(c as usize);
        let rows = if a < 0 {
            rows
        } else {
            rows.start + a as usize..rows.start + a as usize + 1
        };
        for r in rows {
            world.for_each_successor(r, |t, p| {
                col.push(spec.state_of[t] as u32);
                prob.push(p);
            });
            poll.tick(8)?;
            end_row(&mut col, &mut row_ptr, &mut cost, 1.0);
        }
    }
    state_ptr.push(row_ptr.len() - 1);
    for (field, value) in [("rows", row_ptr.len() - 1), ("entries", col.len())] {
        if value > MAX_IDS {
            return Err(SemiMdpError::TooLarge {
                field,
                value,
                max: MAX_IDS,
            });
        }
    }
    let trans = Transitions::Sparse {
        state_ptr,
        row_ptr,
        col,
        prob,
    };
    Ok(Mdp::from_parts(
        n_states,
        trans,
        abstract_costs.then_some(cost),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A corridor of `n` cells with actions left/right that slip to the other side with
    /// probability 0.2 (ends: the wall keeps the cell).
    fn corridor(n: i64) -> Mdp {
        let mut state_ptr = vec![0i64];
        let (mut row_ptr, mut col, mut prob) = (vec![0i64], vec![], vec![]);
        for s in 0..n {
            let (l, r) = ((s - 1).max(0), (s + 1).min(n - 1));
            for (aim, other) in [(l, r), (r, l)] {
                col.extend([aim, other]);
                prob.extend([0.8, 0.2]);
                row_ptr.push(col.len() as i64);
            }
            state_ptr.push(row_ptr.len() as i64 - 1);
        }
        Mdp::from_csr(&state_ptr, &row_ptr, &col, &prob, None).unwrap()
    }

    fn rows_of(m: &Mdp, s: usize) -> Vec<Vec<(usize, f64)>> {
        m.rows(s)
            .map(|r| {
                let mut v = vec![];
                m.for_each_successor(r, |t, p| v.push((t, p)));
                v
            })
            .collect()
    }

    #[test]
    fn abstract_and_expanded_states() {
        let world = corridor(6);
        // cells 0..3 one room (abstract state 2), cell 3 expanded free, cell 4 expanded
        // following "right", cell 5 the goal
        let state_of = [2, 2, 2, 3, 4, 0];
        // option 0 (unused), option 1: leaves at cell 3 (0.9) or gets stuck (-1, 0.1)
        let spec = SemiMdpSpec {
            state_of: &state_of,
            base: 3,
            options: &[1],
            option_state: &[2],
            exit_ptr: &[0, 1, 3],
            exit_cells: &[5, 3, -1],
            exit_probs: &[1.0, 0.9, 0.1],
            mean_steps: &[7.0, 2.5],
            expanded: &[3, 4],
            follows: &[-1, 1],
        };
        let m = semi_mdp(&world, &spec, &|| false).unwrap();
        assert_eq!(m.n_states(), 5);
        assert_eq!(rows_of(&m, TARGET), vec![vec![(0, 1.0)]]);
        assert_eq!(rows_of(&m, FAILURE), vec![vec![(1, 1.0)]]);
        assert_eq!(rows_of(&m, 2), vec![vec![(3, 0.9), (1, 0.1)]]);
        assert_eq!(
            rows_of(&m, 3),
            vec![vec![(2, 0.8), (4, 0.2)], vec![(4, 0.8), (2, 0.2)]]
        );
        assert_eq!(rows_of(&m, 4), vec![vec![(0, 0.8), (3, 0.2)]]);
        let cost = m.cost().unwrap();
        assert_eq!(cost, &[1.0, 1.0, 2.5, 1.0, 1.0, 1.0]);
    }

    #[test]
    fn abstract_state_without_options_fails() {
        let world = corridor(3);
        let spec = SemiMdpSpec {
            state_of: &[2, 3, 0],
            base: 4,
            options: &[0],
            option_state: &[3],
            exit_ptr: &[0, 1],
            exit_cells: &[2],
            exit_probs: &[1.0],
            mean_steps: &[4.0],
            expanded: &[],
            follows: &[],
        };
        let m = semi_mdp(&world, &spec, &|| false).unwrap();
        assert_eq!(rows_of(&m, 2), vec![vec![(1, 1.0)]]);
        assert_eq!(rows_of(&m, 3), vec![vec![(0, 1.0)]]);
        assert_eq!(m.cost().unwrap(), &[1.0, 1.0, 1.0, 4.0]);
    }

    fn base_spec<'a>(state_of: &'a [i32]) -> SemiMdpSpec<'a> {
        SemiMdpSpec {
            state_of,
            base: 2,
            options: &[],
            option_state: &[],
            exit_ptr: &[0],
            exit_cells: &[],
            exit_probs: &[],
            mean_steps: &[],
            expanded: &[0],
            follows: &[-1],
        }
    }

    #[test]
    fn errors_name_the_field_and_value() {
        let world = corridor(3);
        let short = base_spec(&[2, 1]);
        let e = semi_mdp(&world, &short, &|| false).unwrap_err();
        assert_eq!(e.to_string(), "state_of has length 2, expected 3");
        let far = base_spec(&[2, 1, 9]);
        let e = semi_mdp(&world, &far, &|| false).unwrap_err();
        assert_eq!(e.to_string(), "state_of[2] is 9, out of range [0, 3)");
        let bad_follow = SemiMdpSpec {
            follows: &[2],
            ..base_spec(&[2, 1, 0])
        };
        let e = semi_mdp(&world, &bad_follow, &|| false).unwrap_err();
        assert_eq!(e.to_string(), "follows[0] is 2, out of range [-1, 2)");
        let unordered = SemiMdpSpec {
            base: 4,
            options: &[0, 0],
            option_state: &[3, 2],
            exit_ptr: &[0, 1],
            exit_cells: &[2],
            exit_probs: &[1.0],
            mean_steps: &[1.0],
            ..base_spec(&[2, 1, 0])
        };
        let e = semi_mdp(&world, &unordered, &|| false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "option_state[1] is 2, below option_state[0] = 3"
        );
        let bad_sum = SemiMdpSpec {
            base: 3,
            options: &[0],
            option_state: &[2],
            exit_ptr: &[0, 1],
            exit_cells: &[2],
            exit_probs: &[0.5],
            mean_steps: &[1.0],
            expanded: &[],
            follows: &[],
            ..base_spec(&[2, 1, 0])
        };
        let e = semi_mdp(&world, &bad_sum, &|| false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "option 0's exit probabilities sum to 0.5, expected 1 (within 1e-9)"
        );
        let bad_prob = SemiMdpSpec {
            exit_probs: &[1.5],
            ..bad_sum
        };
        let e = semi_mdp(&world, &bad_prob, &|| false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "exit_probs[0] is 1.5 (option 0), expected a number in [0, 1]"
        );
        let bad_cost = SemiMdpSpec {
            exit_probs: &[1.0],
            mean_steps: &[f64::INFINITY],
            ..bad_sum
        };
        let e = semi_mdp(&world, &bad_cost, &|| false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "mean_steps[0] is inf, expected a finite number"
        );
    }

    #[test]
    fn stop_flag_interrupts() {
        let world = corridor(40_000);
        let state_of: Vec<i32> = (0..40_000).map(|c| c + 2).collect();
        let expanded: Vec<i64> = (0..40_000).collect();
        let follows = vec![-1i8; 40_000];
        let spec = SemiMdpSpec {
            expanded: &expanded,
            follows: &follows,
            ..base_spec(&state_of)
        };
        let e = semi_mdp(&world, &spec, &|| true).unwrap_err();
        assert_eq!(e, SemiMdpError::Interrupted);
        assert!(semi_mdp(&world, &spec, &|| false).is_ok());
    }
}
