"""Scaling runs: a subprocess per world and planner, time and peak memory, table and plot."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from apmdp.bench import run_scaling
from apmdp.errors import InvalidArgumentError

pytest.importorskip("matplotlib", reason="the scaling plot needs matplotlib (apmdp[viz])")


def test_two_sizes_two_planners(tmp_path: Path) -> None:
    specs = ["grid:2x2x2:3", "grid:3x2x2:4"]
    result = run_scaling(specs, tmp_path, n_tasks=2, seed=1, progress=False, timeout_s=300)
    table = result["table"]
    assert [(e["world"], e["method"]) for e in table] == [
        (s, m) for s in specs for m in ("apmdp", "pmdp")
    ]
    for e in table:
        assert e["exit"] == 0 and not e["timed_out"]
        assert e["solved"] == 2 and e["median_seconds"] > 0
        assert e["peak_rss_mb"] >= e["rss_after_world_mb"] > 0
        assert e["first_call_seconds"] > 0
    assert table[0]["cells"] < table[2]["cells"]
    for spec in specs:
        assert result["comparisons"][spec]["n"] == 2
    assert json.loads((tmp_path / "scaling.json").read_text())["table"] == table
    assert (tmp_path / "scaling.png").read_bytes()[:4] == b"\x89PNG"
    md = (tmp_path / "scaling.md").read_text()
    assert "| `grid:3x2x2:4` |" in md
    # Both planners saw the same tasks.
    a = (tmp_path / "grid_2x2x2_3" / "apmdp" / "tasks.csv").read_text().splitlines()
    p = (tmp_path / "grid_2x2x2_3" / "pmdp" / "tasks.csv").read_text().splitlines()
    assert [r.split(",")[4] for r in a[1:]] == [r.split(",")[4] for r in p[1:]]


def test_a_child_past_its_limit_is_reported(tmp_path: Path) -> None:
    result = run_scaling(
        ["grid:2x2x2:3"], tmp_path, methods=["pmdp"], n_tasks=2, progress=False, timeout_s=0.01
    )
    (e,) = result["table"]
    assert e["timed_out"] is True and e["exit"] is None
    assert "timed out" in (tmp_path / "scaling.md").read_text()


def test_no_specs() -> None:
    with pytest.raises(InvalidArgumentError, match="at least one world spec"):
        run_scaling([], "unused")


def test_a_memory_limit_stops_the_child_not_the_run(tmp_path: Path) -> None:
    spec = "grid:10x10x8:20"  # 320,000 cells: the world alone needs well over 60 MB
    capped = run_scaling(
        [spec],
        tmp_path / "capped",
        methods=["pmdp"],
        n_tasks=2,
        memory_limit_mb=60,
        progress=False,
    )
    (e,) = capped["table"]
    assert e["memory_limit_hit"] is True and e["exit"] is None
    assert e["peak_rss_mb"] > 60
    assert e["solved"] < 2
    assert "killed at the memory limit (60 MB)" in (tmp_path / "capped" / "scaling.md").read_text()
    free = run_scaling([spec], tmp_path / "free", methods=["pmdp"], n_tasks=2, progress=False)
    assert free["table"][0]["solved"] == 2 and free["table"][0]["memory_limit_hit"] is False


def test_a_method_over_its_size_limit_is_skipped(tmp_path: Path) -> None:
    result = run_scaling(
        ["grid:2x2x2:3"], tmp_path, n_tasks=1, progress=False, max_cells={"pmdp": 10}
    )
    apmdp_row, pmdp_row = result["table"]
    assert apmdp_row["solved"] == 1 and not apmdp_row.get("skipped")
    assert pmdp_row["solved"] == 0 and pmdp_row["skipped"].startswith("skipped: 90 cells")
    assert "over its limit of 10" in (tmp_path / "scaling.md").read_text()
    assert not (tmp_path / "grid_2x2x2_3" / "pmdp").exists()
    with pytest.raises(InvalidArgumentError, match="max_cells"):
        run_scaling(["grid:2x2x2:3"], tmp_path, max_cells={"pmdp": 0})
