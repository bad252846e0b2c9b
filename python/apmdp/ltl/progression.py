"""Formula progression and the stutter test, as formulas (the translator's two steps).

``progress(f, a)`` is the obligation left for the rest of the word after a position
labelled ``a``: ``a w |= f`` iff ``w |= progress(f, a)``. ``holds_constant(f, a)`` decides
``a^omega |= f``. Both are the translator's own (:mod:`apmdp.ltl.translate`, one
implementation of the semantics), on the negation normal form (:func:`nnf`), with the
residual returned as a formula: the disjunction of its canonical DNF's terms.
"""

from __future__ import annotations

from collections.abc import Set

from apmdp.ltl.formula import Formula
from apmdp.ltl.nnf import nnf
from apmdp.ltl.translate import Dnf, const, dnf_formula, prog

__all__ = ["holds_constant", "nnf", "progress"]


def _assignment(f: Formula, letter: Set[str]) -> dict[str, bool]:
    return {p: p in letter for p in f.propositions}


def progress(f: Formula, letter: Set[str], memo: dict[Formula, Dnf] | None = None) -> Formula:
    """Progress a formula through one position labelled ``letter``.

    Args:
        f: a formula; one not in negation normal form is first put in it (:func:`nnf`,
            cached, and the identity on NNF formulas).
        letter: the names true at the position.
        memo: a cache for this letter (shared across calls with the same letter).

    Returns:
        The residual formula, in negation normal form.
    """
    g = nnf(f)
    return dnf_formula(prog(g, _assignment(g, letter), {} if memo is None else memo))


def holds_constant(f: Formula, letter: Set[str], memo: dict[Formula, bool] | None = None) -> bool:
    """Whether the constant word ``letter^omega`` satisfies ``f`` (any formula).

    On a constant word every suffix is the same word, so ``X a``, ``F a`` and ``G a`` mean
    ``a``, ``a U b`` and ``a R b`` mean ``b``, ``a W b`` means ``a | b`` and ``a M b``
    means ``a & b``.
    """
    g = nnf(f)
    return const(g, _assignment(g, letter), {} if memo is None else memo)
