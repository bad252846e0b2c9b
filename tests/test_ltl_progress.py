"""Progression (the translator's, returned as a formula) and the bounded LTL caches."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from apmdp.ltl import formula, holds, parse, progress, random_formula, to_automaton, translate
from apmdp.ltl.lru import Lru
from apmdp.ltl.progression import holds_constant

LETTERS = [frozenset(s) for s in ([], ["a"], ["b"], ["a", "b"], ["c"], ["a", "c"])]


@pytest.mark.parametrize("seed", range(60))
def test_progress_is_the_rest_of_the_word(seed: int) -> None:
    rng = np.random.default_rng(seed)
    f = random_formula(["a", "b", "c"], depth=int(rng.integers(1, 5)), rng=seed)
    first = LETTERS[int(rng.integers(len(LETTERS)))]
    prefix = [LETTERS[i] for i in rng.integers(len(LETTERS), size=int(rng.integers(0, 3)))]
    loop = [LETTERS[i] for i in rng.integers(len(LETTERS), size=int(rng.integers(1, 3)))]
    rest = progress(f, first)
    assert holds(f, [first, *prefix], loop) == holds(rest, prefix, loop)
    assert holds_constant(f, first) == holds(f, [], [first])


def test_formulas_are_freed_and_stay_unique_while_alive() -> None:
    f = parse("F (zz_free_1 & X zz_free_2)")
    assert parse("F (zz_free_1 & X zz_free_2)") is f
    key = ("ap", "zz_free_3", *())
    g = parse("G zz_free_3")
    assert formula._interned(key) is g.args[0]
    del g
    gc.collect()
    assert formula._interned(key) is None  # nothing held it: it is gone
    assert str(parse("G zz_free_3")) == "G zz_free_3"


def test_translation_caches_are_bounded() -> None:
    for i in range(50):
        to_automaton(parse(f"F (p{i} & F q{i}) & G !r{i}"))
    assert isinstance(translate._DNF_CACHE, Lru)
    assert len(translate._DNF_CACHE) <= translate._DNF_CACHE.maxsize
    info = translate._implies.cache_info()
    assert info.maxsize == translate.IMPLIES_CACHE and info.currsize <= info.maxsize


def test_lru_drops_the_least_recently_used() -> None:
    cache: Lru[str, int] = Lru(2)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1  # a is now the most recent
    cache.put("c", 3)
    assert "b" not in cache and cache.get("a") == 1 and cache.get("c") == 3
    with pytest.raises(ValueError, match="maxsize"):
        Lru(0)
