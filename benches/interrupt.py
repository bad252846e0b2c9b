"""Ctrl-C latency of a large P-MDP plan: SIGINT at 10 moments, time to KeyboardInterrupt.

Builds the 10^7-cell world of ``benches/scaling.py`` (``grid:20x20x10:50``) once, runs the
uninterrupted ``apmdp.plan(world, TASK, method="pmdp")`` twice as the baseline (the faster
run's duration T and its phases: translate, product build, solve), then plans again MOMENTS
times; in run i a helper thread sends SIGINT to this process (``os.kill``, as a terminal's
Ctrl-C does) (i + 0.5) / MOMENTS of the way through T, and the main thread measures the
time from the signal to the ``KeyboardInterrupt`` it catches. A run that ends before its
moment (the machine's load varies) sets T to its own duration and is retried. Every
moment's phase is read off the baseline's timeline, scaled to T. Prints the table, the
maximum, and the maximum as a ratio of the target (1 s). Memory: the 10^7 plan peaks at
about 5 GB; run one at a time.

``--gaps`` instead plans once with the core's poll hook and prints the longest stretches
between two consecutive polls of the core (Python code between core calls included): a
timing-free view of where a signal would wait longest.

Usage: python benches/interrupt.py [--world grid:20x20x10:50] [--task "F (room_4000 & F room_1)"]
       [--moments 10] [--json FILE] [--gaps]
"""

from __future__ import annotations

import argparse
import gc
import itertools
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import apmdp
from apmdp.bench.files import write_json_atomic
from apmdp.bench.worldspec import load_world

WORLD = "grid:20x20x10:50"  # benches/scaling.py's 10^7-cell world
TASK = "F (room_4000 & F room_1)"  # the far corner of the top floor, then room 1
TARGET_S = 1.0


def phases(stats: Any) -> list[tuple[str, float, float]]:
    """The baseline's phases as (name, start, end) seconds from the call."""
    out, t = [], 0.0
    for name in ("translate", "build", "solve", "extract", "check"):
        d = float(stats.seconds.get(name, 0.0))
        out.append((name, t, t + d))
        t += d
    return out


def phase_at(timeline: list[tuple[str, float, float]], t: float) -> str:
    for name, a, b in timeline:
        if a <= t < b:
            return {"build": "build (product)"}.get(name, name)
    return "after"


def trial(world: Any, task: str, delay: float) -> dict[str, Any]:
    """Plan, with SIGINT sent ``delay`` seconds in; the signal-to-exception latency."""
    done = threading.Event()
    sent: list[float] = []

    def killer() -> None:
        if not done.wait(delay):
            sent.append(time.perf_counter())
            os.kill(os.getpid(), signal.SIGINT)

    t0 = time.perf_counter()
    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    caught = None
    try:
        apmdp.plan(world, task, method="pmdp")
        done.set()
        thread.join()
    except KeyboardInterrupt:
        caught = time.perf_counter()
        done.set()
        thread.join()
    gc.collect()
    if caught is None or not sent:
        took = time.perf_counter() - t0
        return {"planned_s": delay, "sent_s": None, "latency_s": None, "took_s": took}
    return {"planned_s": delay, "sent_s": sent[0] - t0, "latency_s": caught - sent[0]}


def gaps(world: Any, task: str, top: int) -> None:
    from apmdp import _core

    stamps: list[float] = []
    _core._set_poll_hook(lambda n: stamps.append(time.perf_counter()))
    t0 = time.perf_counter()
    try:
        apmdp.plan(world, task, method="pmdp")
    finally:
        _core._set_poll_hook(None)
    t1 = time.perf_counter()
    marks = [t0, *stamps, t1]
    spans = sorted(((b - a, a - t0) for a, b in itertools.pairwise(marks)), reverse=True)
    print(f"{len(stamps)} polls in {t1 - t0:.2f} s (with the hook re-attaching at every poll)")
    print("| gap (ms) | starts at (s) |")
    print("| ---: | ---: |")
    for g, at in spans[:top]:
        print(f"| {g * 1000:.1f} | {at:.3f} |")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--world", default=WORLD)
    p.add_argument("--task", default=TASK)
    p.add_argument("--moments", type=int, default=10)
    p.add_argument("--json", type=Path, help="also write the results to this file")
    p.add_argument("--gaps", action="store_true", help="longest stretches between polls")
    a = p.parse_args(argv)
    signal.signal(signal.SIGINT, signal.default_int_handler)

    t = time.perf_counter()
    world = load_world(a.world)
    world.to_mdp()
    print(f"world {a.world}: {world.n_cells} cells, built in {time.perf_counter() - t:.1f} s")
    if a.gaps:
        gaps(world, a.task, 15)
        return 0
    # The baseline: the faster of two runs (the first one also fills the world's caches).
    total, base = float("inf"), None
    for _ in range(2):
        t = time.perf_counter()
        res = apmdp.plan(world, a.task, method="pmdp")
        if time.perf_counter() - t < total:
            total, base = time.perf_counter() - t, res
        del res
        gc.collect()
    assert base is not None
    timeline = phases(base.stats)
    sizes = base.stats.sizes
    print(
        f"baseline: {a.task!r} {base.status}, {base.length} moves, "
        f"{sizes.get('product_states')} product states, {total:.2f} s "
        + ", ".join(f"{n} {b - s:.2f} s" for n, s, b in timeline if b > s)
    )
    gc.collect()

    rows = []
    span = total  # the fastest uninterrupted run seen so far (the machine's load varies)
    for i in range(a.moments):
        for _ in range(3):  # a run that finished before its moment is retried, re-spread
            delay = (i + 0.5) / a.moments * span
            r = trial(world, a.task, delay)
            if r["latency_s"] is not None:
                break
            span = min(span, r["took_s"])
        r["phase"] = phase_at(timeline, (r["sent_s"] or delay) * total / span)
        r["fraction"] = (r["sent_s"] or delay) / span
        rows.append(r)
        lat = "-" if r["latency_s"] is None else f"{r['latency_s'] * 1000:.1f}"
        print(f"  moment {i + 1}: SIGINT at {delay:.2f} s ({r['phase']}): {lat} ms", flush=True)

    print()
    print("| # | SIGINT at (s) | of T | phase | latency (ms) |")
    print("| ---: | ---: | ---: | --- | ---: |")
    for i, r in enumerate(rows):
        at = r["sent_s"] if r["sent_s"] is not None else r["planned_s"]
        lat = "finished first" if r["latency_s"] is None else f"{r['latency_s'] * 1000:.1f}"
        print(f"| {i + 1} | {at:.2f} | {r['fraction']:.0%} | {r['phase']} | {lat} |")
    measured = [r["latency_s"] for r in rows if r["latency_s"] is not None]
    worst = max(measured) if measured else float("nan")
    print()
    print(
        f"max latency {worst * 1000:.1f} ms over {len(measured)} moments; "
        f"max / target ({TARGET_S:.0f} s) = {worst / TARGET_S:.3f}: "
        + ("met" if worst < TARGET_S else "NOT met")
    )
    if a.json:
        doc = {
            "world": a.world,
            "task": a.task,
            "baseline_seconds": total,
            "phases": timeline,
            "moments": rows,
            "max_latency_s": worst,
            "target_s": TARGET_S,
        }
        write_json_atomic(a.json, doc)
    return 0 if worst < TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
