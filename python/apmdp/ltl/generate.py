"""Random formulas for property tests and benchmarks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from apmdp.errors import InvalidArgumentError
from apmdp.ltl.formula import BINARY, FALSE, TRUE, UNARY, Formula, prop

__all__ = ["OPERATORS", "random_formula"]

#: Every operator :func:`random_formula` can draw.
OPERATORS: tuple[str, ...] = (*UNARY, *BINARY)


def random_formula(
    propositions: Sequence[str],
    *,
    depth: int = 4,
    rng: int | np.random.Generator | None = None,
    operators: Sequence[str] | None = None,
    leaf_probability: float = 0.2,
) -> Formula:
    """Draw a random formula (after simplification it may be smaller than ``depth``).

    Args:
        propositions: the names to draw leaves from (non-empty).
        depth: the largest operator nesting depth (0: a single proposition).
        rng: a seed or generator.
        operators: the operators to draw (default :data:`OPERATORS`).
        leaf_probability: chance that an inner position becomes a leaf early.

    Returns:
        The formula.

    Raises:
        InvalidArgumentError: on no propositions, a negative depth or an unknown operator.
    """
    names = list(propositions)
    if not names or any(not isinstance(p, str) for p in names):
        raise InvalidArgumentError(f"random_formula needs proposition names, got {names!r}")
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
        raise InvalidArgumentError(f"depth must be a non-negative int, got {depth!r}")
    ops = list(OPERATORS if operators is None else operators)
    unknown = [o for o in ops if o not in UNARY and o not in BINARY]
    if unknown or not ops:
        raise InvalidArgumentError(f"unknown operators {unknown!r}; choose from {OPERATORS}")
    if not 0.0 <= leaf_probability <= 1.0:
        raise InvalidArgumentError(f"leaf_probability must be in [0, 1], got {leaf_probability}")
    gen = np.random.default_rng(rng)
    atoms = [prop(p) for p in names]

    def draw(d: int) -> Formula:
        if d == 0 or gen.random() < leaf_probability:
            r = gen.random()
            if r < 0.03:
                return TRUE
            if r < 0.06:
                return FALSE
            return atoms[int(gen.integers(len(atoms)))]
        op = ops[int(gen.integers(len(ops)))]
        if op in UNARY:
            return UNARY[op](draw(d - 1))
        return BINARY[op](draw(d - 1), draw(d - 1))

    return draw(depth)
