"""Minimal boolean formulas for sets of letters (automaton guards).

A guard is a set of letters of an alphabet; as a formula it must be true on those letters
and false on the alphabet's other letters, while valuations that are no letter of the
alphabet are don't-cares (two rooms are never true together, so ``red_room`` alone
suffices). The result is a minimum sum of products: fewest cubes, then fewest literals.

Exact while the search stays within a work budget: the prime implicants through an
on-letter ``m`` are the minimal hitting sets of the sets of propositions on which ``m``
differs from each off-letter (a cube through ``m`` excludes an off-letter iff it fixes a
proposition where the two differ), found by Berge's incremental algorithm; then a
minimum cover by an exact search over covers of increasing size. Past the budgets
(:data:`_PRIME_BUDGET`, :data:`_COVER_BUDGET`) the result is still exact as a guard (true
on every on-letter, false on every off-letter) but may not be minimum: greedily expanded
cubes, greedily covered. The work depends on the number of letters, never on 2^n. Under
an active deadline (:func:`apmdp.ltl.budget.running`) the search checks it as it goes.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
from itertools import combinations
from math import comb

from apmdp.ltl.budget import tick
from apmdp.ltl.formula import FALSE, TRUE, And, Formula, Not, Or, prop

__all__ = ["minimal_dnf"]

#: Most set operations the prime search may spend (all on-letters together).
_PRIME_BUDGET = 200_000
#: Most candidate covers the exact cover search may try for one cover size.
_COVER_BUDGET = 20_000

_Cube = tuple[int, int]  # (care mask, values on the cared-for bits)


def minimal_dnf(
    propositions: Sequence[str], on: Collection[frozenset[str]], off: Collection[frozenset[str]]
) -> Formula:
    """A minimum sum of products true on every ``on`` letter and false on every ``off`` one.

    Args:
        propositions: the names the formula may use (letters are projected onto them).
        on: letters where the formula must hold.
        off: letters where it must not; any other valuation is a don't-care.

    Returns:
        ``true``, ``false`` or an ``|`` of ``&``s of literals.

    Raises:
        ValueError: if a letter is both in ``on`` and ``off`` (after projection).
    """
    letters = [*on, *off]
    # A name true in every letter or in none never separates on from off: leave it out.
    props = tuple(
        p
        for p in sorted(set(propositions))
        if any(p in x for x in letters) and not all(p in x for x in letters)
    )
    index = {p: i for i, p in enumerate(props)}

    def code(letter: frozenset[str]) -> int:
        return sum(1 << index[p] for p in letter if p in index)

    on_codes = sorted({code(x) for x in on})
    off_codes = sorted({code(x) for x in off})
    clash = set(on_codes) & set(off_codes)
    if clash:
        bad = sorted(p for p in props if (next(iter(clash)) >> index[p]) & 1)
        raise ValueError(f"letter {{{', '.join(bad)}}} is both inside and outside the guard")
    if not on_codes:
        return FALSE
    if not off_codes:
        return TRUE
    full = (1 << len(props)) - 1

    def valid(cube: _Cube) -> bool:
        care, value = cube
        return all((o & care) != value for o in off_codes)

    primes = _all_primes(on_codes, off_codes, full)
    if primes is None:
        primes = sorted({_greedy_expand(c, full, valid) for c in on_codes})
    cover = _minimum_cover(primes, on_codes)
    return _to_formula(cover, props)


def _minimal_sets(sets: Collection[int]) -> list[int]:
    """The inclusion-minimal bit sets of ``sets``, fewest bits first."""
    kept: list[int] = []
    for s in sorted(sets, key=lambda x: (x.bit_count(), x)):
        if not any(k & s == k for k in kept):
            kept.append(s)
    return kept


def _all_primes(on_codes: list[int], off_codes: list[int], full: int) -> list[_Cube] | None:
    """Every prime implicant through an on-letter, or None past :data:`_PRIME_BUDGET`.

    For an on-letter ``m``, a cube through ``m`` fixing the bits ``care`` (to ``m``'s
    values) excludes off-letter ``o`` iff ``care`` meets ``m ^ o``: the primes through
    ``m`` are the minimal hitting sets of the sets ``m ^ o``.
    """
    work = 0
    primes: set[_Cube] = set()
    for m in on_codes:
        tick()
        family = _minimal_sets({(m ^ o) & full for o in off_codes})
        work += len(family) * len(family)
        # Bits in every set are each a hitting set alone, and no other minimal hitting set
        # holds them: take them out first (with exclusive names, such as rooms or cells,
        # every set is {m's name, the off-letter's name}, and this is all the work).
        common = full
        for d in family:
            common &= d
        bits = common
        while bits:
            bit = bits & -bits
            bits ^= bit
            primes.add((bit, m & bit))
        if common:
            rest = [d & ~common for d in family]
            if not all(rest):
                continue  # some set lies inside the common bits: no other hitting set
            family = _minimal_sets(set(rest))
        # A set of one bit forces that bit into every hitting set (and, the sets being
        # minimal, no other set holds it).
        forced = 0
        for d in family:
            if not d & (d - 1):
                forced |= d
        hitting = [forced]
        for d in family:
            if d & forced:
                continue
            grown: set[int] = set()
            for h in hitting:
                if h & d:
                    grown.add(h)
                    continue
                bits = d
                while bits:
                    bit = bits & -bits
                    bits ^= bit
                    grown.add(h | bit)
            work += len(grown) * (len(hitting) + 1)
            if work > _PRIME_BUDGET:
                return None
            hitting = _minimal_sets(grown)
        primes.update((h, m & h) for h in hitting)
    return sorted(primes)


def _greedy_expand(code: int, full: int, valid: Callable[[_Cube], bool]) -> _Cube:
    care, value = full, code
    bit = 1
    while bit <= full:
        if care & bit:
            up = (care & ~bit, value & ~bit)
            if valid(up):
                care, value = up
        bit <<= 1
    return care, value


def _covers(cube: _Cube, code: int) -> bool:
    return (code & cube[0]) == cube[1]


def _cost(cubes: Sequence[_Cube]) -> tuple[int, int]:
    return len(cubes), sum(c[0].bit_count() for c in cubes)


def _minimum_cover(primes: list[_Cube], on_codes: list[int]) -> list[_Cube]:
    """Fewest cubes, then fewest literals, covering every on-code (exact within budget)."""
    # Bit i of a prime's mask: it covers on_codes[i].
    masks = [sum(1 << i for i, c in enumerate(on_codes) if _covers(p, c)) for p in primes]
    everything = (1 << len(on_codes)) - 1
    # Greedy cover first (an upper bound and the fallback).
    remaining = everything
    greedy: list[_Cube] = []
    while remaining:
        j = max(
            range(len(primes)),
            key=lambda i: ((masks[i] & remaining).bit_count(), -primes[i][0].bit_count(), i),
        )
        greedy.append(primes[j])
        remaining &= ~masks[j]
    best_cover = sorted(greedy)
    # Essential primes (the only one covering some on-code), then an exact search over
    # the rest with fewer cubes while it stays small.
    essential = set()
    for i in range(len(on_codes)):
        having = [j for j, mk in enumerate(masks) if (mk >> i) & 1]
        if len(having) == 1:
            essential.add(having[0])
    base = [primes[j] for j in sorted(essential)]
    rest = everything
    for j in essential:
        rest &= ~masks[j]
    if not rest:
        return sorted(base) if _cost(base) <= _cost(best_cover) else best_cover
    candidates = [j for j in range(len(primes)) if j not in essential and masks[j] & rest]
    for k in range(1, len(best_cover) - len(base) + 1):
        if comb(len(candidates), k) > _COVER_BUDGET:
            break
        tick()
        found: list[list[_Cube]] = []
        for extra in combinations(candidates, k):
            got = 0
            for j in extra:
                got |= masks[j]
            if got & rest == rest:
                found.append([primes[j] for j in extra])
        if found:
            cover = sorted(base + min(found, key=_cost))
            return cover if _cost(cover) <= _cost(best_cover) else best_cover
    return best_cover


def _to_formula(cubes: list[_Cube], props: tuple[str, ...]) -> Formula:
    terms = []
    for care, value in cubes:
        lits = []
        for i, p in enumerate(props):
            if (care >> i) & 1:
                lits.append(prop(p) if (value >> i) & 1 else Not(prop(p)))
        terms.append(And(*lits))
    return Or(*terms)
