"""Flying the slippery plan's policy (``apmdp.sim.fly`` with slip, ``fly_policy``): every
action is the policy's at the (cell, automaton state) reached, nothing is re-planned, the
flight reports the plan's exact values, and many flights complete the task as often as
the plan's ``success_probability`` says."""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import apmdp
from apmdp.cli import main
from apmdp.env.actions import action_id
from apmdp.env.world import World
from apmdp.errors import InvalidArgumentError
from apmdp.plan.evaluate import evaluate_policy, format_probability
from apmdp.plan.result import PlanResult, PlanStats, PlanStatus
from apmdp.sim import Flight, fly, fly_policy

DRONE = apmdp.worlds.get("drone")
SLIP = 0.3
Z = 3.29  # two-sided 99.9 %
TASKS = (
    "F red_room",
    "!landmark_2 U blue_room",
    "F (orange_room & F purple_room)",
    "F (landmark_3 & F yellow_room)",
    "F blue_room & G !landmark_2",
)


def corridor() -> World:
    """A corridor (y = 2) between two forbidden rooms (y = 1 and 3), the goal at its end.

    Every move along the corridor slips into a forbidden room with probability ``slip``
    (north and south are both forbidden; pressing against a wall is no way round, as in a
    corridor beside one room only), and there is no other way: the best policy completes
    ``F goal & G !pit`` with probability (1 - slip)^5, strictly between 0 and 1.
    """
    rooms = np.zeros((6, 3, 1), dtype=np.int64)
    rooms[:, 0, 0] = 2
    rooms[:, 1, 0] = 1
    rooms[:, 2, 0] = 3
    places = {"goal": {"cells": [(6, 2, 1)]}, "pit": {"rooms": [2, 3]}}
    return World(rooms, [1], start=(1, 2, 1), places=places, name="corridor")


def assert_follows(world: World, result: PlanResult, flight: Flight) -> None:
    """Every action the drone was told is ``policy[q][c]`` at the (cell, state) it was in."""
    assert result.task is not None and result.policy is not None
    task = result.task
    assert flight.mode == "policy" and flight.replans == 0 and len(flight.plans) == 1
    q = task.q_after(world.index_of(flight.start))
    assert q == result.automaton_states[0]
    for step in flight.steps:
        cell = world.index_of(step.move.before)
        assert action_id(step.move.intended) == int(result.policy[q][cell])
        assert step.replanned is None
        q = task.q_after(world.index_of(step.move.after), q)
        assert step.state == q
    assert flight.automaton_state == q
    assert flight.success_probability == result.success_probability
    assert flight.expected_steps == result.expected_steps


@pytest.mark.parametrize("text", TASKS)
def test_seeded_flights_follow_the_policy_and_never_replan(
    text: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import apmdp.sim.flight as flight_module

    result = apmdp.plan(DRONE, text, slip=SLIP)
    assert result.solved and result.policy is not None
    calls: list[dict[str, object]] = []
    real_plan = flight_module.plan

    def recording_plan(world, task, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(kwargs)
        return real_plan(world, task, **kwargs)

    monkeypatch.setattr(flight_module, "plan", recording_plan)
    slipped = 0
    for seed in range(10):
        flight = fly(DRONE, text, slip=SLIP, seed=seed)
        assert_follows(DRONE, result, flight)
        assert len(calls) == seed + 1 and calls[-1]["slip"] == SLIP  # one plan, with slip
        slipped += flight.slips
        if flight.outcome == "done":
            assert flight.checked and flight.automaton_state == result.task.accepting
        else:  # the planner returned a risky policy: a slip lost the task
            assert flight.outcome == "violated" and result.success_probability < 1
        # the same flight from the plan already made
        again = fly_policy(DRONE, result, slip=SLIP, seed=seed)
        assert again.to_dict() == flight.to_dict()
    assert slipped > 0  # the policy was followed off its most likely execution too


def test_policy_rows_may_be_numpy_arrays() -> None:
    result = apmdp.plan(DRONE, "F (orange_room & F purple_room)", slip=SLIP)
    assert result.policy is not None
    as_lists = {q: [int(a) for a in row] for q, row in result.policy.items()}
    as_arrays = {q: np.asarray(row, dtype=np.int32) for q, row in as_lists.items()}
    for policy in (as_lists, as_arrays):
        result.policy = policy  # type: ignore[assignment]
        flight = fly_policy(DRONE, result, slip=SLIP, seed=4)
        assert_follows(DRONE, result, flight)
        assert flight.outcome == "done" and flight.checked


def test_monte_carlo_success_rate_matches_the_success_probability() -> None:
    world = corridor()
    result = apmdp.plan(world, "F goal & G !pit", slip=0.2)
    assert result.solved and result.success_probability is not None
    p = result.success_probability
    assert 0.0 < p < 1.0 and result.expected_steps is None
    n = 3000
    rng = np.random.default_rng(2024)
    flights = [fly_policy(world, result, slip=0.2, seed=rng) for _ in range(n)]
    outcomes = Counter(f.outcome for f in flights)
    assert set(outcomes) <= {"done", "violated"}, outcomes
    for f in flights[:50]:
        assert_follows(world, result, f)
    for f in flights:
        if f.outcome == "violated":
            assert "pit" in world.label(f.cells[-1]) and f.steps[-1].move.slipped
    freq = outcomes["done"] / n
    assert abs(freq - p) <= Z * math.sqrt(p * (1 - p) / n), (freq, p)


def naive_result(world: World, text: str, slip: float) -> PlanResult:
    """The slip-free plan as a policy (its action at each of its cells, none elsewhere),
    with the exact success probability of that policy under ``slip``."""
    det = apmdp.plan(world, text)
    assert det.solved and det.task is not None
    policy: dict[int, list[int]] = {}
    for cell, q, action in zip(det.cells, det.automaton_states, det.actions, strict=False):
        policy.setdefault(q, [-1] * world.n_cells)[world.index_of(cell)] = action_id(action)
    value = evaluate_policy(world, det.task, policy, det.cells[0], slip=slip)
    stats = PlanStats(method="apmdp", objective="steps")
    return PlanResult(
        PlanStatus.SOLVED,
        det.cells,
        det.actions,
        det.automaton_states,
        det.task,
        stats,
        policy=policy,
        expected_steps=value.expected_steps,
        success_probability=value.success_probability,
    )


def test_a_policy_without_an_action_ends_the_flight_as_no_action() -> None:
    # Off the slip-free plan the policy has nothing to do: the flight says where, and the
    # share of flights that complete the task is the policy's exact probability.
    result = naive_result(DRONE, "F (landmark_3 & F yellow_room)", SLIP)
    p = result.success_probability
    assert p is not None and 0.0 < p < 1.0
    n = 2000
    rng = np.random.default_rng(7)
    flights = [fly_policy(DRONE, result, slip=SLIP, seed=rng) for _ in range(n)]
    outcomes = Counter(f.outcome for f in flights)
    assert set(outcomes) == {"done", "no_action"}, outcomes
    for f in flights[:100]:
        assert_follows(DRONE, result, f)
        if f.outcome == "no_action":
            state = f.automaton_state
            assert f.reason == (
                f"the policy has no action at cell {f.cells[-1]} in automaton state {state}"
            )
            assert result.policy is not None
            row = result.policy.get(state)  # type: ignore[arg-type]
            assert row is None or row[DRONE.index_of(f.cells[-1])] == -1
            assert not f.checked
    freq = outcomes["done"] / n
    assert abs(freq - p) <= Z * math.sqrt(p * (1 - p) / n), (freq, p)


def test_a_looping_policy_is_stopped_by_the_step_budget() -> None:
    # "west" everywhere: from the start, against the arena's wall, the drone never moves
    det = apmdp.plan(DRONE, "F red_room")
    assert det.task is not None
    west = {q: [action_id("west")] * DRONE.n_cells for q in range(det.task.n_states)}
    stats = PlanStats(method="apmdp", objective="steps")
    result = PlanResult(
        PlanStatus.SOLVED, det.cells, det.actions, det.automaton_states, det.task, stats, west
    )
    flight = fly_policy(DRONE, result, slip=0.0, max_steps=25)
    assert flight.outcome == "max_steps" and len(flight.steps) == 25
    assert set(flight.cells) == {DRONE.start} and "(25)" in flight.reason
    assert not flight.checked


def test_already_satisfied_and_unsolved_plans() -> None:
    flight = fly(DRONE, "F first_floor", slip=SLIP, seed=0)
    assert flight.outcome == "done" and flight.steps == [] and flight.checked
    assert flight.success_probability == 1.0 and flight.expected_steps == 0.0
    assert flight.reason == "the task is satisfied where the drone is"
    none = fly(DRONE, "F red_room & G !red_room", slip=SLIP, seed=0)
    assert none.outcome == "no_plan" and none.mode == "policy" and none.steps == []
    assert none.success_probability is None and none.reason.startswith("infeasible")


def test_bad_policies_and_results_are_refused() -> None:
    result = apmdp.plan(DRONE, "F red_room", slip=SLIP)
    assert result.task is not None and result.policy is not None
    q = result.automaton_states[0]
    start = DRONE.start_index
    bad = dict(result.policy)
    for value, shown in ((7, "7"), (-2, "-2"), (1.0, "1.0"), (True, "True")):
        row = list(bad[q])
        row[start] = value  # type: ignore[call-overload]
        bad[q] = row
        result.policy = bad
        with pytest.raises(InvalidArgumentError, match=rf"policy\[{q}\]\[{start}\] is {shown}"):
            fly_policy(DRONE, result, slip=SLIP, seed=0)
    deterministic = apmdp.plan(DRONE, "F red_room")
    with pytest.raises(InvalidArgumentError, match="no policy"):
        fly_policy(DRONE, deterministic, slip=SLIP)
    with pytest.raises(InvalidArgumentError, match="expected a PlanResult"):
        fly_policy(DRONE, "F red_room", slip=SLIP)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="replan"):
        fly(DRONE, "F red_room", slip=SLIP, replan=1)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="max_steps"):
        fly_policy(DRONE, result, max_steps=0)


def test_a_result_planned_for_another_world_is_refused() -> None:
    # its cell indices are another world's: flying them here would be silently wrong
    e2 = apmdp.worlds.get("e2")
    other = apmdp.plan(e2, "F room_2", slip=SLIP)
    assert other.solved and other.policy is not None
    with pytest.raises(InvalidArgumentError, match="built for the world 'e2'"):
        fly_policy(apmdp.worlds.get("e1"), other, slip=SLIP, seed=0)
    # the same letters (a copy of the world) but policy rows of another length
    result = apmdp.plan(DRONE, "F red_room", slip=SLIP)
    assert result.policy is not None
    q = result.automaton_states[0]
    result.policy = {**result.policy, q: result.policy[q][:-1]}
    with pytest.raises(
        InvalidArgumentError, match=rf"policy\[{q}\] has {DRONE.n_cells - 1} entries"
    ):
        fly_policy(DRONE, result, slip=SLIP, seed=0)


def test_start_state_plans_are_checked_on_the_automaton() -> None:
    # A plan for what is left after the orange room: the flown trace alone does not
    # satisfy the formula, so the check runs the automaton from the plan's start state.
    task = apmdp.task(DRONE, "F (orange_room & F purple_room)")
    orange = DRONE.cell_at(int(np.flatnonzero(DRONE.mask("orange_room"))[0]))
    state = task.q_after(DRONE.index_of(orange))
    assert state not in (task.q_after(DRONE.start_index), task.accepting)
    result = apmdp.plan(DRONE, task, start=orange, start_state=state, slip=SLIP)
    flight = fly_policy(DRONE, result, slip=SLIP, seed=3)
    assert flight.start == orange and flight.outcome == "done" and flight.checked
    assert task.run([DRONE.index_of(c) for c in flight.cells[1:]], state) == task.accepting
    assert_follows(DRONE, result, flight)


def test_cli_fly_follows_the_policy(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["fly", "--ltl", "F (landmark_3 & F yellow_room)", "--slip", "0.3", "--seed", "2"]
    result = apmdp.plan(DRONE, "F (landmark_3 & F yellow_room)", slip=0.3)
    assert result.expected_steps is not None
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert err == ""
    expected = f"{result.expected_steps:.4f}"
    assert (
        f"policy    completes the task with probability 1 (exact), expected {expected} moves; "
        "followed without re-planning\n"
    ) in out
    assert "following the slippery plan's policy (no re-plan)" in out
    assert "re-planned" not in out and " 0 re-plans)" in out and "SLIPPED" in out
    assert main([*argv, "--json"]) == 0
    doc = json.loads(capsys.readouterr()[0])
    assert doc["mode"] == "policy" and doc["replans"] == 0 and doc["plans"] == [len(result.actions)]
    assert doc["success_probability"] == 1.0 and doc["expected_steps"] == result.expected_steps
    assert doc["max_steps"] == 1000 and doc["outcome"] == "done" and doc["checked"]
    assert result.task is not None and result.policy is not None
    q = result.automaton_states[0]
    for step in doc["steps"]:
        assert action_id(step["intended"]) == result.policy[q][DRONE.index_of(step["from"])]
        q = result.task.q_after(DRONE.index_of(step["to"]), q)
        assert step["state"] == q
    # --replan: the slip-free plans, re-planned after slips
    assert main([*argv, "--json", "--replan"]) == 0
    doc = json.loads(capsys.readouterr()[0])
    assert doc["mode"] == "replan" and doc["replans"] > 0 and doc["success_probability"] is None
    assert all("state" in s for s in doc["steps"])
    # no slip: the plan as planned
    assert main(["fly", "--ltl", "F red_room", "--json"]) == 0
    doc = json.loads(capsys.readouterr()[0])
    assert doc["mode"] == "plan" and doc["expected_steps"] == len(doc["steps"]) == 5
    assert doc["success_probability"] is None


def test_cli_fly_reports_a_risky_policy_and_its_violation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the corridor's best policy is risky: the CLI says so, and a seed that loses the
    # drone in the pit ends as violated with exit status 1
    world = corridor()
    path = tmp_path / "corridor.toml"
    world.save(path)
    result = apmdp.plan(world, "F goal & G !pit", slip=0.2)
    p = result.success_probability
    assert p is not None and 0 < p < 1
    lost = next(
        s for s in range(50) if fly(world, "F goal & G !pit", slip=0.2, seed=s).outcome != "done"
    )
    argv = ["fly", "--world", str(path), "--ltl", "F goal & G !pit", "--slip", "0.2"]
    assert main([*argv, "--seed", str(lost)]) == 1
    out, err = capsys.readouterr()
    line = f"policy    RISKY: completes the task with probability {format_probability(p)} < 1"
    assert f"{line} (exact); followed without re-planning\n" in out and "SLIPPED" in out
    assert err.count("\n") == 1 and "flight violated" in err
    assert main([*argv, "--seed", str(lost), "--json"]) == 1
    doc = json.loads(capsys.readouterr()[0])
    assert doc["outcome"] == "violated" and doc["success_probability"] == p
    assert doc["expected_steps"] is None and doc["replans"] == 0
