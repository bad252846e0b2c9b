//! Phases of the `benches/vi.py` slip row in the core alone (the same model: a 3-d grid,
//! 6 actions, slip 0.1 to the perpendicular horizontal directions, vertical moves stay):
//! `cargo run --release --example slip_phases -- 100 100 100 [runs]`.
//!
//! Prints, per run, the setup (graph analyses, renumbered copy, policy: a solve with
//! `max_sweeps = 0`), the full solve, the sweeps and the time per sweep.

use std::time::Instant;

use apmdp_core::{solve, Objective, Options, Problem};

#[path = "common/slip_grid.rs"]
mod slip_grid;
use slip_grid::slip_grid;

/// CPU seconds of this process so far (user + system, from `/proc/self/stat`; 0 elsewhere):
/// on a loaded machine a steadier measure than the wall clock.
fn cpu() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .map_or("", |(_, rest)| rest)
        .split_whitespace()
        .collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    // Fields 14 and 15 of the file (utime, stime) are 11 and 12 after the command name.
    (ticks(11) + ticks(12)) / 100.0
}

fn main() {
    let args = slip_grid::args();
    let (nx, ny, nz) = (args[0], args[1], args[2]);
    let runs = args.get(3).copied().unwrap_or(3);
    let n = nx * ny * nz;
    let t = Instant::now();
    let mdp = slip_grid(nx, ny, nz, 0.1);
    println!("build {:.3}s", t.elapsed().as_secs_f64());
    let mut target = vec![false; n];
    target[n - 1] = true;
    let p = Problem {
        target: Some(&target),
        avoid: None,
        start: None,
    };
    let full = Options::default();
    let setup = Options {
        max_sweeps: 0,
        ..full
    };
    let t = Instant::now();
    let _ = solve(&mdp, Objective::MinCost, &p, &setup, &|| false).unwrap();
    println!(
        "first setup (predecessors, packed probs) {:.3}s",
        t.elapsed().as_secs_f64()
    );
    for _ in 0..runs {
        let (t, c) = (Instant::now(), cpu());
        let _ = solve(&mdp, Objective::MinCost, &p, &setup, &|| false).unwrap();
        let (s, sc) = (t.elapsed().as_secs_f64(), cpu() - c);
        let (t, c) = (Instant::now(), cpu());
        let sol = solve(&mdp, Objective::MinCost, &p, &full, &|| false).unwrap();
        let (a, ac) = (t.elapsed().as_secs_f64(), cpu() - c);
        println!(
            "setup {s:.3}s (cpu {sc:.2}s) solve {a:.3}s (cpu {ac:.2}s) sweeps {} per sweep {:.2} ms (cpu {:.2} ms) residual {:.2e} v0 {:.9}",
            sol.sweeps,
            (a - s) / sol.sweeps as f64 * 1e3,
            (ac - sc) / sol.sweeps as f64 * 1e3,
            sol.residual,
            sol.values[0]
        );
    }
}
