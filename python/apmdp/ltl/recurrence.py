"""The test the planners use to refuse recurrence tasks (``G F a``, patrolling).

Under the stutter semantics every formula has a meaning, but a formula that asks for
something to happen again and again (a guarantee operator ``F U M`` inside the repeated
operand of a safety operator ``G R W``, in negation normal form) only means "end where it
holds" once the robot stops; its intent is an infinite behaviour no finite plan has.
Persistence (``F G a``: "end up staying in a") and obligations (``F a & G b``) are fine.
The test is syntactic and conservative on purpose: it names the offending subformula.
"""

from __future__ import annotations

from apmdp.ltl.formula import Formula, describe
from apmdp.ltl.nnf import nnf

__all__ = ["recurrence_reason"]

_GUARANTEE = frozenset({"F", "U", "M"})


def _find(
    node: Formula,
    repeated: bool,
    outer: Formula | None,
    clean: set[tuple[Formula, bool]],
) -> tuple[Formula, Formula] | None:
    """The first (safety operator, guarantee operator) pair, or None.

    ``clean`` remembers (subformula, repeated) pairs already found free of recurrence, so
    that shared subformulas of the DAG are visited once.
    """
    if (node, repeated) in clean:
        return None
    op, a = node.op, node.args
    hit: tuple[Formula, Formula] | None = None
    if repeated and op in _GUARANTEE:
        assert outer is not None
        return outer, node
    if op == "G":
        hit = _find(a[0], True, node if not repeated else outer, clean)
    elif op == "R":  # b is the invariant that must hold repeatedly
        hit = _find(a[0], repeated, outer, clean) or _find(
            a[1], True, outer if repeated else node, clean
        )
    elif op == "W":  # a is the invariant
        hit = _find(a[0], True, outer if repeated else node, clean) or _find(
            a[1], repeated, outer, clean
        )
    else:
        for x in a:
            hit = _find(x, repeated, outer, clean)
            if hit is not None:
                break
    if hit is None:
        clean.add((node, repeated))
    return hit


def recurrence_reason(formula: Formula) -> str | None:
    """Why the planners refuse ``formula``, or None when it is a finite task.

    Args:
        formula: the task.

    Returns:
        A sentence naming the recurrence subformula, or None.
    """
    hit = _find(nnf(formula), False, None, set())
    if hit is None:
        return None
    outer, inner = hit
    return (
        f"task {describe(formula)} is a recurrence: in {describe(outer)}, the obligation "
        f"{describe(inner)} must be met again "
        "and again forever (e.g. patrolling); a plan is finite and the robot then stays, so "
        "under the stutter semantics it would only mean 'end where it holds'. State the "
        "finite goal instead (e.g. F (...))"
    )
