"""plan(): statuses, errors, results, the paper's worked examples, slip, path bound, check."""

from __future__ import annotations

import dataclasses
import json

import pytest

import apmdp
from apmdp import errors, worlds
from apmdp.plan import PlanStatus, check
from apmdp.plan.result import PathStatus


@pytest.fixture(scope="module")
def e1():
    return worlds.get("e1")


METHODS = ("pmdp", "apmdp", "apmdp-level0")


# ---------------------------------------------------------------- statuses


@pytest.mark.parametrize("method", METHODS)
def test_already_satisfied(e1, method: str) -> None:
    res = apmdp.plan(e1, "F floor_1", method=method)
    assert res.status is PlanStatus.SOLVED and res.status == "solved"
    assert res.length == 0 and res.actions == [] and res.cells == [(1, 1, 1)]
    assert res.stats.already_satisfied


@pytest.mark.parametrize("method", METHODS)
def test_infeasible_after_search(e1, method: str) -> None:
    # Floor 2 is only reachable through the shaft, room 6: "avoid room 6 until floor 2".
    res = apmdp.plan(e1, "!room_6 U floor_2", method=method)
    assert res.status == "infeasible" and res.length is None and res.actions == []
    assert "no plan" in res.stats.note
    if method != "pmdp":
        # Every path was tried, then the complete fallback confirmed it.
        assert res.stats.fallbacks and res.stats.paths


@pytest.mark.parametrize("method", METHODS)
def test_infeasible_at_start(e1, method: str) -> None:
    res = apmdp.plan(e1, "G !floor_1", method=method)
    assert res.status == "infeasible"
    assert "start cell" in res.stats.note


@pytest.mark.parametrize("method", METHODS)
def test_unsupported_recurrence(e1, method: str) -> None:
    res = apmdp.plan(e1, "G F room_1 & G F room_2", method=method)
    assert res.status == "unsupported"
    assert "recurrence" in res.stats.note
    assert res.length is None


@pytest.mark.parametrize("method", METHODS)
def test_paper_objective_never_ends_in_a_failure(e1, method: str) -> None:
    # From (1, 4, 1) (room 4) the next cell would have to be in room 11: impossible. With
    # the paper's rewards every move is equally bad and the greedy policy walks into a
    # failure state; that must read as "no plan", not as a plan.
    res = apmdp.plan(
        e1, "floor_2 U (room_4 & X room_11)", method=method, objective="paper", start=(1, 4, 1)
    )
    assert res.status == "infeasible"


def test_budget_status(e1) -> None:
    # A plan of 13 moves exists, but a step cap of 5 cannot hold it.
    res = apmdp.plan(e1, "F cell_1_4_3", method="pmdp", max_plan_steps=5)
    assert res.status == "budget"
    assert "budget" in res.stats.note


# ---------------------------------------------------------------- errors


def test_unknown_proposition(e1) -> None:
    with pytest.raises(errors.UnknownPropositionError, match="kitchen"):
        apmdp.plan(e1, "F kitchen")


def test_parse_error(e1) -> None:
    with pytest.raises(errors.ParseError):
        apmdp.plan(e1, "F (room_1 &")


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        ({"method": "astar"}, "astar"),
        ({"objective": "reward"}, "reward"),
        ({"level_rule": "magic"}, "magic"),
        ({"slip": 1.5}, "1.5"),
        ({"max_paths": 0}, "max_paths"),
        ({"max_plan_steps": -3}, "max_plan_steps"),
        ({"refine": "zigzag"}, "zigzag"),
        ({"slip": 0.7}, "likelier"),
    ],
)
def test_bad_options(e1, kw: dict[str, object], word: str) -> None:
    with pytest.raises(errors.InvalidArgumentError, match=word):
        apmdp.plan(e1, "F room_2", **kw)


def test_bad_start(e1) -> None:
    with pytest.raises(errors.WorldError):
        apmdp.plan(e1, "F room_2", start=(1, 1, 2))  # a wall in E1
    with pytest.raises(errors.WorldError, match="not a cell"):
        apmdp.plan(e1, "F room_2", start="here")


def test_bad_task_type(e1) -> None:
    with pytest.raises(errors.InvalidArgumentError, match="int"):
        apmdp.plan(e1, 42)


# ---------------------------------------------------------------- results


def test_result_shape_and_json(e1) -> None:
    res = apmdp.plan(e1, "F (room_5 & F room_9)")
    assert res.length == 9 == res.stats.length
    assert len(res.cells) == res.length + 1 == len(res.automaton_states)
    assert res.cells[0] == (1, 1, 1)
    assert all(a in {"north", "south", "west", "east", "up", "down"} for a in res.actions)
    assert res.automaton_states[-1] != res.automaton_states[0]
    for phase in ("automaton", "solve", "check", "total"):
        assert res.stats.seconds[phase] >= 0.0
    # ("build" is there only when something was built: a world planned on before keeps
    # its models in the planning context, whatever test ran first.)
    assert set(res.stats.seconds) <= {"automaton", "build", "solve", "extract", "check", "total"}
    assert res.stats.backups > 0 and res.stats.backups_paper >= res.stats.backups
    data = json.loads(res.to_json())
    assert data["status"] == "solved" and data["length"] == 9
    assert data["cells"][0] == [1, 1, 1]
    assert data["stats"]["paths"][0]["outcome"] == "solved"


def test_task_as_formula_and_automaton(e1) -> None:
    f = apmdp.ltl.parse("F (room_5 & F room_9)")
    letters, _ = e1.letters(sorted(f.propositions))
    aut = apmdp.ltl.to_automaton(f, letters)
    lengths = {apmdp.plan(e1, t, method=m).length for t in (f, aut) for m in METHODS}
    assert lengths == {9}


def test_start_option(e1) -> None:
    res = apmdp.plan(e1, "F room_1", start=(2, 4, 1))
    assert res.cells[0] == (2, 4, 1) and res.length == 2


def test_check_rejects_tampered_plans(e1) -> None:
    res = apmdp.plan(e1, "F (room_5 & F room_9)")
    assert check(e1, res, "F (room_5 & F room_9)")
    short = dataclasses.replace(res, cells=res.cells[:-1], actions=res.actions[:-1])
    rep = check(e1, short, "F (room_5 & F room_9)")
    assert not rep and rep.replay_ok and not rep.holds
    wrong = dataclasses.replace(res, actions=["up", *res.actions[1:]])
    rep = check(e1, wrong, "F (room_5 & F room_9)")
    assert not rep and not rep.replay_ok and "move 0" in rep.reason
    # The formula is evaluated on the stutter trace: G-tasks see the final cell forever.
    assert not check(e1, res, "F (room_5 & F room_9) & G !room_9")


@pytest.mark.parametrize("from_state", [False, True])
def test_check_ties_the_plan_to_the_requested_start(e1, monkeypatch, from_state: bool) -> None:
    """A valid plan from another cell than the requested start fails plan()'s check."""
    from apmdp.plan import api

    task = apmdp.task(e1, "F (room_5 & F room_9)")
    elsewhere = (2, 1, 1)
    q = task.q_after(e1.index_of(elsewhere)) if from_state else None
    real = api._plan

    def planned_elsewhere(world, data, start, start_cell, *rest):  # type: ignore[no-untyped-def]
        return real(world, data, world.index_of(elsewhere), elsewhere, *rest)

    monkeypatch.setattr(api, "_plan", planned_elsewhere)
    unchecked = apmdp.plan(e1, task, start=(1, 1, 1), start_state=q, check_plan=False)
    assert unchecked.solved and unchecked.cells[0] == elsewhere and unchecked.check is None
    match = r"starts at \(2, 1, 1\), not at the requested start \(1, 1, 1\)"
    with pytest.raises(errors.PlanCheckError, match=match):
        apmdp.plan(e1, task, start=(1, 1, 1), start_state=q)


# ---------------------------------------------------------------- the paper's examples


def test_example_phi1_two_abstract_actions(e1) -> None:
    """phi_1 = F floor_3: one level-2 sub-problem whose abstract plan is two actions.

    Grounding in E1: "go to the third floor" from
    (1, 1, 1) is solved on the floor graph as floor 1 -> floor 2 -> floor 3, each abstract
    action refined through the room graph (room 6 -> 12, room 12 -> 18) down to moves.
    """
    res = apmdp.plan(e1, "F floor_3", method="apmdp")
    assert res.length == 10 == apmdp.plan(e1, "F floor_3", method="pmdp").length
    assert res.stats.levels_used["2"] == 1
    top = [p for p in res.stats.abstract_plans if p["level"] == 2]
    assert len(top) == 1 and len(top[0]["blocks"]) - 1 == 2
    floors = [e1.floor_of(c) for c in res.cells]
    assert [f for i, f in enumerate(floors) if i == 0 or f != floors[i - 1]] == [1, 2, 3]


def test_example_phi2_direct_path_infeasible(e1) -> None:
    """phi_2 = F (a & F b): the direct path is infeasible, the two-step one succeeds.

    Grounding in E1, with a = room_3 | room_5 | room_6 (the rooms around the shaft) and
    b = room_6 | room_2: the automaton has a direct edge a & b (= room 6) whose stay guard
    is !a, but every way into room 6 passes room 3 or room 5 first (room 12 lies behind
    room 6), so that sub-problem has no plan; the path a & !b, then b, reaches room 5 in
    4 moves and room 2 in one more.
    """
    task = "F ((room_3 | room_5 | room_6) & F (room_6 | room_2))"
    res = apmdp.plan(e1, task, method="apmdp")
    outcomes = {len(p.states): (p.outcome, p.failed_edge) for p in res.stats.paths}
    assert outcomes == {2: (PathStatus.FAILED, 0), 3: (PathStatus.SOLVED, None)}
    assert [p.describe() for p in res.stats.paths] == ["failed at edge 0", "solved"]
    assert res.length == 5 == apmdp.plan(e1, task, method="pmdp").length
    assert not res.stats.fallbacks


# ---------------------------------------------------------------- beyond the paper


def test_greedy_failure_repaired(e1) -> None:
    """The paper's greedy concatenation fails here; AP-MDP repairs the hand-off cell.

    "Be in room 4 or 6, then reach room 3 avoiding rooms 2 and 5": the nearest a-room is
    room 4, from which room 3 cannot be reached without rooms 2 or 5 (floor 1's middle
    column). The path fails at its second edge; re-solving the first edge towards the cells
    from which the rest can be completed finds room 6, then room 3: 7 moves, the optimum.
    """
    task = "F ((room_4 | room_6) & (!(room_2 | room_5) U room_3))"
    res = apmdp.plan(e1, task)
    assert res.status == "solved" and res.length == 7
    assert res.length == apmdp.plan(e1, task, method="pmdp").length
    assert [p.outcome for p in res.stats.paths] == ["solved after hand-off repair"]
    assert res.stats.fallbacks == ["hand-off repair on path [0, 1, 2] (failed at edge 1)"]


def test_product_fallback_when_paths_fail(e1) -> None:
    """A plan whose automaton run revisits a state lies on no simple path: P-MDP fallback.

    "Reach room 3, never room 4, and after room 2 always room 5 next": from room 1 the
    only way on is room 2 (the automaton leaves its initial state), then room 5 (back to
    it), then rooms 6 and 3. No simple path of the automaton has a plan; the complete
    fallback finds the optimum and records it.
    """
    task = "F room_3 & G (room_2 -> X room_5) & G !room_4"
    res = apmdp.plan(e1, task)
    assert res.status == "solved" and res.length == 7
    assert res.length == apmdp.plan(e1, task, method="pmdp").length
    assert all(p.outcome.startswith("failed") for p in res.stats.paths)
    assert res.stats.fallbacks == ["no automaton path succeeded: P-MDP on the whole task"]
    q = res.automaton_states
    left = next(i for i, x in enumerate(q) if x != q[0])
    assert q[0] in q[left:]  # the run returns to its initial state: a cycle


def test_landmark_abstraction_saves_backups(e1) -> None:
    task = "F cell_5_1_5"
    with_lm = apmdp.plan(e1, task, objective="paper")
    without = apmdp.plan(e1, task, objective="paper", landmarks=False)
    assert with_lm.length == without.length == 12
    assert with_lm.stats.levels_used.get("landmark") == 1
    assert with_lm.stats.backups_paper < without.stats.backups_paper


def test_semantic_level_can_exceed_syntactic(e1) -> None:
    # "Any room of floor 3" mentions only rooms (syntactic level 1), but over E1's letters
    # its cells are exactly floor 3: the semantic rule solves it on the floor graph.
    task = " | ".join(f"room_{r}" for r in range(13, 19))
    task = f"F ({task})"
    sem = apmdp.plan(e1, task, level_rule="semantic", objective="paper", refine="hop")
    syn = apmdp.plan(e1, task, level_rule="syntactic", objective="paper", refine="hop")
    assert sem.length == syn.length == 10
    assert sem.stats.paths[0].levels == [2] and syn.stats.paths[0].levels == [1]
    assert sem.stats.backups_paper < syn.stats.backups_paper


def test_path_bound_reported(e1) -> None:
    task = "F room_2 & F room_9 & F room_14 & F room_17"
    full = apmdp.plan(e1, task)
    bounded = apmdp.plan(e1, task, max_paths=5)
    assert full.stats.paths_total == 24 and not full.stats.paths_truncated
    assert bounded.stats.paths_truncated and bounded.stats.paths_total == 5
    assert bounded.status == "solved" and bounded.length >= full.length


@pytest.mark.parametrize("method", METHODS)
def test_slippery_world_policy(e1, method: str) -> None:
    res = apmdp.plan(e1, "F (room_5 & F room_9)", method=method, slip=0.2)
    assert res.status == "solved" and res.length == 9
    assert res.policy is not None and res.policy
    assert all(len(row) == e1.n_cells for row in res.policy.values())
    if method == "pmdp":
        assert res.expected_steps is not None and res.expected_steps > res.length
    det = apmdp.plan(e1, "F (room_5 & F room_9)", method=method)
    assert det.policy is None and det.expected_steps == det.length


# ---------------------------------------------------------------- the Task


@pytest.mark.parametrize("method", METHODS)
def test_a_task_is_built_once_and_reused(e1, method: str) -> None:
    text = "F (room_5 & F room_9)"
    task = apmdp.task(e1, text)
    assert isinstance(task, apmdp.Task) and task.world is e1 and str(task) == text
    assert task.delta.shape == (task.n_states, len(task.letters))
    assert not task.delta.flags.writeable
    runs = [apmdp.plan(e1, task, method=method) for _ in range(2)]
    runs.append(apmdp.plan(e1, text, method=method))
    for res in runs:
        assert (res.cells, res.actions, res.automaton_states) == (
            runs[0].cells,
            runs[0].actions,
            runs[0].automaton_states,
        )
        assert res.stats.backups == runs[0].stats.backups and res.length == 9
        assert res.check is not None and res.check.ok
        assert res.to_dict()["task"] == text
    assert runs[0].task is task and runs[1].task is task
    assert isinstance(runs[2].task, apmdp.Task) and runs[2].task is not task
    assert apmdp.task(e1, task) is task


def test_task_is_refused_by_another_world(e1, tmp_path) -> None:
    e2 = worlds.get("e2")
    task = apmdp.task(e1, "F room_5")
    with pytest.raises(errors.InvalidArgumentError, match=r"built for the world 'e1'.*'e2'"):
        apmdp.plan(e2, task)
    with pytest.raises(errors.InvalidArgumentError, match="built for the world 'e1'"):
        apmdp.task(e2, task)
    # the same world loaded again has the same letters: the Task fits it
    e1.save(tmp_path / "e1.json")
    again = apmdp.World.load(tmp_path / "e1.json")
    assert again is not e1
    assert apmdp.plan(again, task).cells == apmdp.plan(e1, task).cells


@pytest.mark.parametrize("method", METHODS)
def test_plan_from_start_state_is_a_plan_for_the_residual(e1, method: str) -> None:
    task = apmdp.task(e1, "F (room_5 & F room_9)")
    full = apmdp.plan(e1, task, method=method)
    # the first cell of room 5 on the plan: from there only "F room_9" is left
    i = next(k for k, c in enumerate(full.cells) if "room_5" in e1.label(c))
    q = full.automaton_states[i]
    assert q not in (task.q0, task.accepting)
    rest = apmdp.plan(e1, task, start=full.cells[i], start_state=q, method=method)
    residual = apmdp.plan(e1, "F room_9", start=full.cells[i], method=method)
    assert rest.solved and rest.length == residual.length
    assert rest.cells == residual.cells and rest.actions == residual.actions
    assert rest.automaton_states[0] == q and rest.automaton_states[-1] == task.accepting
    assert rest.task is task and rest.check is not None and rest.check.ok
    assert rest.stats.sizes["automaton_states"] == task.n_states
    # the default start state is the initial state after reading the start cell
    start = e1.index_of(full.cells[0])
    same = apmdp.plan(e1, task, start_state=task.q_after(start), method=method)
    assert same.cells == full.cells and same.stats.backups == full.stats.backups
    # already accepting there
    done = apmdp.plan(e1, task, start_state=task.accepting, method=method)
    assert done.solved and done.length == 0
    # on a slippery world too (a policy over the automaton states from q on)
    slippery = apmdp.plan(e1, task, start=full.cells[i], start_state=q, method=method, slip=0.1)
    residual = apmdp.plan(e1, "F room_9", start=full.cells[i], method=method, slip=0.1)
    assert slippery.solved and slippery.cells == residual.cells
    assert slippery.policy is not None and q in slippery.policy


def test_start_state_is_validated(e1) -> None:
    task = apmdp.task(e1, "F (room_5 & F room_9)")
    for bad in (-1, task.n_states, True, "0", 1.0, [0]):
        with pytest.raises(errors.InvalidArgumentError, match=r"start_state is .*automaton state"):
            apmdp.plan(e1, task, start_state=bad)


def test_check_plan_false_leaves_no_report(e1) -> None:
    res = apmdp.plan(e1, "F room_5", check_plan=False)
    assert res.solved and res.check is None and "check" not in res.stats.seconds


def test_json_path_outcomes_are_words(e1) -> None:
    # the JSON form keeps the outcome in words ("failed at edge i"), the enum beside it
    res = apmdp.plan(e1, "!room_6 U floor_2", method="apmdp")
    path = res.stats.paths[0]
    assert path.outcome == "failed" and path.failed_edge == 0
    row = json.loads(res.to_json())["stats"]["paths"][0]
    assert row["outcome"] == "failed at edge 0" and row["failed_edge"] == 0


def test_option_enums_match_the_planners_vocabularies() -> None:
    from apmdp.plan import METHODS, LevelRule, Method, Objective, PlanOptions, Refine
    from apmdp.plan.solver import OBJECTIVES

    assert tuple(o.value for o in Objective) == tuple(OBJECTIVES)  # the core's planner names
    assert tuple(m.value for m in Method) == METHODS
    assert str(Method.APMDP_LEVEL0) == "apmdp-level0" and Refine("corridor") is Refine.CORRIDOR
    options = PlanOptions.of(objective="paper", slip=0.1)
    assert options.max_plan_steps == 100 and options.effective_level_rule is LevelRule.LEVEL0
    assert PlanOptions.of(method="apmdp-level0").effective_level_rule is LevelRule.LEVEL0
    with pytest.raises(errors.InvalidArgumentError, match="level_rule is 'level0'"):
        PlanOptions.of(level_rule="level0")  # internal: follows from the method and the slip


@pytest.mark.parametrize(
    "task",
    [
        "F (room_4 & (!(room_2 | room_5) U room_3))",
        "F ((room_4 | room_6) & (!(room_2 | room_5) U room_3))",
        "F (room_4 & F (room_6 & (!(room_2 | room_5) U room_3)))",
        "F (floor_1 & (!(room_2 | room_5) U room_3))",
    ],
)
def test_rooms_rule_futile_repairs_out_alike(e1, monkeypatch, task: str) -> None:
    """The room-level pre-check of a hand-off repair changes no plan and no count.

    It skips the cells' reachability (a world-sized MDP and masks) only where that would
    find the path incompletable from the start: "room 4, then room 3 avoiding rooms 2 and
    5" is infeasible (room 4 reaches room 3 only through them), and is decided so with no
    call to the cells' reachability.
    """
    from apmdp.plan import apmdp as module

    calls: list[int] = []
    exact = module._completable

    def counted(ctx, edges):  # type: ignore[no-untyped-def]
        calls.append(len(edges))
        return exact(ctx, edges)

    monkeypatch.setattr(module, "_completable", counted)
    got = apmdp.plan(e1, task)
    skipped = not calls
    monkeypatch.setattr(module, "_rooms_may_complete", lambda *_: True)
    ref = apmdp.plan(e1, task)
    assert (got.status, got.cells, got.actions) == (ref.status, ref.cells, ref.actions)
    assert (got.stats.backups, got.stats.solves, got.stats.fallbacks) == (
        ref.stats.backups,
        ref.stats.solves,
        ref.stats.fallbacks,
    )
    if task.startswith("F (room_4 & (!"):
        assert got.status == "infeasible" and skipped and calls
