//! Times value iteration on a 3-d slip gridworld: `cargo run --release --example grid_vi -- 50 50 40`.

use std::time::Instant;

use apmdp_core::{solve, Method, Objective, Options, Order, Problem};

#[path = "common/slip_grid.rs"]
mod slip_grid;
use slip_grid::slip_grid;

fn main() {
    let args = slip_grid::args();
    let (nx, ny, nz) = (args[0], args[1], args[2]);
    let n = nx * ny * nz;
    let mdp = slip_grid(nx, ny, nz, 0.1);
    let mut target = vec![false; n];
    target[n - 1] = true;
    let p = Problem {
        target: Some(&target),
        avoid: None,
        start: None,
    };
    let desc: Vec<i64> = (0..n as i64).rev().collect();
    let d0 = solve(
        &mdp,
        Objective::MinCost,
        &p,
        &Options {
            max_sweeps: 0,
            ..Options::default()
        },
        &|| false,
    )
    .unwrap();
    let mut layered: Vec<i64> = (0..n as i64).collect();
    layered.sort_by(|&a, &b| {
        d0.values[a as usize]
            .partial_cmp(&d0.values[b as usize])
            .unwrap()
            .then(a.cmp(&b))
    });
    let _ = solve(
        &mdp,
        Objective::MinCost,
        &p,
        &Options {
            max_sweeps: 1,
            ..Options::default()
        },
        &|| false,
    );
    for (name, order, reorder, method) in [
        ("index", Order::Index, usize::MAX, Method::GaussSeidel),
        (
            "desc",
            Order::Explicit(&desc),
            usize::MAX,
            Method::GaussSeidel,
        ),
        (
            "rbfs in place",
            Order::ReverseBfs,
            usize::MAX,
            Method::GaussSeidel,
        ),
        ("rbfs copy", Order::ReverseBfs, 0, Method::GaussSeidel),
        (
            "layers in place",
            Order::Explicit(&layered),
            usize::MAX,
            Method::GaussSeidel,
        ),
        (
            "layers copy",
            Order::Explicit(&layered),
            0,
            Method::GaussSeidel,
        ),
        ("jacobi", Order::Index, usize::MAX, Method::Jacobi),
    ] {
        if name == "rbfs in place" && n > 200_000 {
            continue; // minutes at this size: scattered memory access
        }
        let o = Options {
            order,
            reorder_threshold: reorder,
            method,
            n_threads: 1,
            ..Options::default()
        };
        let t = Instant::now();
        let sol0 = solve(
            &mdp,
            Objective::MinCost,
            &p,
            &Options { max_sweeps: 0, ..o },
            &|| false,
        )
        .unwrap();
        let setup = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let sol = solve(&mdp, Objective::MinCost, &p, &o, &|| false).unwrap();
        let all = t.elapsed().as_secs_f64();
        println!(
            "{name:14} setup {setup:.3}s total {all:.3}s sweeps {} per sweep {:.2} ms v0 {} {}",
            sol.sweeps,
            (all - setup) / sol.sweeps as f64 * 1e3,
            sol.values[0],
            sol0.sweeps
        );
    }
}
