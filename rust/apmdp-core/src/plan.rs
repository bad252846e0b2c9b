//! Plan extraction: the most likely execution of a policy from a start state.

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
    match extract(mdp, policy, start, stop, max_steps, &Poller::new(&|| false)) {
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
    extract(mdp, policy, start, stop, max_steps, &Poller::new(interrupt))
}

pub(crate) fn extract(
    mdp: &Mdp,
    policy: &[i32],
    start: usize,
    stop: &[bool],
    max_steps: usize,
    poll: &Poller<'_>,
) -> Result<Plan, Interrupted> {
    let max_steps = max_steps.min(mdp.n_states());
    let mut states = vec![start];
    let mut actions = Vec::new();
    let mut s = start;
    let mut reached = stop[s];
    while !reached && actions.len() < max_steps {
        poll.tick(1)?;
        let a = policy[s];
        let rows = mdp.rows(s);
        if a < 0 || a as usize >= rows.len() {
            break;
        }
        let t = mdp.most_likely_successor(rows.start + a as usize);
        actions.push(a as usize);
        states.push(t);
        s = t;
        reached = stop[s];
    }
    Ok(Plan {
        states,
        actions,
        reached,
    })
}
