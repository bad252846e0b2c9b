//! The lexicographic min-cost solve (`Options::lexicographic`) against brute force: on tiny
//! random MDPs, every deterministic memoryless policy is evaluated exactly (linear systems),
//! giving per state the maximal probability of reaching the target and, among the
//! policies attaining it there, the fewest expected steps until the run ends (at a target,
//! an avoid state or a state from which the target is unreachable).
#![allow(clippy::needless_range_loop)]

use apmdp_core::graph::{backward_reachable, prob1e};
use apmdp_core::{solve, Mdp, Method, Objective, Options, Problem, Status};
use proptest::prelude::*;

mod common;

/// CSR arrays (state_ptr, row_ptr, col, prob), a target mask and an avoid mask.
type Case = (Vec<i64>, Vec<i64>, Vec<i64>, Vec<f64>, Vec<bool>, Vec<bool>);

/// The transitions of [`common::random_mdp`] with sparser targets (one at least) and some
/// avoid states: each state a target or an avoid state with probability 0.15.
fn random_case() -> impl Strategy<Value = Case> {
    common::random_mdp().prop_flat_map(|(sp, rp, col, prob, _)| {
        let n = sp.len() - 1;
        (prop::collection::vec(0u8..20, n), 0..n).prop_map(move |(kind, forced)| {
            let mut target: Vec<bool> = kind.iter().map(|&k| k < 3).collect();
            target[forced] = true;
            let avoid: Vec<bool> = (0..n)
                .map(|s| (3..6).contains(&kind[s]) && !target[s])
                .collect();
            (
                sp.clone(),
                rp.clone(),
                col.clone(),
                prob.clone(),
                target,
                avoid,
            )
        })
    })
}

/// Per state of a Markov chain (`p[s]`: successor probabilities; `absorbing` states have
/// none used), whether `goal` is reached with positive probability.
fn reaches(p: &[Vec<(usize, f64)>], absorbing: &[bool], goal: &[bool]) -> Vec<bool> {
    let n = p.len();
    let mut r = goal.to_vec();
    loop {
        let mut changed = false;
        for s in 0..n {
            if !r[s] && !absorbing[s] && p[s].iter().any(|&(t, _)| r[t]) {
                r[s] = true;
                changed = true;
            }
        }
        if !changed {
            return r;
        }
    }
}

/// Exact `(probability of reaching target, expected steps until an end state)` of every
/// state under the chain `p`; steps `inf` where the run does not end almost surely.
fn evaluate(p: &[Vec<(usize, f64)>], target: &[bool], end: &[bool]) -> (Vec<f64>, Vec<f64>) {
    let n = p.len();
    // Probability: 0 where the target is unreachable; a transient system on the rest.
    let pos = reaches(p, end, target);
    let idx: Vec<usize> = (0..n).filter(|&s| pos[s] && !end[s]).collect();
    let at = |s: usize| idx.iter().position(|&x| x == s);
    let mut a = vec![vec![0.0; idx.len()]; idx.len()];
    let mut b = vec![0.0; idx.len()];
    for (i, &s) in idx.iter().enumerate() {
        a[i][i] += 1.0;
        for &(t, q) in &p[s] {
            match at(t) {
                Some(j) => a[i][j] -= q,
                None if target[t] => b[i] += q,
                None => {}
            }
        }
    }
    let x = common::linear_solve(a, b);
    let mut prob: Vec<f64> = (0..n).map(|s| if target[s] { 1.0 } else { 0.0 }).collect();
    for (i, &s) in idx.iter().enumerate() {
        prob[s] = x[i];
    }
    // Steps: proper states (every state reachable from them reaches an end state).
    let reach_end = reaches(p, end, end);
    let mut proper = vec![true; n];
    for s in 0..n {
        // Forward closure from s through non-end states.
        let mut seen = vec![false; n];
        let mut stack = vec![s];
        seen[s] = true;
        while let Some(u) = stack.pop() {
            if !reach_end[u] {
                proper[s] = false;
            }
            if end[u] {
                continue;
            }
            for &(t, _) in &p[u] {
                if !seen[t] {
                    seen[t] = true;
                    stack.push(t);
                }
            }
        }
    }
    let idx: Vec<usize> = (0..n).filter(|&s| proper[s] && !end[s]).collect();
    let at = |s: usize| idx.iter().position(|&x| x == s);
    let mut a = vec![vec![0.0; idx.len()]; idx.len()];
    let mut b = vec![1.0; idx.len()];
    for (i, &s) in idx.iter().enumerate() {
        a[i][i] += 1.0;
        for &(t, q) in &p[s] {
            if let Some(j) = at(t) {
                a[i][j] -= q;
            } else if !end[t] {
                b[i] = f64::INFINITY;
            }
        }
    }
    let x = common::linear_solve(a, b);
    let mut steps: Vec<f64> = (0..n)
        .map(|s| if end[s] { 0.0 } else { f64::INFINITY })
        .collect();
    for (i, &s) in idx.iter().enumerate() {
        steps[s] = x[i];
    }
    (prob, steps)
}

/// The chain of a policy (`-1`: the state keeps no successor).
fn chain(mdp: &Mdp, policy: &[i32]) -> Vec<Vec<(usize, f64)>> {
    (0..mdp.n_states())
        .map(|s| {
            let mut out = Vec::new();
            if policy[s] >= 0 {
                mdp.for_each_successor(mdp.rows(s).start + policy[s] as usize, |t, p| {
                    out.push((t, p))
                });
            }
            out
        })
        .collect()
}

/// Brute force: per state `(Pmax, min expected steps to the end among max-prob policies)`,
/// and the end mask (target, avoid, target unreachable).
fn brute_force(mdp: &Mdp, target: &[bool], avoid: &[bool]) -> (Vec<f64>, Vec<f64>, Vec<bool>) {
    let n = mdp.n_states();
    let terminal: Vec<bool> = (0..n).map(|s| target[s] || avoid[s]).collect();
    // The target is unreachable (under every policy): graph search over all rows.
    let all: Vec<Vec<(usize, f64)>> = (0..n)
        .map(|s| {
            let mut out = Vec::new();
            for r in mdp.rows(s) {
                mdp.for_each_successor(r, |t, p| out.push((t, p)));
            }
            out
        })
        .collect();
    let pos = reaches(&all, &terminal, target);
    let end: Vec<bool> = (0..n).map(|s| terminal[s] || !pos[s]).collect();
    let counts: Vec<usize> = (0..n).map(|s| mdp.rows(s).len()).collect();
    let mut policy = vec![0i32; n];
    let mut results = Vec::new();
    loop {
        let pol: Vec<i32> = (0..n)
            .map(|s| if end[s] { -1 } else { policy[s] })
            .collect();
        results.push(evaluate(&chain(mdp, &pol), target, &end));
        // Next policy (odometer over the non-end states).
        let mut s = 0;
        while s < n {
            if end[s] || policy[s] as usize + 1 == counts[s] {
                policy[s] = 0;
                s += 1;
            } else {
                policy[s] += 1;
                break;
            }
        }
        if s == n {
            break;
        }
    }
    let pmax: Vec<f64> = (0..n)
        .map(|s| results.iter().map(|r| r.0[s]).fold(0.0, f64::max))
        .collect();
    let steps: Vec<f64> = (0..n)
        .map(|s| {
            results
                .iter()
                .filter(|r| r.0[s] >= pmax[s] - 1e-9)
                .map(|r| r.1[s])
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    (pmax, steps, end)
}

fn lex_options(method: Method) -> Options<'static> {
    Options {
        lexicographic: true,
        method,
        parallel_threshold: 0,
        tol: 1e-12,
        ..Options::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn lexicographic_matches_brute_force((sp, rp, col, prob, target, avoid) in random_case(), jacobi in any::<bool>()) {
        let mdp = Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap();
        let n = mdp.n_states();
        let method = if jacobi { Method::Jacobi } else { Method::GaussSeidel };
        let p = Problem { target: Some(&target), avoid: Some(&avoid), start: None };
        let sol = solve(&mdp, Objective::MinCost, &p, &lex_options(method), &|| false).unwrap();
        prop_assert_eq!(sol.status, Status::Converged);
        let plain = solve(&mdp, Objective::MinCost, &p, &Options { method, parallel_threshold: 0, tol: 1e-12, ..Options::default() }, &|| false).unwrap();
        let (pmax, steps, end) = brute_force(&mdp, &target, &avoid);
        let got_p = sol.probability.as_ref().unwrap();
        let got_t = sol.steps_to_end.as_ref().unwrap();
        // The policy's own exact probability and steps.
        let (pol_p, pol_t) = evaluate(&chain(&mdp, &sol.policy), &target, &end);
        for s in 0..n {
            // `values` keep their meaning: finite exactly on the probability-1 states.
            prop_assert_eq!(sol.values[s].is_finite(), plain.values[s].is_finite(), "state {}", s);
            if plain.values[s].is_finite() {
                prop_assert!((sol.values[s] - plain.values[s]).abs() <= 1e-12 * plain.values[s].max(1.0));
            }
            prop_assert!((got_p[s] - pmax[s]).abs() <= 1e-9, "state {} P {} brute {}", s, got_p[s], pmax[s]);
            prop_assert!((pol_p[s] - pmax[s]).abs() <= 1e-9, "state {} policy P {} brute {}", s, pol_p[s], pmax[s]);
            if end[s] && !target[s] && !avoid[s] {
                prop_assert_eq!(got_p[s], 0.0);
                prop_assert_eq!(got_t[s], f64::INFINITY);
                prop_assert_eq!(sol.policy[s], -1);
            } else if end[s] {
                prop_assert_eq!(got_t[s], 0.0);
            } else {
                prop_assert!(sol.policy[s] >= 0, "state {} has no action", s);
                let tol = 1e-7 * steps[s].max(1.0);
                prop_assert!((got_t[s] - steps[s]).abs() <= tol, "state {} steps {} brute {}", s, got_t[s], steps[s]);
                prop_assert!((pol_t[s] - steps[s]).abs() <= tol, "state {} policy steps {} brute {}", s, pol_t[s], steps[s]);
            }
            if pmax[s] == 1.0 && !target[s] {
                prop_assert_eq!(got_p[s], 1.0);
                prop_assert_eq!(got_t[s], sol.values[s]);
            }
        }
        // From every state of positive probability the plan reaches the target.
        for s0 in 0..n {
            let ps = Problem { target: Some(&target), avoid: Some(&avoid), start: Some(s0) };
            let opts = Options { max_plan_steps: usize::MAX, ..lex_options(method) };
            let sol = solve(&mdp, Objective::MinCost, &ps, &opts, &|| false).unwrap();
            let plan = sol.plan.unwrap();
            let last = *plan.states.last().unwrap();
            prop_assert_eq!(plan.reached && target[last], pmax[s0] > 0.0, "start {}", s0);
            prop_assert!((sol.probability.unwrap()[s0] - pmax[s0]).abs() <= 1e-9);
        }
    }

    #[test]
    fn prob1_is_the_nested_fixed_point((sp, rp, col, prob, target, avoid) in random_case()) {
        let mdp = Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap();
        let n = mdp.n_states();
        let allowed: Vec<bool> = (0..n).map(|s| !target[s] && !avoid[s]).collect();
        let b = backward_reachable(&mdp, &target, &allowed, &|| false).unwrap();
        let (p1, strat) = prob1e(&mdp, &target, &b.seen, &b.via, &|| false).unwrap();
        // The textbook iteration: u = reach; repeat u = attractor of the target in u
        // through rows whose successors all lie in u, until it no longer shrinks.
        let mut u = b.seen.clone();
        loop {
            let stays = |r: usize, u: &[bool]| {
                let mut ok = true;
                mdp.for_each_successor(r, |t, _| ok &= u[t]);
                ok
            };
            let mut a = target.clone();
            loop {
                let grow: Vec<usize> = (0..n)
                    .filter(|&s| u[s] && !a[s] && mdp.rows(s).any(|r| {
                        let mut hit = false;
                        mdp.for_each_successor(r, |t, _| hit |= a[t]);
                        hit && stays(r, &u)
                    }))
                    .collect();
                if grow.is_empty() { break; }
                for s in grow { a[s] = true; }
            }
            if a == u { break; }
            u = a;
        }
        prop_assert_eq!(&p1, &u);
        // The strategy's rows stay in the set.
        for s in 0..n {
            if p1[s] && !target[s] {
                let r = strat[s] as usize;
                prop_assert!(mdp.rows(s).contains(&r));
                mdp.for_each_successor(r, |t, _| assert!(p1[t]));
            }
        }
    }

    #[test]
    fn deterministic_models_are_unchanged(succ in prop::collection::vec(0i64..10, 10 * 3), t in 0usize..10, s0 in 0usize..10) {
        let mdp = Mdp::from_successors(3, &succ, None).unwrap();
        let mut target = vec![false; 10];
        target[t] = true;
        let p = Problem { target: Some(&target), avoid: None, start: Some(s0) };
        let on = solve(&mdp, Objective::MinCost, &p, &lex_options(Method::GaussSeidel), &|| false).unwrap();
        let off = solve(&mdp, Objective::MinCost, &p, &Options { lexicographic: false, ..lex_options(Method::GaussSeidel) }, &|| false).unwrap();
        prop_assert_eq!(on.values.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), off.values.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
        prop_assert_eq!(&on.policy, &off.policy);
        prop_assert_eq!((on.sweeps, on.backups), (off.sweeps, off.backups));
        prop_assert_eq!(&on.plan, &off.plan);
        let pr = on.probability.unwrap();
        for s in 0..10 {
            if !on.values[s].is_nan() {
                prop_assert_eq!(pr[s], if on.values[s].is_finite() { 1.0 } else { 0.0 });
            }
        }
    }
}

/// States: 0 start, 1 detour, 2 target, 3 trap (avoid), 4 a second detour.
/// 0: a -> {2: .5, 3: .5}; b -> 1; c -> 0 (keeps the probability, never ends); d -> 4.
/// 1: -> {2: p1, 3: 1 - p1}.  4: -> {2: .5, 3: .5}.
fn detours(p1: f64, cost: Option<&[f64]>) -> Mdp {
    Mdp::from_csr(
        &[0, 4, 5, 6, 7, 8],
        &[0, 2, 3, 4, 5, 7, 8, 9, 11],
        &[2, 3, 1, 0, 4, 2, 3, 2, 3, 2, 3],
        &[0.5, 0.5, 1.0, 1.0, 1.0, p1, 1.0 - p1, 1.0, 1.0, 0.5, 0.5],
        cost,
    )
    .unwrap()
}

/// A risky shortcut against a safer detour, and a tie broken by steps.
#[test]
fn safer_detour_then_fewer_steps() {
    let target = [false, false, true, false, false];
    let avoid = [false, false, false, true, false];
    let p = Problem {
        target: Some(&target),
        avoid: Some(&avoid),
        start: Some(0),
    };
    let opts = Options::planner(apmdp_core::ObjectiveKind::Steps);
    let sol = solve(&detours(0.6, None), Objective::MinCost, &p, &opts, &|| {
        false
    })
    .unwrap();
    let pr = sol.probability.unwrap();
    assert_eq!(sol.policy[0], 1, "the detour through 1 (0.6 > 0.5)");
    assert!((pr[0] - 0.6).abs() < 1e-12);
    assert_eq!(sol.steps_to_end.unwrap()[0], 2.0);
    assert_eq!(sol.values[0], f64::INFINITY);
    let plan = sol.plan.unwrap();
    assert_eq!((plan.states, plan.reached), (vec![0, 1, 2], true));
    // Without the better detour (1 as risky as the shortcut) the shortcut wins on steps.
    let sol = solve(&detours(0.5, None), Objective::MinCost, &p, &opts, &|| {
        false
    })
    .unwrap();
    assert_eq!(sol.policy[0], 0);
    assert_eq!(sol.steps_to_end.unwrap()[0], 1.0);
    // With row costs the detour (cost 0.1 + 0.1) is cheaper than the shortcut (cost 1).
    let cost = [1.0, 0.1, 1.0, 1.0, 0.1, 1.0, 1.0, 1.0];
    let sol = solve(
        &detours(0.5, Some(&cost)),
        Objective::MinCost,
        &p,
        &opts,
        &|| false,
    )
    .unwrap();
    assert_eq!(sol.policy[0], 1);
    assert!((sol.steps_to_end.unwrap()[0] - 0.2).abs() < 1e-12);
}

/// A plan whose most likely walk closes a cycle takes the policy's shortest path instead.
#[test]
fn plan_leaves_a_most_likely_cycle() {
    // 0 -> {1: .6, 2: .4}; 1 -> {0: .6, 3: .4}; 2 -> target 4 or trap 3 (.5 each);
    // 3 trap (avoid), 4 target. The most likely walk 0 -> 1 -> 0 -> ... never ends.
    let mdp = Mdp::from_csr(
        &[0, 1, 2, 3, 4, 5],
        &[0, 2, 4, 6, 7, 8],
        &[1, 2, 0, 3, 3, 4, 3, 4],
        &[0.6, 0.4, 0.6, 0.4, 0.5, 0.5, 1.0, 1.0],
        None,
    )
    .unwrap();
    let target = [false, false, false, false, true];
    let avoid = [false, false, false, true, false];
    let p = Problem {
        target: Some(&target),
        avoid: Some(&avoid),
        start: Some(0),
    };
    let opts = Options::planner(apmdp_core::ObjectiveKind::Steps);
    let sol = solve(&mdp, Objective::MinCost, &p, &opts, &|| false).unwrap();
    let plan = sol.plan.unwrap();
    assert_eq!((plan.states, plan.reached), (vec![0, 2, 4], true));
    // Without lexicographic there is no policy at 0 (its probability is below 1).
    let plain = solve(&mdp, Objective::MinCost, &p, &Options::default(), &|| false).unwrap();
    assert_eq!(plain.policy[0], -1);
    assert!(plain.probability.is_none() && plain.steps_to_end.is_none());
}

#[test]
fn linear_solve_inverts_a_system_that_needs_pivoting() {
    // a[0][0] = 0: without the row swap the elimination divides by zero.
    let a = vec![
        vec![0.0, 2.0, 1.0],
        vec![1.0, 1.0, 0.0],
        vec![3.0, 0.0, 1.0],
    ];
    let x = [1.0, -2.0, 0.5];
    let b: Vec<f64> = a
        .iter()
        .map(|r| r.iter().zip(&x).map(|(p, q)| p * q).sum())
        .collect();
    let got = common::linear_solve(a, b);
    for (g, w) in got.iter().zip(&x) {
        assert!((g - w).abs() < 1e-12, "{got:?}");
    }
}
