//! A chain of hops solved in one call: each hop on its own small model, the next hop
//! starting where the previous one ended.
//!
//! A hop is "reach `goal` without entering `avoid`" on a model whose states stand for
//! cells of a larger world (`cells[local]` is the world cell of a local state). Hop 0
//! starts at a given world cell; hop `i + 1` starts at the world cell where hop `i` ended,
//! found in hop `i + 1`'s cell map. The result is what the same sequence of single
//! [`solve`](crate::solve) calls with a start gives: the concatenated world cells and
//! actions, the summed counts, and where the chain stopped.

use crate::error::SolveError;
use crate::mdp::Mdp;
use crate::stop::Poller;
use crate::vi::{solve_polled, Objective, Options, Problem, Status};

/// One hop of a chain.
#[derive(Debug, Clone, Copy)]
pub struct Hop<'a> {
    /// The hop's model.
    pub mdp: &'a Mdp,
    /// Goal states (absorbing), one per state of `mdp`.
    pub goal: &'a [bool],
    /// Avoid states (absorbing), one per state of `mdp`.
    pub avoid: &'a [bool],
    /// The world cell of every state of `mdp`.
    pub cells: &'a [i64],
    /// World cells at which this hop must not be solved (the caller knows its answer):
    /// when the hop would start at one of them, the chain ends with
    /// [`ChainEnd::Stopped`].
    pub stop_at: &'a [i64],
}

/// How a chain ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChainEnd {
    /// Every hop was solved and reached its goal.
    Done,
    /// Hop `i` has no plan: its goal is empty (no solve is run), or its policy does not
    /// reach a goal state from its start. Later hops are not looked at.
    Failed(usize),
    /// Hop `i` would start at one of its `stop_at` cells; it is not solved.
    Stopped(usize),
}

/// The result of [`solve_chain`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChainSolution {
    /// World cells visited, the start first, every solved hop's cells after it.
    pub cells: Vec<i64>,
    /// Action (index among the local state's rows) of each step.
    pub actions: Vec<usize>,
    /// Per solved hop, the index in `cells` where it ended (hop `i` spans
    /// `cells[ends[i - 1]..=ends[i]]`, with `ends[-1] = 0`).
    pub ends: Vec<usize>,
    /// How the chain ended.
    pub end: ChainEnd,
    /// Solves run (one per hop looked at, except an empty goal or a stop).
    pub solves: u64,
    /// Sweeps, summed over the solves.
    pub sweeps: u64,
    /// Backups, summed.
    pub backups: u64,
    /// Paper-compatible backups, summed.
    pub backups_paper: u64,
    /// Considered states, summed.
    pub considered: u64,
    /// Whether every solve converged.
    pub converged: bool,
    /// The start state's value in the last solve (`NaN` when none ran).
    pub last_value: f64,
}

/// Solves `hops` in turn from world cell `start` (see the module documentation), each
/// with `objective` and `opts`, polling `stop` throughout.
///
/// A hop ends at a goal state: its solve must give a plan that reaches a stop state of the
/// solve which is a goal state (not an avoid state, not the step cap). The counts are the
/// sums over the solves run, the failing one included.
///
/// ```
/// use apmdp_core::{solve_chain, ChainEnd, Hop, Mdp, Objective, Options};
/// // Two rooms of a corridor 10 - 11 - 12 - 13, each a 3-state model (its cells + a rim).
/// let succ: Vec<i64> = (0..3i64).flat_map(|s| [(s - 1).max(0), (s + 1).min(2)]).collect();
/// let mdp = Mdp::from_successors(2, &succ, None).unwrap();
/// let goal = [false, false, true];
/// let avoid = [false; 3];
/// let hops = [
///     Hop { mdp: &mdp, goal: &goal, avoid: &avoid, cells: &[10, 11, 12], stop_at: &[] },
///     Hop { mdp: &mdp, goal: &goal, avoid: &avoid, cells: &[11, 12, 13], stop_at: &[] },
/// ];
/// let opts = Options::default();
/// let c = solve_chain(&hops, 10, Objective::MinCost, &opts, &|| false).unwrap();
/// assert_eq!(c.cells, vec![10, 11, 12, 13]);
/// assert_eq!((c.ends, c.end, c.solves), (vec![2, 3], ChainEnd::Done, 2));
/// ```
pub fn solve_chain(
    hops: &[Hop<'_>],
    start: i64,
    objective: Objective<'_>,
    opts: &Options<'_>,
    stop: &dyn Fn() -> bool,
) -> Result<ChainSolution, SolveError> {
    for (i, h) in hops.iter().enumerate() {
        check_hop(h).map_err(|e| e.at("hop", i))?;
    }
    let poll = Poller::new(stop);
    let mut out = ChainSolution {
        cells: vec![start],
        actions: Vec::new(),
        ends: Vec::new(),
        end: ChainEnd::Done,
        solves: 0,
        sweeps: 0,
        backups: 0,
        backups_paper: 0,
        considered: 0,
        converged: true,
        last_value: f64::NAN,
    };
    let mut at = start;
    for (i, h) in hops.iter().enumerate() {
        if h.stop_at.contains(&at) {
            out.end = ChainEnd::Stopped(i);
            break;
        }
        let local = h
            .cells
            .iter()
            .position(|&c| c == at)
            .ok_or(SolveError::NotInCells { cell: at }.at("hop", i))?;
        if !h.goal.iter().any(|&g| g) {
            out.end = ChainEnd::Failed(i);
            break;
        }
        let problem = Problem {
            target: Some(h.goal),
            avoid: Some(h.avoid),
            start: Some(local),
        };
        let sol =
            solve_polled(h.mdp, objective, &problem, opts, &poll).map_err(|e| e.at("hop", i))?;
        out.solves += 1;
        out.sweeps += sol.sweeps;
        out.backups += sol.backups;
        out.backups_paper += sol.backups_paper;
        out.considered += sol.n_considered as u64;
        out.converged &= sol.status == Status::Converged;
        out.last_value = sol.values[local];
        let plan = match sol.plan {
            Some(p) if p.reached && h.goal[p.states[p.states.len() - 1]] => p,
            _ => {
                out.end = ChainEnd::Failed(i);
                break;
            }
        };
        out.cells
            .extend(plan.states[1..].iter().map(|&s| h.cells[s]));
        out.actions.extend_from_slice(&plan.actions);
        out.ends.push(out.cells.len() - 1);
        at = out.cells[out.cells.len() - 1];
    }
    Ok(out)
}

/// The lengths of a hop's arrays.
fn check_hop(h: &Hop<'_>) -> Result<(), SolveError> {
    let n = h.mdp.n_states();
    for (field, len) in [
        ("goal", h.goal.len()),
        ("avoid", h.avoid.len()),
        ("cells", h.cells.len()),
    ] {
        if len != n {
            return Err(SolveError::Length {
                field,
                got: len,
                expected: n,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vi::solve;

    fn corridor(n: i64) -> Mdp {
        let succ: Vec<i64> = (0..n)
            .flat_map(|s| [(s - 1).max(0), (s + 1).min(n - 1)])
            .collect();
        Mdp::from_successors(2, &succ, None).unwrap()
    }

    #[test]
    fn failures_stops_and_bad_cells() {
        let mdp = corridor(3);
        let goal = [false, false, true];
        let hop = |goal: &'static [bool], stop_at: &'static [i64]| Hop {
            mdp: &mdp,
            goal,
            avoid: &[false; 3],
            cells: &[10, 11, 12],
            stop_at,
        };
        let opts = Options::default();
        let c = solve_chain(
            &[hop(&[false, false, true], &[]), hop(&[false; 3], &[])],
            10,
            Objective::MinCost,
            &opts,
            &|| false,
        )
        .unwrap();
        // The empty goal fails hop 1 without a solve; hop 0 stays in the result.
        assert_eq!((c.end, c.solves, c.ends), (ChainEnd::Failed(1), 1, vec![2]));
        let c = solve_chain(
            &[hop(&[false, false, true], &[10])],
            10,
            Objective::MinCost,
            &opts,
            &|| false,
        )
        .unwrap();
        assert_eq!(
            (c.end, c.solves, c.cells),
            (ChainEnd::Stopped(0), 0, vec![10])
        );
        let err = solve_chain(
            &[hop(&[false, false, true], &[])],
            99,
            Objective::MinCost,
            &opts,
            &|| false,
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "hop 0: its start cell 99 (where the previous hop ended) is not in its cell map"
        );
        let short = Hop {
            goal: &goal[..2],
            ..hop(&[false; 3], &[])
        };
        let err = solve_chain(
            &[hop(&[false, false, true], &[]), short],
            10,
            Objective::MinCost,
            &opts,
            &|| false,
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "hop 1: goal has length 2, expected 3");
        // An avoid state reached first fails the hop (the plan stops there).
        let trap = Hop {
            avoid: &[false, true, false],
            ..hop(&[false, false, true], &[])
        };
        let c = solve_chain(&[trap], 10, Objective::Paper, &Options::default(), &|| {
            false
        })
        .unwrap();
        assert_eq!(c.end, ChainEnd::Failed(0));
        assert_eq!(c.solves, 1);
        // The stop flag interrupts (no partial result).
        let big = corridor(200_000);
        let mut g = vec![false; 200_000];
        g[199_999] = true;
        let cells: Vec<i64> = (0..200_000).collect();
        let a = vec![false; 200_000];
        let h = Hop {
            mdp: &big,
            goal: &g,
            avoid: &a,
            cells: &cells,
            stop_at: &[],
        };
        let err = solve_chain(&[h], 0, Objective::MinCost, &opts, &|| true).unwrap_err();
        assert_eq!(err, SolveError::Interrupted);
    }

    #[test]
    fn chain_counts_are_the_single_solves_summed() {
        let mdp = corridor(5);
        let goal = [false, false, false, false, true];
        let avoid = [false; 5];
        let cells = [[0i64, 1, 2, 3, 4], [4, 5, 6, 7, 8]];
        let hops: Vec<Hop<'_>> = cells
            .iter()
            .map(|c| Hop {
                mdp: &mdp,
                goal: &goal,
                avoid: &avoid,
                cells: c,
                stop_at: &[],
            })
            .collect();
        for obj in [Objective::MinCost, Objective::Paper] {
            let opts = Options::planner(obj.kind());
            let c = solve_chain(&hops, 0, obj, &opts, &|| false).unwrap();
            let p = Problem {
                target: Some(&goal),
                avoid: Some(&avoid),
                start: Some(0),
            };
            let one = solve(&mdp, obj, &p, &opts, &|| false).unwrap();
            assert_eq!(c.cells, (0..9).collect::<Vec<i64>>());
            assert_eq!(c.ends, vec![4, 8]);
            assert_eq!(c.backups, 2 * one.backups);
            assert_eq!(c.backups_paper, 2 * one.backups_paper);
            assert_eq!(c.sweeps, 2 * one.sweeps);
            assert_eq!(c.last_value.to_bits(), one.values[0].to_bits());
        }
    }
}
