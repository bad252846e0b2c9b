"""Formula progression and the stutter test, the two steps of apmdp's own translator.

``progress(f, a)`` is the obligation left for the rest of the word after a position
labelled ``a``: ``a w |= f`` iff ``w |= progress(f, a)``. ``holds_constant(f, a)`` decides
``a^omega |= f``. Both work on negation normal form (:func:`nnf`), which progression
preserves, so the simplifying constructors keep the residuals small and canonical.
"""

from __future__ import annotations

from collections.abc import Callable, Set

from apmdp.ltl.formula import (
    FALSE,
    TRUE,
    And,
    F,
    Formula,
    G,
    M,
    Not,
    Or,
    R,
    U,
    W,
    X,
)

__all__ = ["holds_constant", "nnf", "progress"]


def nnf(f: Formula) -> Formula:
    """The negation normal form: ``!`` only on propositions, no ``<->`` (cached)."""
    cached = f._nnf
    if cached is None:
        # Children first, so that each step below recurses one level only.
        for node in f.subformulas():
            if node._nnf is None:
                object.__setattr__(node, "_nnf", _nnf(node, False))
            _neg(node)
        cached = f._nnf
        assert cached is not None
    return cached


_NEG_CACHE: dict[Formula, Formula] = {}


def _neg(f: Formula) -> Formula:
    """The negation normal form of ``!f`` (cached)."""
    r = _NEG_CACHE.get(f)
    if r is None:
        r = _NEG_CACHE[f] = _nnf(f, True)
    return r


def _nnf(f: Formula, negate: bool) -> Formula:
    op, a = f.op, f.args
    if not negate:
        if op in ("true", "false", "ap"):
            return f
        if op == "!":
            return _neg(a[0])
        if op == "<->":
            x, y = nnf(a[0]), nnf(a[1])
            nx, ny = _neg(a[0]), _neg(a[1])
            return Or(And(x, y), And(nx, ny))
        return _rebuild_nnf(op, tuple(nnf(x) for x in a))
    if op == "true":
        return FALSE
    if op == "false":
        return TRUE
    if op == "ap":
        return Not(f)
    if op == "!":
        return nnf(a[0])
    if op == "<->":
        x, y = nnf(a[0]), nnf(a[1])
        nx, ny = _neg(a[0]), _neg(a[1])
        return Or(And(x, ny), And(nx, y))
    neg = tuple(_neg(x) for x in a)
    if op == "&":
        return Or(*neg)
    if op == "|":
        return And(*neg)
    if op == "X":
        return X(neg[0])
    if op == "F":
        return G(neg[0])
    if op == "G":
        return F(neg[0])
    if op == "U":  # !(a U b) = !a R !b
        return R(neg[0], neg[1])
    if op == "R":
        return U(neg[0], neg[1])
    if op == "W":  # !(a W b) = !a M !b
        return M(neg[0], neg[1])
    if op == "M":
        return W(neg[0], neg[1])
    raise AssertionError(op)


_NNF_BUILD: dict[str, Callable[..., Formula]] = {
    "&": And,
    "|": Or,
    "X": X,
    "F": F,
    "G": G,
    "U": U,
    "R": R,
    "W": W,
    "M": M,
}


def _rebuild_nnf(op: str, args: tuple[Formula, ...]) -> Formula:
    builder = _NNF_BUILD[op]
    return builder(*args)


def progress(f: Formula, letter: Set[str], memo: dict[Formula, Formula] | None = None) -> Formula:
    """Progress a formula through one position labelled ``letter``.

    Args:
        f: a formula; one not in negation normal form is first put in it (:func:`nnf`,
            cached, and the identity on NNF formulas).
        letter: the names true at the position.
        memo: a cache for this letter (shared across calls with the same letter).

    Returns:
        The residual formula, in negation normal form.
    """
    if memo is None:
        memo = {}
    return _progress(nnf(f), letter, memo)


def _progress(f: Formula, letter: Set[str], memo: dict[Formula, Formula]) -> Formula:
    r = memo.get(f)
    if r is not None:
        return r
    op, a = f.op, f.args
    if op == "ap":
        r = TRUE if f.name in letter else FALSE
    elif op == "true" or op == "false":
        r = f
    elif op == "!":
        r = FALSE if a[0].name in letter else TRUE
    elif op == "&":
        parts = []
        for x in a:
            px = _progress(x, letter, memo)
            if px is FALSE:
                r = FALSE
                break
            parts.append(px)
        else:
            r = And(*parts)
    elif op == "|":
        parts = []
        for x in a:
            px = _progress(x, letter, memo)
            if px is TRUE:
                r = TRUE
                break
            parts.append(px)
        else:
            r = Or(*parts)
    elif op == "X":
        r = a[0]
    elif op == "F":
        r = Or(_progress(a[0], letter, memo), f)
    elif op == "G":
        r = And(_progress(a[0], letter, memo), f)
    elif op == "U" or op == "W":
        r = Or(_progress(a[1], letter, memo), And(_progress(a[0], letter, memo), f))
    elif op == "R" or op == "M":
        r = And(_progress(a[1], letter, memo), Or(_progress(a[0], letter, memo), f))
    else:
        raise AssertionError(f"progress needs negation normal form, got {op!r}")
    memo[f] = r
    return r


def holds_constant(f: Formula, letter: Set[str], memo: dict[Formula, bool] | None = None) -> bool:
    """Whether the constant word ``letter^omega`` satisfies ``f`` (any formula).

    On a constant word every suffix is the same word, so ``X a``, ``F a`` and ``G a`` mean
    ``a``, ``a U b`` and ``a R b`` mean ``b``, ``a W b`` means ``a | b`` and ``a M b``
    means ``a & b``.
    """
    if memo is None:
        memo = {}
    return _const(f, letter, memo)


def _const(f: Formula, letter: Set[str], memo: dict[Formula, bool]) -> bool:
    r = memo.get(f)
    if r is not None:
        return r
    op, a = f.op, f.args
    if op == "ap":
        r = f.name in letter
    elif op == "true":
        r = True
    elif op == "false":
        r = False
    elif op == "!":
        r = not _const(a[0], letter, memo)
    elif op == "&":
        r = all(_const(x, letter, memo) for x in a)
    elif op == "|":
        r = any(_const(x, letter, memo) for x in a)
    elif op == "<->":
        r = _const(a[0], letter, memo) == _const(a[1], letter, memo)
    elif op in ("X", "F", "G"):
        r = _const(a[0], letter, memo)
    elif op in ("U", "R"):
        r = _const(a[1], letter, memo)
    elif op == "W":
        r = _const(a[0], letter, memo) or _const(a[1], letter, memo)
    elif op == "M":
        r = _const(a[0], letter, memo) and _const(a[1], letter, memo)
    else:
        raise AssertionError(op)
    memo[f] = r
    return r
