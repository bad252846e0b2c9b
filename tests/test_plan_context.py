"""The planning context's caches: shared by threads, bounded, freed without the collector."""

from __future__ import annotations

import gc
import pickle
import sys
import threading
import weakref
from collections import OrderedDict
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import apmdp
from apmdp import worlds
from apmdp.mdp import MDP
from apmdp.plan import context as context_module
from apmdp.plan import guards as guards_module
from apmdp.plan.context import EdgeCache, PlanningContext, context_of
from apmdp.plan.guards import LRU, LetterGuard, MaskGuard
from apmdp.plan.level0 import CellSolver, SlipperySolver
from apmdp.plan.levels import LevelSolver
from apmdp.plan.result import PlanStats
from apmdp.plan.solver import Solver, SolverSettings
from plan_tasks import TEMPLATES, random_task


@pytest.fixture
def fast_switches() -> Iterator[None]:
    """Threads switch often: a race between a cache's lookup and its insertion shows."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        yield
    finally:
        sys.setswitchinterval(before)


def _tasks(world: apmdp.World, n: int) -> list[str]:
    rng = np.random.default_rng(3)
    return [str(random_task(world, TEMPLATES[i % len(TEMPLATES)], rng)) for i in range(n)]


def _summary(r: apmdp.PlanResult) -> tuple[object, ...]:
    return (r.status, r.length, tuple(r.cells), r.stats.backups, r.stats.solves)


def test_threads_planning_on_one_world_keep_the_room_count_exact(
    monkeypatch: pytest.MonkeyPatch, fast_switches: None
) -> None:
    w = worlds.get("e2")
    tasks = _tasks(w, 40)
    monkeypatch.setattr(context_module, "_contexts", OrderedDict())
    alone = [_summary(apmdp.plan(w, f)) for f in tasks]
    for _ in range(3):  # fresh small caches: every thread misses the same rooms at first
        ctx = PlanningContext(w, max_local_states=40)
        context_module._contexts[id(w)] = (weakref.ref(w), ctx)
        with ThreadPoolExecutor(max_workers=4) as pool:
            got = list(pool.map(lambda f: _summary(apmdp.plan(w, f)), tasks * 4))
        assert got == alone * 4
        assert context_of(w) is ctx
        real = sum(room.n_states for room in ctx._local.values())
        assert ctx.cached_local_states == real
        assert real <= 40 or ctx.cached_rooms == 1


def test_threads_asking_for_one_world_share_one_context(
    monkeypatch: pytest.MonkeyPatch, fast_switches: None
) -> None:
    monkeypatch.setattr(context_module, "_contexts", OrderedDict())
    w = worlds.grid(3, 3, 2, 3)
    with ThreadPoolExecutor(max_workers=8) as pool:
        got = list(pool.map(lambda _: context_of(w), range(64)))
    assert all(c is got[0] for c in got)
    assert len(context_module._contexts) == 1


def test_lru_lookups_race_evictions_without_error(fast_switches: None) -> None:
    cache: LRU[int, int] = LRU(8, 20)
    errors: list[BaseException] = []

    def work(seed: int) -> None:
        rng = np.random.default_rng(seed)
        try:
            for k in rng.integers(0, 32, 4000).tolist():
                if cache.get(k) is None:
                    cache.put(k, k, k % 5)
        except BaseException as e:
            errors.append(e)

    threads = [threading.Thread(target=work, args=(s,)) for s in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert len(cache) <= 8 and cache.size <= 20
    assert cache.size == sum(k % 5 for k in cache.values())


def test_lru_bounds() -> None:
    cache: LRU[str, int] = LRU(3, 10)
    for i, k in enumerate("abcd"):
        cache.put(k, i, 1)
    assert len(cache) == 3 and "a" not in cache
    assert cache.get("b") == 1  # now the most recent: "c" goes next
    cache.put("e", 4, 8)
    assert "c" not in cache and "d" in cache and cache.size == 10
    assert cache.put("e", 99) == 4  # the entry kept wins
    assert cache.put("e", 5, 2, replace=True) == 5 and cache.size == 4
    # keep=1 keeps the latest even alone above the size bound; keep=0 does not keep it.
    one: LRU[str, int] = LRU(None, 10, keep=1)
    one.put("x", 0, 50)
    assert "x" in one and one.size == 50
    none: LRU[str, int] = LRU(None, 10, keep=0)
    none.put("y", 0, 5)
    assert none.put("x", 0, 50) == 0 and "x" not in none and "y" in none and none.size == 5


def test_a_context_is_not_pickled() -> None:
    w = worlds.grid(3, 3, 2, 3)
    with pytest.raises(TypeError, match="context_of"):
        pickle.dumps(PlanningContext(w))


def _guards(ctx: PlanningContext) -> list[LetterGuard]:
    """The context's guards and the restricted guards derived from them."""
    out: list[LetterGuard] = []
    for entry in ctx._letters.values():
        for g in entry.guards.values():
            out.append(g)
            for v in g.derived.values():
                parts = v if isinstance(v, tuple) else (v,)
                out.extend(x for x in parts if isinstance(x, LetterGuard))
    return out


def _plans(world: apmdp.World, tasks: list[str]) -> list[tuple[object, ...]]:
    return [
        _summary(apmdp.plan(world, f, objective=o, refine=r))
        for f in tasks
        for o in ("steps", "paper")
        for r in ("hop", "corridor")
    ]


def test_caches_keep_to_their_bounds_with_the_same_plans(monkeypatch: pytest.MonkeyPatch) -> None:
    w = worlds.get("e2")
    tasks = [*_tasks(w, 30), "!room_4 U (room_20 & F floor_1)", "!room_8 U floor_3"]
    monkeypatch.setattr(context_module, "_contexts", OrderedDict())
    free = _plans(w, tasks)
    ctx = context_of(w)
    assert len(ctx._children) > 3 and len(ctx._regions) >= 1
    assert max(len(g.derived) for g in _guards(ctx)) > 2
    monkeypatch.setattr(context_module, "_contexts", OrderedDict())
    monkeypatch.setattr(guards_module, "MAX_DERIVED", 2)
    monkeypatch.setattr(guards_module, "DERIVED_BYTES", 64)
    monkeypatch.setattr(guards_module, "MAX_MIXED", 1)
    monkeypatch.setattr(context_module, "MAX_CHILDREN", 3)
    monkeypatch.setattr(context_module, "CHILDREN_BYTES", 1 << 20)
    monkeypatch.setattr(context_module, "TABLE_BYTES", 1)
    monkeypatch.setattr(context_module, "REGION_STATES", 10)
    assert _plans(w, tasks) == free
    ctx = context_of(w)
    assert len(ctx._children) <= 3 and len(ctx._regions) == 0
    for g in _guards(ctx):
        assert len(g.derived) <= 2 and (g.derived.size <= 64 or len(g.derived) == 1)
        assert len(g._mixed) <= 1
    for entry in ctx._letters.values():
        assert len(entry.tables) == 1  # each table alone above the bytes bound: the latest


def test_dropped_guards_are_freed_without_the_cycle_collector(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    w = worlds.get("e2")
    monkeypatch.setattr(context_module, "_contexts", OrderedDict())
    tasks = [*_tasks(w, 12), "!room_4 U (room_20 & F floor_1)", "F (room_3 & F cell_5_5_1)"]
    _plans(w, tasks)
    ctx = context_of(w)
    assert _guards(ctx)
    gc.collect()
    gc.disable()
    try:
        gc.set_debug(gc.DEBUG_SAVEALL)
        ctx._letters.clear()
        ctx._children.clear()
        del ctx
        context_module._contexts.clear()
        gc.collect()
        kinds = (LetterGuard, LRU, EdgeCache, context_module.Labelling, PlanningContext)
        cyclic = [type(o).__name__ for o in gc.garbage if isinstance(o, kinds)]
    finally:
        gc.set_debug(0)
        gc.garbage.clear()
        gc.enable()
    assert cyclic == []


def _copies_alive(n_cells: int) -> int:
    """MDPs of ``n_cells + 1`` states alive: a level-0 solver's start copies."""
    # type(), not isinstance(): isinstance reads __class__, which some objects gc holds
    # (torch's lazy module attributes) answer with a deprecation warning.
    return sum(type(o) is MDP and o.n_states == n_cells + 1 for o in gc.get_objects())


@pytest.mark.parametrize("slip", [0.0, 0.1])
def test_level0_solvers_keep_one_start_copy(slip: float) -> None:
    w = worlds.get("e1")
    n = w.n_cells
    h = w.hierarchy

    def solver() -> CellSolver:
        stats = PlanStats(method="apmdp", objective="steps")
        if slip:
            return SlipperySolver(w.to_mdp(slip), Solver(SolverSettings(), stats), stats, {})
        ctx = context_of(w)
        return LevelSolver(ctx, Solver(SolverSettings(), stats), stats).cells

    starts = [int(s) for s in np.linspace(0, n - 1, 8, dtype=int)]
    goal_of = {}
    for s in starts:  # the start is a goal cell: its solve needs a start copy
        mask = np.zeros(n, dtype=bool)
        mask[[s, (s + n // 2) % n]] = True
        goal_of[s] = MaskGuard(h, mask)
    stay = MaskGuard(h, np.ones(n, dtype=bool))
    before = _copies_alive(n)
    cells = solver()
    got = []
    for s in [*starts, starts[0], starts[3]]:
        got.append(cells.solve(s, goal_of[s], stay))
        assert _copies_alive(n) - before <= 1
    alone = [solver().solve(s, goal_of[s], stay) for s in [*starts, starts[0], starts[3]]]
    assert got == alone and all(seg is not None for seg in got)
    del cells
    gc.collect()
    assert _copies_alive(n) == before


def test_build_seconds_count_the_calling_threads_builds_only() -> None:
    # A planning call reports the builds of its own thread: another thread building into
    # the shared caches meanwhile adds nothing to it.
    world = worlds.grid(3, 3, 2, 3)
    ctx = PlanningContext(world)
    seen: list[float] = []

    def build() -> None:
        ctx.local_room(0)
        seen.append(ctx.build_seconds)

    worker = threading.Thread(target=build)
    worker.start()
    worker.join()
    assert seen and seen[0] > 0.0
    assert ctx.build_seconds == 0.0
    ctx.local_room(1)
    assert ctx.build_seconds > 0.0
