"""The level solver as data: sub-problems as memo keys, refinement strategies, the context."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from apmdp import worlds
from apmdp.env import grid
from apmdp.plan import context as context_module
from apmdp.plan import plan
from apmdp.plan.apmdp import plan_apmdp
from apmdp.plan.context import PlanningContext, context_of
from apmdp.plan.guards import MaskGuard, letter_blocks, letter_blocks_of_layout
from apmdp.plan.level0 import SlipperySolver
from apmdp.plan.levels import LevelSolver
from apmdp.plan.options import Refine
from apmdp.plan.refine import CorridorRefinement, HopRefinement, refinement
from apmdp.plan.result import PlanStats
from apmdp.plan.solver import Solver, SolverSettings
from apmdp.plan.subproblem import SubProblem, block_key, blocks_key
from apmdp.plan.task import build_task


def _levels(world: object, refine: str = "hop") -> tuple[LevelSolver, PlanStats]:
    stats = PlanStats(method="apmdp", objective="steps")
    ctx = context_of(world)  # type: ignore[arg-type]
    return LevelSolver(
        ctx, Solver(SolverSettings(), stats), stats, refinement=refinement(refine)
    ), stats


def test_subproblem_is_its_own_memo_key() -> None:
    a = SubProblem(1, 5, blocks_key(np.array([True, False])), (b"x", None))
    b = SubProblem(1, 5, blocks_key(np.array([True, False])), (b"x", None))
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    # A hop of level 1 and an abstract plan at level 0 never share a key.
    assert SubProblem(0, 5, block_key(1, 2), block_key(1, 1)) != SubProblem(0, 5, b"\x01", b"\x01")
    with pytest.raises(AttributeError):
        a.start = 6  # type: ignore[misc]


def test_memo_answers_a_repeated_subproblem_without_a_solve() -> None:
    w = worlds.get("e2")
    levels, stats = _levels(w)
    h = w.hierarchy
    goal = MaskGuard(h, w.mask("room_30"))
    stay = MaskGuard(h, ~w.mask("room_30"))
    first = levels.reach(1, w.start_index, goal, stay)
    assert first is not None and goal.has(first.end)
    solves, hits = stats.solves, stats.memo_hits
    # The same question, asked with other objects describing the same cells.
    again = levels.reach(1, w.start_index, MaskGuard(h, goal.mask.copy()), MaskGuard(h, stay.mask))
    assert again is first and stats.solves == solves and stats.memo_hits == hits + 1
    assert any(isinstance(k, SubProblem) and k.level == 1 for k in levels.memo)
    assert all(isinstance(k, SubProblem) for k in levels.memo)


def test_refinement_strategies() -> None:
    assert isinstance(refinement("hop"), HopRefinement)
    assert isinstance(refinement(Refine.CORRIDOR), CorridorRefinement)
    assert refinement("hop").mode is Refine.HOP and refinement("corridor").mode is Refine.CORRIDOR
    with pytest.raises(ValueError):
        refinement("zigzag")
    w = worlds.get("e2")
    h = w.hierarchy
    goal = MaskGuard(h, w.mask("floor_3"))
    stay = MaskGuard(h, ~w.mask("floor_3"))
    segs = {}
    for mode in ("hop", "corridor"):
        levels, stats = _levels(w, mode)
        seg = levels.reach(2, w.start_index, goal, stay)
        assert seg is not None and goal.has(seg.end)
        assert not any(goal.has(c) for c in seg.cells[:-1])
        segs[mode] = (seg, stats.solves)
    # The corridor solves fewer sub-problems and is never longer than the hops.
    assert segs["corridor"][1] <= segs["hop"][1]
    assert len(segs["corridor"][0].actions) <= len(segs["hop"][0].actions)


def test_context_bounds_and_lifetime() -> None:
    w = grid(3, 3, 2, 3)
    ctx = context_of(w)
    assert context_of(w) is ctx and ctx.hierarchy is w.hierarchy
    small = PlanningContext(w, max_local_states=50, max_labellings=2)
    for room in range(small.hierarchy.n_blocks(1)):
        small.local_room(room)
        assert small.cached_local_states <= max(50, small.local_room(room).n_states)
    labellings = [np.asarray(w.letters([p])[1]) for p in ("room_1", "room_2", "floor_1")]
    for lab in labellings:
        assert small.letter_blocks(lab, int(lab.max()) + 1) is not None
    assert small.cached_labellings == 2
    # The least recently used labelling went first; a hit keeps the others.
    assert small.letter_blocks(labellings[2], int(labellings[2].max()) + 1) is not None
    assert small.cached_labellings == 2
    # A context dies with its world.
    before = len(context_module._contexts)
    del w, ctx, small
    gc.collect()
    assert len(context_module._contexts) < before


def test_slippery_worlds_are_solved_at_level_zero_only() -> None:
    w = worlds.get("e1")
    stats = PlanStats(method="apmdp", objective="steps")
    solver = Solver(SolverSettings(), stats)
    slippery = SlipperySolver(w.to_mdp(0.2), solver, stats, {})
    h = w.hierarchy
    goal, stay = MaskGuard(h, w.mask("room_5")), MaskGuard(h, ~w.mask("room_5"))
    with pytest.raises(ValueError, match="level 0"):
        slippery.reach(1, w.start_index, goal, stay)
    seg = slippery.reach(0, w.start_index, goal, stay)
    assert seg is not None and slippery.policy_of(w.start_index, goal, stay) is not None
    task = build_task(w, "F room_5")
    with pytest.raises(ValueError, match="level 0"):
        plan_apmdp(w, task, w.start_index, solver, stats, world_mdp=w.to_mdp(0.2))
    assert plan(w, "F room_5", slip=0.2).solved


@pytest.mark.parametrize(
    ("name", "props"),
    [
        ("e1", ["room_3", "cell_5_3_4", "floor_2"]),
        ("e2", ["room_25", "floor_4", "cell_12_2_7", "cell_1_1_1"]),
        ("e2", ["floor_1", "floor_3"]),
    ],
)
def test_blocks_letters_from_the_layout_match_the_cells(name: str, props: list[str]) -> None:
    w = worlds.get(name)
    props = sorted([*props, *sorted(w.places)[:3]])
    _, letter_of_cell = w.letters(props)
    ref = letter_blocks(w.hierarchy, np.asarray(letter_of_cell), int(letter_of_cell.max()) + 1)
    got = letter_blocks_of_layout(w.hierarchy, w.letter_layout(props))
    assert got.n_letters == ref.n_letters and got.patterns == ref.patterns
    for level in range(1, w.hierarchy.top + 1):
        assert np.array_equal(got.bits[level], ref.bits[level])
        assert np.array_equal(got.rep_letter[level], ref.rep_letter[level])


def test_what_calls_share_never_changes_a_plan_or_its_counts() -> None:
    """Guards, edges, landmark views and restricted guards are shared between calls."""
    w = worlds.get("e2")
    tasks = [
        "!room_25 U floor_4",
        "!cell_12_2_7 U floor_6",
        "F (room_3 & F room_30)",
        "F floor_2 & F floor_3",
        "!room_5 U room_4",
        "F (floor_1 & F cell_5_5_1)",
    ]

    def run(order: list[str], **kw: object) -> dict[str, tuple[object, ...]]:
        out = {}
        for f in order:
            r = plan(w, f, **kw)  # type: ignore[arg-type]
            s = r.stats
            out[f] = (r.cells, s.backups, s.solves, s.memo_hits, sorted(s.levels_used.items()))
        return out

    first = run(tasks)
    assert run(tasks[::-1]) == first
    assert run(tasks, refine="corridor") == run(tasks[::-1], refine="corridor")
    assert run(tasks) == first
    # A fresh context (as in a new process) gives the same answers.
    context_module._contexts.clear()
    assert run(tasks[::-1]) == first


@pytest.mark.parametrize("objective", ["steps", "paper"])
def test_level0_on_a_floor_model_is_the_whole_world_solve(objective: str) -> None:
    # A stay guard restricted to a floor: the floor's local model (states in world order)
    # gives the whole world's plan and counts, start copies included.
    w = worlds.get("e2")
    ctx = context_of(w)
    h = ctx.hierarchy
    task = build_task(w, "!cell_12_2_7 U (floor_3 | room_5)")
    lab = ctx.cell_letters(task.propositions)
    n_letters = int(task.delta.shape[1])
    every = np.ones(n_letters, dtype=bool)
    goal = ctx.guard(task.delta[task.q0] != task.delta[task.q0, 0], lab)
    free = ctx.guard(every, lab)
    solved = 0
    for floor in range(h.n_blocks(2)):
        blocks = np.zeros(h.n_blocks(2), dtype=bool)
        blocks[floor] = True
        stay = free.restricted(2, blocks, every)
        cells = np.flatnonzero(h.block_of_cell(2) == floor)
        named = [c for c in (w.index_of((12, 2, 7)),) if h.block_of_cell(2)[c] == floor]
        starts = [*cells[::97].tolist(), *cells[goal.at(cells)][:3].tolist(), *named]
        for start in starts:
            got = []
            for local in (True, False):
                stats = PlanStats(method="apmdp", objective=objective)
                levels = LevelSolver(ctx, Solver(SolverSettings(objective), stats), stats)
                if local:
                    seg = levels.cells.solve(start, goal, stay, region=ctx.local_region(2, blocks))
                else:
                    seg = levels.cells.solve(start, goal, stay)
                counts = (stats.backups, stats.backups_paper, stats.solves, stats.sweeps)
                got.append((seg, counts, dict(stats.sizes), stats.converged))
            assert got[0] == got[1]
            solved += got[0][0] is not None
    assert solved > 0
    # Sub-problems over a small enough part of the world take the local path.
    assert ctx.local_region(2, blocks).cells.shape[0] < h.n_cells


@pytest.mark.parametrize("objective", ["steps", "paper"])
def test_level0_on_the_reached_states_is_the_whole_world_solve(monkeypatch, objective: str) -> None:
    # Every level-0 sub-problem on the rooms it can move in (as on worlds over 2^20 cells):
    # the same plans and counts as on the whole world, task for task.
    from apmdp.bench.tasks import generate_tasks
    from apmdp.plan import levels as module

    w = worlds.get("e2")
    tasks = [t.formula for t in generate_tasks(w, 100, seed=7).tasks]
    tasks += ["!cell_12_2_7 U (floor_3 | room_5)", "F cell_5_5_1 & F floor_2"]

    def run() -> list[tuple[object, ...]]:
        out = []
        for t in tasks:
            r = plan(w, t, objective=objective)
            s = r.stats
            out.append((r.status, r.cells, s.backups, s.solves, s.sweeps, dict(s.sizes)))
        return out

    calls: list[int] = []
    reached = PlanningContext.reached_rooms

    def counted(self, *args):  # type: ignore[no-untyped-def]
        got = reached(self, *args)
        calls.append(int(got.sum()))
        return got

    ref = run()
    monkeypatch.setattr(module, "REACHED_REGION_CELLS", 0)
    monkeypatch.setattr(module, "REGION_SHARE", 1)  # any share of the world
    monkeypatch.setattr(PlanningContext, "reached_rooms", counted)
    assert run() == ref
    assert any(calls)  # some sub-problems were solved on the rooms they can move in


def test_block_set_models_alike_chunk_by_chunk(monkeypatch) -> None:
    w = worlds.get("e2")
    h = w.hierarchy
    for level in (1, 2):
        blocks = np.zeros(h.n_blocks(level), dtype=bool)
        blocks[::3] = True
        ref = PlanningContext(w).local_region(level, blocks)
        monkeypatch.setattr(context_module, "REGION_CHUNK", 7)
        got = PlanningContext(w).local_region(level, blocks)
        monkeypatch.undo()
        assert np.array_equal(got.cells, ref.cells) and np.array_equal(got.table, ref.table)
        inside = blocks[h.block_of_cell(level)[ref.cells]]
        succ = w.successor_table()[ref.cells[inside]]
        assert np.array_equal(ref.cells[ref.table[inside]], succ)  # the world's moves
        rim = np.flatnonzero(~inside)
        assert np.array_equal(ref.table[rim], np.repeat(rim[:, None], succ.shape[1], axis=1))


def test_block_set_models_read_by_runs_without_the_table(monkeypatch) -> None:
    # A floor is one run of cells: its moves come from the world's grid of a few layers,
    # the same rows as the successor table's.
    monkeypatch.setattr(context_module, "RUN_CELLS", 4)
    monkeypatch.setattr(context_module, "REGION_CHUNK", 5)
    fresh, ref = grid(3, 3, 3, 4), grid(3, 3, 3, 4)
    ref.successor_table()
    h = fresh.hierarchy
    for level in (1, 2):
        blocks = np.zeros(h.n_blocks(level), dtype=bool)
        blocks[1::2] = True
        a = PlanningContext(fresh).local_region(level, blocks)
        b = PlanningContext(ref).local_region(level, blocks)
        assert np.array_equal(a.cells, b.cells) and np.array_equal(a.table, b.table)


def test_slippery_plan_after_a_hand_off_repair_keeps_the_policy_it_was_solved_with() -> None:
    # The first edge's sub-goal (room 4 or 6) is reached in room 6 first, where
    # "!(room_2 | room_5) U room_3" cannot go on: the repair restricts edge 0's goal. The
    # policy is looked up with the guards each edge was solved with (it was None before).
    e1 = worlds.get("e1")
    task = "F ((room_4 | room_6) & (!(room_2 | room_5) U room_3))"
    result = plan(e1, task, slip=0.1)
    assert result.solved
    assert any("hand-off repair" in f for f in result.stats.fallbacks)
    assert isinstance(result.policy, dict)
    assert result.task is not None
    for k, action in enumerate(result.actions):
        q = result.automaton_states[k]
        cell = e1.index_of(result.cells[k])
        # The plan is the policy's most likely execution: its action at every step.
        assert e1.step(result.cells[k], result.policy[q][cell]) == result.cells[k + 1], (k, action)


def test_corridor_refinement_keeps_a_letter_guard_restricted_to_its_blocks(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The corridor "reach the goal through the plan's blocks" is the stay letters inside
    # those blocks, answered per block: no mask over the world is built for it.
    from apmdp.plan.guards import LetterGuard

    seen: list[object] = []
    below = LevelSolver.below

    def spy(self: LevelSolver, level: int, start: int, goal: object, stay: object) -> object:
        seen.append(stay)
        return below(self, level, start, goal, stay)  # type: ignore[arg-type]

    monkeypatch.setattr(LevelSolver, "below", spy)
    e2 = worlds.get("e2")
    corridor = plan(e2, "F (room_21 & F floor_4)", refine="corridor")
    hop = plan(e2, "F (room_21 & F floor_4)")
    assert corridor.solved and hop.solved and corridor.length <= hop.length
    assert seen and all(isinstance(g, LetterGuard) and g.within is not None for g in seen)


def test_labellings_are_bounded_by_the_bytes_they_keep(monkeypatch: pytest.MonkeyPatch) -> None:
    # Each task's labelling keeps its letter array (4 B per cell on a small world); the
    # context keeps at most its byte bound of them (two at least), LRU first.
    w = grid(3, 3, 2, 3)  # a fresh world: its context is made with the bound below
    monkeypatch.setattr(context_module, "LABELLING_BYTES", 3 * 4 * w.n_cells)
    for r in range(1, 9):
        assert plan(w, f"F room_{r}").solved
    ctx = context_of(w)
    assert ctx._letters.size <= 3 * 4 * w.n_cells
    assert 2 <= ctx.cached_labellings <= 3
