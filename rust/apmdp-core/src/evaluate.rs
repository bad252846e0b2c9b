//! Exact evaluation of a policy over (world state, automaton state) as a Markov chain.
//!
//! A policy gives, per automaton state `q` and world state `s`, the row to take (its index
//! among `s`'s rows) or none. Executed on the product of the world with a deterministic
//! automaton (the convention of [`crate::product`]: a row of `s` moving to `s'` moves the
//! automaton to `q' = delta(q, L(s'))`, the start is `(s0, delta(q0, L(s0)))`), it is a
//! Markov chain. [`policy_chain`] builds the chain over the product states it reaches from
//! the start only (breadth first, taking each state's chosen row); [`evaluate_policy`]
//! builds it and solves it with the core's solver: the probability of reaching an
//! accepting state, exactly 1.0 when the graph analysis of the solve shows it is reached
//! with probability 1 (and then the expected number of steps), never 1.0 otherwise.
//!
//! Accepting product states are terminal (the task is done). Rejecting ones, and product
//! states where the policy has no row, are failures: terminal, not accepting.

use thiserror::Error;

use crate::error::{ModelError, SolveError};
use crate::graph::{backward, prob1};
use crate::mdp::{prefetch, Mdp, Transitions, MAX_IDS};
use crate::product::{reserve, validate, Automaton, DENSE_LIMIT};
use crate::stop::{collect, Interrupted, Poller, POLL_EVERY};
use crate::vi::{solve_polled, Objective, Options, Problem, Status, BELOW_ONE};

/// A bad argument to [`policy_chain`] or [`evaluate_policy`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EvaluateError {
    /// The world or the automaton is malformed, the start is out of range, the chain is
    /// too large for 32-bit ids or its arrays could not be allocated, or the stop flag was
    /// raised during the construction.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A solve of the chain failed (the stop flag was raised).
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// The policy table does not have one entry per (automaton state, world state).
    #[error("policy has length {got}, expected n_q * n_states = {n_q} * {n_states} = {expected}")]
    PolicyLength {
        /// Its length.
        got: usize,
        /// Automaton states.
        n_q: usize,
        /// World states.
        n_states: usize,
        /// `n_q * n_states`.
        expected: usize,
    },
    /// A policy entry is neither -1 nor a row index of its world state.
    #[error("policy[{q}][{state}] is {value}, expected a row index in [0, {rows}) or -1 (none)")]
    PolicyAction {
        /// The automaton state.
        q: usize,
        /// The world state.
        state: usize,
        /// The entry.
        value: i64,
        /// The number of rows of the world state.
        rows: usize,
    },
    /// A solve of the chain hit its sweep cap before converging (its value would be wrong).
    #[error("the {objective} solve of the policy's chain did not converge in {sweeps} sweeps")]
    NotConverged {
        /// The objective solved.
        objective: &'static str,
        /// The sweeps run.
        sweeps: u64,
    },
}

impl EvaluateError {
    /// Whether the caller's stop flag ended the call.
    pub fn is_interrupted(&self) -> bool {
        matches!(self, EvaluateError::Model(ModelError::Interrupted))
            || matches!(self, EvaluateError::Solve(e) if *e.innermost() == SolveError::Interrupted)
    }
}

impl From<Interrupted> for EvaluateError {
    fn from(_: Interrupted) -> Self {
        EvaluateError::Model(ModelError::Interrupted)
    }
}

/// The Markov chain of a policy on the product: one row per chain state, chain state 0 the
/// start, states in breadth-first discovery order. Terminal states (accepting or failed)
/// have a self-loop.
#[derive(Debug)]
pub struct PolicyChain {
    /// The chain (one row per state).
    pub mdp: Mdp,
    /// World state of each chain state.
    pub state: Vec<u32>,
    /// Automaton state of each chain state.
    pub q: Vec<u32>,
    /// Chain states whose automaton state is accepting (the task is done).
    pub accepting: Vec<bool>,
    /// Chain states that failed: rejecting, or without a row of the policy.
    pub failed: Vec<bool>,
}

/// What a policy achieves from its start (the result of [`evaluate_policy`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// The probability of reaching an accepting product state: exactly 1.0 when the
    /// graph analysis shows every execution does, otherwise below 1.0 (a value the sweeps
    /// bring to within rounding of 1 is reported as the largest `f64` below 1).
    pub success_probability: f64,
    /// The expected number of steps until an accepting state when the probability is 1,
    /// else `None` (the expectation is infinite).
    pub expected_steps: Option<f64>,
    /// The number of chain states (product states the policy reaches from the start,
    /// terminal and failed states included).
    pub chain_states: usize,
    /// Sweeps of the solve run on the chain (0 when none was needed: the start accepting,
    /// or no accepting state reachable).
    pub sweeps: u64,
    /// Bellman updates of single states of that solve.
    pub backups: u64,
}

/// The chain's ids of (world state, automaton state) pairs seen so far (dense up to the
/// product's [`DENSE_LIMIT`] pairs).
enum Seen {
    /// `id[s * n_q + q]` is the chain id + 1 (0: not seen); zeroed memory, so only the
    /// pages of reached cells are ever touched.
    Dense { n_q: usize, id: Vec<u32> },
    /// Keyed by `(s << 32) | q`.
    Sparse(rustc_hash::FxHashMap<u64, u32>),
}

impl Seen {
    /// The id of `(s, q)`, giving it `next` when it is new; `(id, new)`.
    #[inline(always)]
    fn get_or_insert(&mut self, s: usize, q: usize, next: u32) -> (u32, bool) {
        match self {
            Seen::Dense { n_q, id } => {
                let slot = &mut id[s * *n_q + q];
                if *slot == 0 {
                    *slot = next + 1;
                    (next, true)
                } else {
                    (*slot - 1, false)
                }
            }
            Seen::Sparse(map) => {
                let mut new = false;
                let id = *map.entry(((s as u64) << 32) | q as u64).or_insert_with(|| {
                    new = true;
                    next
                });
                (id, new)
            }
        }
    }
}

/// How many queue entries ahead the chain's breadth-first construction fetches the world
/// rows it will read (in stages: the policy entry, the row's pointer, its entries, their
/// letters and index slots); each is a cache miss otherwise, the construction's main cost.
const AHEAD: usize = 8;

/// Checks that `policy` has one entry per (q, state), each -1 or a row index of its state.
fn check_policy<A: Copy + Into<i64>>(
    world: &Mdp,
    policy: &[A],
    n_q: usize,
    poll: &Poller<'_>,
) -> Result<(), EvaluateError> {
    let n = world.n_states();
    let expected = n_q.saturating_mul(n);
    if policy.len() != expected {
        return Err(EvaluateError::PolicyLength {
            got: policy.len(),
            n_q,
            n_states: n,
            expected,
        });
    }
    // Fast path: every entry in [-1, fewest rows of a state); else find the first bad one.
    let mut fewest = usize::MAX;
    for s in 0..n {
        poll.at(s)?;
        fewest = fewest.min(world.rows(s).len());
    }
    let fewest = fewest as i64;
    let mut start = 0;
    for block in policy.chunks(POLL_EVERY) {
        poll.tick(block.len())?;
        let ok = block.iter().fold(true, |ok, &a| {
            let a: i64 = a.into();
            ok & (a >= -1) & (a < fewest)
        });
        if !ok {
            for (i, &a) in block.iter().enumerate() {
                let (q, s) = ((start + i) / n, (start + i) % n);
                let (a, rows) = (a.into(), world.rows(s).len());
                if a < -1 || a >= rows as i64 {
                    return Err(EvaluateError::PolicyAction {
                        q,
                        state: s,
                        value: a,
                        rows,
                    });
                }
            }
        }
        start += block.len();
    }
    Ok(())
}

/// The Markov chain of `policy` on the product of `world` with `aut`, from world state
/// `s0`: only the product states the chain reaches from `(s0, delta(q0, L(s0)))`.
///
/// `letters[s]` is the letter id of world state `s`; `policy[q * n_states + s]` is the row
/// (index among `s`'s rows) the policy takes at product state `(s, q)`, -1 for none. A
/// product state is expanded by its chosen row only; accepting, rejecting and policy-less
/// states are terminal (a self-loop). Fails with [`EvaluateError::PolicyLength`] or
/// [`EvaluateError::PolicyAction`] for a malformed policy (every entry is checked, reached
/// or not), with [`EvaluateError::Model`] for a malformed world, automaton or start, a
/// chain beyond 32-bit ids or arrays that cannot be allocated, and once `stop` (polled as
/// [`crate::stop`] describes) returns true.
///
/// ```
/// use apmdp_core::{policy_chain, Automaton, Mdp};
/// // A corridor 0 - 1 - 2 (actions left, right); letter 1 only at cell 2; "F b".
/// let world = Mdp::from_successors(2, &[0, 1, 0, 2, 1, 2], None).unwrap();
/// let aut = Automaton { delta: &[0, 1, 1, 1], n_letters: 2, q0: 0, accepting: &[false, true], rejecting: &[false, false] };
/// // Right everywhere in q0; in q1 (accepting) no action is needed.
/// let chain = policy_chain(&world, &[0, 0, 1], &aut, &[1i8, 1, 1, -1, -1, -1], 0, &|| false).unwrap();
/// assert_eq!((chain.state, chain.q), (vec![0, 1, 2], vec![0, 0, 1]));
/// assert_eq!(chain.accepting, vec![false, false, true]);
/// ```
pub fn policy_chain<A: Copy + Into<i64>>(
    world: &Mdp,
    letters: &[i64],
    aut: &Automaton<'_>,
    policy: &[A],
    s0: usize,
    stop: &dyn Fn() -> bool,
) -> Result<PolicyChain, EvaluateError> {
    build(world, letters, aut, policy, s0, &Poller::new(stop))
}

fn build<A: Copy + Into<i64>>(
    world: &Mdp,
    letters: &[i64],
    aut: &Automaton<'_>,
    policy: &[A],
    s0: usize,
    poll: &Poller<'_>,
) -> Result<PolicyChain, EvaluateError> {
    let n_q = validate(world, letters, aut, s0, poll)?;
    check_policy(world, policy, n_q, poll)?;
    let n = world.n_states();
    let nl = aut.n_letters;
    let step = |q: usize, s: usize| aut.delta[q * nl + letters[s] as usize] as usize;
    let pairs = n.saturating_mul(n_q);
    let mut seen = if pairs <= DENSE_LIMIT {
        Seen::Dense {
            n_q,
            id: vec![0; pairs],
        }
    } else {
        Seen::Sparse(rustc_hash::FxHashMap::default())
    };
    let q_start = step(aut.q0, s0);
    seen.get_or_insert(s0, q_start, 0);
    let mut state: Vec<u32> = vec![s0 as u32];
    let mut qs: Vec<u32> = vec![q_start as u32];
    let mut accepting: Vec<bool> = Vec::new();
    let mut failed: Vec<bool> = Vec::new();
    let mut row_ptr: Vec<usize> = vec![0];
    let mut col: Vec<u32> = Vec::new();
    let mut prob: Vec<f64> = Vec::new();
    let too_large = |count: usize| ModelError::TooLarge {
        field: "chain states",
        value: count,
        max: MAX_IDS,
    };
    let sparse = match world.transitions() {
        Transitions::Sparse {
            state_ptr,
            row_ptr,
            col,
            prob,
        } => Some((state_ptr, row_ptr, col, prob)),
        Transitions::Deterministic { .. } => None,
    };
    // The world row the policy takes at (s, q); none at terminal and policy-less states.
    let chosen = |s: usize, q: usize| -> Option<usize> {
        let a: i64 = policy[q * n + s].into();
        (a >= 0 && !aut.accepting[q] && !aut.rejecting[q]).then(|| world.rows(s).start + a as usize)
    };
    let mut head = 0;
    while head < state.len() {
        if let Some((sp, rp, wc, wp)) = sparse {
            // The queue says which world rows come next: fetch them ahead, in stages.
            if let Some(&s) = state.get(head + 3 * AHEAD) {
                prefetch(policy, qs[head + 3 * AHEAD] as usize * n + s as usize);
                prefetch(sp, s as usize);
            }
            if let Some(&s) = state.get(head + 2 * AHEAD) {
                if let Some(r) = chosen(s as usize, qs[head + 2 * AHEAD] as usize) {
                    prefetch(rp, r);
                }
            }
            if let Some(&s) = state.get(head + AHEAD) {
                if let Some(r) = chosen(s as usize, qs[head + AHEAD] as usize) {
                    prefetch(wc, rp[r]);
                    prefetch(wp, rp[r]);
                }
            }
            if let Some(&s) = state.get(head + AHEAD / 2) {
                if let Some(r) = chosen(s as usize, qs[head + AHEAD / 2] as usize) {
                    for &t in &wc[rp[r]..rp[r + 1]] {
                        prefetch(letters, t as usize);
                        if let Seen::Dense { n_q, id } = &seen {
                            prefetch(id, t as usize * n_q);
                        }
                    }
                }
            }
        }
        let (s, q) = (state[head] as usize, qs[head] as usize);
        let me = head as u32;
        head += 1;
        let row = chosen(s, q);
        reserve(&mut accepting, 1, "chain states")?;
        reserve(&mut failed, 1, "chain states")?;
        reserve(&mut row_ptr, 1, "chain rows")?;
        accepting.push(aut.accepting[q]);
        failed.push(row.is_none() && !aut.accepting[q]);
        if let Some(row) = row {
            let mut err: Result<(), ModelError> = Ok(());
            let entries = sparse.map_or(1, |(_, rp, _, _)| rp[row + 1] - rp[row]);
            poll.tick(entries)?;
            reserve(&mut col, entries, "chain entries")?;
            reserve(&mut prob, entries, "chain entries")?;
            world.for_each_successor(row, |s2, p| {
                let q2 = step(q, s2);
                let (id, new) = seen.get_or_insert(s2, q2, state.len() as u32);
                if new {
                    if state.len() >= MAX_IDS {
                        err = Err(too_large(state.len() + 1));
                    }
                    if err.is_ok() {
                        err = reserve(&mut state, 1, "chain states")
                            .and_then(|()| reserve(&mut qs, 1, "chain states"));
                    }
                    if err.is_ok() {
                        state.push(s2 as u32);
                        qs.push(q2 as u32);
                    }
                }
                col.push(id);
                prob.push(p);
            });
            err?;
        } else {
            poll.tick(1)?;
            reserve(&mut col, 1, "chain entries")?;
            reserve(&mut prob, 1, "chain entries")?;
            col.push(me);
            prob.push(1.0);
        }
        if col.len() > MAX_IDS {
            return Err(too_large(col.len()).into());
        }
        row_ptr.push(col.len());
    }
    let n_chain = state.len();
    let trans = Transitions::Sparse {
        state_ptr: (0..=n_chain).collect(),
        row_ptr,
        col,
        prob,
    };
    Ok(PolicyChain {
        mdp: Mdp::from_parts(n_chain, trans, None),
        state,
        q: qs,
        accepting,
        failed,
    })
}

/// The success probability and expected steps of `policy` from `s0`, computed exactly on
/// its chain ([`policy_chain`], whose arguments and errors it shares).
///
/// The accepting chain states are the target, the failed ones are avoided. The graph
/// analysis of [`crate::solve`] (the states reaching the target with positive probability,
/// and those reaching it with probability 1: [`crate::graph::prob1e`]) decides first:
/// probability 0 with nothing to solve, or exactly 1 and a min-cost solve for the
/// expected steps, or else a max-probability solve for its value, reported below 1. Fails
/// with [`EvaluateError::NotConverged`] when the solve hits its sweep cap.
///
/// ```
/// use apmdp_core::{evaluate_policy, Automaton, Mdp};
/// // State 0 moves to 1 (the goal) or 2 (a trap), 1/2 each, or stays; "F b" with b at 1.
/// let world = Mdp::from_csr(&[0, 2, 3, 4], &[0, 2, 3, 4, 5], &[1, 2, 0, 1, 2], &[0.5, 0.5, 1.0, 1.0, 1.0], None).unwrap();
/// let aut = Automaton { delta: &[0, 1, 1, 1], n_letters: 2, q0: 0, accepting: &[false, true], rejecting: &[false, false] };
/// let letters = [0, 1, 0];
/// let risky = evaluate_policy(&world, &letters, &aut, &[0i8, 0, 0, -1, -1, -1], 0, &|| false).unwrap();
/// assert_eq!((risky.success_probability, risky.expected_steps), (0.5, None));
/// assert_eq!(risky.chain_states, 3); // (0, q0), (1, q1), (2, q0)
/// let idle = evaluate_policy(&world, &letters, &aut, &[1i8, 0, -1, -1, -1, -1], 0, &|| false).unwrap();
/// assert_eq!(idle.success_probability, 0.0);
/// ```
pub fn evaluate_policy<A: Copy + Into<i64>>(
    world: &Mdp,
    letters: &[i64],
    aut: &Automaton<'_>,
    policy: &[A],
    s0: usize,
    stop: &dyn Fn() -> bool,
) -> Result<Evaluation, EvaluateError> {
    let poll = Poller::new(stop);
    let chain = build(world, letters, aut, policy, s0, &poll)?;
    let n = chain.mdp.n_states();
    let mut out = Evaluation {
        success_probability: 0.0,
        expected_steps: None,
        chain_states: n,
        sweeps: 0,
        backups: 0,
    };
    if chain.accepting[0] {
        out.success_probability = 1.0; // done at the start: nothing to solve
        out.expected_steps = Some(0.0);
        return Ok(out);
    }
    // The graph analysis first (the chain states reaching an accepting one with positive
    // probability, and those reaching it with probability 1): it decides which solve runs
    // (each solve runs its own analysis of the chain again).
    let allowed = collect(n, &poll, |s| !chain.accepting[s] && !chain.failed[s])?;
    let reach = backward(&chain.mdp, &chain.accepting, &allowed, &poll)?;
    if !reach.seen[0] {
        return Ok(out); // the task is never completed: nothing to solve
    }
    let sure = match prob1(&chain.mdp, &chain.accepting, &reach.seen, &reach.via, &poll)? {
        Some((p1, _)) => p1[0],
        None => true, // a deterministic chain reaching the target reaches it surely
    };
    let problem = Problem {
        target: Some(&chain.accepting),
        avoid: Some(&chain.failed),
        start: Some(0),
    };
    let opts = Options {
        max_plan_steps: 0,
        ..Options::default()
    };
    let objective = if sure {
        Objective::MinCost
    } else {
        Objective::MaxProb
    };
    let sol = solve_polled(&chain.mdp, objective, &problem, &opts, &poll)?;
    out.sweeps = sol.sweeps;
    out.backups = sol.backups;
    if sol.status != Status::Converged {
        return Err(EvaluateError::NotConverged {
            objective: objective.name(),
            sweeps: sol.sweeps,
        });
    }
    let value = sol.values[0];
    if sure {
        // The solve's own graph analysis is this one: its value is finite.
        debug_assert!(value.is_finite());
        out.success_probability = 1.0;
        out.expected_steps = Some(value);
    } else {
        // Not reached with probability 1 (the graph analysis says so): never 1.0.
        out.success_probability = value.clamp(0.0, BELOW_ONE);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corridor() -> (Mdp, [i64; 3]) {
        let world = Mdp::from_successors(2, &[0, 1, 0, 2, 1, 2], None).unwrap();
        (world, [0, 0, 1])
    }

    const F_B: Automaton<'static> = Automaton {
        delta: &[0, 1, 1, 1],
        n_letters: 2,
        q0: 0,
        accepting: &[false, true],
        rejecting: &[false, false],
    };

    #[test]
    fn bad_policies_name_the_entry() {
        let (world, letters) = corridor();
        let err = evaluate_policy(&world, &letters, &F_B, &[0i8; 5], 0, &|| false).unwrap_err();
        assert_eq!(
            err.to_string(),
            "policy has length 5, expected n_q * n_states = 2 * 3 = 6"
        );
        let bad = [1i32, 1, 1, -1, 2, -1];
        let err = evaluate_policy(&world, &letters, &F_B, &bad, 0, &|| false).unwrap_err();
        assert_eq!(
            err.to_string(),
            "policy[1][1] is 2, expected a row index in [0, 2) or -1 (none)"
        );
        let err = evaluate_policy(&world, &letters, &F_B, &[-2i8, 0, 0, 0, 0, 0], 0, &|| false)
            .unwrap_err();
        assert!(err.to_string().starts_with("policy[0][0] is -2"), "{err}");
        let err = evaluate_policy(&world, &letters, &F_B, &[0i8; 6], 3, &|| false).unwrap_err();
        assert_eq!(err.to_string(), "start is 3, expected a state in [0, 3)");
        let err = evaluate_policy(&world, &[0, 0], &F_B, &[0i8; 6], 0, &|| false).unwrap_err();
        assert!(
            err.to_string().contains("letter_of_state has length 2"),
            "{err}"
        );
    }

    #[test]
    fn deterministic_world_and_start_already_accepting() {
        let (world, letters) = corridor();
        let right = [1i8, 1, 1, -1, -1, -1];
        let v = evaluate_policy(&world, &letters, &F_B, &right, 0, &|| false).unwrap();
        assert_eq!(v.success_probability, 1.0);
        assert_eq!((v.expected_steps, v.chain_states), (Some(2.0), 3));
        let v = evaluate_policy(&world, &letters, &F_B, &right, 2, &|| false).unwrap();
        assert_eq!((v.success_probability, v.expected_steps), (1.0, Some(0.0)));
        assert_eq!((v.chain_states, v.sweeps), (1, 0));
        // A hole at cell 1: the chain stops there, a failure.
        let hole = [1i8, -1, 1, -1, -1, -1];
        let v = evaluate_policy(&world, &letters, &F_B, &hole, 0, &|| false).unwrap();
        assert_eq!(
            (v.success_probability, v.expected_steps, v.chain_states),
            (0.0, None, 2)
        );
    }

    #[test]
    fn stop_flag_ends_a_large_evaluation() {
        // A ring of 300,000 cells (one action): the chain is the whole ring.
        let n = 300_000i64;
        let succ: Vec<i64> = (0..n).map(|s| (s + 1) % n).collect();
        let world = Mdp::from_successors(1, &succ, None).unwrap();
        let mut letters = vec![0i64; n as usize];
        letters[n as usize - 1] = 1;
        let policy = vec![0i8; 2 * n as usize];
        for raise_at in [2, 8] {
            let calls = std::cell::Cell::new(0u32);
            let stop = || {
                calls.set(calls.get() + 1);
                calls.get() >= raise_at
            };
            let err = evaluate_policy(&world, &letters, &F_B, &policy, 0, &stop).unwrap_err();
            assert!(err.is_interrupted(), "{err}");
            assert_eq!(calls.get(), raise_at);
        }
        let v = evaluate_policy(&world, &letters, &F_B, &policy, 0, &|| false).unwrap();
        assert_eq!(v.expected_steps, Some((n - 1) as f64));
        assert_eq!(v.chain_states, n as usize);
    }
}
