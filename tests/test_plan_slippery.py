"""AP-MDP on slippery worlds (apmdp.plan.slippery): room options, the edges' semi-MDPs and the
hierarchical policy they compose, against P-MDP's optimum and the exact evaluation."""

from __future__ import annotations

from typing import cast

import numpy as np
import pytest
from numpy.typing import NDArray

import apmdp
from apmdp import _core, worlds
from apmdp.bench.tasks import generate_tasks
from apmdp.env.actions import ACTIONS
from apmdp.env.world import World
from apmdp.mdp import MDP
from apmdp.plan.api import EXACT_EDGES_NOTE, FLOOR_OPTIONS_NOTE, SEMI_MDP_NOTE
from apmdp.plan.apmdp import edge_guards_of
from apmdp.plan.context import context_of
from apmdp.plan.evaluate import evaluate_from_index
from apmdp.plan.guards import Guard
from apmdp.plan.result import PathStatus, PlanResult, PlanStats
from apmdp.plan.slippery import EdgeSolution, build_world_options, plan_slippery, solve_edge
from apmdp.plan.task import Task
from plan_tasks import gauntlet_world

SLIP = 0.1
SEMI_MDP = "semi-MDPs over room options"


def on_semi_mdp_route(res: PlanResult) -> bool:
    """The plan came from the edges' semi-MDPs, and its note and levels agree on whether
    some floor stayed abstract (level 2), some room (level 1) or every room was expanded
    (level 0)."""
    if res.stats.levels_used.get("2", 0) >= 1:
        return res.stats.note.startswith(FLOOR_OPTIONS_NOTE)
    if res.stats.levels_used.get("1", 0) >= 1:
        return res.stats.note.startswith(SEMI_MDP_NOTE)
    return res.stats.note.startswith(EXACT_EDGES_NOTE) and res.stats.levels_used.get("0", 0) >= 1


@pytest.fixture(scope="module")
def e1() -> World:
    return worlds.get("e1")


@pytest.fixture(scope="module")
def e2() -> World:
    return worlds.get("e2")


@pytest.fixture(scope="module")
def tower() -> World:
    """Six floors of 8 x 8 rooms of 3 x 3 cells (3,510 cells): floors that pay to keep abstract."""
    return worlds.grid(8, 8, 6, 3)


@pytest.fixture(scope="module")
def drone() -> World:
    return worlds.get("drone")


def missing_actions(world: World, res: PlanResult, slip: float) -> list[tuple[int, int]]:
    """The non-terminal product states (cell, automaton state) that the policy's chain reaches
    from the start and where the policy has no action (a breadth-first search of its own)."""
    task = res.task
    assert task is not None and res.policy is not None
    indptr, indices, _ = world.transition_csr(slip)
    start = world.index_of(res.cells[0])
    todo = [(start, task.q_after(start))]
    seen = set(todo)
    missing = []
    while todo:
        c, q = todo.pop()
        row = res.policy.get(q)
        a = -1 if row is None else int(row[c])
        if a < 0:
            missing.append((c, q))
            continue
        r = c * 6 + a
        for c2 in indices[indptr[r] : indptr[r + 1]].tolist():
            q2 = task.q_after(c2, q)
            if q2 in (task.accepting, task.rejecting) or (c2, q2) in seen:
                continue
            seen.add((c2, q2))
            todo.append((c2, q2))
    return missing


CASES = [
    ("e1", "F (room_5 & F room_9)"),
    ("e1", "!green_room U blue_room"),
    ("e1", "F landmark_3 & G !room_9"),
    ("e2", "F (cell_25_10_3 & F cell_26_19_9)"),
    ("e2", "F cell_1_18_2 & F room_18"),
    ("e2", "!floor_5 U cell_28_16_1"),
    ("e2", "F room_15 & G !floor_4"),
    ("drone", "F (red_room & F blue_room)"),
    ("drone", "F landmark_1 & F landmark_2"),
]


@pytest.mark.parametrize(("name", "text"), CASES)
def test_the_policy_acts_wherever_its_chain_goes(name: str, text: str) -> None:
    world = worlds.get(name)
    res = apmdp.plan(world, text, slip=SLIP)
    assert res.solved and on_semi_mdp_route(res) and not res.stats.fallbacks
    assert res.check is not None and res.check.ok and res.check.holds
    assert missing_actions(world, res, SLIP) == []
    assert res.success_probability == 1.0 and res.expected_steps is not None
    for row in (res.policy or {}).values():
        assert isinstance(row, np.ndarray) and row.dtype == np.int8
        assert row.shape == (world.n_cells,) and not row.flags.writeable


def test_never_less_safe_and_close_to_the_optimum_on_e2(e2: World) -> None:
    tasks = generate_tasks(e2, 16, seed=7).tasks
    gaps = []
    for t in tasks:
        p = apmdp.plan(e2, t.formula, method="pmdp", slip=SLIP)
        a = apmdp.plan(e2, t.formula, method="apmdp", slip=SLIP)
        assert a.solved and a.check is not None and a.check.ok
        if p.success_probability == 1.0:
            assert a.success_probability is not None
            assert a.success_probability >= 1.0 - 1e-9
            assert p.expected_steps is not None and a.expected_steps is not None
            # never better than the optimum (up to the solves' tolerance)
            assert a.expected_steps >= p.expected_steps * (1 - 1e-6)
            gaps.append(a.expected_steps / p.expected_steps - 1)
    assert len(gaps) == len(tasks)
    assert float(np.median(gaps)) <= 0.05 and max(gaps) <= 0.15


def test_never_less_safe_and_close_to_the_optimum_with_floors(tower: World) -> None:
    tasks = generate_tasks(tower, 16, seed=7).tasks
    gaps, floors = [], 0
    for t in tasks:
        p = apmdp.plan(tower, t.formula, method="pmdp", slip=SLIP)
        a = apmdp.plan(tower, t.formula, slip=SLIP)
        assert a.solved and a.check is not None and a.check.ok and not a.stats.fallbacks
        assert p.success_probability == a.success_probability == 1.0
        assert p.expected_steps is not None and a.expected_steps is not None
        assert a.expected_steps >= p.expected_steps * (1 - 1e-6)
        gaps.append(a.expected_steps / p.expected_steps - 1)
        floors += a.stats.levels_used.get("2", 0) >= 1
    assert float(np.median(gaps)) <= 0.05 and max(gaps) <= 0.15
    assert floors >= 8  # most of these plans kept some floor abstract in some edge


def test_the_path_is_chosen_on_refined_values(e2: World) -> None:
    # Unrefined, the rooms' averaged values rank path [0, 2, 4, 7] first (38.91 vs 40.52);
    # refined, [0, 1, 4, 7] is the shorter (before: 37.87 vs P-MDP's 32.62, a 16 % gap).
    text = "F room_5 & F room_10 & F room_20"
    p = apmdp.plan(e2, text, method="pmdp", slip=SLIP)
    a = apmdp.plan(e2, text, slip=SLIP)
    assert p.expected_steps is not None and a.expected_steps is not None
    assert on_semi_mdp_route(a) and a.success_probability == 1.0
    assert p.expected_steps * (1 - 1e-6) <= a.expected_steps <= p.expected_steps * 1.05


def test_levels_and_note_say_what_was_abstracted(e1: World, e2: World, tower: World) -> None:
    # e1's first edge reaches at most EXACT_CELLS cells: every room expanded, level 0 (the
    # note said "room options (level 1)" and levels_used {"1": 1} before)
    small = apmdp.plan(e1, "F room_9", slip=SLIP)
    assert small.stats.levels_used == {"0": 1}
    assert small.stats.note == EXACT_EDGES_NOTE
    big = apmdp.plan(e2, "F room_30", slip=SLIP)
    # E2's floor 2 would save 5 of its semi-MDP's states: below FLOOR_GAIN, rooms only
    assert big.stats.levels_used == {"1": 2} and big.stats.note == SEMI_MDP_NOTE
    best = apmdp.plan(e2, "F room_30", method="pmdp", slip=SLIP)
    assert big.expected_steps is not None and best.expected_steps is not None
    assert big.expected_steps <= best.expected_steps * 1.03  # 42.79 vs P-MDP's 42.02
    # the tower's route stays on floors 0 and 1: floors 3 to 5 abstract in both solves
    high = apmdp.plan(tower, "F room_70", slip=SLIP)
    assert high.stats.levels_used == {"2": 2} and high.stats.note == FLOOR_OPTIONS_NOTE
    assert [o.levels for o in high.stats.paths] == [[2]]
    # options_reused: none while this call builds the options; the used ones after
    built = big.stats.sizes.get("options_built", 0)
    assert built == 0 or big.stats.sizes["options_reused"] == 0
    again = apmdp.plan(e2, "F room_30", slip=SLIP)
    assert again.stats.sizes["options_built"] == 0 and again.stats.sizes["options_reused"] > 0


def test_every_edge_of_a_small_world_is_solved_exactly() -> None:
    # The drone arena (72 cells, rooms of 4): every edge's rooms with a stay cell hold at
    # most EXACT_CELLS cells, so every edge (not only the first) is solved on its cells.
    # Before, the later edges were semi-MDPs over the 4-cell rooms' averaged options: this
    # task's policy took 13.31 expected moves against P-MDP's 8.96 (a 48.6 % gap).
    drone = apmdp.worlds.get("drone")
    text = "F (room_11 & F (floor_1 & F room_8))"
    p = apmdp.plan(drone, text, method="pmdp", slip=SLIP)
    a = apmdp.plan(drone, text, slip=SLIP)
    assert p.expected_steps is not None and a.expected_steps is not None
    assert set(a.stats.levels_used) == {"0"} and a.stats.note == EXACT_EDGES_NOTE
    assert a.success_probability == 1.0
    assert p.expected_steps * (1 - 1e-6) <= a.expected_steps <= p.expected_steps * 1.02


def test_a_policy_that_waits_for_a_slip_keeps_its_semi_mdp() -> None:
    # REVIEW2 F1: six 5x5 rooms, seven single-cell pits, two walls. The edge's semi-MDP
    # completes the task with probability 1 (P-MDP's optimum) but its nominal walk cycles
    # beside a pit (a "wait for the slip" policy). Before, the path was given up for the
    # level-0 route; now the hand-off and the plan are the policy's shortest execution, a
    # slip step reported as the move that happened (as the core's plans).
    rooms = np.zeros((15, 10, 1), dtype=np.int64)
    for i in range(3):
        for j in range(2):
            rooms[i * 5 : (i + 1) * 5, j * 5 : (j + 1) * 5, 0] = 1 + i * 2 + j
    pits = [(7, 8), (2, 9), (6, 9), (0, 7), (7, 6), (8, 4), (4, 6)]
    for t, (x, y) in enumerate(pits):
        rooms[x, y, 0] = 7 + t
    rooms[9, 2, 0] = rooms[10, 5, 0] = 0
    places = {"goal": {"cells": [(4, 8, 1)]}, "pit": {"rooms": list(range(7, 14))}}
    world = World(rooms, [1], start=(1, 1, 1), places=places, name="cycling")
    res = apmdp.plan(world, "F goal & G !pit", slip=SLIP)
    p = apmdp.plan(world, "F goal & G !pit", method="pmdp", slip=SLIP)
    assert res.success_probability == p.success_probability == 1.0
    assert res.stats.fallbacks == []  # the abstraction's own policy, no level-0 route
    assert res.expected_steps is not None and p.expected_steps is not None
    assert res.expected_steps == pytest.approx(p.expected_steps, rel=1e-6)
    assert res.check is not None and res.check.ok  # the plan replays move by move
    assert res.policy is not None
    names = {name: i for i, name in enumerate(ACTIONS)}
    waits = [
        i
        for i, (cell, q, act) in enumerate(
            zip(res.cells, res.automaton_states, res.actions, strict=False)
        )
        if int(res.policy[q][world.index_of(cell)]) != names[act]
    ]
    assert waits  # somewhere the policy's action is not the move: it counts on a slip


def cell_rooms_world(width: int, height: int) -> World:
    """A flat world in which every cell is its own room (an option is then exact)."""
    rooms = np.arange(1, width * height + 1, dtype=np.int64).reshape(width, height, 1)
    return World(
        rooms,
        [1],
        places={"goal": {"cells": [(width, height, 1)]}, "mid": {"cells": [(width, 1, 1)]}},
        name="cells",
    )


def semi_mdp_plan(world: World, text: str) -> tuple[float, Task, dict[int, np.ndarray]]:
    """:func:`plan_slippery` directly: its semi-MDPs' expected steps, the task, the policy."""
    task = apmdp.task(world, text)
    ctx = context_of(world)
    letters = ctx.cell_letters(task.propositions)
    guards = edge_guards_of(ctx, ctx.edges(letters, task.delta), task, letters)
    got = plan_slippery(
        ctx,
        world,
        task,
        world.start_index,
        SLIP,
        PlanStats("apmdp", "steps"),
        guards=guards,
        letters=letters,
    )
    assert got is not None
    return got.expected, task, got.policy


@pytest.mark.parametrize("text", ["F goal", "F (mid & F goal)"])
def test_semi_mdp_steps_are_the_policys_where_options_are_exact(text: str) -> None:
    # One cell per room: an option's model is that cell's own, so the semi-MDP's expected
    # steps are exactly those of the policy it returns (evaluated on the flat product).
    world = cell_rooms_world(5, 4)
    expected, task, policy = semi_mdp_plan(world, text)
    value = evaluate_from_index(world, task, policy, world.start_index, SLIP)
    assert value.safe and value.expected_steps == pytest.approx(expected, rel=1e-6)


def test_semi_mdp_steps_estimate_the_policys_on_e2(e2: World) -> None:
    # Rooms of 100 cells: the route's rooms are exact, a slip into another room is priced
    # at the room's average over its entries; the estimate stays close.
    for text in ("F cell_18_16_5", "!cell_5_2_5 U cell_12_8_9", "F (floor_3 & F room_19)"):
        expected, task, policy = semi_mdp_plan(e2, text)
        value = evaluate_from_index(e2, task, policy, e2.start_index, SLIP)
        assert value.safe and value.expected_steps == pytest.approx(expected, rel=0.03)


def test_world_options_hold_every_rooms_options(e1: World) -> None:
    wo = build_world_options(e1, SLIP)
    g = e1.hierarchy.graph(1)
    assert wo.n_options == int(g.degree.sum()) == g.edges.shape[0]
    assert np.array_equal(np.sort(wo.cells), np.arange(e1.n_cells))
    for o in range(wo.n_options):
        r = int(wo.block[o])
        assert int(wo.toward[o]) == int(g.table[r, int(wo.local[o])])
        cells, act = wo.cells_of(np.array([o]))
        assert np.array_equal(np.sort(cells), np.asarray(e1.room_cells(r)))
        assert act.shape == cells.shape
        lo, hi = wo.exit_ptr[o], wo.exit_ptr[o + 1]
        assert wo.exit_probs[lo:hi].sum() == pytest.approx(1.0, abs=1e-9)
    assert context_of(e1).world_options(SLIP)[0].n_options == wo.n_options


def test_world_options_hold_every_floors_options(e2: World) -> None:
    wo = build_world_options(e2, SLIP, 2)
    g = e2.hierarchy.graph(2)
    foc = np.asarray(e2.hierarchy.block_of_cell(2))
    assert wo.level == 2 and wo.n_options == int(g.degree.sum()) == g.edges.shape[0] == 10
    for o in range(wo.n_options):
        f = int(wo.block[o])
        assert int(wo.toward[o]) == int(g.table[f, int(wo.local[o])])
        cells, act = wo.cells_of(np.array([o]))
        assert np.array_equal(cells, np.flatnonzero(foc == f))
        assert np.array_equal(wo.actions_at(cells, np.full(cells.shape[0], wo.local[o])), act)
        assert (act >= 0).all()  # every cell of a floor can leave it, toward either side
        lo, hi = wo.exit_ptr[o], wo.exit_ptr[o + 1]
        exits = wo.exit_cells[lo:hi]
        assert (exits >= 0).all() and (foc[exits] == wo.toward[o]).all()
        assert wo.exit_probs[lo:hi].sum() == pytest.approx(1.0, abs=1e-9)
    # kept beside the rooms' options of the same slip
    ctx = context_of(e2)
    assert ctx.world_options(SLIP, 2)[0].n_options == wo.n_options
    assert ctx.world_options(SLIP)[0].level == 1


def first_edge(world: World, text: str, stats: PlanStats) -> EdgeSolution:
    """The semi-MDP of ``text``'s first automaton edge from the start, solved."""
    task = apmdp.task(world, text)
    ctx = context_of(world)
    letters = ctx.cell_letters(task.propositions)
    guards = edge_guards_of(ctx, ctx.edges(letters, task.delta), task, letters)
    goal, stay = guards(task.q_after(world.start_index), task.accepting)
    boc = world.hierarchy.block_of_cell(1)
    return solve_edge(
        ctx,
        world,
        SLIP,
        goal,
        stay,
        start_room=int(boc[world.start_index]),
        extra=np.zeros(0, np.int64),
        stats=stats,
    )


def test_a_floor_kept_abstract_is_one_state_that_acts_by_its_option(tower: World) -> None:
    # "F room_300" from floor 0: rooms 0 (the start) and 299 (the goal, floor 4) are
    # expanded, floors 1, 3 and 5 lie beside them; floor 2 alone is one state (its 64
    # rooms' states replaced by one: more than FLOOR_GAIN of the semi-MDP's)
    ctx = context_of(tower)
    foc = np.asarray(tower.hierarchy.block_of_cell(2))
    stats = PlanStats("apmdp", "steps")
    sol = first_edge(tower, "F room_300", stats)
    lay = sol.layout
    assert sol.level == 2 and stats.levels_used == {"2": 1}
    assert np.flatnonzero(lay.floor_state >= 0).tolist() == [2]
    state = int(lay.floor_state[2])
    assert (lay.dense[foc == 2] == state).all() and (lay.dense[foc != 2] != state).all()
    # the floor's rooms have no state of their own
    rooms = np.flatnonzero(tower.hierarchy.ancestors(1, 2) == 2)
    assert (lay.room_state[rooms] == state).all()
    # every cell of the floor acts by the floor option the state chose
    wf = ctx.world_options(SLIP, 2)[0]
    local = sol.floor_choice[2]
    cells, act = wf.cells_of(np.array([wf.block_ptr[2] + local]))
    assert np.array_equal(sol.cell_policy[cells], act)
    assert int(wf.toward[wf.block_ptr[2] + local]) == 3  # up, toward the goal's floor
    # the floor's value is its option's mean steps plus the average over its exits
    o = int(wf.block_ptr[2] + local)
    lo, hi = wf.exit_ptr[o], wf.exit_ptr[o + 1]
    after = sol.values[lay.state_of(wf.exit_cells[lo:hi])]
    want = wf.mean_steps[o] + float(wf.exit_probs[lo:hi] @ after)
    assert sol.values[state] == pytest.approx(want, abs=1e-4) and sol.prob[state] == 1.0


def test_no_floor_beside_an_expanded_room_is_kept_abstract(tower: World) -> None:
    # A floor's option averages over its entry cells: a cell beside it that chooses its
    # move could step in and back out "elsewhere on average" (before this rule, "F room_30"
    # was planned at 355.98 expected steps against P-MDP's 42.02: its route's cells stepped
    # up into an abstract floor 5 and straight back down, waiting for a slip).
    foc = np.asarray(tower.hierarchy.block_of_cell(2))
    graph = tower.hierarchy.graph(2)
    kept = 0
    for text in ("F room_300", "F room_70", "F (room_70 & F room_200)", "F room_10"):
        sol = first_edge(tower, text, PlanStats("apmdp", "steps"))
        expanded_floors = set(foc[sol.layout.expanded].tolist())
        for f in np.flatnonzero(sol.layout.floor_state >= 0).tolist():
            near = set(graph.table[f, : graph.degree[f]].tolist())
            assert f not in expanded_floors and not (near & expanded_floors), (text, f)
            kept += 1
    assert kept == 1 + 3 + 3 + 4  # floors [2], [3, 4, 5], [3, 4, 5], [2, 3, 4, 5]


@pytest.mark.parametrize("slip", [0.1, 0.3])
def test_no_abstract_floor_ends_in_two_rooms_of_a_floor_beside_it(slip: float) -> None:
    # Where every cell moves up and down, a floor's option back down ends all over the
    # floor below: a room there chose its option up into the abstract floor, valued at the
    # floor's average, and the floor's option came straight back down (REVIEW F1: 6,029.7
    # expected steps at slip 0.1, 1,111.6 at 0.3, against rooms only 34.00 / 45.98 and
    # P-MDP's 33.67 / 43.03). Such a floor keeps its rooms.
    world = worlds.grid(8, 8, 6, 3, connection="open")
    text = "F (cell_24_4_1 & F (floor_5 & F floor_4))"
    a = apmdp.plan(world, text, slip=slip)
    p = apmdp.plan(world, text, method="pmdp", slip=slip)
    assert a.success_probability == p.success_probability == 1.0 and not a.stats.fallbacks
    assert a.expected_steps is not None and p.expected_steps is not None
    assert a.expected_steps <= p.expected_steps * 1.10
    assert "2" not in a.stats.levels_used


def test_floors_are_kept_abstract_only_where_they_pay(e2: World) -> None:
    # E2's first edge of "F room_30": floor 2 qualifies by its rooms (as on the tower) but
    # would replace 6 room states by one in a semi-MDP of hundreds of cells
    sol = first_edge(e2, "F room_30", PlanStats("apmdp", "steps"))
    assert sol.level == 1 and not (sol.layout.floor_state >= 0).any()


def test_a_policy_through_abstract_floors_evaluates_to_storms_value(tower: World) -> None:
    # the hierarchical policy with floors 3 to 5 kept abstract (the chosen path's edge at
    # level 2), exported as a DTMC on the product: Storm's probability and expected steps
    # are the exact evaluation's
    from test_plan_evaluate import policy_chain, storm_value

    res = apmdp.plan(tower, "F (room_70 & F room_200)", slip=SLIP)
    assert [o.levels for o in res.stats.paths] == [[2, 1]] and on_semi_mdp_route(res)
    assert res.task is not None and res.policy is not None and res.expected_steps is not None
    chain = policy_chain(tower, res.task, res.policy, tower.start_index, slip=SLIP)
    p, steps = storm_value(chain)
    assert abs(p - 1.0) <= 1e-6 and abs(steps - res.expected_steps) <= 1e-6 * steps
    assert missing_actions(tower, res, SLIP) == []


def pit_world(width: int) -> World:
    """Three rooms in a row (start, middle, goal) of ``width`` rows; a pit above the middle."""
    rooms = np.zeros((12, width + 1, 1), dtype=np.int64)
    rooms[0:4, :width, 0] = 1
    rooms[4:8, :width, 0] = 2
    rooms[8:12, :width, 0] = 3
    rooms[4:8, width, 0] = 4
    return World(
        rooms,
        [1],
        start=(1, width, 1),
        places={"goal": {"cells": [(12, width, 1)]}, "pit": {"rooms": [4]}},
        name="pit",
    )


def test_a_slip_into_a_forbidden_room_is_planned_around() -> None:
    # The middle room's options may slip into the pit: it is expanded into its cells,
    # which keep away from the pit (walk the bottom row): as safe as P-MDP's policy.
    world = pit_world(3)
    text = "F goal & G !pit"
    p = apmdp.plan(world, text, method="pmdp", slip=SLIP)
    a = apmdp.plan(world, text, slip=SLIP)
    assert p.success_probability == 1.0 and a.success_probability == 1.0
    assert on_semi_mdp_route(a) and not a.stats.fallbacks
    assert a.expected_steps == pytest.approx(p.expected_steps, rel=1e-6)
    assert missing_actions(world, a, SLIP) == []


def test_an_unavoidable_risk_is_reported() -> None:
    # One row between two pits: every move may slip into one. No policy is safe; the
    # result says so (probability below 1, no expected steps), never "safe".
    world = gauntlet_world()
    text = "F goal & G !pit"
    p = apmdp.plan(world, text, method="pmdp", slip=SLIP)
    a = apmdp.plan(world, text, slip=SLIP)
    assert p.success_probability is not None and 0 < p.success_probability < 1
    assert a.solved and a.success_probability is not None
    assert a.success_probability < 1 and a.expected_steps is None
    assert "probability" in a.stats.note
    assert a.success_probability >= p.success_probability - 1e-9


def handoff_world() -> World:
    # Two rooms; the task's "a" has two cells: (2,3,1) open, (8,3,1) boxed in by "b". A slip
    # on the way to the open one may end the first edge at the boxed one, from where
    # "!b U goal" cannot be completed.
    rooms = np.ones((9, 5, 1), dtype=np.int64)
    rooms[4:, :, 0] = 2
    places = {
        "a": {"cells": [(2, 3, 1), (8, 3, 1)]},
        "b": {"cells": [(7, 3, 1), (9, 3, 1), (8, 2, 1), (8, 4, 1)]},
        "goal": {"cells": [(5, 1, 1)]},
    }
    return World(rooms, [1], start=(5, 3, 1), places=places, name="handoff")


@pytest.mark.parametrize("method", ["apmdp", "apmdp-level0"])
def test_never_less_safe_than_pmdp_where_goal_cells_differ(method: str) -> None:
    world = handoff_world()
    text = "F (a & (!b U goal))"
    p = apmdp.plan(world, text, method="pmdp", slip=0.3)
    a = apmdp.plan(world, text, method=method, slip=0.3)
    assert p.success_probability == 1.0 and p.expected_steps is not None
    assert a.solved and a.success_probability == 1.0 and a.expected_steps is not None
    assert a.expected_steps == pytest.approx(p.expected_steps, rel=1e-4)  # 13.19 steps
    assert missing_actions(world, a, 0.3) == []
    assert a.stats.note.count("probability") <= 1
    assert a.stats.seconds.get("evaluate", 0.0) > 0
    if method == "apmdp":
        # the hand-off repair: edge 1's goal without the boxed-in a (edge 2's Pmax 0)
        assert not a.stats.fallbacks and on_semi_mdp_route(a)
        assert [o.outcome for o in a.stats.paths] == [PathStatus.REPAIRED]
    else:
        # the level-0 route has the same flaw: the safety net keeps P-MDP's policy
        assert len(a.stats.fallbacks) == 1 and "P-MDP's policy (1) kept" in a.stats.fallbacks[0]
        assert a.stats.seconds.get("safety", 0.0) > 0


def test_options_are_kept_per_world_and_slip(e2: World) -> None:
    ctx = context_of(e2)
    first = apmdp.plan(e2, "F cell_18_16_5", slip=0.15)
    again = apmdp.plan(e2, "F cell_3_3_7", slip=0.15)
    rooms = int(e2.hierarchy.graph(1).degree.sum())
    assert first.stats.sizes.get("options_built", 0) in (0, rooms)
    assert again.stats.sizes["options_built"] == 0 and again.stats.sizes["options_reused"] > 0
    assert ctx.world_options(0.15)[1] == 0


def test_floor_options_are_built_once_and_kept(tower: World) -> None:
    ctx = context_of(tower)
    rooms = int(tower.hierarchy.graph(1).degree.sum())
    floors = int(tower.hierarchy.graph(2).degree.sum())
    first = apmdp.plan(tower, "F room_70", slip=0.15)
    assert first.stats.sizes["options_built"] in (floors, rooms + floors)
    again = apmdp.plan(tower, "F room_10", slip=0.15)
    assert again.stats.sizes["options_built"] == 0 and again.stats.sizes["options_reused"] > 0
    assert ctx.world_options(0.15, 2)[1] == 0 and ctx.world_options(0.15, 2)[0].n_options == floors


def test_semi_mdp_matrix_is_an_mdp() -> None:
    # the semi-MDP's rows are distributions: a tiny world solves without a model error
    world = cell_rooms_world(3, 2)
    res = apmdp.plan(world, "F goal", slip=0.3)
    assert res.solved and res.success_probability == 1.0


def _semi_mdp_by_rows(
    world: World,
    dense: NDArray[np.int32],
    base: int,
    used: NDArray[np.int64],
    rs: NDArray[np.int64],
    expanded: NDArray[np.int64],
    follows: NDArray[np.int8],
    slip: float,
) -> tuple[list[list[list[tuple[int, float]]]], list[float]]:
    """The semi-MDP's rows state by state in plain Python (what the core's is checked against)."""
    wo = context_of(world).world_options(slip)[0]
    indptr, indices, probs = world.transition_csr(slip)
    states: list[list[list[tuple[int, float]]]] = [[[(0, 1.0)]], [[(1, 1.0)]]]
    costs = [1.0, 1.0]
    for s in range(2, base):
        rows = []
        for o in used[rs == s].tolist():
            lo, hi = int(wo.exit_ptr[o]), int(wo.exit_ptr[o + 1])
            rows.append(
                [
                    (1 if c < 0 else int(dense[c]), float(p))
                    for c, p in zip(
                        wo.exit_cells[lo:hi].tolist(), wo.exit_probs[lo:hi], strict=True
                    )
                ]
            )
            costs.append(float(wo.mean_steps[o]))
        if not rows:
            rows, costs = [[(1, 1.0)]], [*costs, 1.0]
        states.append(rows)
    for c, a in zip(expanded.tolist(), follows.tolist(), strict=True):
        rows = []
        for r in range(6) if a < 0 else [a]:
            lo, hi = int(indptr[6 * c + r]), int(indptr[6 * c + r + 1])
            rows.append(
                [
                    (int(dense[t]), float(p))
                    for t, p in zip(indices[lo:hi], probs[lo:hi], strict=True)
                ]
            )
            costs.append(1.0)
        states.append(rows)
    return states, costs


def test_core_semi_mdp_equals_a_row_by_row_assembly(e1: World) -> None:
    slip = SLIP
    wo = context_of(e1).world_options(slip)[0]
    boc = np.asarray(e1.hierarchy.block_of_cell(1))
    nb = int(boc.max()) + 1
    # rooms 0, 2, 4, ... abstract; rooms 1 and 3 expanded, room 3's cells following their
    # first option; the goal: room 5's first cell; other rooms' cells failures
    pure = np.arange(0, nb, 2)
    room_state = np.full(nb, -1, dtype=np.int64)
    room_state[pure] = 2 + np.arange(pure.shape[0])
    base = 2 + pure.shape[0]
    expanded = np.sort(np.flatnonzero((boc == 1) | (boc == 3))).astype(np.int64)
    follows = np.full(expanded.shape[0], -1, dtype=np.int8)
    in3 = boc[expanded] == 3
    follows[in3] = wo.action[wo.cell_base[expanded[in3]]]
    assert (follows[in3] >= 0).any()
    dense = np.maximum(room_state.astype(np.int32), 1)[boc]
    dense[expanded] = base + np.arange(expanded.shape[0], dtype=np.int32)
    dense[np.flatnonzero(boc == 5)[0]] = 0
    used = np.flatnonzero(np.isin(wo.block, pure[1:]))  # room 0 has no option: one failure row
    rs = room_state[wo.block[used]]
    args = (wo.exit_ptr, wo.exit_cells, wo.exit_probs, wo.mean_steps, expanded, follows)
    model = MDP._wrap(_core.semi_mdp(e1.to_mdp(slip)._core, dense, base, used, rs, *args))
    want, costs = _semi_mdp_by_rows(e1, dense, base, used, rs, expanded, follows, slip)
    state_ptr, row_ptr, col, prob = model.to_csr()
    got = [
        [
            list(
                zip(
                    col[row_ptr[r] : row_ptr[r + 1]].tolist(),
                    prob[row_ptr[r] : row_ptr[r + 1]].tolist(),
                    strict=True,
                )
            )
            for r in range(state_ptr[s], state_ptr[s + 1])
        ]
        for s in range(model.n_states)
    ]
    assert model.n_states == base + expanded.shape[0]
    assert got == [[[(t, p) for t, p in row if p > 0] for row in rows] for rows in want]
    assert model.cost is not None and model.cost.tolist() == costs
    # bad input is named
    with pytest.raises(apmdp.errors.InvalidArgumentError, match=r"state_of has length 3"):
        _core.semi_mdp(e1.to_mdp(slip)._core, dense[:3], base, used, rs, *args)
    bad = follows.copy()
    bad[0] = 6
    with pytest.raises(apmdp.errors.InvalidArgumentError, match=r"follows\[0\] is 6"):
        _core.semi_mdp(e1.to_mdp(slip)._core, dense, base, used, rs, *args[:-1], bad)
    half = wo.exit_probs * 0.5
    o = int(used[0])
    with pytest.raises(
        apmdp.errors.InvalidModelError, match=rf"option {o}'s exit probabilities sum to"
    ):
        _core.semi_mdp(
            e1.to_mdp(slip)._core, dense, base, used, rs, args[0], args[1], half, *args[3:]
        )


def test_no_edge_is_solved_twice_with_the_same_inputs(
    e2: World, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The chosen path is followed again with every edge refined: the edges refined in the
    # first pass (a walk that cycled) are met again, and two hand-offs in one room may give
    # the same corridor; they come from the memo (REVIEW2 F6: an identical semi-MDP was
    # solved again; these three tasks solved 1-2 edges twice each).
    import apmdp.plan.slippery as slippery

    seen: list[tuple[object, ...]] = []
    solve = slippery.solve_edge

    def counted(*args: object, **kw: object) -> EdgeSolution:
        goal, stay = cast(Guard, args[3]), cast(Guard, args[4])
        corridor = kw.get("corridor")
        fixed = kw.get("fixed")
        seen.append(
            (
                goal.mask.tobytes(),
                stay.mask.tobytes(),
                kw.get("start_room"),
                kw.get("only_reached"),
                None if corridor is None else tuple(np.asarray(corridor).tolist()),
                None if fixed is None else tuple(sorted(fixed.items())),  # type: ignore[union-attr]
            )
        )
        return solve(*args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(slippery, "solve_edge", counted)
    for text in ("F cell_5_18_5", "F (floor_6 & F cell_10_20_6)", "F cell_7_19_6 & F room_19"):
        seen.clear()
        res = apmdp.plan(e2, text, slip=SLIP)
        assert res.solved and len(seen) > 1 and res.stats.memo_hits > 0
        assert len(set(seen)) == len(seen), text
