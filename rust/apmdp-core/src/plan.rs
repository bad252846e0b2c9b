//! Plan extraction: the most likely execution of a policy from a start state.

use std::collections::{HashMap, VecDeque};

use crate::mdp::Mdp;
use crate::stop::{Interrupted, Poller};

/// A finite execution: `states[i]` takes `actions[i]` and moves to `states[i + 1]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    /// Visited states, the start first; one more than `actions`.
    pub states: Vec<usize>,
    /// Action (index among the state's rows) taken at each step.
    pub actions: Vec<usize>,
    /// Whether the execution ended in a `stop` state (rather than at the step cap or at a
    /// state without an action).
    pub reached: bool,
}

/// Follows `policy` from `start`, always to the most likely successor (the first listed
/// among equally likely ones), until a `stop` state, a state whose policy is negative, or
/// `max_steps` steps.
///
/// The walk is a function of the current state, so once it has taken as many steps as the
/// MDP has states it has closed a cycle and can only repeat it: the cap is therefore
/// `min(max_steps, n_states)`, and any `max_steps` (up to `usize::MAX`) is safe.
///
/// ```
/// use apmdp_core::{extract_plan, Mdp};
/// let mdp = Mdp::from_successors(1, &[1, 2, 2], None).unwrap();
/// let plan = extract_plan(&mdp, &[0, 0, -1], 0, &[false, false, true], 10);
/// assert_eq!(plan.states, vec![0, 1, 2]);
/// assert!(plan.reached);
/// // A loop 0 -> 1 -> 0: the walk stops after n_states = 2 steps, whatever the cap.
/// let ring = Mdp::from_successors(1, &[1, 0], None).unwrap();
/// let plan = extract_plan(&ring, &[0, 0], 0, &[false, false], usize::MAX);
/// assert_eq!((plan.states, plan.reached), (vec![0, 1, 0], false));
/// ```
pub fn extract_plan(
    mdp: &Mdp,
    policy: &[i32],
    start: usize,
    stop: &[bool],
    max_steps: usize,
) -> Plan {
    match extract_plan_with_stop(mdp, policy, start, stop, max_steps, &|| false) {
        Ok(p) => p,
        Err(Interrupted) => unreachable!("the stop flag is never raised"),
    }
}

/// [`extract_plan`], polling the caller's stop flag `interrupt` (see [`crate::stop`]).
pub fn extract_plan_with_stop(
    mdp: &Mdp,
    policy: &[i32],
    start: usize,
    stop: &[bool],
    max_steps: usize,
    interrupt: &dyn Fn() -> bool,
) -> Result<Plan, Interrupted> {
    extract(
        mdp,
        policy,
        start,
        stop,
        max_steps,
        None,
        &Poller::new(interrupt),
    )
}

/// [`extract_plan`] with the caller's poller. With `alive` (a per-state value, e.g. the
/// probability of reaching the target), the walk moves only to successors whose `alive`
/// value is positive (the most likely among them); if that walk stops at the cap without
/// reaching a `stop` state (a policy that waits for a slip: its most likely outcome is to
/// stay), the plan is instead the shortest path under `policy` through such successors to
/// a `stop` state (cut at the cap; unchanged when there is none). On that path a step that
/// is not the most likely outcome of the policy's action reports the state's first action
/// of which it is the most likely outcome, if any: the plan's actions are then the moves
/// that happened, so a deterministic replay of the plan follows its states.
pub(crate) fn extract(
    mdp: &Mdp,
    policy: &[i32],
    start: usize,
    stop: &[bool],
    max_steps: usize,
    alive: Option<&[f64]>,
    poll: &Poller<'_>,
) -> Result<Plan, Interrupted> {
    let max_steps = max_steps.min(mdp.n_states());
    let row_of = |s: usize| {
        let a = policy[s];
        let rows = mdp.rows(s);
        (a >= 0 && (a as usize) < rows.len()).then(|| (a as usize, rows.start + a as usize))
    };
    let mut states = vec![start];
    let mut actions = Vec::new();
    let mut s = start;
    let mut reached = stop[s];
    while !reached && actions.len() < max_steps {
        poll.tick(1)?;
        let Some((a, row)) = row_of(s) else {
            break;
        };
        let t = match alive {
            None => mdp.most_likely_successor(row),
            Some(v) => match most_likely_alive(mdp, row, v) {
                Some(t) => t,
                None => break,
            },
        };
        actions.push(a);
        states.push(t);
        s = t;
        reached = stop[s];
    }
    if let (false, true, Some(v)) = (reached, actions.len() == max_steps, alive) {
        if let Some(p) = shortest(mdp, start, stop, v, max_steps, &row_of, poll)? {
            return Ok(p);
        }
    }
    Ok(Plan {
        states,
        actions,
        reached,
    })
}

/// The most likely successor of `row` among those with a positive `alive` value (the
/// first listed among equally likely ones).
fn most_likely_alive(mdp: &Mdp, row: usize, alive: &[f64]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    mdp.for_each_successor(row, |t, p| {
        if alive[t] > 0.0 && p > 0.0 && best.is_none_or(|(_, q)| p > q) {
            best = Some((t, p));
        }
    });
    best.map(|(t, _)| t)
}

/// The shortest path from `start` under the policy (`row_of`) through successors with a
/// positive `alive` value to a `stop` state, cut at `max_steps` (`reached` then false);
/// `None` when no `stop` state is reachable so.
fn shortest(
    mdp: &Mdp,
    start: usize,
    stop: &[bool],
    alive: &[f64],
    max_steps: usize,
    row_of: &dyn Fn(usize) -> Option<(usize, usize)>,
    poll: &Poller<'_>,
) -> Result<Option<Plan>, Interrupted> {
    let mut parent: HashMap<usize, (usize, usize)> = HashMap::new();
    parent.insert(start, (usize::MAX, 0));
    let mut queue = VecDeque::from([start]);
    let mut end = None;
    while let Some(s) = queue.pop_front() {
        poll.tick(1)?;
        if stop[s] {
            end = Some(s);
            break;
        }
        let Some((a, row)) = row_of(s) else {
            continue;
        };
        mdp.for_each_successor(row, |t, p| {
            if p > 0.0 && alive[t] > 0.0 && !parent.contains_key(&t) {
                parent.insert(t, (s, a));
                queue.push_back(t);
            }
        });
    }
    let Some(mut s) = end else {
        return Ok(None);
    };
    let (mut states, mut actions) = (vec![s], Vec::new());
    while s != start {
        let (p, a) = parent[&s];
        states.push(p);
        actions.push(a);
        s = p;
    }
    states.reverse();
    actions.reverse();
    // A step that is not its action's most likely outcome (a slip the policy waits for)
    // reports the action of which it is: the move that happened, when there is one.
    for (i, a) in actions.iter_mut().enumerate() {
        let (s, t) = (states[i], states[i + 1]);
        let rows = mdp.rows(s);
        if mdp.most_likely_successor(rows.start + *a) != t {
            if let Some(r) = rows.clone().find(|&r| mdp.most_likely_successor(r) == t) {
                *a = r - rows.start;
            }
        }
    }
    let reached = actions.len() <= max_steps;
    states.truncate(max_steps + 1);
    actions.truncate(max_steps);
    Ok(Some(Plan {
        states,
        actions,
        reached,
    }))
}
