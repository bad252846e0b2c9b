"""Negation normal form: ``!`` only on propositions, no ``<->``.

Progression and the stutter test (:mod:`apmdp.ltl.translate`) work on it; the
simplifying constructors keep it small. ``nnf(f)`` and ``nnf(!f)`` are kept on ``f``
(slots of the formula, freed with it).
"""

from __future__ import annotations

from apmdp.ltl.formula import FALSE, TRUE, And, F, Formula, G, M, Not, Or, R, U, W, X, rebuild

__all__ = ["nnf"]


def nnf(f: Formula) -> Formula:
    """The negation normal form: ``!`` only on propositions, no ``<->`` (cached)."""
    cached = f._nnf
    if cached is None:
        order = f.subformulas()  # children first
        pos, neg = _needed(f, order)
        for node in order:  # so that each step below recurses one level only
            if node in pos and node._nnf is None:
                object.__setattr__(node, "_nnf", _nnf(node, False))
            if node in neg:
                _neg(node)
        cached = f._nnf
        assert cached is not None
    return cached


def _needed(f: Formula, order: list[Formula]) -> tuple[set[Formula], set[Formula]]:
    """The subformulas whose form (``pos``) or negated form (``neg``) ``nnf(f)`` lacks.

    ``!x`` reads the negated form of ``x``, ``x <-> y`` both forms of both operands,
    any other operator the same form of its operands.
    """
    pos, neg = {f}, set()
    for node in reversed(order):  # parents first
        p = node in pos and node._nnf is None
        n = node in neg and node._neg is None
        if not (p or n):
            continue
        op = node.op
        for x in node.args:
            if op == "<->":
                pos.add(x)
                neg.add(x)
            elif op == "!":
                if p:
                    neg.add(x)
                if n:
                    pos.add(x)
            else:
                if p:
                    pos.add(x)
                if n:
                    neg.add(x)
    return pos, neg


def _neg(f: Formula) -> Formula:
    """The negation normal form of ``!f`` (kept on ``f``)."""
    r = f._neg
    if r is None:
        r = _nnf(f, True)
        object.__setattr__(f, "_neg", r)
    return r


def _equiv(a: Formula, b: Formula, negate: bool) -> Formula:
    """The negation normal form of ``a <-> b`` (of its negation, ``a xor b``, if negate)."""
    x, y, nx, ny = nnf(a), nnf(b), _neg(a), _neg(b)
    if negate:
        y, ny = ny, y
    return Or(And(x, y), And(nx, ny))


def _nnf(f: Formula, negate: bool) -> Formula:
    op, a = f.op, f.args
    if not negate:
        if op in ("true", "false", "ap"):
            return f
        if op == "!":
            return _neg(a[0])
        if op == "<->":
            return _equiv(a[0], a[1], False)
        return rebuild(op, tuple(nnf(x) for x in a))
    if op == "true":
        return FALSE
    if op == "false":
        return TRUE
    if op == "ap":
        return Not(f)
    if op == "!":
        return nnf(a[0])
    if op == "<->":
        return _equiv(a[0], a[1], True)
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
