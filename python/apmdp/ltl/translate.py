"""apmdp's own translator: formula progression to an exact stutter monitor.

The monitor is a deterministic machine over the alphabet's projected letters whose states
are residual formulas (negation normal form, canonically simplified). For a state psi and
letter a it records the successor ``progress(psi, a)`` and the *stay bit*
``a^omega |= psi``: a finite trace ``a_0 .. a_n`` satisfies the formula under the stutter
semantics iff the stay bit of (state before ``a_n``, ``a_n``) is set.
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

from apmdp.errors import AutomatonTooLargeError
from apmdp.ltl.budget import Deadline, running, tick
from apmdp.ltl.formula import Formula, describe, order_key
from apmdp.ltl.lru import Lru
from apmdp.ltl.nnf import nnf

__all__ = ["Monitor", "translate"]


# A residual in canonical form: a monotone DNF over *atoms* (literals and temporal
# subformulas of the NNF formula), as a set of terms, each a set of atoms, with no term a
# superset of another and no term holding a literal and its negation. Atoms are treated
# as independent variables; the minimisation that follows merges what they do not.
Term = frozenset[Formula]
Dnf = frozenset[Term]

_EMPTY_TERM: Term = frozenset()
D_TRUE: Dnf = frozenset({_EMPTY_TERM})
D_FALSE: Dnf = frozenset()


class Monitor:
    """An exact stutter monitor over letter columns.

    Attributes:
        delta: successor table ``[n_states, n_columns]`` (int64).
        stay: stay bits ``[n_states, n_columns]``: the word ends here and holds this letter.
        initial: the state before any letter.
        states: the residual of each state as a canonical DNF, when known.
    """

    __slots__ = ("_residuals", "delta", "initial", "states", "stay")

    def __init__(
        self,
        delta: npt.NDArray[np.int64],
        stay: npt.NDArray[np.bool_],
        initial: int,
        states: tuple[Dnf, ...] | None = None,
    ) -> None:
        self.delta = delta
        self.stay = stay
        self.initial = initial
        self.states = states
        self._residuals: tuple[Formula, ...] | None = None

    @property
    def residuals(self) -> tuple[Formula, ...] | None:
        """The residual formula of each state, when known (built on first use)."""
        if self._residuals is None and self.states is not None:
            self._residuals = tuple(dnf_formula(d) for d in self.states)
        return self._residuals


def implies(f: Formula, g: Formula) -> bool:
    """A sound (incomplete) syntactic test that NNF ``f`` implies NNF ``g`` at a position.

    Every rule is a valid LTL implication and each recursive call is on a smaller ``f`` or
    ``g``; a False answer only means "not shown".
    """
    if f is g or g.op == "true" or f.op == "false":
        return True
    if f.op == "true" or g.op == "false":
        return False
    return _implies(f, g)


#: Most implication tests remembered (an LRU memo: each is a pure function of the pair).
IMPLIES_CACHE = 1 << 16


@functools.lru_cache(maxsize=IMPLIES_CACHE)
def _implies(f: Formula, g: Formula) -> bool:
    fo, go = f.op, g.op
    fa, ga = f.args, g.args
    if fo == "|":
        return all(implies(x, g) for x in fa)
    if go == "&":
        return all(implies(f, y) for y in ga)
    if go == "|" and any(implies(f, y) for y in ga):
        return True
    if fo == "&" and any(implies(x, g) for x in fa):
        return True
    if go == "F":
        if implies(f, ga[0]):
            return True
        if fo in ("F", "X", "G") and implies(fa[0], g):
            return True
        if fo == "U" and implies(fa[1], g):
            return True
        if fo == "M" and (implies(fa[0], g) or implies(fa[1], g)):
            return True
    elif go == "G":
        if fo == "G" and implies(f, ga[0]):
            return True
    elif go == "X":
        if fo == "X" and implies(fa[0], ga[0]):
            return True
        if fo == "G" and implies(f, ga[0]):
            return True
    elif go == "U" or go == "W":
        if implies(f, ga[1]):
            return True
        if fo == go and implies(fa[0], ga[0]) and implies(fa[1], ga[1]):
            return True
        if go == "W" and fo == "G" and implies(fa[0], ga[0]):
            return True
    elif go == "R" or go == "M":
        if implies(f, ga[0]) and implies(f, ga[1]):
            return True
        if fo == go and implies(fa[0], ga[0]) and implies(fa[1], ga[1]):
            return True
        if go == "R" and fo == "G" and implies(fa[0], ga[1]):
            return True
    if fo == "G" and implies(fa[0], g):
        return True
    if fo in ("R", "M") and implies(fa[1], g):
        return True
    return fo in ("U", "W") and implies(fa[0], g) and implies(fa[1], g)


def _term_implies(s: Term, t: Term) -> bool:
    """Conjunction ``s`` implies conjunction ``t`` (each atom of t implied by one of s)."""
    return all(a in s or any(implies(b, a) for b in s) for a in t)


def _merge_terms(x: Term, y: Term) -> Term:
    """The reduced conjunction of two reduced conjunctions.

    Only pairs of atoms from different sides are tested (each side is already reduced),
    so conjoining one atom to a term of n atoms costs n implication tests, not n^2.
    """
    if x <= y:
        return y
    if y <= x:
        return x
    xs, ys = x - y, y - x
    drop = set()
    for mine, theirs in ((xs, ys), (ys, xs)):
        for a in mine:
            for b in theirs:
                if b in drop:
                    continue
                if implies(b, a):
                    if implies(a, b) and order_key(a) < order_key(b):
                        continue  # equivalent atoms: keep the first in order
                    drop.add(a)
                    break
    t = x | y
    return t - drop if drop else t


#: Most terms for which :func:`_absorb` looks for implied terms (quadratic in implication
#: tests), and most for which it drops superset terms (quadratic in set tests).
_IMPLIED_TERMS = 16
_SUBSET_TERMS = 256


def _absorb(terms: set[Term]) -> Dnf:
    """Canonical disjunction: drop terms that imply another term (incl. supersets).

    Absorption only shrinks the representation (it is not needed for correctness), so
    past the size limits it is done in part or skipped.
    """
    if len(terms) <= 1:
        return frozenset(terms)
    if _EMPTY_TERM in terms:
        return D_TRUE
    if len(terms) > _SUBSET_TERMS:
        return frozenset(terms)
    tick()
    strong = len(terms) <= _IMPLIED_TERMS
    kept: list[Term] = []
    for t in sorted(terms, key=lambda x: (len(x), sorted(map(order_key, x)))):
        if strong:
            if any(_term_implies(t, k) for k in kept):
                continue
            kept = [k for k in kept if not _term_implies(k, t)]
        elif any(k <= t for k in kept):
            continue
        kept.append(t)
    return frozenset(kept)


def _consistent(term: Term) -> bool:
    return all(not (a.op == "!" and a.args[0] in term) for a in term)


def d_or(a: Dnf, b: Dnf) -> Dnf:
    """Disjunction of two canonical DNFs."""
    if not a or b == D_TRUE:
        return b
    if not b or a == D_TRUE:
        return a
    if len(a) + len(b) > MAX_DNF_TERMS:
        raise _DnfTooLargeError
    return _absorb(set(a) | set(b))


#: Most disjuncts a residual may have (a product of DNFs can grow exponentially).
MAX_DNF_TERMS = 1024


class _DnfTooLargeError(Exception):
    """A residual's DNF passed :data:`MAX_DNF_TERMS` (re-raised with the formula)."""


def d_and(a: Dnf, b: Dnf) -> Dnf:
    """Conjunction of two canonical DNFs."""
    if not a or not b:
        return D_FALSE
    if a == D_TRUE:
        return b
    if b == D_TRUE:
        return a
    if len(a) * len(b) > MAX_DNF_TERMS:
        raise _DnfTooLargeError
    tick()
    out = {t for t in (_merge_terms(x, y) for x in a for y in b) if _consistent(t)}
    return _absorb(out)


#: DNFs of subformulas already expanded (bounded; a pure function of the formula).
_DNF_CACHE: Lru[Formula, Dnf] = Lru(1 << 14)
#: Boolean structure is expanded into the DNF only while it stays this small; a larger
#: ``&``/``|`` subformula is kept whole as one atom (sound: atoms are arbitrary formulas).
_EXPAND_TERMS = 64


def to_dnf(f: Formula) -> Dnf:
    """The canonical DNF of an NNF formula over its atoms (no progression)."""
    r = _DNF_CACHE.get(f)
    if r is not None:
        return r
    if f.op not in ("&", "|"):
        return _DNF_CACHE.put(f, _dnf_one(f, {}))
    memo: dict[Formula, Dnf] = {}
    for node in f.subformulas():  # children first: no deep recursion
        if node.op in ("&", "|"):
            d = _DNF_CACHE.get(node)
            memo[node] = d if d is not None else _DNF_CACHE.put(node, _dnf_one(node, memo))
    return memo[f]


def _dnf_one(f: Formula, memo: dict[Formula, Dnf]) -> Dnf:
    """DNF of one node whose ``&``/``|`` children are already in ``memo``."""
    op = f.op
    if op == "true":
        return D_TRUE
    if op == "false":
        return D_FALSE
    if op not in ("&", "|"):
        return frozenset({frozenset({f})})
    parts = [memo[x] if x.op in ("&", "|") else _dnf_one(x, memo) for x in f.args]
    size = 1
    for d in parts:
        size = size * len(d) if op == "&" else size + len(d)
    if size > _EXPAND_TERMS:
        return frozenset({frozenset({f})})  # kept whole: an atom like any other
    r = D_TRUE if op == "&" else D_FALSE
    for d in parts:
        r = d_and(r, d) if op == "&" else d_or(r, d)
    return r


class _NeedError(Exception):
    """Raised when an evaluation reads a proposition the partial letter leaves open."""

    __slots__ = ("prop",)

    def __init__(self, prop: str) -> None:
        self.prop = prop


_Assign = dict[str, bool]
_Memos = tuple[dict[Formula, Dnf], dict[Formula, bool]]


#: The operators whose truth at a position needs no progression: literals and constants.
_PRESENT = frozenset({"ap", "!", "true", "false"})


def _present(f: Formula, assign: _Assign) -> bool:
    """Truth of a literal (``a`` or ``!a``) or a constant under a (partial) letter."""
    if f.op == "true" or f.op == "false":
        return f.op == "true"
    positive = f.op == "ap"
    name = f.name if positive else f.args[0].name
    assert name is not None
    v = assign.get(name)
    if v is None:
        raise _NeedError(name)
    return v == positive


def prog(f: Formula, assign: _Assign, memo: dict[Formula, Dnf]) -> Dnf:
    """Progression of an NNF formula through a (partial) letter, as a canonical DNF.

    ``a w |= f`` iff ``w |= prog(f, a)``: the one implementation of progression (the
    public :func:`apmdp.ltl.progress` returns it as a formula).

    Raises:
        _NeedError: the letter leaves open a proposition the progression reads.
    """
    r = memo.get(f)
    if r is not None:
        return r
    op, a = f.op, f.args
    if op in _PRESENT:
        r = D_TRUE if _present(f, assign) else D_FALSE
    elif op == "&":
        r = D_TRUE
        for x in a:
            r = d_and(r, prog(x, assign, memo))
            if not r:
                break
    elif op == "|":
        r = D_FALSE
        for x in a:
            r = d_or(r, prog(x, assign, memo))
            if r == D_TRUE:
                break
    elif op == "X":
        r = to_dnf(a[0])
    elif op == "F":
        r = d_or(prog(a[0], assign, memo), to_dnf(f))
    elif op == "G":
        px = prog(a[0], assign, memo)
        r = d_and(px, to_dnf(f)) if px else D_FALSE
    elif op == "U" or op == "W":
        py = prog(a[1], assign, memo)
        r = py if py == D_TRUE else d_or(py, d_and(prog(a[0], assign, memo), to_dnf(f)))
    elif op == "R" or op == "M":
        py = prog(a[1], assign, memo)
        r = D_FALSE if not py else d_and(py, d_or(prog(a[0], assign, memo), to_dnf(f)))
    else:
        raise AssertionError(f"progression needs negation normal form, got {op!r}")
    memo[f] = r
    return r


def const(f: Formula, assign: _Assign, memo: dict[Formula, bool]) -> bool:
    """Truth of an NNF ``f`` on the constant word of a (partial) letter (memoised).

    On a constant word every suffix is the word itself: ``X F G`` drop, ``U R`` keep
    their right operand, ``W`` is ``|`` and ``M`` is ``&``. A proposition the letter
    leaves open raises ``_NeedError``.
    """
    r = memo.get(f)
    if r is None:
        op, a = f.op, f.args
        if op in _PRESENT:
            r = _present(f, assign)
        elif op == "&" or op == "M":
            r = all(const(x, assign, memo) for x in a)
        elif op == "|" or op == "W":
            r = any(const(x, assign, memo) for x in a)
        elif op in ("X", "F", "G"):
            r = const(a[0], assign, memo)
        elif op in ("U", "R"):
            r = const(a[1], assign, memo)
        else:
            raise AssertionError(f"needs negation normal form, got {op!r}")
        memo[f] = r
    return r


def _successor(psi: Dnf, assign: _Assign, memo: dict[Formula, Dnf]) -> Dnf:
    nxt = D_FALSE
    for t in psi:
        # Atoms that progress to themselves (``F b`` while b is false, ``G a`` while a
        # holds) form a subset of the reduced term t, so they need no implication tests:
        # only the atoms that changed are conjoined one by one.
        same: list[Formula] = []
        changed: list[Dnf] = []
        for x in t:
            px = prog(x, assign, memo)
            if not px:
                break
            if len(px) == 1:
                (only,) = px
                if not only:
                    continue  # progressed to true
                if len(only) == 1 and x in only:
                    same.append(x)
                    continue
            changed.append(px)
        else:
            pt = frozenset({frozenset(same)}) if same else D_TRUE
            for px in changed:
                pt = d_and(pt, px)
                if not pt:
                    break
            nxt = d_or(nxt, pt)
            if nxt == D_TRUE:
                break
    return nxt


def _stays(psi: Dnf, assign: _Assign, memo: dict[Formula, bool]) -> bool:
    return any(all(const(x, assign, memo) for x in t) for t in psi)


def dnf_formula(d: Dnf) -> Formula:
    """A canonical DNF back as a formula."""
    from apmdp.ltl.formula import And, Or

    return Or(*(And(*t) for t in d))


def translate(
    formula: Formula,
    projections: tuple[frozenset[str], ...],
    *,
    max_states: int,
    deadline: Deadline | None = None,
) -> Monitor:
    """Build the monitor of ``formula`` over the given (projected, distinct) letters.

    Letters are not enumerated one by one: for each residual, the evaluation runs on a
    partial letter and splits the remaining letters on a proposition only when it reads
    one, so letters that agree on what the residual looks at share one evaluation.

    Args:
        formula: the task.
        projections: the distinct letters, projected onto the formula's propositions.
        max_states: the most residual states.
        deadline: the time budget (checked at every partial letter and DNF product; the
            calling thread's active deadline applies too, whichever is earlier).

    Raises:
        AutomatonTooLargeError: if more than ``max_states`` residuals are reachable, or a
            residual needs more than :data:`MAX_DNF_TERMS` disjuncts.
        AutomatonTimeLimitError: past the deadline.
    """
    try:
        with running(deadline):
            return _translate(formula, projections, max_states)
    except _DnfTooLargeError:
        raise AutomatonTooLargeError(
            f"translating {describe(formula)} needs a residual with more than {MAX_DNF_TERMS} "
            "disjuncts (nested <-> or xor?); simplify the task",
            limit="dnf_terms",
        ) from None


def _translate(
    formula: Formula, projections: tuple[frozenset[str], ...], max_states: int
) -> Monitor:
    start = to_dnf(nnf(formula))
    states: list[Dnf] = [start]
    index: dict[Dnf, int] = {start: 0}
    n_cols = len(projections)
    rows: list[list[int]] = []
    stays: list[list[bool]] = []
    everything = list(range(n_cols))
    # The memos of an assignment hold only what it decides, so every state shares them.
    root: frozenset[tuple[str, bool]] = frozenset()
    memos: dict[frozenset[tuple[str, bool]], _Memos] = {root: ({}, {})}
    i = 0
    while i < len(states):
        psi = states[i]
        row = [0] * n_cols
        srow = [False] * n_cols
        work: list[tuple[list[int], _Assign, frozenset[tuple[str, bool]]]] = [
            (everything, {}, root)
        ]
        while work:
            tick()
            cols, assign, key = work.pop()
            pmemo, cmemo = memos[key]
            try:
                nxt = _successor(psi, assign, pmemo)
                stay = _stays(psi, assign, cmemo)
            except _NeedError as need:
                p = need.prop
                yes: list[int] = []
                no: list[int] = []
                for c in cols:
                    (yes if p in projections[c] else no).append(c)
                for part, value in ((yes, True), (no, False)):
                    if part:
                        sub = key | {(p, value)}
                        if sub not in memos:
                            memos[sub] = (dict(pmemo), dict(cmemo))
                        work.append((part, {**assign, p: value}, sub))
                continue
            k = index.get(nxt)
            if k is None:
                k = index[nxt] = len(states)
                states.append(nxt)
                if len(states) > max_states:
                    raise AutomatonTooLargeError(
                        f"translating {describe(formula)} passed max_states={max_states} "
                        f"residual states (over {n_cols} letters); raise it with "
                        "--max-states N (max_states= in Python) or simplify the task"
                    )
            for c in cols:
                row[c] = k
                srow[c] = stay
        rows.append(row)
        stays.append(srow)
        i += 1
    delta = np.asarray(rows, dtype=np.int64).reshape(len(states), n_cols)
    stay_arr = np.asarray(stays, dtype=bool).reshape(len(states), n_cols)
    return Monitor(delta, stay_arr, 0, tuple(states))
