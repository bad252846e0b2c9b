//! Option models: for a block of states (a room) and a neighbouring block, the policy that
//! leaves the block into the neighbour (maximal probability first, then fewest expected
//! steps: the lexicographic min-cost solve of [`crate::vi`]) and what it does from the
//! block's entry states: where it leaves, how likely, after how many steps.
//!
//! The option `(block, toward)` is solved on a local model: the block's states with their
//! own rows, and its rim (the states outside the block that one row of a block state
//! reaches) as terminals: the rim states in block `toward` are the target, every other rim
//! state is avoided. Its exit distribution is the forward propagation of the uniform
//! distribution over the block's entry states (those a row of a state outside the block
//! reaches; every state of the block when there are none) through the option's policy.
//!
//! ```
//! use apmdp_core::{option_models, Mdp};
//! // A corridor 0 - 1 - 2 - 3 (left, right); blocks {0}, {1, 2}, {3}.
//! let succ: Vec<i64> = (0..4i64).flat_map(|s| [(s - 1).max(0), (s + 1).min(3)]).collect();
//! let mdp = Mdp::from_successors(2, &succ, None).unwrap();
//! let models = option_models(&mdp, &[0, 1, 1, 2], &[[1, 2]], &|| false).unwrap();
//! let m = &models[0];
//! assert_eq!(m.cells, vec![1, 2]);
//! assert_eq!((m.action.clone(), m.steps.clone()), (vec![1, 1], vec![2.0, 1.0]));
//! assert_eq!((m.exit_cells.clone(), m.exit_probs.clone()), (vec![3], vec![1.0]));
//! assert_eq!(m.mean_steps, 1.5); // from the entries 1 (from 0) and 2 (from 3)
//! ```

use std::ops::Range;

use rayon::prelude::*;
use thiserror::Error;

use crate::error::SolveError;
use crate::mdp::{Mdp, Transitions};
use crate::stop::{filled, Interrupted, Poller};
use crate::vi::{solve_polled, Objective, ObjectiveKind, Options, Problem};

/// The forward propagation of an option's exit distribution stops when less than this
/// probability mass is still inside the block.
pub const EXIT_MASS_TOL: f64 = 1e-12;

/// ... or after this many of its sweeps (the mass still inside is then reported in
/// [`OptionModel::p_unfinished`]).
pub const MAX_EXIT_SWEEPS: usize = 100_000;

/// Options over at least this many block states in all run in parallel (rayon's pool),
/// in batches of about [`BATCH_STATES`] block states (and at least one option per worker
/// thread) with a poll of the stop flag between batches.
pub const PARALLEL_STATES: usize = 1 << 14;

/// Block states per parallel batch (see [`PARALLEL_STATES`]).
pub const BATCH_STATES: usize = 1 << 16;

/// An option's solve over at least this many local states sweeps a copy of the local
/// model renumbered in sweep order ([`Options::reorder_threshold`]: the same results;
/// large blocks are swept out of index order).
pub const REORDER_STATES: usize = 1 << 12;

/// A bad argument of [`option_models`]; messages name the index and the value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum OptionError {
    /// `block_of` does not have one entry per state.
    #[error("block_of has length {got}, expected {expected} (one block per state)")]
    Length {
        /// Its length.
        got: usize,
        /// The number of states.
        expected: usize,
    },
    /// A block id is negative or not below the number of states.
    #[error(
        "block_of[{index}] is {value}, out of range [0, {bound}) (block ids are dense indices)"
    )]
    BadBlock {
        /// The state.
        index: usize,
        /// Its block id.
        value: i64,
        /// The number of states.
        bound: usize,
    },
    /// An option names a block with no states.
    #[error("option {index}: {field} is {value}, a block with no states")]
    UnknownBlock {
        /// The option's position.
        index: usize,
        /// `"block"` or `"toward"`.
        field: &'static str,
        /// The block id.
        value: i64,
    },
    /// An option leads toward its own block.
    #[error("option {index}: toward is {value}, its own block")]
    SameBlock {
        /// The option's position.
        index: usize,
        /// The block id.
        value: i64,
    },
    /// No row of the block reaches the block it should lead toward.
    #[error("option {index}: no row of block {block} reaches block {toward} (not a neighbour)")]
    NotAdjacent {
        /// The option's position.
        index: usize,
        /// The option's block.
        block: i64,
        /// The block it leads toward.
        toward: i64,
    },
    /// An option's local solve failed (a bug: its inputs are built valid).
    #[error("option {index}: {source}")]
    Solve {
        /// The option's position.
        index: usize,
        /// The solve's error.
        source: SolveError,
    },
    /// The caller's stop flag was raised (see [`crate::stop`]).
    #[error("interrupted: the caller's stop flag was raised")]
    Interrupted,
}

impl From<Interrupted> for OptionError {
    fn from(_: Interrupted) -> Self {
        OptionError::Interrupted
    }
}

/// The model of one option `(block, toward)`.
#[derive(Debug, Clone, PartialEq)]
pub struct OptionModel {
    /// The block's states, ascending.
    pub cells: Vec<i64>,
    /// Per block state, the option's action (index among the state's rows); -1 where the
    /// block `toward` cannot be reached from it (its probability is 0).
    pub action: Vec<i32>,
    /// Per block state, the expected steps (row costs) until the option ends: it leaves
    /// the block, or reaches a block state without an action; `+inf` where `action` is -1.
    pub steps: Vec<f64>,
    /// Per block state, the maximal probability of leaving the block into `toward` (the
    /// option's policy attains it).
    pub p_target: Vec<f64>,
    /// The block's entry states: those a row of a state outside the block reaches,
    /// ascending.
    pub entry: Vec<i64>,
    /// The states outside the block where the option ends with positive probability from
    /// the start distribution (the uniform one over `entry`, or over `cells` when `entry`
    /// is empty), ascending.
    pub exit_cells: Vec<i64>,
    /// Their probabilities.
    pub exit_probs: Vec<f64>,
    /// The probability, from the start distribution, of reaching a block state without an
    /// action (a failure of the option).
    pub p_stuck: f64,
    /// The probability mass still inside the block when the propagation stopped (below
    /// [`EXIT_MASS_TOL`] unless [`MAX_EXIT_SWEEPS`] were run).
    pub p_unfinished: f64,
    /// The expected steps (row costs) from the start distribution until the option ends.
    pub mean_steps: f64,
    /// Sweeps of the option's solve.
    pub sweeps: u64,
    /// Backups of the option's solve.
    pub backups: u64,
}

/// The option models of `options` (pairs `[block, toward]` of block ids of `block_of`, one
/// per state) on `mdp`, in order; see the module documentation.
///
/// Each option is solved with [`Options::planner`] for [`ObjectiveKind::Steps`] (the
/// lexicographic objective; [`REORDER_STATES`] as its reorder threshold), on its block's
/// local model (built once for all the block's options). Options over at least
/// [`PARALLEL_STATES`] block states in all are solved in parallel. `stop` is polled
/// throughout (between parallel batches).
///
/// # Errors
///
/// [`OptionError`]: `block_of` of the wrong length or with an id outside `[0, n_states)`,
/// an option whose block or `toward` has no states, equal ones, or a `toward` that no row
/// of the block reaches; [`OptionError::Interrupted`] when `stop` rises.
pub fn option_models(
    mdp: &Mdp,
    block_of: &[i32],
    options: &[[i64; 2]],
    stop: &dyn Fn() -> bool,
) -> Result<Vec<OptionModel>, OptionError> {
    let poll = Poller::new(stop);
    let blocks = Blocks::new(mdp, block_of, &poll)?;
    for (index, &[b, t]) in options.iter().enumerate() {
        for (field, value) in [("block", b), ("toward", t)] {
            if !blocks.has(value) {
                return Err(OptionError::UnknownBlock {
                    index,
                    field,
                    value,
                });
            }
        }
        if b == t {
            return Err(OptionError::SameBlock { index, value: b });
        }
    }
    let total: usize = options.iter().map(|&[b, _]| blocks.members(b).len()).sum();
    let par = total >= PARALLEL_STATES && options.len() >= 2;
    let groups = Groups::new(options);
    let size = |g: usize| blocks.members(groups.block(options, g)).len();
    let mut rims: Vec<Vec<u32>> = Vec::with_capacity(groups.len());
    for range in batches(groups.len(), size, |_| 1, par) {
        if par {
            poll.tick(range.clone().map(size).sum())?;
        }
        rims.extend(map_range(range, par, &poll, |g, p| {
            blocks.rim(mdp, groups.block(options, g), p)
        })?);
    }
    for (index, &[block, toward]) in options.iter().enumerate() {
        let rim = &rims[groups.of[index]];
        poll.tick(rim.len())?;
        if !rim.iter().any(|&t| block_of[t as usize] as i64 == toward) {
            return Err(OptionError::NotAdjacent {
                index,
                block,
                toward,
            });
        }
    }
    let work = |g: usize| size(g) * groups.members(g).len();
    let count = |g: usize| groups.members(g).len();
    let mut out: Vec<Option<OptionModel>> = vec![None; options.len()];
    for range in batches(groups.len(), work, count, par) {
        if par {
            poll.tick(range.clone().map(work).sum())?;
        }
        let first = range.start;
        let models = map_range(range.clone(), par, &poll, |g, p| {
            let block = groups.block(options, g);
            BlockModel::new(mdp, &blocks, block, &rims[g], p)
        })?;
        let todo = groups.members_of(range);
        let solved = map_range(0..todo.len(), par, &poll, |j, p| {
            let index = todo[j];
            let local = &models[groups.of[index] - first];
            solve_option(&blocks, index, options[index][1], local, p)
        })?;
        for (&index, m) in todo.iter().zip(solved) {
            out[index] = Some(m);
        }
    }
    Ok(out
        .into_iter()
        .map(|m| m.expect("every option is solved"))
        .collect())
}

/// Consecutive ranges of the items `0..n` (of `work(i)` block states and `count(i)`
/// options): one range when not `par`, else batches of about [`BATCH_STATES`] block states
/// holding at least one option per worker thread.
fn batches(
    n: usize,
    work: impl Fn(usize) -> usize,
    count: impl Fn(usize) -> usize,
    par: bool,
) -> Vec<Range<usize>> {
    if !par {
        return std::iter::once(0..n).collect();
    }
    let threads = rayon::current_num_threads();
    let mut out = Vec::new();
    let mut a = 0;
    while a < n {
        let (mut b, mut w, mut c) = (a, 0, 0);
        while b < n && (b == a || w + work(b) <= BATCH_STATES || c < threads) {
            w += work(b);
            c += count(b);
            b += 1;
        }
        out.push(a..b);
        a = b;
    }
    out
}

/// `f(i)` for every `i` of `range`, in order: on rayon's pool when `par` (each with a
/// poller that never stops: the caller polls between batches), else on this thread with
/// `poll`.
fn map_range<T: Send>(
    range: Range<usize>,
    par: bool,
    poll: &Poller<'_>,
    f: impl Fn(usize, &Poller<'_>) -> Result<T, OptionError> + Sync,
) -> Result<Vec<T>, OptionError> {
    if par {
        let res: Vec<Result<T, OptionError>> = range
            .into_par_iter()
            .map(|i| {
                let never = || false;
                f(i, &Poller::new(&never))
            })
            .collect();
        res.into_iter().collect()
    } else {
        range.map(|i| f(i, poll)).collect()
    }
}

/// The options grouped by block (each group in the options' order).
struct Groups {
    /// `order[start[g]..start[g + 1]]` are the options of group `g`.
    order: Vec<usize>,
    start: Vec<usize>,
    /// The group of each option.
    of: Vec<usize>,
}

impl Groups {
    fn new(options: &[[i64; 2]]) -> Self {
        let mut order: Vec<usize> = (0..options.len()).collect();
        order.sort_by_key(|&i| options[i][0]);
        let mut start = vec![0];
        let mut of = vec![0; options.len()];
        for (k, &i) in order.iter().enumerate() {
            if k > 0 && options[i][0] != options[order[k - 1]][0] {
                start.push(k);
            }
            of[i] = start.len() - 1;
        }
        if !order.is_empty() {
            start.push(order.len());
        }
        Groups { order, start, of }
    }

    fn len(&self) -> usize {
        self.start.len() - 1
    }

    /// The options of group `g`.
    fn members(&self, g: usize) -> &[usize] {
        &self.order[self.start[g]..self.start[g + 1]]
    }

    /// The options of the groups `range`.
    fn members_of(&self, range: Range<usize>) -> &[usize] {
        &self.order[self.start[range.start]..self.start[range.end]]
    }

    /// The block of group `g`.
    fn block(&self, options: &[[i64; 2]], g: usize) -> i64 {
        options[self.order[self.start[g]]][0]
    }
}

/// The states of each block and which states are entries.
struct Blocks<'a> {
    block_of: &'a [i32],
    /// `states[ptr[b]..ptr[b + 1]]` are block `b`'s states, ascending.
    ptr: Vec<usize>,
    states: Vec<u32>,
    /// The position of each state among its block's states.
    pos: Vec<u32>,
    /// Whether a row of a state of another block reaches the state.
    entry: Vec<bool>,
}

impl<'a> Blocks<'a> {
    fn new(mdp: &Mdp, block_of: &'a [i32], poll: &Poller<'_>) -> Result<Self, OptionError> {
        let n = mdp.n_states();
        if block_of.len() != n {
            return Err(OptionError::Length {
                got: block_of.len(),
                expected: n,
            });
        }
        let mut count = filled(n + 1, 0usize, poll)?;
        for (s, &b) in block_of.iter().enumerate() {
            poll.at(s)?;
            if b < 0 || b as usize >= n {
                return Err(OptionError::BadBlock {
                    index: s,
                    value: b as i64,
                    bound: n,
                });
            }
            count[b as usize + 1] += 1;
        }
        for b in 0..n {
            poll.at(b)?;
            count[b + 1] += count[b];
        }
        let ptr = count.clone();
        let mut states = filled(n, 0u32, poll)?;
        let mut pos = filled(n, 0u32, poll)?;
        let mut entry = filled(n, false, poll)?;
        for (s, &b) in block_of.iter().enumerate() {
            poll.at(s)?;
            let b = b as usize;
            states[count[b]] = s as u32;
            pos[s] = (count[b] - ptr[b]) as u32;
            count[b] += 1;
            for r in mdp.rows(s) {
                mdp.for_each_successor(r, |t, _| {
                    if block_of[t] as usize != b {
                        entry[t] = true;
                    }
                });
            }
        }
        Ok(Blocks {
            block_of,
            ptr,
            states,
            pos,
            entry,
        })
    }

    fn has(&self, b: i64) -> bool {
        b >= 0 && (b as usize) + 1 < self.ptr.len() && !self.members(b).is_empty()
    }

    fn members(&self, b: i64) -> &[u32] {
        &self.states[self.ptr[b as usize]..self.ptr[b as usize + 1]]
    }

    /// The rim of `block`: the states outside it that a row of a block state reaches,
    /// ascending.
    fn rim(&self, mdp: &Mdp, block: i64, poll: &Poller<'_>) -> Result<Vec<u32>, OptionError> {
        let mut rim: Vec<u32> = Vec::new();
        for &s in self.members(block) {
            let rows = mdp.rows(s as usize);
            poll.tick(rows.len())?;
            for r in rows {
                mdp.for_each_successor(r, |t, _| {
                    if self.block_of[t] as i64 != block {
                        rim.push(t as u32);
                    }
                });
            }
        }
        rim.sort_unstable();
        rim.dedup();
        Ok(rim)
    }
}

/// The local model of a block, shared by its options: the block's states `0..m` with their
/// rows (successors renumbered), then its rim states `m..`, each absorbing (one self-loop
/// per action of a deterministic model, one row otherwise; cost 1).
struct BlockModel<'a> {
    /// The block's states (local `0..m`).
    cells: &'a [u32],
    /// Its rim (local `m..`).
    rim: &'a [u32],
    model: Mdp,
}

impl<'a> BlockModel<'a> {
    fn new(
        mdp: &Mdp,
        blocks: &'a Blocks<'_>,
        block: i64,
        rim: &'a [u32],
        poll: &Poller<'_>,
    ) -> Result<Self, OptionError> {
        let cells = blocks.members(block);
        let (m, k) = (cells.len(), cells.len() + rim.len());
        // The local id of a successor of a block state.
        let local = |t: u32| -> u32 {
            if blocks.block_of[t as usize] as i64 == block {
                blocks.pos[t as usize]
            } else {
                let j = rim
                    .binary_search(&t)
                    .expect("a successor outside the block is on its rim");
                (m + j) as u32
            }
        };
        let cost = mdp.cost().map(|_| {
            let mut c: Vec<f64> = cells
                .iter()
                .flat_map(|&s| mdp.rows(s as usize).map(|r| mdp.row_cost(r)))
                .collect();
            let per_rim = match mdp.transitions() {
                Transitions::Deterministic { n_actions, .. } => *n_actions,
                Transitions::Sparse { .. } => 1,
            };
            c.resize(c.len() + rim.len() * per_rim, 1.0);
            c
        });
        let trans = match mdp.transitions() {
            Transitions::Deterministic { n_actions, succ } => {
                let a = *n_actions;
                let mut out = Vec::with_capacity(k * a);
                for &s in cells {
                    poll.tick(a)?;
                    let r = s as usize * a;
                    out.extend(succ[r..r + a].iter().map(|&t| local(t)));
                }
                for j in m..k {
                    out.extend(std::iter::repeat_n(j as u32, a));
                }
                Transitions::Deterministic {
                    n_actions: a,
                    succ: out,
                }
            }
            Transitions::Sparse {
                state_ptr,
                row_ptr,
                col,
                prob,
            } => {
                let (mut n_rows, mut n_entries) = (rim.len(), rim.len());
                for &s in cells {
                    let rows = state_ptr[s as usize]..state_ptr[s as usize + 1];
                    n_entries += row_ptr[rows.end] - row_ptr[rows.start];
                    n_rows += rows.len();
                }
                let mut sp = Vec::with_capacity(k + 1);
                let mut rp = Vec::with_capacity(n_rows + 1);
                let mut lcol = Vec::with_capacity(n_entries);
                let mut lprob = Vec::with_capacity(n_entries);
                sp.push(0);
                rp.push(0);
                for &s in cells {
                    let rows = state_ptr[s as usize]..state_ptr[s as usize + 1];
                    let (e0, e1) = (row_ptr[rows.start], row_ptr[rows.end]);
                    poll.tick(e1 - e0)?;
                    let base = lcol.len();
                    lcol.extend(col[e0..e1].iter().map(|&t| local(t)));
                    lprob.extend_from_slice(&prob[e0..e1]);
                    rp.extend(
                        row_ptr[rows.start + 1..=rows.end]
                            .iter()
                            .map(|&e| e - e0 + base),
                    );
                    sp.push(rp.len() - 1);
                }
                for j in m..k {
                    lcol.push(j as u32);
                    lprob.push(1.0);
                    rp.push(lcol.len());
                    sp.push(rp.len() - 1);
                }
                Transitions::Sparse {
                    state_ptr: sp,
                    row_ptr: rp,
                    col: lcol,
                    prob: lprob,
                }
            }
        };
        let model = Mdp::from_parts(k, trans, cost);
        // The caches its solves read, built once here rather than by each of the options
        // solved at the same time.
        model.predecessors(poll)?;
        model.folded(poll)?;
        Ok(BlockModel { cells, rim, model })
    }
}

/// Option `index`, toward `toward`, on its block's local model.
fn solve_option(
    blocks: &Blocks<'_>,
    index: usize,
    toward: i64,
    local: &BlockModel<'_>,
    poll: &Poller<'_>,
) -> Result<OptionModel, OptionError> {
    let (cells, rim, model) = (local.cells, local.rim, &local.model);
    let (m, k) = (cells.len(), cells.len() + rim.len());
    let target: Vec<bool> = (0..k)
        .map(|i| i >= m && blocks.block_of[rim[i - m] as usize] as i64 == toward)
        .collect();
    let avoid: Vec<bool> = (0..k).map(|i| i >= m && !target[i]).collect();
    let problem = Problem {
        target: Some(&target),
        avoid: Some(&avoid),
        start: None,
    };
    let opts = Options {
        reorder_threshold: REORDER_STATES,
        ..Options::planner(ObjectiveKind::Steps)
    };
    let sol =
        solve_polled(model, Objective::MinCost, &problem, &opts, poll).map_err(|e| match e {
            SolveError::Interrupted => OptionError::Interrupted,
            source => OptionError::Solve { index, source },
        })?;
    let prob = sol
        .probability
        .expect("a lexicographic solve gives probabilities");
    let to_end = sol
        .steps_to_end
        .expect("a lexicographic solve gives steps to the end");
    let action: Vec<i32> = (0..m)
        .map(|i| if prob[i] > 0.0 { sol.policy[i] } else { -1 })
        .collect();
    let steps: Vec<f64> = (0..m)
        .map(|i| {
            if action[i] >= 0 {
                to_end[i]
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let entry: Vec<usize> = (0..m)
        .filter(|&i| blocks.entry[cells[i] as usize])
        .collect();
    let start: Vec<usize> = if entry.is_empty() {
        (0..m).collect()
    } else {
        entry.clone()
    };
    let flow = propagate(model, &action, &steps, m, &start, poll)?;
    let (exit_cells, exit_probs) = rim
        .iter()
        .zip(&flow.exit)
        .filter(|(_, &p)| p > 0.0)
        .map(|(&t, &p)| (t as i64, p))
        .unzip();
    Ok(OptionModel {
        cells: cells.iter().map(|&s| s as i64).collect(),
        action,
        steps,
        p_target: prob[..m].to_vec(),
        entry: entry.iter().map(|&i| cells[i] as i64).collect(),
        exit_cells,
        exit_probs,
        p_stuck: flow.stuck,
        p_unfinished: flow.unfinished,
        mean_steps: flow.steps,
        sweeps: sol.sweeps,
        backups: sol.backups,
    })
}

/// Where the mass of a start distribution goes under an option's policy.
struct Flow {
    /// Per rim state, the mass that ends there.
    exit: Vec<f64>,
    stuck: f64,
    unfinished: f64,
    /// Expected row costs until the option ends.
    steps: f64,
}

/// Propagates the uniform distribution over the local states `start` through the policy
/// `action` (block states `0..m` of `model`; states from `m` on are the rim): the expected
/// visits `x = x0 + x Q` of the block states (`Q` the policy's moves between them) by
/// Gauss-Seidel sweeps in the order of the flow (most expected `steps` to the end first,
/// the states without an action last; self-loops folded in), from 0 (so from below), until
/// the mass they have
/// not yet sent out of the block or into a state without an action is below
/// [`EXIT_MASS_TOL`] (or after [`MAX_EXIT_SWEEPS`] sweeps).
fn propagate(
    model: &Mdp,
    action: &[i32],
    steps: &[f64],
    m: usize,
    start: &[usize],
    poll: &Poller<'_>,
) -> Result<Flow, Interrupted> {
    let row_of = |i: usize| model.rows(i).start + action[i] as usize;
    // Incoming moves of every block state (CSR; a self-loop is folded into its state's
    // update), and each acting state's mass out.
    let mut ptr = vec![0usize; m + 1];
    let mut stay = vec![0.0; m];
    for i in (0..m).filter(|&i| action[i] >= 0) {
        model.for_each_successor(row_of(i), |t, p| {
            if t == i {
                stay[i] += p;
            } else if t < m {
                ptr[t + 1] += 1;
            }
        });
    }
    for i in 0..m {
        ptr[i + 1] += ptr[i];
    }
    let mut fill = ptr.clone();
    let mut from = vec![(0u32, 0.0f64); ptr[m]];
    let mut out = vec![0.0; m];
    for i in (0..m).filter(|&i| action[i] >= 0) {
        model.for_each_successor(row_of(i), |t, p| {
            if t >= m {
                out[i] += p;
            } else if t != i {
                from[fill[t]] = (i as u32, p);
                fill[t] += 1;
            }
        });
    }
    let x0 = 1.0 / start.len() as f64;
    let mut first = vec![0.0; m];
    for &i in start {
        first[i] = x0;
    }
    // (Descending keys, ties in index order: the pairs are distinct.)
    let mut keyed: Vec<(f64, u32)> = (0..m)
        .map(|i| (if action[i] < 0 { -1.0 } else { steps[i] }, i as u32))
        .collect();
    keyed.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let order: Vec<usize> = keyed.iter().map(|&(_, i)| i as usize).collect();
    let mut x = vec![0.0; m];
    let mut left = 1.0;
    for _ in 0..MAX_EXIT_SWEEPS {
        poll.tick(m + from.len())?;
        for &i in &order {
            let mut v = first[i];
            for &(j, p) in &from[ptr[i]..ptr[i + 1]] {
                v += x[j as usize] * p;
            }
            // (stay < 1: an acting state's policy leaves it with positive probability.)
            x[i] = v / (1.0 - stay[i]);
        }
        let done: f64 = (0..m)
            .map(|i| if action[i] < 0 { x[i] } else { x[i] * out[i] })
            .sum();
        left = 1.0 - done;
        if left < EXIT_MASS_TOL {
            break;
        }
    }
    let k = model.n_states();
    let mut flow = Flow {
        exit: vec![0.0; k - m],
        stuck: 0.0,
        unfinished: left.max(0.0),
        steps: 0.0,
    };
    for i in 0..m {
        if action[i] < 0 {
            flow.stuck += x[i];
            continue;
        }
        let row = row_of(i);
        flow.steps += x[i] * model.row_cost(row);
        model.for_each_successor(row, |t, p| {
            if t >= m {
                flow.exit[t - m] += x[i] * p;
            }
        });
    }
    Ok(flow)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w x h` grid (actions north, south, west, east; slip: a move goes sideways with
    /// probability `slip / 2` each way, walls keep the robot in place), state `x + w y`.
    fn grid(w: usize, h: usize, slip: f64) -> Mdp {
        let idx = |x: i64, y: i64| -> i64 {
            let (x, y) = (x.clamp(0, w as i64 - 1), y.clamp(0, h as i64 - 1));
            x + w as i64 * y
        };
        let moves: [(i64, i64); 4] = [(0, 1), (0, -1), (-1, 0), (1, 0)];
        let side = [[2, 3], [2, 3], [0, 1], [0, 1]];
        let (mut sp, mut rp, mut col, mut prob) = (vec![0i64], vec![0i64], vec![], vec![]);
        for s in 0..(w * h) as i64 {
            let (x, y) = (s % w as i64, s / w as i64);
            for a in 0..4 {
                let mut out: Vec<(i64, f64)> = vec![];
                let mut add = |t: i64, p: f64| match out.iter_mut().find(|(u, _)| *u == t) {
                    Some(e) => e.1 += p,
                    None => out.push((t, p)),
                };
                let (dx, dy) = moves[a];
                add(idx(x + dx, y + dy), 1.0 - slip);
                for &b in &side[a] {
                    let (dx, dy) = moves[b];
                    add(idx(x + dx, y + dy), slip / 2.0);
                }
                out.retain(|&(_, p)| p > 0.0);
                for (t, p) in out {
                    col.push(t);
                    prob.push(p);
                }
                rp.push(col.len() as i64);
            }
            sp.push(rp.len() as i64 - 1);
        }
        Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap()
    }

    /// Rooms of a 6 x 3 grid: three 2 x 3 rooms side by side (blocks 0, 1, 2).
    fn rooms() -> Vec<i32> {
        (0..18).map(|s| (s % 6) / 2).collect()
    }

    #[test]
    fn deterministic_option_walks_straight_out() {
        let mdp = grid(6, 3, 0.0);
        let got = option_models(&mdp, &rooms(), &[[1, 2], [1, 0]], &|| false).unwrap();
        let east = &got[0];
        assert_eq!(east.cells, vec![2, 3, 8, 9, 14, 15]);
        assert_eq!(east.action, vec![3; 6]);
        assert_eq!(east.steps, vec![2.0, 1.0, 2.0, 1.0, 2.0, 1.0]);
        assert_eq!(east.p_target, vec![1.0; 6]);
        // Entries: the cells next to rooms 0 and 2.
        assert_eq!(east.entry, vec![2, 3, 8, 9, 14, 15]);
        assert_eq!(east.exit_cells, vec![4, 10, 16]);
        for p in &east.exit_probs {
            assert!((p - 1.0 / 3.0).abs() < 1e-15);
        }
        assert_eq!(
            (east.p_stuck, east.p_unfinished, east.mean_steps),
            (0.0, 0.0, 1.5)
        );
        assert_eq!(got[1].action, vec![2; 6]);
        assert_eq!(option_models(&mdp, &rooms(), &[], &|| false), Ok(vec![]));
    }

    #[test]
    fn slippery_option_exits_where_its_probabilities_say() {
        let slip = 0.2;
        let mdp = grid(6, 3, slip);
        let got = option_models(&mdp, &rooms(), &[[1, 2]], &|| false).unwrap();
        let east = &got[0];
        // Room 1 is open to rooms 0 and 2 on its whole sides: moving east from the west
        // column can slip nowhere outside (north/south stay in the room), so every state
        // leaves into room 2 with probability 1.
        for (i, &p) in east.p_target.iter().enumerate() {
            assert!((p - 1.0).abs() < 1e-12, "cell {}: {p}", east.cells[i]);
        }
        let total: f64 = east.exit_probs.iter().sum();
        assert!((total - 1.0).abs() < 1e-12 && east.p_stuck == 0.0);
        assert!(east.exit_cells.iter().all(|&c| c % 6 == 4));
        // Mean steps from the uniform entry distribution = the mean of the steps there.
        let mean: f64 = east.steps.iter().sum::<f64>() / 6.0;
        assert!((east.mean_steps - mean).abs() < 1e-9);
        assert!(east.sweeps > 0 && east.backups > 0);
    }

    #[test]
    fn slips_and_dead_ends() {
        // A 3 x 1 grid, one cell per block: from the middle, east reaches block 2 w.p. 1/2
        // and otherwise stays (a sideways slip hits the wall); north/south risk block 0.
        let mdp = grid(3, 1, 0.5);
        let got = option_models(&mdp, &[0, 1, 2], &[[1, 2]], &|| false).unwrap();
        let m = &got[0];
        assert_eq!((m.action.clone(), m.steps.clone()), (vec![3], vec![2.0]));
        assert_eq!(m.exit_cells, vec![2]);
        assert!(m.p_unfinished < EXIT_MASS_TOL);
        assert!((m.exit_probs[0] + m.p_unfinished - 1.0).abs() < 1e-15);
        assert!((m.mean_steps - 2.0).abs() < 1e-9);
        // Block 0 = {0, 1}: 0 -> {1: .5, 2: .5}; 1 is a dead end (a self-loop); 2 is block
        // 1. Nothing enters block 0, so the start is uniform over its states: half the mass
        // is stuck at once, a quarter after one step.
        let mdp = Mdp::from_csr(
            &[0, 1, 2, 3],
            &[0, 2, 3, 4],
            &[1, 2, 1, 2],
            &[0.5, 0.5, 1.0, 1.0],
            None,
        )
        .unwrap();
        let got = option_models(&mdp, &[0, 0, 1], &[[0, 1]], &|| false).unwrap();
        let m = &got[0];
        assert_eq!(
            (m.action.clone(), m.p_target.clone()),
            (vec![0, -1], vec![0.5, 0.0])
        );
        assert_eq!(m.steps, vec![1.0, f64::INFINITY]);
        assert_eq!(m.entry, Vec::<i64>::new());
        assert_eq!(
            (m.exit_cells.clone(), m.exit_probs.clone()),
            (vec![2], vec![0.25])
        );
        assert_eq!((m.p_stuck, m.mean_steps), (0.75, 0.5));
    }

    #[test]
    fn bad_blocks_and_options_are_named() {
        let mdp = grid(6, 3, 0.1);
        let b = rooms();
        let err = |bo: &[i32], o: &[[i64; 2]]| option_models(&mdp, bo, o, &|| false).unwrap_err();
        assert_eq!(
            err(&b[..5], &[]).to_string(),
            "block_of has length 5, expected 18 (one block per state)"
        );
        let mut bad = b.clone();
        bad[7] = -3;
        assert!(err(&bad, &[])
            .to_string()
            .starts_with("block_of[7] is -3, out of range [0, 18)"));
        assert_eq!(
            err(&b, &[[0, 1], [1, 7]]).to_string(),
            "option 1: toward is 7, a block with no states"
        );
        assert_eq!(
            err(&b, &[[-1, 1]]).to_string(),
            "option 0: block is -1, a block with no states"
        );
        assert_eq!(
            err(&b, &[[2, 2]]).to_string(),
            "option 0: toward is 2, its own block"
        );
        assert_eq!(
            err(&b, &[[0, 1], [0, 2]]).to_string(),
            "option 1: no row of block 0 reaches block 2 (not a neighbour)"
        );
    }

    #[test]
    fn parallel_batches_match_one_by_one_and_stop() {
        // A 160 x 160 grid of 8 x 8 rooms: 400 rooms, each toward its (up to) 4 neighbours.
        let (w, r) = (160usize, 8usize);
        let nb = (w / r) as i64;
        let mdp = grid(w, w, 0.1);
        let block_of: Vec<i32> = (0..w * w)
            .map(|s| ((s % w) / r + (w / r) * ((s / w) / r)) as i32)
            .collect();
        let mut options = Vec::new();
        for b in 0..nb * nb {
            let (bx, by) = (b % nb, b / nb);
            for (dx, dy) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                let (x, y) = (bx + dx, by + dy);
                if (0..nb).contains(&x) && (0..nb).contains(&y) {
                    options.push([b, x + nb * y]);
                }
            }
        }
        let all = option_models(&mdp, &block_of, &options, &|| false).unwrap();
        assert_eq!(all.len(), options.len());
        let work = options.len() * r * r;
        // (BATCH_STATES >= PARALLEL_STATES: this runs in parallel.)
        assert!(work > BATCH_STATES, "two parallel batches at least");
        for (i, o) in options.iter().enumerate().step_by(37) {
            let one = option_models(&mdp, &block_of, &[*o], &|| false).unwrap();
            assert_eq!(one[0], all[i], "option {i}");
        }
        assert_eq!(
            option_models(&mdp, &block_of, &options, &|| true).unwrap_err(),
            OptionError::Interrupted
        );
    }

    #[test]
    fn big_blocks_in_any_order_match_one_by_one() {
        // A 128 x 128 grid in four 64 x 64 blocks (each solved on a reordered copy), every
        // option between neighbours, the options of a block scattered over the list.
        let w = 128usize;
        let mdp = grid(w, w, 0.1);
        let block_of: Vec<i32> = (0..w * w)
            .map(|s| ((s % w) / 64 + 2 * ((s / w) / 64)) as i32)
            .collect();
        // (Parallel: 8 options of 4096 states.)
        const { assert!(64 * 64 >= REORDER_STATES && 8 * 64 * 64 >= PARALLEL_STATES) };
        let options = [
            [0, 1],
            [3, 1],
            [1, 0],
            [2, 3],
            [0, 2],
            [3, 2],
            [1, 3],
            [2, 0],
        ];
        let all = option_models(&mdp, &block_of, &options, &|| false).unwrap();
        for (i, o) in options.iter().enumerate() {
            let one = option_models(&mdp, &block_of, &[*o], &|| false).unwrap();
            assert_eq!(one[0], all[i], "option {i}");
            assert_eq!(all[i].cells.len(), 64 * 64);
            assert!(all[i]
                .exit_cells
                .iter()
                .all(|&c| block_of[c as usize] as i64 == o[1]));
        }
        assert_eq!(
            option_models(&mdp, &block_of, &options, &|| true).unwrap_err(),
            OptionError::Interrupted
        );
    }

    #[test]
    fn batches_hold_an_option_per_thread() {
        let threads = rayon::current_num_threads();
        // Not parallel: one range.
        let whole = batches(5, |_| 1 << 20, |_| 1, false);
        assert_eq!((whole.len(), whole[0].clone()), (1, 0..5));
        // Blocks of one option each, every one over BATCH_STATES: `threads` per batch.
        let got = batches(2 * threads + 1, |_| BATCH_STATES + 1, |_| 1, true);
        let mut want: Vec<Range<usize>> = (0..2).map(|b| b * threads..(b + 1) * threads).collect();
        want.push(2 * threads..2 * threads + 1);
        assert_eq!(got, want);
        // Small blocks: batches of about BATCH_STATES block states.
        let got = batches(100, |_| BATCH_STATES / 10, |_| 1, true);
        assert!(got
            .iter()
            .all(|r| r.len() == 10.max(threads).min(100 - r.start)));
        assert_eq!(got.last().map(|r| r.end), Some(100));
    }
}
