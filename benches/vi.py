"""Benchmark: value iteration on gridworld MDPs, apmdp vs numpy Jacobi vs Storm.

Worlds: 3-d grids (6 actions: north, south, west, east, up, down; moves out of the grid
stay) of 10^4, 10^5 and 10^6 cells, deterministic or with slip: with probability ``slip``
a horizontal move goes to one of the two perpendicular horizontal directions (half each),
a vertical move stays. Objective: minimum expected steps from every cell to the far corner.

Timed, for each solver, is the solve only (model building is reported separately):
apmdp's ``solve`` (Gauss-Seidel, its default order), the vectorised numpy Jacobi iteration
of ``benches/numpy_vi.py`` with the same stopping rule (max |dV| <= tol), and Storm's
``Rmin=? [F "goal"]`` with its default min-max method and the same absolute precision
(Storm's default precision, 1e-6 relative, is too coarse to compare values to 1e-6).

``--json`` prints one JSON object per (size, slip) with keys ``states``, ``slip``,
``apmdp_s``, ``numpy_s``, ``storm_s``, ``max_abs_diff_vs_storm`` and more.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import apmdp
from apmdp._fileio import atomic_write_text
from numpy_vi import jacobi_min_steps

SHAPES = {10_000: (25, 20, 20), 100_000: (50, 50, 40), 1_000_000: (100, 100, 100)}


def grid(shape: tuple[int, int, int], slip: float) -> tuple[np.ndarray, np.ndarray]:
    """Successors ``[n, 6, outcomes]`` and outcome probabilities ``[6, outcomes]``."""
    nx, ny, nz = shape
    n = nx * ny * nz
    s = np.arange(n)
    x, y, z = s % nx, (s // nx) % ny, s // (nx * ny)

    def move(dx: int, dy: int, dz: int) -> np.ndarray:
        x2 = np.clip(x + dx, 0, nx - 1)
        y2 = np.clip(y + dy, 0, ny - 1)
        z2 = np.clip(z + dz, 0, nz - 1)
        return x2 + nx * (y2 + ny * z2)

    north, south = move(0, 1, 0), move(0, -1, 0)
    west, east = move(-1, 0, 0), move(1, 0, 0)
    up, down = move(0, 0, 1), move(0, 0, -1)
    if slip == 0:
        return np.stack([north, south, west, east, up, down], axis=1)[..., None], np.ones((6, 1))
    outcomes = [
        (north, west, east),
        (south, west, east),
        (west, north, south),
        (east, north, south),
        (up, s, s),
        (down, s, s),
    ]
    succ = np.stack([np.stack(o, axis=1) for o in outcomes], axis=1)
    prob = np.tile([1 - slip, slip / 2, slip / 2], (6, 1))
    return succ, prob


def build_apmdp(succ: np.ndarray, prob: np.ndarray) -> apmdp.MDP:
    n, k, m = succ.shape
    if m == 1:
        return apmdp.MDP.from_successors(succ[..., 0])
    return apmdp.MDP(
        np.arange(0, n * k + 1, k),
        np.arange(0, n * k * m + 1, m),
        succ.reshape(-1),
        np.broadcast_to(prob, (n, k, m)).reshape(-1),
    )


def build_storm(succ: np.ndarray, prob: np.ndarray, goal: int):
    """The same MDP for Storm, built explicitly with SparseMatrixBuilder."""
    from stormpy import datastructures as sd
    from stormpy import models as sm

    n, k, m = succ.shape
    rows = np.repeat(np.arange(n * k), m)
    cols = succ.reshape(-1)
    vals = np.broadcast_to(prob, (n, k, m)).reshape(-1)
    # Storm wants every row's columns sorted and distinct: merge repeated successors.
    key = rows * n + cols
    order = np.argsort(key, kind="stable")
    key, rows, cols, vals = key[order], rows[order], cols[order], vals[order]
    _, first = np.unique(key, return_index=True)
    vals = np.add.reduceat(vals, first)
    rows, cols = rows[first], cols[first]
    builder = sd.SparseMatrixBuilder[float](
        rows=n * k, columns=n, entries=len(vals), has_custom_row_grouping=True, row_groups=n
    )
    builder.add_next_values(rows.tolist(), cols.tolist(), vals.tolist(), list(range(0, n * k, k)))
    labels = sm.StateLabeling(n)
    labels.add_label("goal")
    labels.add_label_to_state("goal", goal)
    labels.add_label("init")
    labels.add_label_to_state("init", 0)
    steps = sm.SparseRewardModel(optional_state_action_reward_vector=[1.0] * (n * k))
    components = sm.SparseModelComponents(
        transition_matrix=builder.build(), state_labeling=labels, reward_models={"steps": steps}
    )
    return sm.SparseMdp(components)


def storm_solve(model, tol: float):
    import stormpy
    from stormpy import environments as se

    env = se.Environment()
    minmax = env.solver().min_max()
    minmax.precision = stormpy.Rational(repr(tol))
    minmax.relative_termination_criterion = False
    prop = stormpy.parse_properties('Rmin=? [F "goal"]')[0]
    t0 = time.perf_counter()
    result = stormpy.model_checking(model, prop, environment=env)
    seconds = time.perf_counter() - t0
    return np.array(result.get_value_vector()), seconds, str(minmax.method)


def run_one(states: int, slip: float, args: argparse.Namespace) -> dict[str, object]:
    shape = SHAPES[states]
    succ, prob = grid(shape, slip)
    n = succ.shape[0]
    target = np.zeros(n, dtype=bool)
    target[n - 1] = True
    row: dict[str, object] = {"states": n, "slip": slip, "shape": list(shape), "tol": args.tol}

    t0 = time.perf_counter()
    mdp = build_apmdp(succ, prob)
    row["build_apmdp_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = apmdp.solve(mdp, objective="steps", target=target, tol=args.tol)
    row["apmdp_s"] = time.perf_counter() - t0
    row["apmdp_sweeps"] = res.sweeps
    row["apmdp_status"] = str(res.status)
    # Build once, solve many: a second solve reuses the predecessor lists and packed
    # probabilities the first one built.
    t0 = time.perf_counter()
    apmdp.solve(mdp, objective="steps", target=target, tol=args.tol)
    row["apmdp_warm_s"] = time.perf_counter() - t0

    if not args.skip_numpy:
        t0 = time.perf_counter()
        v_np, sweeps_np = jacobi_min_steps(succ, prob, target, tol=args.tol)
        row["numpy_s"] = time.perf_counter() - t0
        row["numpy_sweeps"] = sweeps_np
        row["max_abs_diff_vs_numpy"] = float(np.abs(v_np - res.values).max())
        row["speedup_vs_numpy"] = row["numpy_s"] / row["apmdp_s"]
    if not args.skip_storm:
        t0 = time.perf_counter()
        model = build_storm(succ, prob, n - 1)
        row["build_storm_s"] = time.perf_counter() - t0
        v_storm, storm_s, method = storm_solve(model, args.tol)
        del model
        row["storm_s"] = storm_s
        row["storm_method"] = method
        row["max_abs_diff_vs_storm"] = float(np.abs(v_storm - res.values).max())
        row["speedup_vs_storm"] = storm_s / row["apmdp_s"]
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="one JSON object per size and slip")
    parser.add_argument(
        "--sizes", type=int, nargs="+", default=sorted(SHAPES), choices=sorted(SHAPES)
    )
    parser.add_argument("--slips", type=float, nargs="+", default=[0.0, 0.1])
    parser.add_argument("--tol", type=float, default=1e-10)
    parser.add_argument("--skip-numpy", action="store_true")
    parser.add_argument("--skip-storm", action="store_true")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--out", type=Path, help="also write the JSON lines to this file")
    args = parser.parse_args(argv)
    if not args.skip_storm:
        try:
            import stormpy  # noqa: F401
        except ImportError:
            print("stormpy is not installed: pass --skip-storm", file=sys.stderr)
            return 2
    from tqdm import tqdm

    jobs = [(s, p) for s in args.sizes for p in args.slips]
    quiet = args.quiet or not sys.stderr.isatty()
    lines: list[str] = []
    for states, slip in tqdm(jobs, disable=quiet, desc="vi bench"):
        row = run_one(states, slip, args)
        lines.append(json.dumps(row))
        if args.out is not None:
            # written to a temporary name and renamed: never a half-written file
            args.out.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(args.out, "\n".join(lines) + "\n")
        if args.json:
            print(json.dumps(row), flush=True)
        else:
            parts = [f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()]
            print(" ".join(parts), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
