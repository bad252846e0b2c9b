"""``plan(..., optimum=True)`` and ``apmdp plan --optimum``: P-MDP's answer beside the plan's.

The optimum is P-MDP's own result (checked here against a separate P-MDP call), the gap is
computed from the two expected steps, and asking for it changes nothing of the planning
call's own result, counts or phases.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import apmdp
from apmdp.cli import main
from apmdp.env.world import World
from apmdp.errors import InvalidArgumentError
from apmdp.plan import Optimum
from plan_tasks import gauntlet_world

SLIP = 0.1


def _counts(result: apmdp.PlanResult) -> tuple[object, ...]:
    s = result.stats
    return (result.status, result.cells, s.backups, s.solves, s.sweeps, result.expected_steps)


@pytest.mark.parametrize("slip", [0.0, SLIP])
@pytest.mark.parametrize("method", ["apmdp", "apmdp-level0"])
def test_the_optimum_is_pmdps_answer_and_the_gap_is_computed_from_it(
    method: str, slip: float
) -> None:
    e2 = apmdp.worlds.get("e2")
    text = "F room_5 & F room_10"
    plain = apmdp.plan(e2, text, method=method, slip=slip)
    asked = apmdp.plan(e2, text, method=method, slip=slip, optimum=True)
    exact = apmdp.plan(e2, text, method="pmdp", slip=slip)
    assert plain.stats.optimum is None
    assert _counts(asked) == _counts(plain)  # the call's own result and counts unchanged
    assert "optimum" not in asked.stats.seconds  # its time is the optimum's own
    opt = asked.stats.optimum
    assert isinstance(opt, Optimum) and opt.status == "solved"
    assert opt.expected_steps == exact.expected_steps
    assert opt.success_probability == exact.success_probability
    assert (opt.success_probability is None) == (slip == 0.0)
    assert asked.expected_steps is not None and exact.expected_steps is not None
    gap = (asked.expected_steps - exact.expected_steps) / exact.expected_steps
    assert opt.gap == pytest.approx(gap, rel=0, abs=1e-12)
    assert opt.gap >= -1e-9  # never better than the optimum
    assert opt.seconds is not None  # P-MDP timed on its own (None: inside the call)


def test_pmdp_is_its_own_optimum() -> None:
    e2 = apmdp.worlds.get("e2")
    r = apmdp.plan(e2, "!room_25 U floor_4", method="pmdp", slip=SLIP, optimum=True)
    assert r.stats.optimum is not None
    assert r.stats.optimum.expected_steps == r.expected_steps and r.stats.optimum.gap == 0.0


def test_the_optimum_of_an_infeasible_task_says_so() -> None:
    rooms = np.ones((3, 1, 1), dtype=np.int64)
    rooms[2, 0, 0] = 2
    world = World(rooms, [1], start=(1, 1, 1), places={"wall": {"rooms": [2]}}, name="two")
    r = apmdp.plan(world, "F wall & G !wall", optimum=True)
    assert not r.solved
    assert r.stats.optimum is not None and r.stats.optimum.status == "infeasible"
    assert r.stats.optimum.expected_steps is None and r.stats.optimum.gap is None


def test_the_safety_net_reports_the_optimum_it_planned() -> None:
    # One row between two pits: no policy is safe, so AP-MDP's safety net plans P-MDP (no
    # optimum asked for) and stats.optimum holds P-MDP's answer, timed inside the call.
    world = gauntlet_world()
    text = "F goal & G !pit"
    a = apmdp.plan(world, text, slip=SLIP)
    p = apmdp.plan(world, text, method="pmdp", slip=SLIP)
    opt = a.stats.optimum
    assert opt is not None and opt.seconds is None  # the call's own phases hold its time
    assert opt.success_probability == p.success_probability
    assert opt.expected_steps is None and opt.gap is None  # below 1: no expectation
    assert "safety" in a.stats.seconds


@pytest.mark.parametrize("bad", ["yes", 1, None, 0.0])
def test_optimum_must_be_a_bool(bad: object) -> None:
    with pytest.raises(InvalidArgumentError, match="optimum"):
        apmdp.plan(apmdp.worlds.get("e1"), "F red_room", optimum=bad)  # type: ignore[arg-type]


def test_cli_shows_the_optimum(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["plan", "--ltl", "F room_5 & F room_10", "--world", "e2", "--slip", "0.1"]
    assert main([*args, "--optimum"]) == 0
    text = capsys.readouterr().out
    line = next(ln for ln in text.splitlines() if ln.startswith("optimum"))
    assert "P-MDP: expected" in line and "success probability 1" in line and "gap" in line
    assert main([*args, "--optimum", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    opt = doc["stats"]["optimum"]
    assert opt["status"] == "solved" and opt["success_probability"] == 1.0
    gap = (doc["expected_steps"] - opt["expected_steps"]) / opt["expected_steps"]
    assert opt["gap"] == pytest.approx(gap, abs=1e-12)
    assert main([*args, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["stats"]["optimum"] is None


def test_cli_refuses_a_bad_slip(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "--ltl", "F red_room", "--slip", "0.9"]) == 2
    assert "slip is 0.9" in capsys.readouterr().err
    # not a number: one message for plan, fly and bench (argparse's usage status 2)
    for command in (["plan", "--ltl", "F red_room"], ["fly", "--ltl", "F red_room"], ["bench"]):
        with pytest.raises(SystemExit) as usage:
            main([*command, "--slip", "0.1x"])
        assert usage.value.code == 2
        err = capsys.readouterr().err
        assert "--slip: '0.1x' is not a number (a slip probability in [0, 2/3))" in err
