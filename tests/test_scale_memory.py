"""Memory bounds that matter at scale: dropped labellings are freed, not kept by caches."""

from __future__ import annotations

import gc
import weakref

import apmdp
from apmdp import worlds
from apmdp.plan import context


def test_dropped_labellings_are_freed(monkeypatch) -> None:
    from apmdp.env import labels

    # One labelling's bytes: both caches keep their two, the planner's drops and collects.
    w = worlds.grid(3, 3, 2, 4)
    monkeypatch.setattr(labels, "_LETTER_CACHE_BYTES", 1)
    monkeypatch.setattr(context, "LABELLING_BYTES", 4 * w.n_cells)
    refs = []
    for room in (3, 5, 7, 9, 11, 13):
        task = f"F (room_{room} & F room_{room + 1})"
        refs.append(weakref.ref(w.letters([f"room_{room}", f"room_{room + 1}"])[1]))
        assert apmdp.plan(w, task).status == "solved"
    alive = [r() is not None for r in refs]
    assert sum(alive) <= 4 and alive[-1], alive  # 2 per cache at most, without a gc.collect
    gc.collect()
    assert sum(r() is not None for r in refs) <= 2
