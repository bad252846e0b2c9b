//! The exact evaluation of a policy (`evaluate_policy`, `policy_chain`) against a
//! straightforward reference: on tiny random worlds, automata and policies (with holes),
//! the dense chain over every (state, automaton state) pair, graph closures for
//! "probability 1" and dense linear solves for the values.

use apmdp_core::{evaluate_policy, policy_chain, Automaton, Mdp};
use proptest::prelude::*;

mod common;

/// A world (CSR), its letters, an automaton (q0 = 0, accepting: the last state), a policy
/// (`policy[q * n + s]`, -1: none) and a start.
#[derive(Debug, Clone)]
struct Case {
    sp: Vec<i64>,
    rp: Vec<i64>,
    col: Vec<i64>,
    prob: Vec<f64>,
    letters: Vec<i64>,
    n_letters: usize,
    delta: Vec<i64>,
    accepting: Vec<bool>,
    rejecting: Vec<bool>,
    policy: Vec<i32>,
    start: usize,
}

/// The worlds of [`common::random_mdp`] with random letters, automata and policies, drawn
/// so that runs often branch between success and failure: letter 0 leaves the automaton
/// state as it is, the accepting state is often the successor on a letter, and a tenth of
/// the policy's entries are holes.
fn case() -> impl Strategy<Value = Case> {
    (common::random_mdp(), 2usize..5, 1usize..4).prop_flat_map(
        |((sp, rp, col, prob, _), n_q, nl)| {
            let n = sp.len() - 1;
            (
                prop::collection::vec(prop_oneof![Just(0), 0..nl as i64], n),
                prop::collection::vec(prop_oneof![Just(n_q as i64 - 1), 0..n_q as i64], n_q * nl),
                prop::option::weighted(0.7, 1..n_q),
                prop::collection::vec(0u8..10, n_q * n),
                0..n,
            )
                .prop_map(move |(letters, mut delta, rej, draws, start)| {
                    for q in 0..n_q {
                        delta[q * nl] = q as i64;
                    }
                    let accepting = (0..n_q).map(|q| q == n_q - 1).collect();
                    let rejecting = (0..n_q).map(|q| Some(q) == rej && q != n_q - 1).collect();
                    let policy = draws
                        .iter()
                        .enumerate()
                        .map(|(i, &d)| {
                            let rows = (sp[i % n + 1] - sp[i % n]) as u8;
                            if d == 0 {
                                -1
                            } else {
                                i32::from(d % rows)
                            }
                        })
                        .collect();
                    Case {
                        sp: sp.clone(),
                        rp: rp.clone(),
                        col: col.clone(),
                        prob: prob.clone(),
                        letters,
                        n_letters: nl,
                        delta,
                        accepting,
                        rejecting,
                        policy,
                        start,
                    }
                })
        },
    )
}

/// The straightforward reference: the dense chain over every (s, q) pair, graph
/// closures for "probability 1", dense linear solves for the values.
/// Returns (probability, steps when it is 1, reached pairs).
fn reference(c: &Case) -> (f64, Option<f64>, usize) {
    let n = c.letters.len();
    let n_q = c.accepting.len();
    let m = n * n_q;
    let id = |s: usize, q: usize| s * n_q + q;
    let mut p = vec![vec![0.0; m]; m];
    let mut terminal = vec![false; m];
    let mut acc = vec![false; m];
    for s in 0..n {
        for q in 0..n_q {
            let i = id(s, q);
            let a = c.policy[q * n + s];
            acc[i] = c.accepting[q];
            terminal[i] = c.accepting[q] || c.rejecting[q] || a < 0;
            if terminal[i] {
                p[i][i] = 1.0;
                continue;
            }
            let row = (c.sp[s] + a as i64) as usize;
            for e in c.rp[row] as usize..c.rp[row + 1] as usize {
                let t = c.col[e] as usize;
                let q2 = c.delta[q * c.n_letters + c.letters[t] as usize] as usize;
                p[i][id(t, q2)] += c.prob[e];
            }
        }
    }
    let s0 = id(
        c.start,
        c.delta[c.letters[c.start] as usize] as usize, // q0 = 0
    );
    // Reached from the start (terminals not expanded).
    let mut reached = vec![false; m];
    let mut stack = vec![s0];
    reached[s0] = true;
    while let Some(i) = stack.pop() {
        if terminal[i] {
            continue;
        }
        for j in 0..m {
            if p[i][j] > 0.0 && !reached[j] {
                reached[j] = true;
                stack.push(j);
            }
        }
    }
    // Reaching an accepting pair with positive probability.
    let mut can = acc.clone();
    loop {
        let mut grew = false;
        for i in 0..m {
            if !can[i] && !terminal[i] && (0..m).any(|j| p[i][j] > 0.0 && can[j]) {
                can[i] = true;
                grew = true;
            }
        }
        if !grew {
            break;
        }
    }
    let count = reached.iter().filter(|&&r| r).count();
    if !can[s0] {
        return (0.0, None, count);
    }
    let sure = (0..m).all(|i| !reached[i] || can[i]);
    let live: Vec<usize> = (0..m).filter(|&i| can[i] && !acc[i]).collect();
    let pos = |j: usize| live.iter().position(|&k| k == j);
    let system = |rhs: &dyn Fn(usize) -> f64| {
        let a = live
            .iter()
            .map(|&i| {
                live.iter()
                    .map(|&j| f64::from(u8::from(i == j)) - p[i][j])
                    .collect()
            })
            .collect();
        let b = live.iter().map(|&i| rhs(i)).collect();
        common::linear_solve(a, b)
    };
    let value = |x: &[f64]| pos(s0).map_or(0.0, |k| x[k]);
    let prob = value(&system(&|i| {
        (0..m).filter(|&j| acc[j]).map(|j| p[i][j]).sum()
    }));
    if sure {
        (1.0, Some(value(&system(&|_| 1.0))), count)
    } else {
        (prob, None, count)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn matches_the_dense_reference(c in case()) {
        let world = Mdp::from_csr(&c.sp, &c.rp, &c.col, &c.prob, None).unwrap();
        let aut = Automaton {
            delta: &c.delta,
            n_letters: c.n_letters,
            q0: 0,
            accepting: &c.accepting,
            rejecting: &c.rejecting,
        };
        let v = evaluate_policy(&world, &c.letters, &aut, &c.policy, c.start, &|| false).unwrap();
        let (p, steps, count) = reference(&c);
        prop_assert_eq!(v.chain_states, count);
        prop_assert_eq!(v.success_probability == 1.0, p == 1.0, "{:?} vs {}", v, p);
        prop_assert!((v.success_probability - p).abs() <= 1e-8, "{:?} vs {}", v, p);
        prop_assert!(v.success_probability <= 1.0 && v.success_probability >= 0.0);
        match (v.expected_steps, steps) {
            (Some(a), Some(b)) => prop_assert!((a - b).abs() <= 1e-7 * b.max(1.0), "{} vs {}", a, b),
            (None, None) => {}
            other => prop_assert!(false, "steps {:?}", other),
        }
        // The chain itself: each state's row is its chosen world row, relabelled.
        let chain = policy_chain(&world, &c.letters, &aut, &c.policy, c.start, &|| false).unwrap();
        let n = c.letters.len();
        for i in 0..chain.mdp.n_states() {
            let (s, q) = (chain.state[i] as usize, chain.q[i] as usize);
            prop_assert_eq!(chain.accepting[i], c.accepting[q]);
            let a = c.policy[q * n + s];
            prop_assert_eq!(chain.failed[i], !c.accepting[q] && (c.rejecting[q] || a < 0));
            let mut got = vec![];
            chain.mdp.for_each_successor(i, |j, pr| got.push((chain.state[j], chain.q[j], pr)));
            if chain.accepting[i] || chain.failed[i] {
                prop_assert_eq!(got, vec![(s as u32, q as u32, 1.0)]);
            } else {
                let mut want = vec![];
                world.for_each_successor(world.rows(s).start + a as usize, |t, pr| {
                    let q2 = c.delta[q * c.n_letters + c.letters[t] as usize];
                    want.push((t as u32, q2 as u32, pr));
                });
                prop_assert_eq!(got, want);
            }
        }
    }
}
