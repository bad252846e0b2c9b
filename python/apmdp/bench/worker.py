"""Running one benchmark task with every method: the unit of work of every executor."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

from apmdp.bench.tasks import BenchTask

__all__ = ["run_task", "warm_up"]

_WARM: set[tuple[int, str, str, float]] = set()


def warm_up(
    world: Any,
    methods: Sequence[str],
    objective: str,
    options: Mapping[str, Any],
    slip: float | None = None,
) -> None:
    """Plan one small task per method once per process, world and slip, and discard it.

    The first call of a planner in a process builds the world's cached arrays (level-0
    MDP, room and floor graphs); without this the first task of a run would carry that
    one-off cost for whichever method happens to run first. ``slip``: as
    :func:`run_task`'s.
    """
    import apmdp.plan

    slip = float(world.slip if slip is None else slip)
    rooms = list(world.rooms)
    target = next((r for r in rooms if r != world.room_of(world.start)), rooms[0])
    for method in methods:
        key = (id(world), method, objective, slip)
        if key in _WARM:
            continue
        apmdp.plan.plan(
            world, f"F room_{target}", method=method, objective=objective, slip=slip, **options
        )
        _WARM.add(key)


def run_task(
    world: Any,
    task: BenchTask,
    methods: Sequence[str],
    objective: str,
    options: Mapping[str, Any],
    repeat: int = 1,
    slip: float | None = None,
) -> list[dict[str, Any]]:
    """Plan ``task`` with each method and return one row per method (see ``ROW_COLUMNS``).

    ``slip``: the slip every method plans with (``None``: the world's own). With
    ``slip > 0`` each row also has the :data:`~apmdp.bench.files.SLIP_COLUMNS`: the
    policy's exact ``expected_steps`` and ``success_probability``, the ``gap`` to
    P-MDP's row (:func:`~apmdp.bench.summary.add_gaps`) and ``seconds_evaluate``, the
    time of the exact evaluation, which ``seconds`` leaves out as it leaves out the
    independent check.

    Fairness between methods: the task's alphabet over the world (``world.letter_layout``,
    and ``world.letters`` when a method other than AP-MDP reads it: caches every method
    would otherwise fill for those after it) is computed before any timing, and the
    methods' order rotates with the task index, so no method is always first.
    With ``repeat > 1`` each method plans the task that many times and the fastest time
    is kept (backups and plans are deterministic).

    A planner exception (a bug, e.g. a failed plan check) does not stop the benchmark: it
    becomes a row with status ``"error"`` and the message in ``note``.
    """
    from apmdp.bench.summary import add_gaps
    from apmdp.ltl import parse

    slip = float(world.slip if slip is None else slip)
    try:
        warm_up(world, methods, objective, options, slip)
        props = sorted(parse(task.formula).propositions)
        # What the methods read: AP-MDP the letters per room (the layout), the others the
        # letter of every cell (world-sized: 400 MB at 10^8 cells, kept by the world).
        if len(props) <= 64:
            world.letter_layout(props)
        if len(props) > 64 or any(m != "apmdp" for m in methods):
            world.letters(props)
    except KeyboardInterrupt:
        raise
    except Exception:  # each method then meets (and records) the failure itself
        pass
    k = task.index % len(methods)
    order = list(methods[k:]) + list(methods[:k])
    by_method = {m: _run_method(world, task, m, objective, options, repeat, slip) for m in order}
    rows = [by_method[m] for m in methods]
    if slip > 0:
        add_gaps(rows)
    return rows


def _run_method(
    world: Any,
    task: BenchTask,
    method: str,
    objective: str,
    options: Mapping[str, Any],
    repeat: int,
    slip: float,
) -> dict[str, Any]:
    import apmdp.plan

    row: dict[str, Any] = {
        "task": task.index,
        "method": method,
        "objective": objective,
        "template": task.template,
        "formula": task.formula,
        "propositions": task.propositions_json(),
        "min_level": task.min_level,
        "optimal_length": task.optimal_length,
    }
    best: tuple[float, float, Any] | None = None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        try:
            res = apmdp.plan.plan(
                world, task.formula, method=method, objective=objective, slip=slip, **options
            )
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # a planner bug: recorded, the run goes on
            row.update(
                status="error",
                seconds_total=time.perf_counter() - t0,
                note=f"{type(exc).__name__}: {exc}",
                fallbacks=0,
            )
            return row
        st = res.stats
        total = float(st.seconds.get("total", time.perf_counter() - t0))
        measured = float(st.seconds.get("check", 0.0)) + float(st.seconds.get("evaluate", 0.0))
        planning = max(total - measured, 0.0)
        if best is None or planning < best[0]:
            best = (planning, total, res)
    assert best is not None
    planning, total, res = best
    st = res.stats
    row.update(
        status=str(res.status),
        length=res.length,
        seconds=planning,
        seconds_total=total,
        backups=int(st.backups),
        backups_paper=int(st.backups_paper),
        solves=int(st.solves),
        fallbacks=len(st.fallbacks),
        note=st.note,
    )
    if slip > 0:
        row.update(
            expected_steps=res.expected_steps,
            success_probability=res.success_probability,
            seconds_evaluate=float(st.seconds.get("evaluate", 0.0)),
        )
    return row
