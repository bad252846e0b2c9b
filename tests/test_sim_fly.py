"""The drone simulation: slips, re-planning (``replan=True``), the paper's four commands,
animations, CLI. Following the slippery plan's policy (the default with slip):
tests/test_fly_policy.py."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

import apmdp
from apmdp.cli import main
from apmdp.errors import CellError, InvalidArgumentError, UnknownPropositionError
from apmdp.ltl import holds, parse
from apmdp.sim import SimulatedDrone, flight_frames, fly, save_flight_html, save_gif

DRONE = apmdp.worlds.get("drone")

#: The paper's four flown commands, their formulas, and the optimal plan lengths in the arena.
PAPER = [
    ("Navigate to the red room", "F red_room", 5),
    ("Avoid landmark two until you have been to the blue room", "!landmark_2 U blue_room", 5),
    ("Move to the orange room then the purple room", "F (orange_room & F purple_room)", 10),
    ("Go to landmark three then go to the yellow room", "F (landmark_3 & F yellow_room)", 13),
]


def trajectory_holds(formula: str, cells: list[tuple[int, int, int]]) -> bool:
    labels = [DRONE.label(c) for c in cells]
    return holds(parse(formula), labels, [labels[-1]])


@pytest.mark.parametrize(("command", "formula", "length"), PAPER)
def test_paper_commands_without_slip(command: str, formula: str, length: int) -> None:
    flight = fly(DRONE, formula)
    assert flight.outcome == "done" and flight.checked
    assert flight.plans == [length] and flight.slips == 0 and flight.replans == 0
    assert flight.mode == "plan" and flight.expected_steps == length
    assert flight.success_probability is None
    plan = apmdp.plan(DRONE, formula)
    assert flight.cells == plan.cells and flight.actions == plan.actions
    assert trajectory_holds(formula, flight.cells)


@pytest.mark.parametrize(("command", "formula", "length"), PAPER)
def test_paper_commands_with_slips_replan(command: str, formula: str, length: int) -> None:
    outcomes = []
    for seed in range(8):
        flight = fly(DRONE, formula, slip=0.3, seed=seed, replan=True)
        assert flight.mode == "replan" and flight.success_probability is None
        assert flight.expected_steps is None
        outcomes.append(flight.outcome)
        cells = flight.cells
        # the recorded moves are what happened: they replay in the world
        for step, (a, b) in zip(flight.steps, itertools.pairwise(cells), strict=True):
            assert DRONE.step(a, step.move.actual) == b == step.move.after
        for i, step in enumerate(flight.steps):
            last = i == len(flight.steps) - 1
            if step.move.slipped and step.move.after != step.move.before and not last:
                # off the plan: a new plan from where the drone is (unless blocked in place)
                assert step.replanned is not None
        if flight.outcome == "done":
            assert flight.checked and trajectory_holds(formula, cells)
            assert len(flight.plans) == 1 + sum(s.replanned is not None for s in flight.steps)
        else:
            assert flight.outcome == "violated"
            assert flight.steps[-1].move.slipped
            assert not trajectory_holds(formula, cells)
    assert "done" in outcomes
    assert any(fly(DRONE, formula, slip=0.3, seed=s, replan=True).replans > 0 for s in range(8))


def test_violation_by_a_slip_is_reported() -> None:
    # the only 4-move path to the blue room runs through landmark 2 (the slip-free plans
    # pass beside it; the slippery plan's policy keeps away from it)
    task = "F blue_room & G !landmark_2"
    results = [fly(DRONE, task, slip=0.5, seed=s, replan=True) for s in range(12)]
    violated = [f for f in results if f.outcome == "violated"]
    assert violated, [f.outcome for f in results]
    for f in violated:
        assert "landmark_2" in DRONE.label(f.cells[-1])
        assert "can no longer be satisfied" in f.reason


def test_seeds_reproduce_and_generators_are_accepted() -> None:
    a = fly(DRONE, "F (orange_room & F purple_room)", slip=0.4, seed=7)
    b = fly(DRONE, "F (orange_room & F purple_room)", slip=0.4, seed=7)
    c = fly(DRONE, "F (orange_room & F purple_room)", slip=0.4, seed=np.random.default_rng(7))
    assert a.to_dict() == b.to_dict() == c.to_dict()


def test_drone_slip_model() -> None:
    drone = SimulatedDrone(DRONE, slip=0.999, seed=1, start=(3, 3, 1))
    seen = {drone.move("north").actual for _ in range(60)}
    assert seen <= {"west", "east", "north"} and {"west", "east"} <= seen
    drone = SimulatedDrone(DRONE, slip=0.999, seed=1, start=(3, 3, 1))
    seen = {drone.move("up").actual for _ in range(80)}
    assert seen <= {"north", "south", "west", "east", "up"} and len(seen) >= 4
    still = SimulatedDrone(DRONE, seed=0, start=(1, 1, 1))
    assert still.move("west").after == (1, 1, 1)  # into the arena's wall: stays


def test_bad_input() -> None:
    with pytest.raises(InvalidArgumentError, match=r"1\.5"):
        fly(DRONE, "F red_room", slip=1.5)
    with pytest.raises(InvalidArgumentError, match="'x'"):
        fly(DRONE, "F red_room", seed="x")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="max_steps"):
        fly(DRONE, "F red_room", max_steps=0)
    with pytest.raises(UnknownPropositionError, match="pink_room"):
        fly(DRONE, "F pink_room")
    with pytest.raises(CellError):
        fly(DRONE, "F red_room", start=(0, 1, 1))


def test_step_budget() -> None:
    flight = fly(DRONE, "F (landmark_3 & F yellow_room)", max_steps=3)
    assert flight.outcome == "max_steps" and len(flight.steps) == 3


def test_animations(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from PIL import Image

    flight = fly(DRONE, "!landmark_2 U blue_room", slip=0.3, seed=1)
    gif = tmp_path / "flight.gif"
    save_gif(DRONE, flight, gif, dpi=40)
    with Image.open(gif) as im:
        assert im.n_frames == len(flight.cells)
    page = tmp_path / "flight.html"
    save_flight_html(DRONE, flight, page)
    text = page.read_text()
    frames = flight_frames(flight)
    assert len(frames) == len(flight.cells) and frames[0]["text"].startswith("start")
    head = '<script id="apmdp-data" type="application/json">'
    data = json.loads(text[text.index(head) + len(head) : text.index("</script>")])
    assert data["frames"] == frames and data["formula"] == flight.formula
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flight.gif", "flight.html"]


def test_cli_fly_json_and_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        ["fly", "--ltl", "!landmark_2 U blue_room", "--slip", "0.3", "--seed", "1", "--json"]
    )
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert code == 0 and err == ""
    assert doc["outcome"] == "done" and doc["checked"] and doc["world"] == "drone"
    assert doc["cells"][0] == [1, 1, 1] and len(doc["steps"]) == len(doc["cells"]) - 1
    argv = ["fly", "--ltl", "F blue_room & G !landmark_2", "--slip", "0.5", "--seed", "1"]
    code = main([*argv, "--replan"])
    out, err = capsys.readouterr()
    assert code == 1 and "SLIPPED" in out
    assert err.count("\n") == 1 and "violated" in err
    code = main(["fly", "--ltl", "F red_room", "--slip", "2"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1 and "2.0" in err


def test_cli_fly_paper_commands_in_english(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    for command, formula, length in PAPER:
        code = main(["fly", command])
        out, _ = capsys.readouterr()
        assert code == 0, out
        assert f"formula   {formula}\n" in out
        assert f"plan of {length} moves" in out and "trajectory checked" in out


def test_replans_start_from_the_cell_and_the_automaton_state(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import apmdp.sim.flight as flight_module

    formula = "F (orange_room & F purple_room)"
    calls: list[tuple[object, tuple[int, int, int], int | None]] = []
    real_plan = flight_module.plan

    def recording_plan(world, task, **kwargs):  # type: ignore[no-untyped-def]
        calls.append((task, kwargs["start"], kwargs["start_state"]))
        return real_plan(world, task, **kwargs)

    monkeypatch.setattr(flight_module, "plan", recording_plan)
    flights = [fly(DRONE, formula, slip=0.3, seed=s, replan=True) for s in range(8)]
    replanned = [f for f in flights if f.replans > 0 and f.outcome == "done"]
    assert replanned
    task = apmdp.task(DRONE, formula)
    n = 0
    for f in flights:
        first, rest = calls[n], calls[n + 1 : n + len(f.plans)]
        n += len(f.plans)
        assert first == (formula, f.start, None)  # the Task is built by the first plan
        tasks = {id(t) for t, _, _ in rest}
        assert len(tasks) <= 1 and all(isinstance(t, apmdp.Task) for t, _, _ in rest)
        # every re-plan starts where the drone was, in the state the flown cells lead to
        replan_steps = [k for k, s in enumerate(f.steps) if s.replanned is not None]
        for (_, cell, state), k in zip(rest, replan_steps, strict=True):
            flown = f.cells[: k + 2]
            assert cell == flown[-1]
            assert state == task.run([DRONE.index_of(c) for c in flown])
        if f.outcome == "done":
            assert f.automaton_state == task.accepting
            trajectory = apmdp.plan.check(DRONE, f, formula)
            assert trajectory.ok and f.checked
    assert n == len(calls)


def test_fly_takes_a_task_and_tracks_no_formula(monkeypatch: pytest.MonkeyPatch) -> None:
    import apmdp.ltl as ltl

    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("the drone tracks the automaton, not formula progression")

    monkeypatch.setattr(ltl, "progress", forbidden, raising=False)
    task = apmdp.task(DRONE, "!landmark_2 U blue_room")
    flight = fly(DRONE, task, slip=0.3, seed=1, replan=True)
    assert flight.outcome == "done" and flight.checked and flight.replans > 0
    assert flight.formula == "!landmark_2 U blue_room"
    assert flight.to_dict()["automaton_state"] == task.accepting
    with pytest.raises(InvalidArgumentError, match="built for the world 'drone'"):
        fly(apmdp.worlds.get("e1"), task)
