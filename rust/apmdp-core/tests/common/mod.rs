//! Shared generators of the property tests.

use proptest::prelude::*;

/// CSR arrays (state_ptr, row_ptr, col, prob) and a target mask.
pub type Csr = (Vec<i64>, Vec<i64>, Vec<i64>, Vec<f64>, Vec<bool>);

/// A random CSR MDP with a non-empty target mask.
pub fn random_mdp() -> impl Strategy<Value = Csr> {
    (1usize..9).prop_flat_map(|n| {
        let row = (
            prop::collection::vec(0..n as i64, 1..4),
            prop::collection::vec(1u32..5, 3),
        );
        let state = prop::collection::vec(row, 1..4);
        (
            prop::collection::vec(state, n),
            prop::collection::vec(any::<bool>(), n),
            0..n,
        )
            .prop_map(move |(states, mut target, forced)| {
                target[forced] = true;
                let (mut sp, mut rp, mut col, mut prob) = (vec![0i64], vec![0i64], vec![], vec![]);
                for rows in states {
                    for (succ, w) in rows {
                        let mut s = succ.clone();
                        s.sort();
                        s.dedup();
                        let total: u32 = w[..s.len()].iter().sum();
                        for (i, &t) in s.iter().enumerate() {
                            col.push(t);
                            prob.push(w[i] as f64 / total as f64);
                        }
                        rp.push(col.len() as i64);
                    }
                    sp.push(rp.len() as i64 - 1);
                }
                (sp, rp, col, prob, target)
            })
    })
}

/// Solves `a x = b` (a small dense system, nonsingular) by Gaussian elimination with
/// partial pivoting: the exact reference of the tests' chains.
#[allow(dead_code)] // each test binary compiles this module; not all of them solve
pub fn linear_solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let m = b.len();
    for k in 0..m {
        let p = (k..m)
            .max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))
            .unwrap();
        a.swap(k, p);
        b.swap(k, p);
        let (top, rest) = a.split_at_mut(k + 1);
        let pivot = &top[k];
        for (i, row) in rest.iter_mut().enumerate() {
            let f = row[k] / pivot[k];
            for (x, &y) in row[k..].iter_mut().zip(&pivot[k..]) {
                *x -= f * y;
            }
            b[k + 1 + i] -= f * b[k];
        }
    }
    let mut x = vec![0.0; m];
    for k in (0..m).rev() {
        let s: f64 = (k + 1..m).map(|j| a[k][j] * x[j]).sum();
        x[k] = (b[k] - s) / a[k][k];
    }
    x
}
