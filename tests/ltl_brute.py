"""Brute-force references for the LTL tests: the minimum sum of products of a guard."""

from __future__ import annotations

import itertools


def min_cover_cost(n: int, on: set[int], off: set[int]) -> tuple[int, int]:
    """Fewest cubes, then fewest literals, of a formula over ``n`` names true on ``on``.

    Letters are ints (bit i: name i); the formula must be false on ``off`` and may be
    anything on the other valuations (don't cares). Every cube is enumerated (3^n).
    """
    cubes = []
    for spec in itertools.product((0, 1, 2), repeat=n):  # 2 = don't care
        pts = {
            v
            for v in range(1 << n)
            if all(s == 2 or ((v >> i) & 1) == s for i, s in enumerate(spec))
        }
        if not pts & off and pts & on:
            cubes.append((frozenset(pts & on), sum(s != 2 for s in spec)))
    for k in range(len(on) + 1):
        best = None
        for combo in itertools.combinations(cubes, k):
            if on <= set().union(*(c[0] for c in combo)):
                cost = sum(c[1] for c in combo)
                best = cost if best is None else min(best, cost)
        if best is not None:
            return k, best
    raise AssertionError("no cover: an on-letter is also off")
