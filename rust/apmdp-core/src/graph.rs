//! Graph analyses: forward reachability from a start state, backward reachability of a
//! target set, and the states reaching the target with probability 1 under some policy.
//!
//! Each takes the caller's stop flag (see [`crate::stop`]) and fails with [`Interrupted`]
//! once it is raised.

use crate::error::SolveError;
use crate::mdp::{prefetch, Mdp};
use crate::stop::{collect, copied, filled, Interrupted, Poller};

/// States reachable from `start` through non-terminal states (terminal states are included
/// but not expanded), in breadth-first discovery order. Successors are visited row by row
/// in action order, entries in stored order.
///
/// ```
/// use apmdp_core::{graph::forward_reachable, Mdp};
/// let mdp = Mdp::from_successors(1, &[1, 2, 2], None).unwrap();
/// let (seen, order) = forward_reachable(&mdp, 0, &[false, true, false], &|| false).unwrap();
/// assert_eq!((seen, order), (vec![true, true, false], vec![0, 1]));
/// ```
pub fn forward_reachable(
    mdp: &Mdp,
    start: usize,
    terminal: &[bool],
    stop: &dyn Fn() -> bool,
) -> Result<(Vec<bool>, Vec<u32>), Interrupted> {
    forward(mdp, start, terminal, &Poller::new(stop))
}

pub(crate) fn forward(
    mdp: &Mdp,
    start: usize,
    terminal: &[bool],
    poll: &Poller<'_>,
) -> Result<(Vec<bool>, Vec<u32>), Interrupted> {
    let n = mdp.n_states();
    let mut seen = filled(n, false, poll)?;
    let mut order = Vec::new();
    seen[start] = true;
    order.push(start as u32);
    let mut head = 0;
    while head < order.len() {
        poll.tick(1)?;
        let s = order[head] as usize;
        head += 1;
        if terminal[s] {
            continue;
        }
        for r in mdp.rows(s) {
            mdp.for_each_successor(r, |t, _| {
                if !seen[t] {
                    seen[t] = true;
                    order.push(t as u32);
                }
            });
        }
    }
    Ok((seen, order))
}

/// Backward breadth-first search from the `target` states: a state `s` with `allowed[s]` is
/// added when one of its rows has an already added successor. Returns the mask of added
/// states (targets included), the discovery order (by distance, then state index), per state
/// the row through which it was added and the length of its shortest path to the target.
pub fn backward_reachable(
    mdp: &Mdp,
    target: &[bool],
    allowed: &[bool],
    stop: &dyn Fn() -> bool,
) -> Result<Backward, Interrupted> {
    backward(mdp, target, allowed, &Poller::new(stop))
}

/// [`backward_reachable`] with the caller's poller.
pub(crate) fn backward(
    mdp: &Mdp,
    target: &[bool],
    allowed: &[bool],
    poll: &Poller<'_>,
) -> Result<Backward, Interrupted> {
    backward_rows(mdp, target, allowed, None, poll)
}

/// [`backward`]; with `rows`, only the rows `r` with `rows[r]` count (a state is added
/// through one of those rows only).
pub(crate) fn backward_rows(
    mdp: &Mdp,
    target: &[bool],
    allowed: &[bool],
    rows: Option<&[bool]>,
    poll: &Poller<'_>,
) -> Result<Backward, Interrupted> {
    let n = mdp.n_states();
    let pred = mdp.predecessors(poll)?;
    let mut seen = copied(target, poll)?;
    let mut via = filled(n, u32::MAX, poll)?;
    let mut dist = filled(n, u32::MAX, poll)?;
    let mut order: Vec<u32> = Vec::new();
    for (block, part) in target.chunks(BLOCK).enumerate() {
        poll.tick(part.len())?;
        let base = block * BLOCK;
        order.extend(
            part.iter()
                .enumerate()
                .filter(|(_, &t)| t)
                .map(|(i, _)| (base + i) as u32),
        );
    }
    for &t in &order {
        dist[t as usize] = 0;
    }
    let mut head = 0;
    while head < order.len() {
        poll.tick(1)?;
        // The queue says which predecessor lists come next: fetch them ahead (each is a
        // cache miss otherwise, the search's main cost on large models).
        if let Some(&far) = order.get(head + 2 * AHEAD) {
            prefetch(&pred.ptr, far as usize);
        }
        if let Some(&near) = order.get(head + AHEAD) {
            let k = pred.ptr[near as usize];
            prefetch(&pred.states, k);
            prefetch(&pred.rows, k);
        }
        let t = order[head] as usize;
        head += 1;
        for k in pred.ptr[t]..pred.ptr[t + 1] {
            let s = mdp.pred_state(pred, k);
            if !seen[s] && allowed[s] && rows.is_none_or(|ok| ok[pred.rows[k] as usize]) {
                seen[s] = true;
                via[s] = pred.rows[k];
                dist[s] = dist[t] + 1;
                order.push(s as u32);
            }
        }
    }
    // Sort each breadth-first layer by state index: the same propagation order for
    // Gauss-Seidel, and neighbouring states stay close in memory.
    sort_layers(&mut order, &dist, n, poll)?;
    Ok(Backward {
        seen,
        order,
        via,
        dist,
    })
}

/// Backward along a path of edges `(goal, stay)`: per position `i` the states from which
/// edges `i, i + 1, ...` can all be taken in turn (graph reachability, no value iteration).
///
/// `out[edges.len()]` holds every state. For edge `i`, `W_i` is
/// [`backward_reachable`]`(goal_i & out[i + 1], stay_i)` (the states reaching a goal state
/// that is completable onward, moving through stay states), and `out[i]` holds the states
/// with a successor in `W_i` (the state itself was already read: the next one must be in
/// `W_i`). Every mask must have one entry per state.
///
/// ```
/// use apmdp_core::{completable, Mdp};
/// // A corridor 0 - 1 - 2 - 3 (actions left, right).
/// let succ: Vec<i64> = (0..4i64).flat_map(|s| [(s - 1).max(0), (s + 1).min(3)]).collect();
/// let mdp = Mdp::from_successors(2, &succ, None).unwrap();
/// let (goal, stay) = ([false, false, false, true], [false, true, true, false]);
/// let out = completable(&mdp, &[(&goal, &stay)], &|| false).unwrap();
/// assert_eq!(out[0], vec![true, true, true, true]); // every state moves into 1, 2 or 3
/// assert_eq!(out[1], vec![true; 4]);
/// let out = completable(&mdp, &[(&goal, &[false; 4])], &|| false).unwrap();
/// assert_eq!(out[0], vec![false, false, true, true]);
/// ```
pub fn completable(
    mdp: &Mdp,
    edges: &[(&[bool], &[bool])],
    stop: &dyn Fn() -> bool,
) -> Result<Vec<Vec<bool>>, SolveError> {
    let n = mdp.n_states();
    for (i, (goal, stay)) in edges.iter().enumerate() {
        for (field, m) in [("goal", goal), ("stay", stay)] {
            if m.len() != n {
                let e = SolveError::Length {
                    field,
                    got: m.len(),
                    expected: n,
                };
                return Err(e.at("edge", i));
            }
        }
    }
    let poll = Poller::new(stop);
    let mut out = vec![filled(n, true, &poll)?];
    for (goal, stay) in edges.iter().rev() {
        let onward = &out[out.len() - 1];
        let target = collect(n, &poll, |s| goal[s] && onward[s])?;
        let w = backward(mdp, &target, stay, &poll)?.seen;
        let mut pre = filled(n, false, &poll)?;
        for (s, p) in pre.iter_mut().enumerate() {
            poll.at(s)?;
            for r in mdp.rows(s) {
                mdp.for_each_successor(r, |t, _| *p |= w[t]);
            }
        }
        out.push(pre);
    }
    out.reverse();
    Ok(out)
}

/// How many queue entries ahead the backward search fetches predecessor lists.
const AHEAD: usize = 8;

/// Scans of per-state arrays poll once per block of this many states.
const BLOCK: usize = crate::stop::POLL_EVERY;

/// Sorts every run of equal `dist` in `order` (a breadth-first discovery order, so the
/// layers are contiguous) by state index, polling between layers. A layer of more than
/// `n / 64` states is sorted by marking and scanning `0..n` (in blocks), so that no single
/// uninterruptible sort handles more than `n / 64` states.
fn sort_layers(
    order: &mut [u32],
    dist: &[u32],
    n: usize,
    poll: &Poller<'_>,
) -> Result<(), Interrupted> {
    let mut mark: Vec<bool> = Vec::new();
    let mut a = 0;
    while a < order.len() {
        let d = dist[order[a] as usize];
        let mut b = a + 1;
        while b < order.len() && dist[order[b] as usize] == d {
            b += 1;
        }
        let layer = &mut order[a..b];
        poll.tick(layer.len())?;
        if layer.len().saturating_mul(64) <= n {
            layer.sort_unstable();
        } else {
            if mark.is_empty() {
                mark = filled(n, false, poll)?;
            }
            for &s in layer.iter() {
                mark[s as usize] = true;
            }
            let mut k = 0;
            for (block, part) in mark.chunks_mut(BLOCK).enumerate() {
                poll.tick(part.len())?;
                for (i, m) in part.iter_mut().enumerate() {
                    if *m {
                        *m = false;
                        layer[k] = (block * BLOCK + i) as u32;
                        k += 1;
                    }
                }
            }
        }
        a = b;
    }
    Ok(())
}

/// The result of [`backward_reachable`].
#[derive(Debug, Clone)]
pub struct Backward {
    /// States reaching the target with positive probability (targets included).
    pub seen: Vec<bool>,
    /// Discovery order, targets first.
    pub order: Vec<u32>,
    /// The row through which each state was added (`u32::MAX` for targets and unreached).
    pub via: Vec<u32>,
    /// Steps of the shortest positive-probability path to the target (`u32::MAX`: none).
    pub dist: Vec<u32>,
}

/// States from which `target` is reached with probability 1 under some policy, moving only
/// through `allowed` states (the classic Prob1E fixed point), with an attractor strategy:
/// per state the row to take (`u32::MAX` for targets and states outside the set).
///
/// `reach` must be the result of [`backward_reachable`] with the same arguments (the states
/// reaching the target with positive probability).
pub fn prob1e(
    mdp: &Mdp,
    target: &[bool],
    reach: &[bool],
    reach_via: &[u32],
    stop: &dyn Fn() -> bool,
) -> Result<(Vec<bool>, Vec<u32>), Interrupted> {
    let poll = Poller::new(stop);
    match prob1(mdp, target, reach, reach_via, &poll)? {
        Some(r) => Ok(r),
        None => Ok((copied(reach, &poll)?, copied(reach_via, &poll)?)),
    }
}

/// The states of [`prob1e`] and their attractor rows.
pub(crate) type Prob1 = (Vec<bool>, Vec<u32>);

/// [`prob1e`]; `None` when the answer is `(reach, reach_via)` itself.
pub(crate) fn prob1(
    mdp: &Mdp,
    target: &[bool],
    reach: &[bool],
    reach_via: &[u32],
    poll: &Poller<'_>,
) -> Result<Option<Prob1>, Interrupted> {
    if mdp.is_deterministic() {
        return Ok(None);
    }
    let n = mdp.n_states();
    let pred = mdp.predecessors(poll)?;
    let mut u = copied(reach, poll)?;
    // Rows staying inside u, and per state how many it has; a row turns bad (for good) when
    // a successor leaves u, found through the predecessor lists: O(entries) in all.
    let mut good = filled(mdp.n_rows(), false, poll)?;
    let mut n_good = filled(n, 0u32, poll)?;
    let mut closed = true;
    for s in 0..n {
        poll.tick(1)?;
        if u[s] {
            for r in mdp.rows(s) {
                let mut g = true;
                mdp.for_each_successor(r, |x, _| g &= u[x]);
                good[r] = g;
                if g {
                    n_good[s] += 1;
                } else if !target[s] {
                    closed = false;
                }
            }
        }
    }
    if closed {
        // No row leaves u: the backward search that found u is already an attractor.
        return Ok(Some((u, copied(reach_via, poll)?)));
    }
    // States leaving u: first those without a row staying inside.
    let mut leaving: Vec<u32> = Vec::new();
    for s in 0..n {
        poll.tick(1)?;
        if u[s] && !target[s] && n_good[s] == 0 {
            u[s] = false;
            leaving.push(s as u32);
        }
    }
    loop {
        // A state whose last row staying inside turns bad leaves too.
        let mut head = 0;
        while head < leaving.len() {
            poll.tick(1)?;
            let x = leaving[head] as usize;
            head += 1;
            for &r in &pred.rows[pred.ptr[x]..pred.ptr[x + 1]] {
                if !good[r as usize] {
                    continue;
                }
                good[r as usize] = false;
                let s = mdp.row_state(pred, r as usize);
                if u[s] && !target[s] {
                    n_good[s] -= 1;
                    if n_good[s] == 0 {
                        u[s] = false;
                        leaving.push(s as u32);
                    }
                }
            }
        }
        leaving.clear();
        // The states of u reaching the target through rows staying in u.
        let mut r_set = copied(target, poll)?;
        let mut via = filled(n, u32::MAX, poll)?;
        let mut queue: Vec<u32> = Vec::new();
        for (s, &t) in target.iter().enumerate() {
            poll.tick(1)?;
            if t {
                queue.push(s as u32);
            }
        }
        let mut head = 0;
        while head < queue.len() {
            poll.tick(1)?;
            let t = queue[head] as usize;
            head += 1;
            for &r in &pred.rows[pred.ptr[t]..pred.ptr[t + 1]] {
                if !good[r as usize] {
                    continue;
                }
                let s = mdp.row_state(pred, r as usize);
                if !r_set[s] && u[s] {
                    r_set[s] = true;
                    via[s] = r;
                    queue.push(s as u32);
                }
            }
        }
        let u_size = u.iter().filter(|&&b| b).count();
        if queue.len() == u_size {
            return Ok(Some((r_set, via)));
        }
        // The others leave u.
        for s in 0..n {
            poll.tick(1)?;
            if u[s] && !r_set[s] {
                u[s] = false;
                leaving.push(s as u32);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prob1e_excludes_risky_states() {
        // 0 -a-> {1: 0.5, 2: 0.5}; 1 = target; 2 = trap (self-loop); 3 -> 0 or 3 -> 1.
        let mdp = Mdp::from_csr(
            &[0, 1, 2, 3, 5],
            &[0, 2, 3, 4, 5, 6],
            &[1, 2, 1, 2, 0, 1],
            &[0.5, 0.5, 1.0, 1.0, 1.0, 1.0],
            None,
        )
        .unwrap();
        let target = [false, true, false, false];
        let allowed = [true, false, true, true];
        let b = backward_reachable(&mdp, &target, &allowed, &|| false).unwrap();
        assert_eq!(b.seen, vec![true, true, false, true]);
        assert_eq!(b.dist, vec![1, 0, u32::MAX, 1]);
        let (p1, strat) = prob1e(&mdp, &target, &b.seen, &b.via, &|| false).unwrap();
        assert_eq!(p1, vec![false, true, false, true]);
        assert_eq!(strat[3], 4); // row 4 is state 3's second action, straight to the target
    }

    #[test]
    fn large_layers_are_sorted_by_index() {
        // A star: every state moves to state 0 (the target), so all others form one layer
        // (sorted by marking and scanning); a chain 0 <- 1 <- ... gives one state per layer.
        let n = 100_000usize;
        let star = Mdp::from_successors(1, &vec![0i64; n], None).unwrap();
        let mut target = vec![false; n];
        target[0] = true;
        let allowed = vec![true; n];
        let b = backward_reachable(&star, &target, &allowed, &|| false).unwrap();
        assert_eq!(b.order, (0..n as u32).collect::<Vec<_>>());
        // Two layers interleaved in discovery order: 0 <- {odd} <- {even > 0}.
        let succ: Vec<i64> = (0..n as i64)
            .map(|s| {
                if s == 0 || s % 2 == 1 {
                    0
                } else {
                    n as i64 - 1 - (s % 1000)
                }
            })
            .collect();
        let two = Mdp::from_successors(1, &succ, None).unwrap();
        let b = backward_reachable(&two, &target, &allowed, &|| false).unwrap();
        let mut expect: Vec<u32> = vec![0];
        for d in 1..=2u32 {
            let mut layer: Vec<u32> = (1..n as u32).filter(|&s| b.dist[s as usize] == d).collect();
            layer.sort_unstable();
            expect.extend(layer);
        }
        assert_eq!(b.order, expect);
    }

    #[test]
    fn analyses_stop_when_the_flag_rises() {
        let n = 300_000usize;
        let succ: Vec<i64> = (0..n as i64).map(|s| (s + 1) % n as i64).collect();
        let ring = Mdp::from_successors(1, &succ, None).unwrap();
        let mut target = vec![false; n];
        target[0] = true;
        let allowed = vec![true; n];
        let terminal = vec![false; n];
        assert!(forward_reachable(&ring, 1, &terminal, &|| true).is_err());
        assert!(backward_reachable(&ring, &target, &allowed, &|| true).is_err());
    }

    #[test]
    fn forward_stops_at_terminals() {
        let mdp = Mdp::from_successors(1, &[1, 2, 2], None).unwrap();
        let (seen, order) = forward_reachable(&mdp, 0, &[false, true, false], &|| false).unwrap();
        assert_eq!(seen, vec![true, true, false]);
        assert_eq!(order, vec![0, 1]);
    }
}
