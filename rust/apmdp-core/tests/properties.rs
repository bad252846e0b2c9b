//! Property tests of the solvers on random MDPs.
#![allow(clippy::needless_range_loop)]

use apmdp_core::{
    build_product, completable, graph::backward_reachable, solve, solve_chain, Automaton, ChainEnd,
    Hop, Mdp, Method, Objective, ObjectiveKind, Options, Problem, Status,
};
use proptest::prelude::*;

mod common;
use common::random_mdp;

fn q(mdp: &Mdp, row: usize, v: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut acc = 0.0;
    mdp.for_each_successor(row, |t, p| acc += p * f(v[t]));
    acc
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn min_cost_bellman_residual_below_tol((sp, rp, col, prob, target) in random_mdp(), jacobi in any::<bool>()) {
        let mdp = Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap();
        let tol = 1e-9;
        let method = if jacobi { Method::Jacobi } else { Method::GaussSeidel };
        let opts = Options { tol, method, parallel_threshold: 0, ..Options::default() };
        let p = Problem { target: Some(&target), avoid: None, start: None };
        let sol = solve(&mdp, Objective::MinCost, &p, &opts, &|| false).unwrap();
        prop_assert_eq!(sol.status, Status::Converged);
        for s in 0..mdp.n_states() {
            let v = sol.values[s];
            if target[s] {
                prop_assert_eq!(v, 0.0);
            } else if v.is_finite() {
                let best = mdp.rows(s).map(|r| 1.0 + q(&mdp, r, &sol.values, |x| x)).fold(f64::INFINITY, f64::min);
                prop_assert!((best - v).abs() <= tol, "state {} value {} best {}", s, v, best);
                let a = sol.policy[s];
                prop_assert!(a >= 0);
                let chosen = 1.0 + q(&mdp, mdp.rows(s).start + a as usize, &sol.values, |x| x);
                prop_assert!(chosen <= best + 1e-9 * best.max(1.0));
            } else {
                prop_assert_eq!(sol.policy[s], -1);
            }
        }
    }

    #[test]
    fn discounted_bellman_residual_below_tol((sp, rp, col, prob, target) in random_mdp(), jacobi in any::<bool>(), gamma in 0.5f64..0.999) {
        let mdp = Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap();
        let arrival: Vec<f64> = (0..mdp.n_states()).map(|s| if target[s] { 100.0 } else { -1.0 }).collect();
        let tol = 1e-8;
        let method = if jacobi { Method::Jacobi } else { Method::GaussSeidel };
        let opts = Options { tol, method, ..Options::default() };
        let p = Problem { target: Some(&target), avoid: None, start: None };
        let obj = Objective::Discounted { gamma, row_reward: None, arrival_reward: Some(&arrival) };
        let sol = solve(&mdp, obj, &p, &opts, &|| false).unwrap();
        prop_assert_eq!(sol.status, Status::Converged);
        prop_assert_eq!(sol.backups_paper, sol.sweeps * mdp.n_states() as u64);
        for s in (0..mdp.n_states()).filter(|&s| !target[s]) {
            let best = mdp.rows(s).map(|r| {
                let mut acc = 0.0;
                mdp.for_each_successor(r, |t, pr| acc += pr * (arrival[t] + gamma * sol.values[t]));
                acc
            }).fold(f64::NEG_INFINITY, f64::max);
            prop_assert!((best - sol.values[s]).abs() <= tol + 1e-12);
        }
    }

    #[test]
    fn renumbered_copy_gives_identical_results((sp, rp, col, prob, target) in random_mdp(), obj in 0u8..3) {
        let mdp = Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap();
        let arrival: Vec<f64> = (0..mdp.n_states()).map(|s| if target[s] { 100.0 } else { -1.0 }).collect();
        let objective = match obj {
            0 => Objective::MinCost,
            1 => Objective::MaxProb,
            _ => Objective::Discounted { gamma: 0.9, row_reward: None, arrival_reward: Some(&arrival) },
        };
        let p = Problem { target: Some(&target), avoid: None, start: None };
        let plain = solve(&mdp, objective, &p, &Options::default(), &|| false).unwrap();
        let copy = Options { reorder_threshold: 0, ..Options::default() };
        let local = solve(&mdp, objective, &p, &copy, &|| false).unwrap();
        prop_assert_eq!(plain.sweeps, local.sweeps);
        prop_assert_eq!(&plain.policy, &local.policy);
        for s in 0..mdp.n_states() {
            prop_assert!(plain.values[s] == local.values[s] || (plain.values[s].is_nan() && local.values[s].is_nan()));
        }
    }

    /// Min-cost Gauss-Seidel sweeps the rows with their self-loops folded in (the random
    /// rows loop back often); Jacobi backs up the model's own rows: the same values, with
    /// and without row costs, in place and on the renumbered copy.
    #[test]
    fn folded_gauss_seidel_matches_plain_jacobi((sp, rp, col, prob, target) in random_mdp(), costs in prop::collection::vec(0.5f64..3.0, 36), copy in any::<bool>()) {
        let n_rows = rp.len() - 1;
        for cost in [None, Some(&costs[..n_rows])] {
            let mdp = Mdp::from_csr(&sp, &rp, &col, &prob, cost).unwrap();
            let p = Problem { target: Some(&target), avoid: None, start: None };
            let gs = Options { tol: 1e-12, reorder_threshold: if copy { 0 } else { usize::MAX }, ..Options::default() };
            let g = solve(&mdp, Objective::MinCost, &p, &gs, &|| false).unwrap();
            let jac = Options { tol: 1e-12, method: Method::Jacobi, ..Options::default() };
            let j = solve(&mdp, Objective::MinCost, &p, &jac, &|| false).unwrap();
            prop_assert_eq!(g.status, Status::Converged);
            for s in 0..mdp.n_states() {
                let (a, b) = (g.values[s], j.values[s]);
                prop_assert!(a == b || (a - b).abs() <= 1e-7 * a.abs().max(1.0), "state {} gs {} jacobi {}", s, a, b);
                if a.is_finite() && !target[s] {
                    // The policy is greedy for the model's own rows.
                    let c = |r: usize| cost.map_or(1.0, |c| c[r]);
                    let best = mdp.rows(s).map(|r| c(r) + q(&mdp, r, &g.values, |x| x)).fold(f64::INFINITY, f64::min);
                    let r = mdp.rows(s).start + g.policy[s] as usize;
                    prop_assert!(c(r) + q(&mdp, r, &g.values, |x| x) <= best + 1e-9 * best.max(1.0));
                }
            }
        }
    }

    #[test]
    fn max_prob_in_unit_interval_and_methods_agree((sp, rp, col, prob, target) in random_mdp()) {
        let mdp = Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap();
        let p = Problem { target: Some(&target), avoid: None, start: None };
        let gs = solve(&mdp, Objective::MaxProb, &p, &Options::default(), &|| false).unwrap();
        let jac = Options { method: Method::Jacobi, ..Options::default() };
        let j = solve(&mdp, Objective::MaxProb, &p, &jac, &|| false).unwrap();
        for s in 0..mdp.n_states() {
            prop_assert!((0.0..=1.0).contains(&gs.values[s]));
            prop_assert!((gs.values[s] - j.values[s]).abs() <= 1e-7);
        }
    }

    #[test]
    fn deterministic_plan_length_is_the_value(succ in prop::collection::vec(0i64..12, 12 * 3), t in 0usize..12, s0 in 0usize..12) {
        let mdp = Mdp::from_successors(3, &succ, None).unwrap();
        let mut target = vec![false; 12];
        target[t] = true;
        let p = Problem { target: Some(&target), avoid: None, start: Some(s0) };
        let sol = solve(&mdp, Objective::MinCost, &p, &Options::default(), &|| false).unwrap();
        let plan = sol.plan.unwrap();
        if sol.values[s0].is_finite() {
            prop_assert!(plan.reached);
            prop_assert_eq!(plan.actions.len() as f64, sol.values[s0]);
            prop_assert_eq!(sol.sweeps, 1); // the hop-count start is already the fixed point
        } else {
            prop_assert!(!plan.reached);
            prop_assert!(plan.actions.is_empty());
        }
    }

    #[test]
    fn chain_is_the_sequence_of_single_solves(
        (sp, rp, col, prob, _t) in random_mdp(),
        masks in prop::collection::vec((prop::collection::vec(any::<bool>(), 8), prop::collection::vec(0u8..4, 8)), 0..5),
        s0 in 0usize..8,
        paper in any::<bool>(),
    ) {
        let mdp = Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap();
        let n = mdp.n_states();
        let s0 = s0 % n;
        // Per hop: a goal mask, an avoid mask (a quarter of the rest) and a cell map (identity
        // or reversed, over world cells 100..100 + n).
        let hops_data: Vec<(Vec<bool>, Vec<bool>, Vec<i64>)> = masks.iter().enumerate().map(|(i, (g, a))| {
            let goal: Vec<bool> = g[..n].to_vec();
            let avoid: Vec<bool> = (0..n).map(|s| !goal[s] && a[s] == 0).collect();
            let cells: Vec<i64> = (0..n).map(|s| 100 + if i % 2 == 0 { s } else { n - 1 - s } as i64).collect();
            (goal, avoid, cells)
        }).collect();
        let hops: Vec<Hop<'_>> = hops_data.iter().map(|(g, a, c)| Hop { mdp: &mdp, goal: g, avoid: a, cells: c, stop_at: &[] }).collect();
        let (obj, kind) = if paper { (Objective::Paper, ObjectiveKind::Paper) } else { (Objective::MinCost, ObjectiveKind::Steps) };
        let opts = Options::planner(kind);
        let start_cell = hops_data.first().map_or(100 + s0 as i64, |h| h.2[s0]);
        let chain = solve_chain(&hops, start_cell, obj, &opts, &|| false).unwrap();
        // The same hops one solve at a time.
        let (mut cells, mut actions, mut ends) = (vec![start_cell], vec![], vec![]);
        let (mut solves, mut sweeps, mut backups, mut paper_b, mut considered) = (0u64, 0u64, 0u64, 0u64, 0u64);
        let mut end = ChainEnd::Done;
        for (i, (g, a, c)) in hops_data.iter().enumerate() {
            let at = *cells.last().unwrap();
            let local = c.iter().position(|&x| x == at).unwrap();
            if !g.iter().any(|&x| x) {
                end = ChainEnd::Failed(i);
                break;
            }
            let p = Problem { target: Some(g), avoid: Some(a), start: Some(local) };
            let sol = solve(&mdp, obj, &p, &opts, &|| false).unwrap();
            solves += 1;
            sweeps += sol.sweeps;
            backups += sol.backups;
            paper_b += sol.backups_paper;
            considered += sol.n_considered as u64;
            let plan = sol.plan.unwrap();
            if !plan.reached || !g[*plan.states.last().unwrap()] {
                end = ChainEnd::Failed(i);
                break;
            }
            cells.extend(plan.states[1..].iter().map(|&s| c[s]));
            actions.extend(plan.actions);
            ends.push(cells.len() - 1);
        }
        prop_assert_eq!(chain.end, end);
        prop_assert_eq!(&chain.cells, &cells);
        prop_assert_eq!(&chain.actions, &actions);
        prop_assert_eq!(&chain.ends, &ends);
        prop_assert_eq!((chain.solves, chain.sweeps, chain.backups, chain.backups_paper, chain.considered), (solves, sweeps, backups, paper_b, considered));
    }

    #[test]
    fn completable_is_backward_reachability_then_one_step((sp, rp, col, prob, target) in random_mdp(), stay in prop::collection::vec(any::<bool>(), 8)) {
        let mdp = Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap();
        let n = mdp.n_states();
        let stay = &stay[..n];
        let out = completable(&mdp, &[(&target, stay), (&target, stay)], &|| false).unwrap();
        prop_assert_eq!(out.len(), 3);
        prop_assert!(out[2].iter().all(|&b| b));
        for i in [1usize, 0] {
            let goal: Vec<bool> = (0..n).map(|s| target[s] && out[i + 1][s]).collect();
            let w = backward_reachable(&mdp, &goal, stay, &|| false).unwrap().seen;
            for s in 0..n {
                let mut any = false;
                for r in mdp.rows(s) {
                    mdp.for_each_successor(r, |t, _| any |= w[t]);
                }
                prop_assert_eq!(out[i][s], any);
            }
        }
    }

    #[test]
    fn product_respects_the_automaton(succ in prop::collection::vec(0i64..10, 10 * 2), letters in prop::collection::vec(0i64..3, 10), delta in prop::collection::vec(0i64..4, 4 * 3), s0 in 0usize..10) {
        let world = Mdp::from_successors(2, &succ, None).unwrap();
        let acc = [false, false, false, true];
        let rej = [false, false, true, false];
        let aut = Automaton { delta: &delta, n_letters: 3, q0: 0, accepting: &acc, rejecting: &rej };
        let p = build_product(&world, &letters, &aut, s0, 1000, &|| false).unwrap();
        prop_assert_eq!(p.state[0] as usize, s0);
        prop_assert_eq!(p.q[0] as i64, delta[letters[s0] as usize]);
        for i in 0..p.mdp.n_states() {
            let (s, qq) = (p.state[i] as usize, p.q[i] as usize);
            for a in 0..2 {
                let row = p.mdp.rows(i).start + a;
                let j = p.mdp.most_likely_successor(row);
                if acc[qq] || rej[qq] {
                    prop_assert_eq!(j, i);
                } else {
                    let s2 = succ[s * 2 + a] as usize;
                    prop_assert_eq!(p.state[j] as usize, s2);
                    prop_assert_eq!(p.q[j] as i64, delta[qq * 3 + letters[s2] as usize]);
                }
            }
        }
    }
}
