"""LTL formulas: immutable, hash-consed and structurally simplified syntax trees.

Every formula is built through the constructors of this module (``prop``, ``And``, ``U``,
...), which simplify on the fly (``true & a`` -> ``a``, flattening of ``&``/``|``,
duplicate removal, sorting of their operands) and intern the result: two structurally
equal formulas are the same object, so equality is identity and hashing is cheap.

Operators kept as nodes: ``true false`` propositions ``! & | <-> X F G U R W M``.
``a -> b`` is stored as ``!a | b`` and ``a xor b`` as ``!(a <-> b)``.
"""

from __future__ import annotations

import hashlib
import re
import weakref
from collections.abc import Callable, Iterable
from typing import Any

__all__ = [
    "BINARY",
    "FALSE",
    "TRUE",
    "UNARY",
    "And",
    "Equiv",
    "F",
    "Formula",
    "G",
    "Implies",
    "M",
    "Not",
    "Or",
    "R",
    "U",
    "W",
    "X",
    "Xor",
    "prop",
]

#: Unquoted proposition names (anything else is printed double-quoted).
NAME_RE = re.compile(r"[a-z_][a-z0-9_]*\Z")
#: Lowercase words that are operators or constants, never proposition names.
KEYWORDS = frozenset({"true", "false", "xor"})

#: Operator tags.
OP_TRUE, OP_FALSE, OP_AP = "true", "false", "ap"
OP_NOT, OP_AND, OP_OR, OP_EQUIV = "!", "&", "|", "<->"
UNARY_TEMPORAL = ("X", "F", "G")
BINARY_TEMPORAL = ("U", "R", "W", "M")

# Spot precedence (higher binds tighter), used by the minimal-parenthesis printers.
_PREC = {OP_EQUIV: 1, OP_OR: 2, OP_AND: 4, "U": 5, "R": 5, "W": 5, "M": 5}
_PREC_UNARY = 7
_PREC_ATOM = 9

#: The interned formulas by structure ``(op, name, *args)``, held weakly: a formula lives
#: while something refers to it (a caller, a cache, a larger formula), and while it lives
#: it is the only one of its structure, so equality stays identity.
_table: dict[tuple[Any, ...], weakref.KeyedRef] = {}


def _forget(ref: weakref.KeyedRef) -> None:
    """Drop a dead formula's entry (a weak reference's callback)."""
    if _table.get(ref.key) is ref:
        del _table[ref.key]


def _interned(key: tuple[Any, ...]) -> Formula | None:
    """The live formula of structure ``key``, if any."""
    ref = _table.get(key)
    return None if ref is None else ref()


class Formula:
    """An LTL formula (immutable, interned: equal formulas are the same object).

    Attributes:
        op: the operator tag: ``"true"``, ``"false"``, ``"ap"``, ``"!"``, ``"&"``, ``"|"``,
            ``"<->"``, ``"X"``, ``"F"``, ``"G"``, ``"U"``, ``"R"``, ``"W"`` or ``"M"``.
        args: the operands (``&`` and ``|`` have two or more, sorted; others 0 to 2).
        name: the proposition's name for ``"ap"`` nodes, else ``None``.
    """

    __slots__ = (
        "__weakref__",
        "_bool",
        "_digest",
        "_neg",
        "_nnf",
        "_props",
        "_size",
        "_str",
        "args",
        "name",
        "op",
    )

    op: str
    args: tuple[Formula, ...]
    name: str | None
    _str: str | None
    _digest: bytes | None
    _props: frozenset[str] | None
    _nnf: Formula | None
    _neg: Formula | None
    _size: int
    _bool: bool

    def __init__(self, op: str, args: tuple[Formula, ...], name: str | None) -> None:
        raise TypeError("build formulas with apmdp.ltl.parse or the constructors")

    @classmethod
    def _make(cls, op: str, args: tuple[Formula, ...] = (), name: str | None = None) -> Formula:
        key = (op, name, *args)
        ref = _table.get(key)
        node = None if ref is None else ref()
        if node is None:
            node = object.__new__(cls)
            setter = object.__setattr__
            setter(node, "op", op)
            setter(node, "args", args)
            setter(node, "name", name)
            setter(node, "_str", None)
            setter(node, "_props", None)
            setter(node, "_nnf", None)
            setter(node, "_neg", None)
            setter(node, "_size", 1 + sum(a._size for a in args))
            setter(node, "_digest", None)  # see _digest_of
            temporal = op in UNARY_TEMPORAL or op in BINARY_TEMPORAL
            setter(node, "_bool", not temporal and all(a._bool for a in args))
            _table[key] = weakref.KeyedRef(node, _forget, key)
        return node

    def __setattr__(self, key: str, value: object) -> None:
        raise AttributeError("Formula is immutable")

    def __delattr__(self, key: str) -> None:
        raise AttributeError("Formula is immutable")

    # Equality is identity and the hash is the object's (both inherited from ``object``,
    # so both run at C speed): a live formula is the only one of its structure (``_make``).

    def __reduce__(self) -> tuple[Any, ...]:
        from apmdp.ltl.parser import parse

        return (parse, (str(self),))

    def __copy__(self) -> Formula:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> Formula:
        return self

    def __repr__(self) -> str:
        return f"Formula({str(self)!r})"

    def __str__(self) -> str:
        s = self._str
        if s is None:
            s = _spot(self)
            object.__setattr__(self, "_str", s)
        return s

    def __lt__(self, other: Formula) -> bool:
        return str(self) < str(other)

    # Operator sugar for building formulas in code.
    def __and__(self, other: Formula) -> Formula:
        return And(self, other)

    def __or__(self, other: Formula) -> Formula:
        return Or(self, other)

    def __invert__(self) -> Formula:
        return Not(self)

    @property
    def size(self) -> int:
        """Number of nodes of the syntax tree (shared subtrees counted each time)."""
        return self._size

    @property
    def propositions(self) -> frozenset[str]:
        """The proposition names occurring in the formula."""
        props = self._props
        if props is None:
            if self.op == OP_AP:
                assert self.name is not None
                props = frozenset((self.name,))
            else:
                props = frozenset().union(*(a.propositions for a in self.args))
            object.__setattr__(self, "_props", props)
        return props

    @property
    def is_boolean(self) -> bool:
        """True when the formula has no temporal operator."""
        return self._bool

    def subformulas(self) -> list[Formula]:
        """All distinct subformulas, children before parents (the formula itself last)."""
        seen: set[Formula] = set()
        order: list[Formula] = []
        stack: list[tuple[Formula, bool]] = [(self, False)]
        while stack:
            node, expanded = stack.pop()
            if expanded:
                order.append(node)
                continue
            if node in seen:
                continue
            seen.add(node)
            stack.append((node, True))
            stack.extend((a, False) for a in reversed(node.args) if a not in seen)
        return order

    def to_prism(self) -> str:
        """Storm/PRISM path-formula text: fully parenthesised, only ``! & | X F G U``.

        ``R W M <->`` are rewritten into the core operators first; propositions are quoted
        labels. Example: ``F a & F b`` -> ``((F "a") & (F "b"))``. Rewriting ``<->``
        copies both operands, so nested equivalences grow exponentially.

        Raises:
            InvalidArgumentError: if the text would exceed :data:`MAX_PRISM_CHARS`.
        """
        n = _prism_length(self, {})
        if n > MAX_PRISM_CHARS:
            from apmdp.errors import InvalidArgumentError

            raise InvalidArgumentError(
                f"the PRISM form of this formula (size {self.size}) would have {n} characters, "
                f"more than {MAX_PRISM_CHARS}: nested <-> (or W, M) copy their operands"
            )
        return _prism(self)

    def to_unicode(self) -> str:
        """A readable form with logic symbols (``◇ a ∧ □ ¬b``); not meant to be parsed."""
        return _unicode(self)

    def substitute(self, mapping: dict[str, Formula]) -> Formula:
        """Replace propositions by formulas (names absent from ``mapping`` stay)."""
        memo: dict[Formula, Formula] = {}
        for node in self.subformulas():
            if node.op == OP_AP:
                assert node.name is not None
                memo[node] = mapping.get(node.name, node)
            else:
                memo[node] = rebuild(node.op, tuple(memo[a] for a in node.args))
        return memo[self]


def rebuild(op: str, args: tuple[Formula, ...]) -> Formula:
    """Build a node of operator ``op`` over ``args`` through the simplifying constructors."""
    if op == OP_TRUE:
        return TRUE
    if op == OP_FALSE:
        return FALSE
    builder = _BUILDERS[op]
    return builder(*args)


TRUE: Formula = Formula._make(OP_TRUE)
FALSE: Formula = Formula._make(OP_FALSE)


def prop(name: str) -> Formula:
    """The atomic proposition ``name`` (any non-empty string without a double quote)."""
    if not isinstance(name, str) or not name or '"' in name or "\n" in name:
        from apmdp.errors import ParseError

        raise ParseError(f"invalid proposition name {name!r}")
    return Formula._make(OP_AP, (), name)


def Not(a: Formula) -> Formula:  # noqa: N802 - operator constructors read like the logic
    """Negation, with ``!!a = a`` and ``!true = false``."""
    if a is TRUE:
        return FALSE
    if a is FALSE:
        return TRUE
    if a.op == OP_NOT:
        return a.args[0]
    return Formula._make(OP_NOT, (a,))


def _nary(op: str, operands: Iterable[Formula]) -> Formula:
    unit, zero = (TRUE, FALSE) if op == OP_AND else (FALSE, TRUE)
    dual = OP_OR if op == OP_AND else OP_AND
    flat: list[Formula] = []
    seen: set[Formula] = set()
    stack = list(operands)
    stack.reverse()
    while stack:
        a = stack.pop()
        if a.op == op:
            stack.extend(reversed(a.args))
            continue
        if a is zero:
            return zero
        if a is unit or a in seen:
            continue
        seen.add(a)
        flat.append(a)
    for a in flat:
        neg = _interned((OP_NOT, None, a)) if a.op != OP_NOT else a.args[0]
        if neg is not None and neg in seen:
            return zero
    if len(flat) > 1 and any(a.op == dual for a in flat):
        # Absorption: a & (a | b) = a, a | (a & b) = a.
        flat = [a for a in flat if not (a.op == dual and any(b in seen for b in a.args))]
    if not flat:
        return unit
    if len(flat) == 1:
        return flat[0]
    flat.sort(key=order_key)
    return Formula._make(op, tuple(flat))


#: Formulas up to this tree size are ordered by their printed text, larger ones (which may
#: print exponentially long, e.g. the NNF of nested <->) by a structural digest.
_ORDER_BY_TEXT_SIZE = 64


def order_key(f: Formula) -> tuple[int, int, str | bytes, int]:
    """Operand order of ``&``/``|``: literals by name, then boolean, then temporal parts.

    Deterministic across runs (it depends only on structure) and cheap on shared DAGs.
    """
    if f.op == OP_AP:
        assert f.name is not None
        return (0, 0, f.name, 0)
    if f.op == OP_NOT and f.args[0].op == OP_AP:
        name = f.args[0].name
        assert name is not None
        return (0, 0, name, 1)
    rank = 1 if f._bool else 2
    if f._size <= _ORDER_BY_TEXT_SIZE:
        return (rank, 0, str(f), 0)
    return (rank, 1, _digest_of(f), 0)


def _digest_of(f: Formula) -> bytes:
    """A structural digest of ``f`` (computed on first use and kept).

    Only the nodes without one are visited (children first), so building a chain of
    large formulas one node at a time stays linear.
    """
    stack = [(f, False)]
    while stack:
        node, ready = stack.pop()
        if node._digest is not None:
            continue
        if ready:
            parts = [node.op.encode(), (node.name or "").encode()]
            parts.extend(a._digest for a in node.args)  # type: ignore[misc]
            digest = hashlib.blake2b(b"\0".join(parts), digest_size=12).digest()
            object.__setattr__(node, "_digest", digest)
        else:
            stack.append((node, True))
            stack.extend((a, False) for a in node.args if a._digest is None)
    d = f._digest
    assert d is not None
    return d


def describe(f: Formula, limit: int = 200) -> str:
    """``str(f)`` when short, else a summary (for error messages about large formulas)."""
    if f._size <= limit // 2:
        text = str(f)
        if len(text) <= limit:
            return text
    return f"<{f.op} formula of tree size {f._size}>"


def And(*operands: Formula) -> Formula:  # noqa: N802
    """Conjunction (flattened, deduplicated, sorted; ``a & !a = false``)."""
    return _nary(OP_AND, operands)


def Or(*operands: Formula) -> Formula:  # noqa: N802
    """Disjunction (flattened, deduplicated, sorted; ``a | !a = true``)."""
    return _nary(OP_OR, operands)


def Implies(a: Formula, b: Formula) -> Formula:  # noqa: N802
    """``a -> b``, stored as ``!a | b``."""
    return Or(Not(a), b)


def Equiv(a: Formula, b: Formula) -> Formula:  # noqa: N802
    """``a <-> b`` (operands sorted; constants and ``a <-> a``, ``a <-> !a`` simplified)."""
    if a is b:
        return TRUE
    for x, y in ((a, b), (b, a)):
        if x is TRUE:
            return y
        if x is FALSE:
            return Not(y)
    if Not(a) is b:
        return FALSE
    if a.op == OP_NOT and b.op == OP_NOT:
        a, b = a.args[0], b.args[0]
    if order_key(b) < order_key(a):
        a, b = b, a
    return Formula._make(OP_EQUIV, (a, b))


def Xor(a: Formula, b: Formula) -> Formula:  # noqa: N802
    """``a xor b``, stored as ``!(a <-> b)``."""
    return Not(Equiv(a, b))


def X(a: Formula) -> Formula:  # noqa: N802
    """Next: ``X true = true``, ``X false = false``."""
    if a is TRUE or a is FALSE:
        return a
    return Formula._make("X", (a,))


def _fold(op: str, a: Formula, dual: str, absorbs: str, joins: str) -> Formula:
    """``F`` (dual ``G``, absorbing ``U``, joining ``M``) and ``G`` (the duals).

    ``F F a = F a``, ``F G F a = G F a``, ``F (a U b) = F b``, ``F (a M b) = F (a & b)``;
    ``G`` likewise with ``R`` and ``W`` (``G (a W b) = G (a | b)``); constants stay.
    """
    if a is TRUE or a is FALSE or a.op == op or (a.op == dual and a.args[0].op == op):
        return a
    if a.op == absorbs:
        return _fold(op, a.args[1], dual, absorbs, joins)
    if a.op == joins:
        both = (And if op == "F" else Or)(a.args[0], a.args[1])
        return _fold(op, both, dual, absorbs, joins)
    return Formula._make(op, (a,))


def F(a: Formula) -> Formula:  # noqa: N802
    """Eventually: ``F F a = F a``, ``F G F a = G F a``, constants."""
    return _fold("F", a, "G", "U", "M")


def G(a: Formula) -> Formula:  # noqa: N802
    """Always: ``G G a = G a``, ``G F G a = F G a``, constants."""
    return _fold("G", a, "F", "R", "W")


def _until(op: str, a: Formula, b: Formula, stop: Formula, fold: Callable[..., Formula]) -> Formula:
    """``U`` (``stop`` false, ``fold`` F) and its dual ``R`` (``stop`` true, ``fold`` G).

    ``b`` when ``b`` is a constant, ``a`` is ``stop`` or ``a`` is ``b``; ``fold(b)`` when
    ``a`` is the other constant; ``a U F b = F b`` and ``a R G b = G b``.
    """
    if b is TRUE or b is FALSE or a is stop or a is b:
        return b
    if a is TRUE or a is FALSE:
        return fold(b)
    if b.op == ("F" if op == "U" else "G") and a.op != op:
        return b
    return Formula._make(op, (a, b))


def _weak(op: str, a: Formula, b: Formula, top: Formula, fold: Callable[..., Formula]) -> Formula:
    """``W`` (``top`` true, ``fold`` G) and its dual ``M`` (``top`` false, ``fold`` F).

    ``top`` when either operand is; ``b`` when ``a`` is the other constant or ``b``;
    ``fold(a)`` when ``b`` is the other constant.
    """
    if b is top or a is top:
        return top
    if a is TRUE or a is FALSE or a is b:
        return b
    if b is TRUE or b is FALSE:
        return fold(a)
    return Formula._make(op, (a, b))


def U(a: Formula, b: Formula) -> Formula:  # noqa: N802
    """Until (strong)."""
    return _until("U", a, b, FALSE, F)


def R(a: Formula, b: Formula) -> Formula:  # noqa: N802
    """Release (weak): ``b`` holds up to and including the first position where ``a`` does."""
    return _until("R", a, b, TRUE, G)


def W(a: Formula, b: Formula) -> Formula:  # noqa: N802
    """Weak until: ``(a U b) | G a``."""
    return _weak("W", a, b, TRUE, G)


def M(a: Formula, b: Formula) -> Formula:  # noqa: N802
    """Strong release: ``b U (a & b)``."""
    return _weak("M", a, b, FALSE, F)


#: The constructors by operator token, sugar included (``->`` builds ``!a | b``, ``xor``
#: builds ``!(a <-> b)``): what the parser and the random formulas build with.
UNARY: dict[str, Callable[[Formula], Formula]] = {OP_NOT: Not, "X": X, "F": F, "G": G}
BINARY: dict[str, Callable[[Formula, Formula], Formula]] = {
    OP_AND: And,
    OP_OR: Or,
    "->": Implies,
    OP_EQUIV: Equiv,
    "xor": Xor,
    "U": U,
    "R": R,
    "W": W,
    "M": M,
}
_BUILDERS: dict[str, Callable[..., Formula]] = {**UNARY, **BINARY}


# ----------------------------------------------------------------------------- printers


def quote_name(name: str) -> str:
    """A proposition as Spot writes it: bare if it is a plain name, else double-quoted."""
    if NAME_RE.match(name) and name not in KEYWORDS:
        return name
    return f'"{name}"'


def _prec(f: Formula) -> int:
    if f.op in (OP_TRUE, OP_FALSE, OP_AP):
        return _PREC_ATOM
    if f.op == OP_NOT or f.op in UNARY_TEMPORAL:
        return _PREC_UNARY
    return _PREC[f.op]


def _spot(f: Formula) -> str:
    op = f.op
    if op in (OP_TRUE, OP_FALSE):
        return op
    if op == OP_AP:
        assert f.name is not None
        return quote_name(f.name)
    if op == OP_NOT or op in UNARY_TEMPORAL:
        sub = f.args[0]
        inner = str(sub)
        if _prec(sub) < _PREC_UNARY:
            inner = f"({inner})"
        return f"{op}{inner}" if op == OP_NOT else f"{op} {inner}"
    p = _PREC[op]
    parts = []
    for i, sub in enumerate(f.args):
        s = str(sub)
        sp = _prec(sub)
        # & and | are n-ary and flattened (children never share the operator); U R W M
        # and <-> are right-associative: parenthesise an equal-precedence left operand.
        if sp < p or (sp == p and (op in (OP_AND, OP_OR) or i == 0 or sub.op != op)):
            s = f"({s})"
        parts.append(s)
    return f" {op} ".join(parts)


#: Longest text :meth:`Formula.to_prism` writes.
MAX_PRISM_CHARS = 10_000_000


def _prism_length(f: Formula, memo: dict[Formula, int]) -> int:
    """Length of :func:`_prism` of ``f`` without building it (memoised on the DAG)."""
    n = memo.get(f)
    if n is not None:
        return n
    op, a = f.op, f.args
    if op in (OP_TRUE, OP_FALSE):
        n = len(op)
    elif op == OP_AP:
        assert f.name is not None
        n = len(f.name) + 2
    elif op == OP_NOT:
        n = 3 + _prism_length(a[0], memo)
    elif op in UNARY_TEMPORAL:
        n = 4 + _prism_length(a[0], memo)
    elif op in (OP_AND, OP_OR):
        n = 2 + sum(_prism_length(x, memo) for x in a) + 3 * (len(a) - 1)
    else:
        x, y = _prism_length(a[0], memo), _prism_length(a[1], memo)
        n = {"U": 5 + x + y, OP_EQUIV: 22 + 2 * (x + y), "R": 14 + x + y}.get(op, 0)
        if op == "W":
            n = 14 + 2 * x + y
        elif op == "M":
            n = 12 + x + 2 * y
    memo[f] = n
    return n


def _prism(f: Formula) -> str:
    op = f.op
    a = f.args
    if op in (OP_TRUE, OP_FALSE):
        return op
    if op == OP_AP:
        assert f.name is not None
        return f'"{f.name}"'
    if op == OP_NOT:
        return f"(!{_prism(a[0])})"
    if op in UNARY_TEMPORAL:
        return f"({op} {_prism(a[0])})"
    if op in (OP_AND, OP_OR):
        return "(" + f" {op} ".join(_prism(x) for x in a) + ")"
    x, y = _prism(a[0]), _prism(a[1])
    if op == "U":
        return f"({x} U {y})"
    if op == OP_EQUIV:
        return f"(({x} & {y}) | ((!{x}) & (!{y})))"
    if op == "R":  # a R b = !(!a U !b)
        return f"(!((!{x}) U (!{y})))"
    if op == "W":  # a W b = (a U b) | G a
        return f"(({x} U {y}) | (G {x}))"
    if op == "M":  # a M b = b U (a & b)
        return f"({y} U ({x} & {y}))"
    raise AssertionError(op)


_UNI = {
    OP_AND: "∧",
    OP_OR: "∨",
    OP_EQUIV: "↔",
    "U": "U",
    "R": "R",
    "W": "W",
    "M": "M",
    "X": "◯",
    "F": "◇",
    "G": "□",
    OP_NOT: "¬",
}


def _unicode(f: Formula) -> str:
    op = f.op
    if op == OP_TRUE:
        return "⊤"
    if op == OP_FALSE:
        return "⊥"
    if op == OP_AP:
        assert f.name is not None
        return quote_name(f.name)
    if op == OP_NOT or op in UNARY_TEMPORAL:
        sub = f.args[0]
        if op == OP_NOT and sub.op == OP_EQUIV:
            # Print the operands once (printing ``sub`` as well would double the work at
            # every level of a chain ``a xor b xor c ...``).
            x, y = (_wrap_uni(s, _PREC[OP_EQUIV]) for s in sub.args)
            return f"{x} ⊕ {y}"
        inner = _unicode(sub)
        if _prec(sub) < _PREC_UNARY:
            inner = f"({inner})"
        return f"{_UNI[op]}{inner}" if op == OP_NOT else f"{_UNI[op]} {inner}"
    p = _PREC[op]
    return f" {_UNI[op]} ".join(
        _wrap_uni(s, p + (i == 0 or s.op != op)) for i, s in enumerate(f.args)
    )


def _wrap_uni(f: Formula, min_prec: int) -> str:
    s = _unicode(f)
    return f"({s})" if _prec(f) < min_prec else s
