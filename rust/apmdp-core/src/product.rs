//! The reachable product of a world MDP with a deterministic automaton over letter ids.
//!
//! Convention (as the paper): from product state `(s, q)` a row of `s` moving to `s'` moves
//! the automaton to `q' = delta(q, L(s'))`; the product starts at `(s0, delta(q0, L(s0)))`.
//! Accepting and rejecting product states are terminal (self-loops, never expanded).

use rustc_hash::FxHashMap;

use crate::error::ModelError;
use crate::mdp::{Mdp, Transitions, MAX_IDS};
use crate::stop::Poller;

/// A deterministic automaton over letter ids, as flat arrays.
#[derive(Debug, Clone, Copy)]
pub struct Automaton<'a> {
    /// Transition table, row-major `[n_q, n_letters]`: `delta[q * n_letters + letter]`.
    pub delta: &'a [i64],
    /// Number of letters (columns of `delta`).
    pub n_letters: usize,
    /// Initial state.
    pub q0: usize,
    /// Accepting states (task done), length `n_q`.
    pub accepting: &'a [bool],
    /// Rejecting states (task failed), length `n_q`.
    pub rejecting: &'a [bool],
}

/// The reachable product: product state `p` is world state `state[p]` with automaton state
/// `q[p]`; product state 0 is the start.
#[derive(Debug)]
pub struct Product {
    /// The product MDP (deterministic when the world is).
    pub mdp: Mdp,
    /// World state of each product state.
    pub state: Vec<u32>,
    /// Automaton state of each product state.
    pub q: Vec<u32>,
    /// Product states whose automaton state is accepting.
    pub accepting: Vec<bool>,
    /// Product states whose automaton state is rejecting.
    pub rejecting: Vec<bool>,
}

/// Dense index up to this many (state, q) pairs (and at most 16 per allowed product
/// state), a hash map beyond.
pub(crate) const DENSE_LIMIT: usize = 1 << 26;

/// Makes room for `extra` more entries in `v`, refusing (instead of aborting the process)
/// when the memory cannot be had.
#[inline(always)]
pub(crate) fn reserve<T>(
    v: &mut Vec<T>,
    extra: usize,
    field: &'static str,
) -> Result<(), ModelError> {
    if v.capacity() - v.len() >= extra {
        return Ok(());
    }
    let more = extra.max(v.len()).max(1024);
    v.try_reserve(more).map_err(|_| ModelError::OutOfMemory {
        field,
        count: more,
        bytes: more.saturating_mul(std::mem::size_of::<T>()),
    })
}

enum Index {
    Dense { n_q: usize, id: Vec<u32> },
    Sparse { id: FxHashMap<u64, u32> },
}

impl Index {
    #[inline(always)]
    fn get_or_insert(&mut self, s: usize, q: usize, next: u32) -> (u32, bool) {
        match self {
            Index::Dense { n_q, id } => {
                let slot = &mut id[s * *n_q + q];
                if *slot == u32::MAX {
                    *slot = next;
                    (next, true)
                } else {
                    (*slot, false)
                }
            }
            Index::Sparse { id } => {
                let key = ((s as u64) << 32) | q as u64;
                let mut new = false;
                let v = *id.entry(key).or_insert_with(|| {
                    new = true;
                    next
                });
                (v, new)
            }
        }
    }
}

pub(crate) fn validate(
    world: &Mdp,
    letters: &[i64],
    aut: &Automaton<'_>,
    s0: usize,
    poll: &Poller<'_>,
) -> Result<usize, ModelError> {
    let n = world.n_states();
    if letters.len() != n {
        return Err(ModelError::Length {
            field: "letter_of_state",
            got: letters.len(),
            expected: n,
        });
    }
    if aut.n_letters == 0 {
        return Err(ModelError::BadScalar {
            field: "n_letters",
            value: "0".into(),
            expected: "expected at least 1".into(),
        });
    }
    if aut.delta.is_empty() || aut.delta.len() % aut.n_letters != 0 {
        return Err(ModelError::BadScalar {
            field: "len(delta)",
            value: aut.delta.len().to_string(),
            expected: format!(
                "expected a positive multiple of n_letters = {}",
                aut.n_letters
            ),
        });
    }
    let n_q = aut.delta.len() / aut.n_letters;
    for (i, &l) in letters.iter().enumerate() {
        poll.tick(1)?;
        if l < 0 || l as usize >= aut.n_letters {
            return Err(ModelError::IndexOutOfRange {
                field: "letter_of_state",
                index: i,
                value: l,
                bound: aut.n_letters,
            });
        }
    }
    for (i, &q) in aut.delta.iter().enumerate() {
        poll.tick(1)?;
        if q < 0 || q as usize >= n_q {
            return Err(ModelError::IndexOutOfRange {
                field: "delta",
                index: i,
                value: q,
                bound: n_q,
            });
        }
    }
    for (field, m) in [("accepting", aut.accepting), ("rejecting", aut.rejecting)] {
        if m.len() != n_q {
            return Err(ModelError::Length {
                field,
                got: m.len(),
                expected: n_q,
            });
        }
    }
    if let Some(q) = (0..n_q).find(|&q| aut.accepting[q] && aut.rejecting[q]) {
        return Err(ModelError::BadScalar {
            field: "automaton state",
            value: q.to_string(),
            expected: "expected accepting and rejecting to be disjoint".into(),
        });
    }
    if aut.q0 >= n_q {
        return Err(ModelError::BadScalar {
            field: "q0",
            value: aut.q0.to_string(),
            expected: format!("expected a state in [0, {n_q})"),
        });
    }
    if s0 >= n {
        return Err(ModelError::BadScalar {
            field: "start",
            value: s0.to_string(),
            expected: format!("expected a state in [0, {n})"),
        });
    }
    Ok(n_q)
}

/// The default cap on product states of the bindings (an error beyond it, never a hang).
pub const DEFAULT_MAX_PRODUCT_STATES: usize = 100_000_000;

/// Builds the reachable product of `world` with `aut` from world state `s0`, breadth first
/// (product ids in discovery order). `letters[s]` is the letter id of world state `s`.
/// Fails with [`ModelError::TooLarge`] when more than `max_states` product states are
/// reachable, with [`ModelError::OutOfMemory`] when the product's arrays cannot be
/// allocated, and with [`ModelError::Interrupted`] once `stop` (polled as
/// [`crate::stop`] describes) returns true.
///
/// ```
/// use apmdp_core::{build_product, Automaton, Mdp};
/// // A corridor 0 - 1 - 2 (actions left, right); letter 1 only at cell 2.
/// let world = Mdp::from_successors(2, &[0, 1, 0, 2, 1, 2], None).unwrap();
/// // "F b": q0 --b--> q1 (accepting).
/// let aut = Automaton { delta: &[0, 1, 1, 1], n_letters: 2, q0: 0, accepting: &[false, true], rejecting: &[false, false] };
/// let p = build_product(&world, &[0, 0, 1], &aut, 0, 1000, &|| false).unwrap();
/// assert_eq!(p.mdp.n_states(), 3);
/// assert_eq!(p.accepting, vec![false, false, true]);
/// ```
pub fn build_product(
    world: &Mdp,
    letters: &[i64],
    aut: &Automaton<'_>,
    s0: usize,
    max_states: usize,
    stop: &dyn Fn() -> bool,
) -> Result<Product, ModelError> {
    let poll = Poller::new(stop);
    let n_q = validate(world, letters, aut, s0, &poll)?;
    let n = world.n_states();
    let max_states = max_states.clamp(1, MAX_IDS);
    let nl = aut.n_letters;
    let step = |q: usize, s: usize| aut.delta[q * nl + letters[s] as usize] as usize;
    let pairs = n.saturating_mul(n_q);
    let mut index = if pairs <= DENSE_LIMIT.min(max_states.saturating_mul(16)) {
        Index::Dense {
            n_q,
            id: vec![u32::MAX; n * n_q],
        }
    } else {
        Index::Sparse {
            id: FxHashMap::default(),
        }
    };
    let mut p_state: Vec<u32> = Vec::new();
    let mut p_q: Vec<u32> = Vec::new();
    let q_start = step(aut.q0, s0);
    index.get_or_insert(s0, q_start, 0);
    p_state.push(s0 as u32);
    p_q.push(q_start as u32);
    let terminal_q = |q: usize| aut.accepting[q] || aut.rejecting[q];
    let too_large = |count: usize| ModelError::TooLarge {
        field: "product states",
        value: count,
        max: max_states,
    };

    let mut head = 0usize;
    macro_rules! visit {
        ($q:expr, $s2:expr) => {{
            let s2 = $s2;
            let q2 = step($q, s2);
            let next = p_state.len() as u32;
            let (id, new) = index.get_or_insert(s2, q2, next);
            if new {
                if p_state.len() >= max_states {
                    return Err(too_large(p_state.len() + 1));
                }
                reserve(&mut p_state, 1, "product states")?;
                reserve(&mut p_q, 1, "product states")?;
                p_state.push(s2 as u32);
                p_q.push(q2 as u32);
            }
            id
        }};
    }
    let (trans, cost) = match world.transitions() {
        Transitions::Deterministic { n_actions, succ } => {
            let k = *n_actions;
            let mut out: Vec<u32> = Vec::new();
            let mut cost = world.cost().map(|_| Vec::<f64>::new());
            while head < p_state.len() {
                poll.tick(k)?;
                let s = p_state[head] as usize;
                let q = p_q[head] as usize;
                let me = head as u32;
                head += 1;
                reserve(&mut out, k, "product rows")?;
                if let (Some(c), Some(wc)) = (cost.as_mut(), world.cost()) {
                    reserve(c, k, "product costs")?;
                    c.extend_from_slice(&wc[s * k..(s + 1) * k]);
                }
                if terminal_q(q) {
                    out.extend(std::iter::repeat_n(me, k));
                    continue;
                }
                for a in 0..k {
                    let id = visit!(q, succ[s * k + a] as usize);
                    out.push(id);
                }
            }
            (
                Transitions::Deterministic {
                    n_actions: k,
                    succ: out,
                },
                cost,
            )
        }
        Transitions::Sparse {
            state_ptr,
            row_ptr,
            col,
            prob,
        } => {
            let mut sp = vec![0usize];
            let mut rp = vec![0usize];
            let mut pc: Vec<u32> = Vec::new();
            let mut pp: Vec<f64> = Vec::new();
            let mut cost = world.cost().map(|_| Vec::<f64>::new());
            while head < p_state.len() {
                let s = p_state[head] as usize;
                let q = p_q[head] as usize;
                let me = head as u32;
                head += 1;
                let (r0, r1) = (state_ptr[s], state_ptr[s + 1]);
                let entries = row_ptr[r1] - row_ptr[r0];
                poll.tick(entries + 1)?;
                reserve(&mut rp, r1 - r0, "product rows")?;
                reserve(&mut pc, entries, "product entries")?;
                reserve(&mut pp, entries, "product entries")?;
                if let (Some(c), Some(wc)) = (cost.as_mut(), world.cost()) {
                    reserve(c, r1 - r0, "product costs")?;
                    c.extend_from_slice(&wc[state_ptr[s]..state_ptr[s + 1]]);
                }
                for r in state_ptr[s]..state_ptr[s + 1] {
                    if terminal_q(q) {
                        pc.push(me);
                        pp.push(1.0);
                    } else {
                        for e in row_ptr[r]..row_ptr[r + 1] {
                            let id = visit!(q, col[e] as usize);
                            pc.push(id);
                            pp.push(prob[e]);
                        }
                    }
                    if pc.len() > MAX_IDS {
                        return Err(too_large(pc.len()));
                    }
                    rp.push(pc.len());
                }
                reserve(&mut sp, 1, "product states")?;
                sp.push(rp.len() - 1);
            }
            (
                Transitions::Sparse {
                    state_ptr: sp,
                    row_ptr: rp,
                    col: pc,
                    prob: pp,
                },
                cost,
            )
        }
    };
    let n_p = p_state.len();
    let accepting = p_q.iter().map(|&q| aut.accepting[q as usize]).collect();
    let rejecting = p_q.iter().map(|&q| aut.rejecting[q as usize]).collect();
    Ok(Product {
        mdp: Mdp::from_parts(n_p, trans, cost),
        state: p_state,
        q: p_q,
        accepting,
        rejecting,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_delta() {
        let world = Mdp::from_successors(1, &[0], None).unwrap();
        let aut = Automaton {
            delta: &[3],
            n_letters: 1,
            q0: 0,
            accepting: &[false],
            rejecting: &[false],
        };
        let err = build_product(&world, &[0], &aut, 0, 10, &|| false).unwrap_err();
        assert!(err.to_string().contains("delta[0] is 3"), "{err}");
    }

    #[test]
    fn limit_is_enforced() {
        let world = Mdp::from_successors(1, &[1, 2, 0], None).unwrap();
        let aut = Automaton {
            delta: &[0],
            n_letters: 1,
            q0: 0,
            accepting: &[false],
            rejecting: &[false],
        };
        assert!(build_product(&world, &[0, 0, 0], &aut, 0, 2, &|| false).is_err());
        assert_eq!(
            build_product(&world, &[0, 0, 0], &aut, 0, 3, &|| false)
                .unwrap()
                .mdp
                .n_states(),
            3
        );
    }

    #[test]
    fn stop_flag_ends_a_large_build() {
        // A ring of 300,000 cells, one letter, one automaton state: 300,000 product states.
        let n = 300_000i64;
        let succ: Vec<i64> = (0..n).map(|s| (s + 1) % n).collect();
        let world = Mdp::from_successors(1, &succ, None).unwrap();
        let aut = Automaton {
            delta: &[0],
            n_letters: 1,
            q0: 0,
            accepting: &[false],
            rejecting: &[false],
        };
        let letters = vec![0i64; n as usize];
        let calls = std::cell::Cell::new(0u32);
        // Raised at the third poll: inside the breadth-first expansion.
        let stop = || {
            calls.set(calls.get() + 1);
            calls.get() >= 3
        };
        let err = build_product(&world, &letters, &aut, 0, 1 << 20, &stop).unwrap_err();
        assert_eq!(err, ModelError::Interrupted);
        assert_eq!(calls.get(), 3);
        let p = build_product(&world, &letters, &aut, 0, 1 << 20, &|| false).unwrap();
        assert_eq!(p.mdp.n_states(), n as usize);
    }
}
