"""Where benchmark tasks run: in this process, in a process pool, or as Ray tasks.

Every executor is a generator of ``(task_index, rows)`` pairs in completion order, so the
caller can save each task's rows as soon as it finishes. World shipping:

- ``serial``: the caller's world object.
- ``processes``: each worker process (spawned, not forked: the Rust core's threads do not
  survive a fork) builds the world once, in its initializer, from a portable payload: the
  world's spec (``"e2"``, ``"grid:10x10x16:25"``, ...) or its world-file data
  (:func:`apmdp.env.files.world_to_dict`). Worlds themselves are not pickled: they hold
  native MDPs, which refuse it.
- ``ray``: the payload is put into Ray's object store once (``ray.put``); Ray copies an
  object to a node once and every worker on that node reads it from the node's shared
  store; each worker process builds the world once and keeps it (keyed by the object id).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any

from apmdp.bench.tasks import BenchTask
from apmdp.bench.worker import run_task
from apmdp.errors import InvalidArgumentError, MissingDependencyError

__all__ = ["EXECUTORS", "Execution", "execute"]

#: Executor names accepted by :func:`execute`.
EXECUTORS = ("processes", "ray")

Results = Iterator[tuple[int, list[dict[str, Any]]]]

_WORKER_WORLD: dict[str, Any] = {}


def _serial(world: Any, tasks: Sequence[BenchTask], args: tuple[Any, ...]) -> Results:
    for t in tasks:
        yield t.index, run_task(world, t, *args)


def _payload(world: Any, world_spec: str | None) -> tuple[str, Any]:
    if world_spec is not None:
        return ("spec", world_spec)
    from apmdp.env.files import world_to_dict

    return ("dict", world_to_dict(world))


def _build(payload: tuple[str, Any]) -> Any:
    from apmdp.bench.worldspec import load_world
    from apmdp.env.files import world_from_dict

    kind, data = payload
    return load_world(data) if kind == "spec" else world_from_dict(data)


def _init_process(payload: tuple[str, Any]) -> None:
    _WORKER_WORLD["world"] = _build(payload)


def _process_task(task: BenchTask, args: tuple[Any, ...]) -> tuple[int, list[dict[str, Any]]]:
    return task.index, run_task(_WORKER_WORLD["world"], task, *args)


def _processes(
    payload: tuple[str, Any], tasks: Sequence[BenchTask], args: tuple[Any, ...], jobs: int
) -> Results:
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=jobs, mp_context=ctx, initializer=_init_process, initargs=(payload,)
    )
    try:
        pending = {pool.submit(_process_task, t, args) for t in tasks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _ray_world(holder: list[Any]) -> Any:
    import ray

    ref = holder[0]
    key = ref.hex()
    if key not in _WORKER_WORLD:
        _WORKER_WORLD.clear()
        _WORKER_WORLD[key] = _build(ray.get(ref))
    return _WORKER_WORLD[key]


def _ray_task(
    holder: list[Any], task: BenchTask, args: tuple[Any, ...]
) -> tuple[int, list[dict[str, Any]]]:
    return task.index, run_task(_ray_world(holder), task, *args)


def _ray(
    payload: tuple[str, Any],
    tasks: Sequence[BenchTask],
    args: tuple[Any, ...],
    jobs: int,
    address: str | None,
) -> Results:
    try:
        import ray
    except ImportError:
        raise MissingDependencyError(
            "--executor ray needs Ray: pip install 'apmdp[cluster]'"
        ) from None
    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
        holder = [ray.put(payload)]  # nested in a list: workers fetch and cache it themselves
        pending = [remote.remote(holder, t, args) for t in tasks]
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    yield ray.get(ref)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    finally:
        if started:
            ray.shutdown()


@dataclass(frozen=True)
class Execution:
    """How a run's tasks are planned and where: the same for every task.

    Attributes:
        methods: the planners, run in this order on every task.
        objective: the planners' objective.
        options: further keyword options of :func:`apmdp.plan` (the same for all methods).
        jobs: parallel workers (``processes``: processes; ``ray`` without ``address``: the
            CPUs of the local Ray instance). ``jobs=1`` with ``processes`` runs in this
            process.
        executor: ``"processes"`` or ``"ray"``.
        address: the address of an existing Ray cluster (``ray`` only).
        world_spec: the world's spec (see :func:`~apmdp.bench.worldspec.load_world`):
            workers rebuild the world from it; without it they get the world's file data.
        repeat: plan each task this many times per method and keep the fastest time.
        slip: the slip every method plans with (``None``: the world's own).
    """

    methods: tuple[str, ...]
    objective: str
    options: Mapping[str, Any] = field(default_factory=dict)
    jobs: int = 1
    executor: str = "processes"
    address: str | None = None
    world_spec: str | None = None
    repeat: int = 1
    slip: float | None = None


def execute(world: Any, tasks: Sequence[BenchTask], how: Execution) -> Results:
    """Run ``tasks`` and yield ``(task_index, rows)`` as each task finishes.

    Args:
        world: the world.
        tasks: the tasks to run.
        how: the methods, objective, options, workers and executor.

    Raises:
        InvalidArgumentError: a bad executor, ``jobs``, ``address`` or ``repeat``.
        MissingDependencyError: ``ray`` is asked for but not installed.
    """
    executor, jobs, address, repeat = how.executor, how.jobs, how.address, how.repeat
    if executor not in EXECUTORS:
        raise InvalidArgumentError(
            f"executor is {executor!r}, expected one of {', '.join(EXECUTORS)}"
        )
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InvalidArgumentError(f"jobs is {jobs!r}, expected a positive int")
    if address is not None and executor != "ray":
        raise InvalidArgumentError(f"address {address!r} given but the executor is {executor!r}")
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise InvalidArgumentError(f"repeat is {repeat!r}, expected a positive int")
    args = (tuple(how.methods), how.objective, dict(how.options), repeat, how.slip)
    if executor == "ray":
        return _ray(_payload(world, how.world_spec), tasks, args, jobs, address)
    if jobs == 1:
        return _serial(world, tasks, args)
    return _processes(_payload(world, how.world_spec), tasks, args, jobs)
