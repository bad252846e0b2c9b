//! Typed errors of the core. Messages name the field and the offending numbers.

use thiserror::Error;

use crate::stop::Interrupted;

/// A malformed MDP (or product input): raised on construction, never later.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// The model has no states.
    #[error("the MDP has no states ({field} is empty)")]
    Empty {
        /// The array that is empty.
        field: &'static str,
    },
    /// An array has the wrong length.
    #[error("{field} has length {got}, expected {expected}")]
    Length {
        /// The array.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The length it must have.
        expected: usize,
    },
    /// A pointer array does not start at 0.
    #[error("{field}[0] is {got}, expected 0")]
    PointerStart {
        /// The pointer array.
        field: &'static str,
        /// Its first value.
        got: i64,
    },
    /// A pointer array decreases.
    #[error("{field} is not monotone at index {index}: {prev} > {next}")]
    NotMonotone {
        /// The pointer array.
        field: &'static str,
        /// The index of the later value.
        index: usize,
        /// The earlier value.
        prev: i64,
        /// The later, smaller value.
        next: i64,
    },
    /// A pointer array ends at the wrong value.
    #[error("{field} ends at {got}, expected {expected} (the length of {of})")]
    PointerEnd {
        /// The pointer array.
        field: &'static str,
        /// Its last value.
        got: i64,
        /// The value it must end at.
        expected: usize,
        /// The array it points into.
        of: &'static str,
    },
    /// A state has no action rows.
    #[error(
        "state {state} has no action rows (state_ptr[{state}] == state_ptr[{next}] == {value})"
    )]
    NoActions {
        /// The state.
        state: usize,
        /// `state + 1`.
        next: usize,
        /// The pointer value.
        value: i64,
    },
    /// A row has no successor entries.
    #[error("row {row} has no successors (row_ptr[{row}] == row_ptr[{next}] == {value})")]
    NoSuccessors {
        /// The row.
        row: usize,
        /// `row + 1`.
        next: usize,
        /// The pointer value.
        value: i64,
    },
    /// A successor index is out of range.
    #[error("row {row}: successor index {value} (entry {entry}) is out of range [0, {n_states})")]
    SuccessorOutOfRange {
        /// The row holding the entry.
        row: usize,
        /// The entry index in the flat array.
        entry: usize,
        /// The bad index.
        value: i64,
        /// The number of states.
        n_states: usize,
    },
    /// A probability is NaN, infinite, negative or above 1.
    #[error("row {row}: probability {value} (entry {entry}) is not a finite number in [0, 1]")]
    BadProbability {
        /// The row holding the entry.
        row: usize,
        /// The entry index in the flat array.
        entry: usize,
        /// The bad probability.
        value: f64,
    },
    /// The probabilities of a row do not sum to 1.
    #[error("row {row}: probabilities sum to {sum}, not 1 (tolerance 1e-9)")]
    BadRowSum {
        /// The row.
        row: usize,
        /// The sum.
        sum: f64,
    },
    /// A per-row or per-state number is NaN or infinite (or negative where it must not be).
    #[error("{field}[{index}] is {value}, {expected}")]
    BadNumber {
        /// The array.
        field: &'static str,
        /// The index.
        index: usize,
        /// The bad value.
        value: f64,
        /// What was expected ("expected a finite number", ...).
        expected: &'static str,
    },
    /// An integer value (index, id) is out of its range.
    #[error("{field}[{index}] is {value}, out of range [0, {bound})")]
    IndexOutOfRange {
        /// The array.
        field: &'static str,
        /// The index in the array.
        index: usize,
        /// The bad value.
        value: i64,
        /// The exclusive upper bound.
        bound: usize,
    },
    /// A scalar argument is out of range.
    #[error("{field} is {value}, {expected}")]
    BadScalar {
        /// The argument.
        field: &'static str,
        /// Its value, printed.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// The model is too large for 32-bit state or row ids.
    #[error("{field} is {value}, more than the supported maximum {max}")]
    TooLarge {
        /// What is too large.
        field: &'static str,
        /// The count.
        value: usize,
        /// The maximum.
        max: usize,
    },
    /// Memory for the result could not be allocated (the allocation was refused, not
    /// attempted past what the system gives).
    #[error("{field}: could not allocate memory for {count} more entries ({bytes} bytes)")]
    OutOfMemory {
        /// What was being built.
        field: &'static str,
        /// The number of entries asked for.
        count: usize,
        /// Their size in bytes.
        bytes: usize,
    },
    /// The caller's stop flag was raised (see [`crate::stop`]).
    #[error("interrupted: the caller's stop flag was raised")]
    Interrupted,
}

impl From<Interrupted> for ModelError {
    fn from(_: Interrupted) -> Self {
        ModelError::Interrupted
    }
}

/// A bad argument to a solve (mask lengths, options, start state): the model itself is fine.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolveError {
    /// A per-call array has the wrong length.
    #[error("{field} has length {got}, expected {expected}")]
    Length {
        /// The array.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The length it must have.
        expected: usize,
    },
    /// A per-call number is NaN or infinite.
    #[error("{field}[{index}] is {value}, expected a finite number")]
    NotFinite {
        /// The array.
        field: &'static str,
        /// The index.
        index: usize,
        /// The bad value.
        value: f64,
    },
    /// A scalar option is out of range.
    #[error("{field} is {value}, {expected}")]
    BadScalar {
        /// The option.
        field: &'static str,
        /// Its value, printed.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// An index (start state, order entry) is out of range.
    #[error("{field} is {value}, out of range [0, {bound})")]
    OutOfRange {
        /// The argument (with its position when it is an array entry).
        field: String,
        /// The bad value.
        value: i64,
        /// The exclusive upper bound.
        bound: usize,
    },
    /// The objective needs a target set and none (or an empty one) was given.
    #[error("objective {objective} needs a target mask with at least one state")]
    MissingTarget {
        /// The objective.
        objective: &'static str,
    },
    /// A row cost is zero or negative while minimising expected cost.
    #[error("cost[{row}] is {value}: minimising expected cost needs every cost > 0")]
    NonPositiveCost {
        /// The row.
        row: usize,
        /// Its cost.
        value: f64,
    },
    /// `order = bfs` without a start state.
    #[error("sweep order 'bfs' needs a start state")]
    OrderNeedsStart,
    /// An explicit sweep order lists a state twice.
    #[error("order lists state {state} twice (positions {first} and {second})")]
    DuplicateInOrder {
        /// The state.
        state: usize,
        /// Its first position.
        first: usize,
        /// Its second position.
        second: usize,
    },
    /// A chained solve starts at a cell its hop's cell map does not hold.
    #[error("its start cell {cell} (where the previous hop ended) is not in its cell map")]
    NotInCells {
        /// The world cell.
        cell: i64,
    },
    /// An error of one item of a list argument (a hop of a chain, an edge of a path).
    #[error("{what} {index}: {source}")]
    Item {
        /// What the items are ("hop", "edge").
        what: &'static str,
        /// The item's position in the list.
        index: usize,
        /// The item's error.
        source: Box<SolveError>,
    },
    /// The caller's stop flag was raised (see [`crate::stop`]).
    #[error("interrupted: the caller's stop flag was raised")]
    Interrupted,
}

impl SolveError {
    /// This error as one of item `index` of a list of `what` (an interruption stays one).
    pub fn at(self, what: &'static str, index: usize) -> Self {
        match self {
            SolveError::Interrupted => SolveError::Interrupted,
            source => SolveError::Item {
                what,
                index,
                source: Box::new(source),
            },
        }
    }

    /// The error itself, below any [`SolveError::Item`] wrapping.
    pub fn innermost(&self) -> &SolveError {
        match self {
            SolveError::Item { source, .. } => source.innermost(),
            other => other,
        }
    }
}

impl From<Interrupted> for SolveError {
    fn from(_: Interrupted) -> Self {
        SolveError::Interrupted
    }
}
