"""Exact LTL semantics on ultimately periodic words ``u v^omega`` (the test oracle).

The word has positions ``0 .. len(u) + len(v) - 1``; the successor of the last one is
``len(u)``. Every subformula gets one truth value per position, all positions at once:
a column is an int whose bits are the positions, so ``& | !`` are single int operations
and the until-like operators are one carry-propagating addition each (no iteration to a
fixpoint, no loop over positions).

The columns cover the word with its loop unrolled once more, ``u v v``: position ``i`` is
bit ``N - 1 - i`` (``N = |u| + 2|v|``, time runs towards bit 0). Every operator reads the
values at later positions only, and within ``|v|`` steps of the first copy's end every
suffix of the lasso has occurred, so the first copy (``u v``) is exact when the operators
end the unrolled word with their fixpoint's default (false for ``F U M``, true for
``G W R``); the second copy is then overwritten with the first copy's loop values.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from apmdp.errors import AlphabetError
from apmdp.ltl.formula import Formula

__all__ = ["holds", "holds_columns", "holds_everywhere"]


def _letters(word: Iterable[Iterable[str]], what: str) -> list[frozenset[str]]:
    out = []
    for i, letter in enumerate(word):
        if isinstance(letter, str):
            raise AlphabetError(
                f"{what} letter {i} is the string {letter!r}; a letter is a set of names"
            )
        try:
            out.append(frozenset(letter))
        except TypeError as exc:
            raise AlphabetError(f"{what} letter {i} ({letter!r}) is not a set of names") from exc
    return out


def _until(a: int, b: int, weak: bool) -> int:
    """The column ``v`` with ``v_i = b_i | (a_i & v_{i+1})``, ``v_N = weak``.

    Bit 0 is the last position, so a run of ``a`` leading back (in time) from a ``b``
    position is a run of set bits just above a ``b`` bit: adding that ``b`` bit at the
    run's bottom carries through the run, which the exclusive or then reads off.
    """
    if weak:
        b |= a & 1
    s = a & ~b
    return b | (((s + ((b << 1) & s)) ^ s) & s)


def _evaluate(formula: Formula, column: Mapping[str, int], n: int, loop: int) -> int:
    """The column of ``formula`` over the unrolled word of ``n = |u| + 2|v|`` positions."""
    full = (1 << n) - 1
    low = (1 << loop) - 1
    vals: dict[Formula, int] = {}
    for node in formula.subformulas():
        op, args = node.op, node.args
        if op == "ap":
            assert node.name is not None
            vals[node] = column.get(node.name, 0)
            continue
        if op == "true" or op == "false":
            vals[node] = full if op == "true" else 0
            continue
        x = vals[args[0]]
        if op == "!":
            v = full ^ x
        elif op == "&":
            for a in args[1:]:
                x &= vals[a]
            v = x
        elif op == "|":
            for a in args[1:]:
                x |= vals[a]
            v = x
        elif op == "<->":
            v = full ^ (x ^ vals[args[1]])
        else:
            if op == "X":  # the last position's successor is the second copy's first
                v = ((x << 1) & full) | ((x >> (loop - 1)) & 1)
            elif op == "F":
                v = _until(full, x, False)
            elif op == "G":
                v = _until(x, 0, True)
            else:
                y = vals[args[1]]
                if op == "U" or op == "W":
                    v = _until(x, y, op == "W")
                else:  # a R b = b W (a & b), a M b = b U (a & b)
                    v = _until(y, x & y, op == "R")
            v = (v & ~low) | ((v >> loop) & low)  # the second copy repeats the loop
        vals[node] = v
    return vals[formula]


def _unrolled(bits: Sequence[bool], loop: int) -> int:
    """The column of a proposition given at positions ``u v`` (first position the top)."""
    out = 0
    for b in bits:
        out = (out << 1) | bool(b)
    tail = out & ((1 << loop) - 1)
    return (out << loop) | tail


def holds_everywhere(
    formula: Formula, prefix: Sequence[Iterable[str]], loop: Sequence[Iterable[str]]
) -> list[bool]:
    """Truth of ``formula`` at every position of ``prefix loop^omega``.

    Args:
        formula: the formula.
        prefix: the finite part ``u`` (letters: sets of true proposition names).
        loop: the repeated part ``v``; must not be empty.

    Returns:
        One truth value per position ``0 .. len(prefix) + len(loop) - 1``.

    Raises:
        AlphabetError: if ``loop`` is empty or a letter is not a set of names.
    """
    head, tail = _letters(prefix, "prefix"), _letters(loop, "loop")
    if not tail:
        raise AlphabetError("the loop of a lasso word must not be empty")
    word, n_loop = head + tail, len(tail)
    column = {p: _unrolled([p in letter for letter in word], n_loop) for p in formula.propositions}
    v = _evaluate(formula, column, len(word) + n_loop, n_loop)
    return [bool((v >> (len(word) + n_loop - 1 - i)) & 1) for i in range(len(word))]


def holds(formula: Formula, prefix: Sequence[Iterable[str]], loop: Sequence[Iterable[str]]) -> bool:
    """Whether ``prefix loop^omega`` satisfies ``formula`` (at its first position).

    Args:
        formula: the formula (a :class:`Formula`; parse text with ``apmdp.ltl.parse``).
        prefix: the finite part ``u``: a sequence of letters, each a set of true names.
        loop: the repeated part ``v``; must not be empty.

    Returns:
        The truth value at position 0.

    Raises:
        AlphabetError: if ``loop`` is empty or a letter is not a set of names.
    """
    return holds_everywhere(formula, prefix, loop)[0]


def holds_columns(
    formula: Formula, columns: Mapping[str, npt.NDArray[np.bool_]], loop_start: int
) -> bool:
    """:func:`holds` on a word given per proposition (the plan check's form).

    Args:
        formula: the formula.
        columns: for each proposition of ``formula``, its truth at the positions
            ``0 .. n - 1`` of ``u v`` (bool arrays of one length ``n``; a proposition
            left out is false everywhere).
        loop_start: the first position of the loop ``v`` (``0 <= loop_start < n``).

    Raises:
        AlphabetError: on columns of different or zero lengths, or a bad ``loop_start``.
    """
    lengths = {len(c) for c in columns.values()}
    if len(lengths) > 1:
        raise AlphabetError(f"the columns have different lengths {sorted(lengths)}")
    n = lengths.pop() if lengths else loop_start + 1  # no proposition: any word will do
    if not 0 <= loop_start < n:
        raise AlphabetError(f"loop_start {loop_start} is not in 0..{n - 1}")
    loop = n - loop_start
    pad = -n % 8
    column = {}
    for p, c in columns.items():
        top = int.from_bytes(np.packbits(np.asarray(c, dtype=bool)).tobytes(), "big") >> pad
        column[p] = (top << loop) | (top & ((1 << loop) - 1))
    return bool(_evaluate(formula, column, n + loop, loop) >> (n + loop - 1))
