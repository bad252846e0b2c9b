"""``apmdp bench --slip``: rows, summary, figure, resume, validation, and slip 0 unchanged."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from apmdp import worlds
from apmdp.bench import run_benchmark
from apmdp.bench.figures import FIGURES, SLIP_FIGURE
from apmdp.bench.files import ROW_COLUMNS, SLIP_COLUMNS, read_rows, write_rows
from apmdp.bench.summary import SUCCESS_TOLERANCE, add_gaps, by_task, gap, summarize
from apmdp.cli import main
from apmdp.errors import InvalidArgumentError

pytest.importorskip("matplotlib", reason="the run's figures need matplotlib (apmdp[viz])")

METHODS = ("apmdp", "apmdp-level0", "pmdp")
SLIP = 0.1


@pytest.fixture(scope="module")
def e1():
    return worlds.get("e1")


@pytest.fixture(scope="module", params=["e1", "e2", "drone"])
def slippery(request, tmp_path_factory):
    """A three-task run at slip 0.1 on each built-in world."""
    world = worlds.get(request.param)
    out = tmp_path_factory.mktemp(f"slip-{request.param}")
    return run_benchmark(world, out, n_tasks=3, seed=5, slip=SLIP, progress=False)


def test_rows_have_the_policies_exact_values(slippery) -> None:
    with (slippery.out_dir / "tasks.csv").open(newline="") as fh:
        header = next(csv.reader(fh))
    assert tuple(header) == ROW_COLUMNS + SLIP_COLUMNS
    rows = read_rows(slippery.out_dir / "tasks.csv", ROW_COLUMNS + SLIP_COLUMNS)
    assert [(r["task"], r["method"]) for r in rows] == [(i, m) for i in range(3) for m in METHODS]
    for r in rows:
        assert r["status"] == "solved", r
        assert 0.0 < r["success_probability"] <= 1.0
        assert r["seconds_evaluate"] > 0 and r["seconds_total"] >= r["seconds"]
        if r["success_probability"] == 1.0:
            # every completing execution is a path: never shorter than the optimal plan
            assert math.isfinite(r["expected_steps"])
            assert r["expected_steps"] >= r["optimal_length"] - 1e-9
    # the rows in memory are those of the file
    assert [(r["expected_steps"], r["gap"]) for r in slippery.rows] == [
        (r["expected_steps"], r["gap"]) for r in rows
    ]


def test_gap_is_computed_from_the_rows(slippery) -> None:
    rows = read_rows(slippery.out_dir / "tasks.csv", ROW_COLUMNS + SLIP_COLUMNS)
    gaps: dict[str, list[float]] = {m: [] for m in METHODS}
    for task in by_task(rows).values():
        opt = task["pmdp"]["expected_steps"]
        for m in METHODS:
            e = task[m]["expected_steps"]
            if e is None or opt is None or not (math.isfinite(e) and math.isfinite(opt)):
                assert task[m]["gap"] is None
                continue
            assert task[m]["gap"] == pytest.approx((e - opt) / opt, rel=1e-12, abs=1e-15)
            # P-MDP's policy is the optimum (up to its solver's tolerance)
            assert task[m]["gap"] >= -1e-4
            gaps[m].append(task[m]["gap"])
    assert gaps["pmdp"] == [0.0] * len(gaps["pmdp"])
    s = slippery.summary["slip"]
    for m in ("apmdp", "apmdp-level0"):
        g = s["methods"][m]["gap"]
        assert g["n"] == len(gaps[m])
        assert g["median"] == pytest.approx(float(np.median(gaps[m])))
        assert g["worst"] == max(gaps[m])
        worst_task = next(i for i, t in by_task(rows).items() if t[m]["gap"] == g["worst"])
        assert g["worst_task"] == worst_task


def test_summary_fields(slippery) -> None:
    s = json.loads((slippery.out_dir / "summary.json").read_text())
    assert s["settings"]["slip"] == SLIP
    block = s["slip"]
    assert block["slip"] == SLIP and block["baseline"] == "pmdp"
    assert block["success_tolerance"] == SUCCESS_TOLERANCE
    assert set(block["methods"]) == set(METHODS)
    assert "gap" not in block["methods"]["pmdp"]
    by = by_task(read_rows(slippery.out_dir / "tasks.csv", ROW_COLUMNS + SLIP_COLUMNS))
    for m in ("apmdp", "apmdp-level0"):
        e = block["methods"][m]
        below = [
            i
            for i, t in sorted(by.items())
            if t[m]["success_probability"] < t["pmdp"]["success_probability"] - SUCCESS_TOLERANCE
        ]
        assert e["success_below_baseline"]["tasks"] == below
        assert e["success_below_baseline"]["count"] == len(below)
        faster = sum(t[m]["seconds"] < t["pmdp"]["seconds"] for t in by.values())
        assert e["faster"] == faster
        assert e["median_seconds"] == pytest.approx(
            float(np.median([t[m]["seconds"] for t in by.values()]))
        )
        assert e["success_1"] == sum(t[m]["success_probability"] == 1.0 for t in by.values())
    assert s["faster"] == block["methods"]["apmdp"]["faster"]
    md = (slippery.out_dir / "summary.md").read_text()
    assert md.splitlines()[0].endswith(f"3 tasks, slip {SLIP:g}")
    assert f"## Slippery world (slip {SLIP:g})" in md
    assert (slippery.out_dir / SLIP_FIGURE).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert slippery.figures == [slippery.out_dir / f for f in (*FIGURES, SLIP_FIGURE)]


def _row(task: int, method: str, status: str, e: float | None, p: float | None) -> dict:
    return {
        "task": task,
        "method": method,
        "template": "F a",
        "min_level": 0,
        "optimal_length": 5,
        "status": status,
        "length": 5 if status == "solved" else None,
        "seconds": 0.01,
        "backups": 10,
        "backups_paper": 10,
        "fallbacks": 0,
        "expected_steps": e,
        "success_probability": p,
        "seconds_evaluate": 0.001,
    }


def test_gap_and_success_rules_on_made_up_rows() -> None:
    inf = float("inf")
    tasks = [
        # optimum 10, AP-MDP 11: gap 0.1; both complete surely
        [_row(0, "apmdp", "solved", 11.0, 1.0), _row(0, "pmdp", "solved", 10.0, 1.0)],
        # P-MDP's policy completes with 0.5, AP-MDP's with 0.4: below, but P-MDP's is not 1
        [_row(1, "apmdp", "solved", inf, 0.4), _row(1, "pmdp", "solved", inf, 0.5)],
        # AP-MDP found nothing where P-MDP completes surely: success 0, below where P-MDP's is 1
        [_row(2, "apmdp", "infeasible", None, None), _row(2, "pmdp", "solved", 20.0, 1.0)],
        # within the tolerance: not below; optimum 8, AP-MDP 10: gap 0.25
        [
            _row(3, "apmdp", "solved", 10.0, 1.0 - SUCCESS_TOLERANCE / 2),
            _row(3, "pmdp", "solved", 8.0, 1.0),
        ],
    ]
    rows = []
    for t in tasks:
        add_gaps(t)
        rows += t
    assert [r["gap"] for r in rows] == [0.1, 0.0, None, None, None, 0.0, 0.25, 0.0]
    s = summarize(rows, methods=("apmdp", "pmdp"), settings={"slip": 0.2, "n_tasks": 4})
    e = s["slip"]["methods"]["apmdp"]
    assert e["gap"]["n"] == 2 and e["gap"]["worst"] == 0.25 and e["gap"]["worst_task"] == 3
    assert e["gap"]["median"] == pytest.approx(0.175)
    assert e["success_below_baseline"] == {"count": 2, "where_baseline_1": 1, "tasks": [1, 2]}
    assert e["min_success_probability"] == 0.0 and e["success_1"] == 1
    assert s["slip"]["methods"]["pmdp"]["median_expected_steps"] == 10.0
    assert gap(5.0, 0.0) is None and gap(None, 3.0) is None and gap(3.0, inf) is None
    # without a baseline row there is no gap
    alone = [_row(0, "apmdp", "solved", 11.0, 1.0)]
    add_gaps(alone)
    assert alone[0]["gap"] is None
    # a deterministic run's summary has no slip section
    assert "slip" not in summarize(rows, methods=("apmdp", "pmdp"), settings={"n_tasks": 4})


@pytest.mark.parametrize(
    ("e", "opt", "named"),
    [
        (True, 10.0, "expected_steps is True"),
        (10.0, np.bool_(False), "optimum is np.False_"),
        (float("nan"), 10.0, "expected_steps is nan"),
        (10.0, float("nan"), "optimum is nan"),
        (-1.0, 10.0, "expected_steps is -1.0"),
        ("11", 10.0, "expected_steps is '11'"),
    ],
)
def test_gap_refuses_values_no_expectation_has(e: object, opt: object, named: str) -> None:
    # a broken row is an error, never a silently missing (or negative) gap
    with pytest.raises(InvalidArgumentError, match=re.escape(named)):
        gap(e, opt)  # type: ignore[arg-type]
    assert gap(np.float64(12.0), 10) == pytest.approx(0.2) and gap(0.0, 0.0) is None


def test_median_evaluation_time_counts_the_solved_rows_only() -> None:
    rows = [
        _row(0, "apmdp", "solved", 10.0, 1.0) | {"seconds_evaluate": 0.0},
        _row(1, "apmdp", "solved", 10.0, 1.0) | {"seconds_evaluate": 0.004},
        _row(2, "apmdp", "budget", None, None) | {"seconds_evaluate": 0.0},
    ]
    s = summarize(rows, methods=("apmdp",), settings={"slip": 0.2, "n_tasks": 3})
    # (an unsolved row was not evaluated: its 0.0 is left out, a solved row's 0.0 is not)
    assert s["slip"]["methods"]["apmdp"]["median_seconds_evaluate"] == pytest.approx(0.002)


def test_resume_keeps_the_slip_and_refuses_another(e1, tmp_path) -> None:
    out = tmp_path / "run"
    first = run_benchmark(e1, out, n_tasks=3, seed=1, slip=SLIP, progress=False, figures=False)
    columns = ROW_COLUMNS + SLIP_COLUMNS
    with pytest.raises(InvalidArgumentError, match=r"settings differ in slip \(slip: 0.1 vs 0.2\)"):
        run_benchmark(e1, out, n_tasks=3, seed=1, slip=0.2, resume=True, progress=False)
    with pytest.raises(InvalidArgumentError, match=r"slip: 0.1 vs 0.0"):
        run_benchmark(e1, out, n_tasks=3, seed=1, resume=True, progress=False)
    # drop the last task's rows and resume with the same slip: only that task runs again
    kept = [r for r in read_rows(out / "tasks.csv", columns) if r["task"] < 2]
    write_rows(out / "tasks.csv", kept, columns)
    again = run_benchmark(
        e1, out, n_tasks=3, seed=1, slip=SLIP, resume=True, progress=False, figures=False
    )
    assert again.summary["complete"] is True and again.summary["slip"]["slip"] == SLIP
    assert [r["seconds"] for r in again.rows if r["task"] < 2] == [r["seconds"] for r in kept]
    key = ("task", "method", "expected_steps", "success_probability", "gap")
    assert [tuple(r[k] for k in key) for r in again.rows] == [
        tuple(r[k] for k in key) for r in first.rows
    ]
    # a deterministic run (no slip in its run.json) is not resumed with a slip
    det = tmp_path / "det"
    run_benchmark(e1, det, n_tasks=1, seed=1, progress=False, figures=False)
    with pytest.raises(InvalidArgumentError, match=r"slip: 0.0 vs 0.1"):
        run_benchmark(e1, det, n_tasks=1, seed=1, slip=SLIP, resume=True, progress=False)


def test_process_pool_gives_the_same_values(e1, tmp_path) -> None:
    kw = {"n_tasks": 3, "seed": 1, "slip": SLIP, "progress": False, "figures": False}
    serial = run_benchmark(e1, tmp_path / "serial", **kw)
    par = run_benchmark(e1, tmp_path / "par", jobs=2, **kw)
    key = ("task", "method", "status", "expected_steps", "success_probability", "gap")
    assert [tuple(r[k] for k in key) for r in par.rows] == [
        tuple(r[k] for k in key) for r in serial.rows
    ]


@pytest.mark.parametrize(
    ("slip", "shown"),
    [(0.7, "0.7"), (-0.1, "-0.1"), (float("nan"), "nan"), ("0.1", "'0.1'"), (True, "True")],
)
def test_bad_slip_is_refused_before_anything_is_written(e1, tmp_path, slip, shown) -> None:
    out = tmp_path / "never"
    with pytest.raises(
        InvalidArgumentError, match=rf"^slip is {re.escape(shown)}, .*\[0, 0.6667\)"
    ):
        run_benchmark(e1, out, n_tasks=1, slip=slip, progress=False)
    assert not out.exists()


def test_cli_slip(tmp_path: Path, capsys) -> None:
    out = tmp_path / "cli"
    args = ["bench", "--world", "drone", "--tasks", "2", "--seed", "3", "--quiet"]
    assert main([*args, "--no-figures", "--slip", "0.1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "slip 0.1, apmdp: gap to pmdp median" in printed
    assert "slip 0.1, apmdp-level0: gap to pmdp median" in printed
    s = json.loads((out / "summary.json").read_text())
    assert s["settings"]["slip"] == 0.1 and s["settings"]["world"] == "drone"
    assert not (out / SLIP_FIGURE).exists()
    assert main([*args, "--slip", "0.1", "--out", str(out)]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main([*args, "--slip", "0.2", "--resume", "--out", str(out)]) == 2
    assert "slip: 0.1 vs 0.2" in capsys.readouterr().err
    with pytest.raises(SystemExit) as usage:  # a usage error: argparse's status 2
        main([*args, "--slip", "abc", "--out", str(tmp_path / "a")])
    assert usage.value.code == 2
    assert "'abc' is not a number" in capsys.readouterr().err
    assert main([*args, "--slip", "0.9", "--out", str(tmp_path / "b")]) == 2
    assert "slip is 0.9" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()
    scaling = ["bench", "--scaling", "e1", "--slip", "0.1", "--out", str(tmp_path / "c")]
    assert main(scaling) == 2
    assert "--slip 0.1 applies to a random-task run only: --scaling" in capsys.readouterr().err
    ref = ["bench", "--reference", str(tmp_path / "ref.csv"), "--slip", "0.1"]
    assert main(ref) == 2
    assert "--slip 0.1 applies to a random-task run only: --reference" in capsys.readouterr().err


def test_slip_zero_is_a_deterministic_run(e1, tmp_path) -> None:
    kw = {"n_tasks": 2, "seed": 6, "progress": False}
    zero = run_benchmark(e1, tmp_path / "zero", slip=0, **kw)
    default = run_benchmark(e1, tmp_path / "default", **kw)
    for run in (zero, default):
        with (run.out_dir / "tasks.csv").open(newline="") as fh:
            assert tuple(next(csv.reader(fh))) == ROW_COLUMNS
        assert "slip" not in json.loads((run.out_dir / "run.json").read_text())
        assert "slip" not in run.summary and "slip" not in run.summary["settings"]
        assert "slip" not in (run.out_dir / "summary.md").read_text().splitlines()[0]
        assert {p.name for p in run.out_dir.iterdir() if p.suffix == ".png"} == set(FIGURES)
        assert all(r["status"] == "solved" and "expected_steps" not in r for r in run.rows)
    key = ("task", "method", "formula", "length", "backups")
    assert [tuple(r[k] for k in key) for r in zero.rows] == [
        tuple(r[k] for k in key) for r in default.rows
    ]
    # and it resumes a run made without the option
    again = run_benchmark(e1, tmp_path / "default", slip=0.0, resume=True, **kw)
    assert again.summary["complete"] is True
