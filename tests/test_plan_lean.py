"""AP-MDP's lean internals agree with the straightforward computations they replace.

- The planners' solver (the core called with fixed options) gives what
  :func:`apmdp.solve.solve` gives, for both objectives.
- A room's local model indexes only its own cells and rim, and the room cache is bounded.
- Guards answered per block (letters of rooms and floors) agree with the cell masks.
- Repeated planning calls on one world share its models and give the same counts.
"""

from __future__ import annotations

import numpy as np
import pytest

from apmdp import World, worlds
from apmdp.plan import plan
from apmdp.plan.context import PlanningContext, context_of
from apmdp.plan.guards import Guard, LetterGuard, MaskGuard
from apmdp.plan.result import PlanStats
from apmdp.plan.solver import Solver, SolverSettings
from apmdp.plan.task import build_task


@pytest.mark.parametrize("objective", ["steps", "paper"])
def test_solver_matches_solve(objective: str) -> None:
    from apmdp.solve import solve

    rng = np.random.default_rng(5)
    h = context_of(worlds.get("e2"))
    mdp = h.cell_mdp()
    for _ in range(20):
        target = rng.random(h.n_cells) < 0.01
        avoid = (rng.random(h.n_cells) < 0.2) & ~target
        start = int(rng.integers(h.n_cells))
        if target[start] or avoid[start]:
            continue
        stats = PlanStats(method="apmdp", objective=objective)
        solver = Solver(SolverSettings(objective), stats)
        got = solver.reach(mdp, target, avoid, start, policy=True)
        ref = solve(
            mdp,
            objective=objective,
            target=target,
            avoid=avoid,
            start=start,
            max_plan_steps=mdp.n_states,
        )
        assert stats.backups == ref.backups and stats.sweeps == ref.sweeps
        assert stats.backups_paper == ref.backups_paper
        assert stats.converged == ref.converged
        assert np.array_equal(solver.last_policy, ref.policy)
        assert solver.last_start_value == float(ref.values[start])
        # Without policy=True the same solve converts no policy back.
        assert solver.reach(mdp, target, avoid, start) == got
        assert solver.last_policy.size == 0
        ok = ref.plan is not None and ref.plan.reached and target[ref.plan.states[-1]]
        assert (got is not None) == ok
        if got is not None:
            assert ref.plan is not None
            assert tuple(got.states) == ref.plan.states
            assert tuple(got.actions) == ref.plan.actions
            assert got.expected == pytest.approx(float(ref.values[start]))


def test_local_room_indexes_only_its_cells() -> None:
    w = worlds.get("e2")
    h = context_of(w)
    rooms = h.hierarchy.block_of_cell(1)
    for room in range(h.hierarchy.n_blocks(1)):
        local = h.local_room(room)
        inside = np.flatnonzero(rooms == room)
        assert np.array_equal(local.inside, inside)
        rim = np.setdiff1d(np.unique(h.succ[inside]), inside)
        assert np.array_equal(local.cells, np.concatenate([inside, rim]))
        # Every array of the model is O(room + rim), none O(world).
        assert all(a.shape[0] == local.n_states for a in (local.cells, local.rooms, local.table))
        # The local table is the world's moves, renumbered.
        assert np.array_equal(local.cells[local.table[: inside.size]], h.succ[inside])
        for c in local.cells[::7].tolist():
            assert int(local.cells[local.local_of(c)]) == c
        with pytest.raises(KeyError):
            local.local_of(int(np.setdiff1d(np.arange(h.n_cells), local.cells)[0]))


def test_room_cache_is_bounded() -> None:
    w = worlds.get("e2")
    big = context_of(w)
    h = PlanningContext(w, max_local_states=400)
    n_rooms = h.hierarchy.n_blocks(1)
    for room in range(n_rooms):
        h.local_room(room)
        assert h.cached_local_states <= max(400, h.local_room(room).n_states)
    assert 1 <= h.cached_rooms < n_rooms
    # An evicted room is rebuilt identically.
    again = h.local_room(0)
    assert np.array_equal(again.table, big.local_room(0).table)


def _sets(w: World, formula: str) -> list[tuple[Guard, np.ndarray]]:
    task = build_task(w, formula)
    ctx = context_of(w)
    out = []
    n_letters = task.delta.shape[1]
    for bits in range(1, 1 << n_letters):
        letters = np.array([(bits >> i) & 1 == 1 for i in range(n_letters)])
        out.append((ctx.guard(letters, task.letter_of_cell), letters[task.letter_of_cell]))
    return out


@pytest.mark.parametrize(
    "formula", ["F (room_3 & F cell_5_5_1)", "!room_8 U floor_3", "F (floor_2 & F room_30)"]
)
def test_guards_per_block_agree_with_masks(formula: str) -> None:
    w = worlds.get("e2")
    h = w.hierarchy
    sets = _sets(w, formula)
    rng = np.random.default_rng(3)
    cells = rng.integers(h.n_cells, size=50)
    for cs, mask in sets:
        assert isinstance(cs, LetterGuard) and cs.unrestricted
        plain = MaskGuard(h, mask)
        assert np.array_equal(cs.mask, mask)
        assert cs.nonempty() == bool(mask.any())
        assert np.array_equal(cs.at(cells), mask[cells])
        assert [cs.has(int(c)) for c in cells[:10]] == mask[cells[:10]].tolist()
        for level in range(h.top + 1):
            assert cs.determines(level) == plain.determines(level)
            if level:
                assert np.array_equal(cs.blocks(level), plain.blocks(level))
                assert np.array_equal(cs.any_blocks(level), plain.any_blocks(level))
        assert h.highest(cs.determines) == h.highest(plain.determines) == h.level_of(mask)
        # Restricted to one floor's cells, answered from the rooms' letters.
        floor = int(rng.integers(h.n_blocks(2)))
        only = np.arange(h.n_blocks(2)) == floor
        r = cs.restricted(2, only, cs.letters, context_of(w).children_masks(2, floor, floor)[0])
        rmask = mask & only[h.block_of_cell(2)]
        plain_r = MaskGuard(h, rmask)
        assert np.array_equal(r.mask, rmask)
        for level in (1, 2):
            assert r.determines(level) == plain_r.determines(level)
            assert np.array_equal(r.any_blocks(level), plain_r.any_blocks(level))
            if r.determines(level):
                assert np.array_equal(r.blocks(level), plain_r.blocks(level))


def test_repeated_calls_share_models_and_agree() -> None:
    w = worlds.get("e2")
    first = plan(w, "!room_5 U floor_3", method="apmdp")
    h = context_of(w)
    mdp, rooms = h.cell_mdp(), h.cached_rooms
    second = plan(w, "!room_5 U floor_3", method="apmdp")
    assert h.cell_mdp() is mdp and h.cached_rooms >= rooms
    assert h.cell_mdp() is w.to_mdp(0.0)
    assert first.cells == second.cells
    assert (first.stats.backups, first.stats.solves) == (second.stats.backups, second.stats.solves)
