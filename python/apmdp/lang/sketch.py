"""Task sketches: the structured form of a command, composed into LTL by rule.

A *sketch* lists what a command asks for, one item per role, in a small token language
that a decoder can be constrained to (see :class:`SketchGrammar`)::

    sketch := item+          item := KIND atom ( "or" atom )*

=========  ====================================================  =====================
kind       meaning                                                LTL (by rule)
=========  ====================================================  =====================
``go``     the next step of the sequence: reach one of the atoms  ``F (a & rest)``
``any``    a member of an any-order group (consecutive ``any``    ``F a & F b`` (last);
           items form one step)                                   all orders otherwise
``settle`` reach one of the atoms and stay there (last step)      ``F G a``
``hold``   stay within the atoms until the next step              ``a U (b & rest)``
``shun``   avoid the atoms until the next step                    ``!a U (b & rest)``
``never``  avoid every atom for the whole task                    ``G !a & G !b``
``always`` one of the atoms holds throughout                      ``G (a | b)``
``from``   mentioned with no task role (the origin of "from A")   nothing
=========  ====================================================  =====================

Step items (``go any settle hold shun``) are in execution order; global items (``never
always from``) may stand anywhere (a decoder writes them where they are mentioned). A
``hold`` or ``shun`` is followed by a ``go`` or ``settle`` step, which it waits for.

Composition is by rule, so sketches compose by construction: any number of steps,
choices in any position, any-order groups anywhere in a sequence, and any set of
constraints. :func:`from_formula` recognises the formulas that composition makes (so
that user LTL in the fragment reads back in words), and :func:`verbalise` writes a
sketch in plain English.

Example:
    >>> s = parse_sketch("go red_room go blue_room or landmark_3 never green_room")
    >>> s.formula_text()
    'F ( red_room & F ( blue_room | landmark_3 ) ) & G ( ~ ( green_room ) )'
    >>> verbalise(s)
    'go to red_room, then go to blue_room or landmark_3; never enter green_room'
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass

from apmdp.errors import TranslationError
from apmdp.lang.tokens import EOS, SPECIALS

__all__ = [
    "GLOBAL_KINDS",
    "KINDS",
    "STEP_KINDS",
    "Item",
    "Sketch",
    "SketchGrammar",
    "SketchState",
    "from_formula",
    "parse_sketch",
    "read_back",
    "verbalise",
]

#: Items that are steps of the sequence, in execution order.
STEP_KINDS: tuple[str, ...] = ("go", "any", "settle", "hold", "shun")
#: Items that constrain the whole task (or name a place with no role).
GLOBAL_KINDS: tuple[str, ...] = ("never", "always", "from")
#: Every kind of item.
KINDS: tuple[str, ...] = STEP_KINDS + GLOBAL_KINDS
_OR = "or"
#: Any-order groups larger than this are refused (their composition lists every order).
MAX_ANY_GROUP = 5
_ATOM = re.compile(r"(#\d+|[a-z_][a-z0-9_]*)")


@dataclass(frozen=True, slots=True)
class Item:
    """One item of a sketch.

    Attributes:
        kind: one of :data:`KINDS`.
        atoms: the places (proposition names or placeholders ``#k``), at least one.
    """

    kind: str
    atoms: tuple[str, ...]

    def tokens(self) -> list[str]:
        """The item's tokens (``go a or b``)."""
        out = [self.kind]
        for k, a in enumerate(self.atoms):
            if k:
                out.append(_OR)
            out.append(a)
        return out


# -- formula nodes of the composition (printed in the corpus' token syntax) -------------
_Node = tuple  # ("ap", name) | (op, child...) with op in "! F G U & |"


def _alts(atoms: Sequence[str]) -> _Node:
    nodes = [("ap", a) for a in atoms]
    return nodes[0] if len(nodes) == 1 else ("|", *nodes)


def _and(*parts: _Node | None) -> _Node | None:
    flat: list[_Node] = []
    for p in parts:
        if p is None:
            continue
        flat += list(p[1:]) if p[0] == "&" else [p]
    if not flat:
        return None
    return flat[0] if len(flat) == 1 else ("&", *flat)


def _print(node: _Node) -> str:
    op = node[0]
    if op == "ap":
        return str(node[1])
    if op in ("!", "F", "G"):
        return f"{'~' if op == '!' else op} ( {_print(node[1])} )"
    if op == "U":
        left, right = node[1], node[2]
        ls = _print(left) if left[0] in ("!", "F", "G") else f"( {_print(left)} )"
        return f"{ls} U ( {_print(right)} )"
    parts = []
    for child in node[1:]:
        text = _print(child)
        parts.append(f"( {text} )" if child[0] in ("&", "|", "U") and child[0] != op else text)
    return f" {op} ".join(parts)


@dataclass(frozen=True, slots=True)
class Sketch:
    """A task sketch: items in order (see the module docstring).

    Attributes:
        items: the items.
    """

    items: tuple[Item, ...]

    def __str__(self) -> str:
        return " ".join(self.tokens())

    def tokens(self) -> list[str]:
        """The sketch's tokens."""
        return [t for item in self.items for t in item.tokens()]

    @property
    def places(self) -> tuple[str, ...]:
        """Every place named, in order of first appearance."""
        return tuple(dict.fromkeys(a for item in self.items for a in item.atoms))

    def steps(self) -> list[tuple[str, list[tuple[str, ...]]]]:
        """The sequence's steps, any-order members grouped: ``(kind, [atoms, ...])``."""
        out: list[tuple[str, list[tuple[str, ...]]]] = []
        for item in self.items:
            if item.kind not in STEP_KINDS:
                continue
            if item.kind == "any" and out and out[-1][0] == "any":
                out[-1][1].append(item.atoms)
            else:
                out.append((item.kind, [item.atoms]))
        return out

    def substitute(self, referents: Sequence[str]) -> Sketch:
        """Replace placeholders ``#k`` by ``referents[k]``.

        Args:
            referents: the proposition of each placeholder.

        Returns:
            The grounded sketch.

        Raises:
            TranslationError: a placeholder has no referent.
        """
        items = []
        for item in self.items:
            atoms = []
            for a in item.atoms:
                if a.startswith("#"):
                    k = int(a[1:])
                    if k >= len(referents):
                        raise TranslationError(
                            f"sketch names {a}, but only {len(referents)} places"
                        )
                    a = referents[k]
                atoms.append(a)
            items.append(Item(item.kind, tuple(atoms)))
        return Sketch(tuple(items))

    # -- composition -------------------------------------------------------------------
    def _node(self) -> _Node:
        steps = self.steps()
        globals_: list[_Node] = []
        for item in self.items:
            if item.kind == "never":
                globals_ += [("G", ("!", ("ap", a))) for a in item.atoms]
            elif item.kind == "always":
                globals_.append(("G", _alts(item.atoms)))
        body = _sequence(steps, 0)
        node = _and(body, *globals_)
        if node is None:
            raise TranslationError(f"the sketch {str(self)!r} asks for nothing")
        return node

    def formula_text(self) -> str:
        """The composed formula in the corpus' token syntax (parses with ``ltl.parse``)."""
        return _print(self._node())

    def formula(self) -> object:
        """The composed formula as an :class:`apmdp.ltl.Formula`."""
        from apmdp import ltl

        return ltl.parse(self.formula_text())


def _at(steps: list[tuple[str, list[tuple[str, ...]]]], i: int) -> _Node:
    """The condition "step i is reached now" (the right side of a hold/shun's until)."""
    kind, members = steps[i]
    if kind == "settle":
        return ("G", _alts(members[0]))
    node = _and(_alts(members[0]), _sequence(steps, i + 1))
    assert node is not None
    return node


def _sequence(steps: list[tuple[str, list[tuple[str, ...]]]], i: int) -> _Node | None:
    if i >= len(steps):
        return None
    kind, members = steps[i]
    if kind == "go":
        node = _and(_alts(members[0]), _sequence(steps, i + 1))
        assert node is not None
        return ("F", node)
    if kind == "settle":
        return ("F", ("G", _alts(members[0])))
    if kind in ("hold", "shun"):
        guard = _alts(members[0])
        if kind == "shun":
            guard = ("!", guard)
        return ("U", guard, _at(steps, i + 1))
    # an any-order group
    rest = _sequence(steps, i + 1)
    if rest is None:
        node = _and(*[("F", _alts(m)) for m in members])
        assert node is not None
        return node
    orders = []
    for perm in itertools.permutations(members):
        chain: _Node = rest
        for m in reversed(perm):
            chain = ("F", _and(_alts(m), chain))
        orders.append(chain)
    return ("|", *orders)


def _check(items: Sequence[Item], text: str) -> None:
    steps = [it for it in items if it.kind in STEP_KINDS]
    if not any(it.kind != "from" for it in items):
        raise TranslationError(f"the sketch {text!r} asks for nothing")
    for k, it in enumerate(steps):
        if it.kind == "settle" and k != len(steps) - 1:
            raise TranslationError(f"in {text!r}: 'settle' must be the last step")
        if it.kind in ("hold", "shun") and (
            k + 1 >= len(steps) or steps[k + 1].kind not in ("go", "settle")
        ):
            raise TranslationError(f"in {text!r}: {it.kind!r} must be followed by a go/settle")
        if len(set(it.atoms)) != len(it.atoms):
            raise TranslationError(f"in {text!r}: an item names a place twice")
    group = 0
    for it in [*steps, Item("go", ("",))]:
        group = group + 1 if it.kind == "any" else 0
        if group > MAX_ANY_GROUP:
            raise TranslationError(
                f"in {text!r}: more than {MAX_ANY_GROUP} places in one any-order group"
            )


def parse_sketch(text: str | Sequence[str]) -> Sketch:
    """Parse a sketch from its tokens.

    Args:
        text: the sketch as a string or as tokens.

    Returns:
        The sketch.

    Raises:
        TranslationError: the text is not a well-formed sketch.
    """
    toks = text.split() if isinstance(text, str) else list(text)
    shown = " ".join(toks)[:200]
    items: list[Item] = []
    i = 0
    while i < len(toks):
        kind = toks[i]
        if kind not in KINDS:
            raise TranslationError(f"in sketch {shown!r}: expected a kind, got {kind!r}")
        atoms = []
        i += 1
        while True:
            if i >= len(toks) or not _ATOM.fullmatch(toks[i]) or toks[i] in (*KINDS, _OR):
                got = toks[i] if i < len(toks) else "the end"
                raise TranslationError(f"in sketch {shown!r}: expected a place, got {got!r}")
            atoms.append(toks[i])
            i += 1
            if i < len(toks) and toks[i] == _OR:
                i += 1
                continue
            break
        items.append(Item(kind, tuple(atoms)))
    if not items:
        raise TranslationError("the sketch is empty")
    _check(items, shown)
    return Sketch(tuple(items))


# -- the decoding grammar ---------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class SketchState:
    """Where a prefix of sketch tokens stands.

    Attributes:
        expect: ``"kind"`` (an item or the end), ``"atom"`` or ``"more"`` (``or``, an item
            or the end) .
        kind: the current item's kind.
        item_atoms: atoms of the current item so far.
        used: every atom used so far.
        pending: a hold/shun waits for its go/settle step.
        settled: a settle step was written (no more steps).
        group: members of the any-order group written so far (0 after any other step).
        asks: something other than ``from`` was written.
        done: the end token was written.
        avoided: the places of ``never`` items.
        kept: the places of ``always`` items.
        visited: places of steps (``go any settle hold``).
        origin: a ``from`` item was written.
    """

    expect: str = "kind"
    kind: str = ""
    item_atoms: frozenset[str] = frozenset()
    used: frozenset[str] = frozenset()
    pending: bool = False
    settled: bool = False
    group: int = 0
    asks: bool = False
    done: bool = False
    avoided: frozenset[str] = frozenset()
    kept: frozenset[str] = frozenset()
    visited: frozenset[str] = frozenset()
    origin: bool = False


class SketchGrammar:
    """Valid next tokens of a sketch over a target vocabulary, with coverage.

    Decoding masked by it ends only with a well-formed sketch that uses every referent
    (every place the command names is given a role), so a translation can never drop a
    place. It also rules out sketches that no command means, which keeps a decoder from
    looping on long outputs: a place avoided for the whole task is never also visited,
    kept or avoided twice; a place kept throughout is not kept twice; there is at most one
    origin.

    Args:
        itos: the target vocabulary (id -> token), specials included.
    """

    def __init__(self, itos: Sequence[str]) -> None:
        self.itos = list(itos)
        self.eos = self.itos.index(EOS)
        self.kinds = {t: i for i, t in enumerate(self.itos) if t in KINDS}
        self.or_id = self.itos.index(_OR) if _OR in self.itos else None
        self.atoms = {
            i: t
            for i, t in enumerate(self.itos)
            if t not in SPECIALS and t not in KINDS and t != _OR and _ATOM.fullmatch(t)
        }

    def start(self) -> SketchState:
        """The state of the empty prefix."""
        return SketchState()

    def step(self, state: SketchState, token_id: int) -> SketchState:
        """The state after appending an (allowed) token."""
        if token_id == self.eos:
            return SketchState(done=True, used=state.used)
        if token_id in self.atoms:
            a = self.atoms[token_id]
            roles: dict[str, object] = {}
            if state.kind == "never":
                roles["avoided"] = state.avoided | {a}
            elif state.kind == "always":
                roles["kept"] = state.kept | {a}
            elif state.kind in ("go", "any", "settle", "hold"):
                roles["visited"] = state.visited | {a}
            return _replace(
                state,
                expect="more",
                item_atoms=state.item_atoms | {a},
                used=state.used | {a},
                **roles,
            )
        if token_id == self.or_id:
            return _replace(state, expect="atom")
        kind = self.itos[token_id]
        # members of the current any-order run; a constraint between members does not end it
        group = state.group if kind in GLOBAL_KINDS else state.group + 1 if kind == "any" else 0
        pending = kind in ("hold", "shun") or (state.pending and kind in GLOBAL_KINDS)
        return _replace(
            state,
            expect="atom",
            kind=kind,
            item_atoms=frozenset(),
            pending=pending,
            settled=state.settled or kind == "settle",
            group=group,
            asks=state.asks or kind != "from",
            origin=state.origin or kind == "from",
        )

    def allowed(
        self, state: SketchState, remaining: int, referents: Collection[str] | None = None
    ) -> list[int]:
        """The token ids that keep the prefix completable (with every referent used).

        Args:
            state: the current state.
            remaining: tokens that may still be emitted, the end token included.
            referents: the atoms the sketch may use and must all use; None allows any atom
                of the vocabulary and requires none.

        Returns:
            The allowed ids (empty only when no completion fits in ``remaining``).
        """
        if state.done:
            return [self.eos]
        refs = set(referents) if referents is not None else set(self.atoms.values())
        required = frozenset(referents or ())
        return [
            i
            for i in self._candidates(state, refs, required)
            if 1 + self._cost(self.step(state, i), required) <= remaining
        ]

    def _candidates(
        self, state: SketchState, refs: set[str], required: frozenset[str]
    ) -> list[int]:
        """The tokens the sketch syntax allows next (lengths aside)."""
        if state.expect == "atom":
            return [
                i
                for i, a in self.atoms.items()
                if a in refs and a not in state.item_atoms and self._fits(state, a, refs)
            ]
        out: list[int] = []
        if (
            state.expect == "more"
            and self.or_id is not None
            and state.kind != "from"
            and any(
                a in refs and a not in state.item_atoms and self._fits(state, a, refs)
                for a in self.atoms.values()
            )
        ):
            out.append(self.or_id)
        if required <= state.used and not state.pending and state.asks:
            out.append(self.eos)
        for kind, i in self.kinds.items():
            if kind in STEP_KINDS and state.settled:
                continue
            if state.pending and kind not in ("go", "settle", *GLOBAL_KINDS):
                continue
            if kind == "any" and state.group >= MAX_ANY_GROUP:
                continue
            if kind == "from" and state.origin:
                continue
            probe = self.step(state, i)
            if not any(a in refs and self._fits(probe, a, refs) for a in self.atoms.values()):
                continue  # no place could fill the item
            out.append(i)
        return out

    @staticmethod
    def _fits(state: SketchState, atom: str, refs: Collection[str]) -> bool:
        """Whether the current item may name ``atom`` (see the class docstring)."""
        kind = state.kind
        if kind == "never":
            if atom in state.avoided | state.visited | state.kept:
                return False
            # a pending until still needs a place to reach that is not avoided
            taken = state.avoided | state.item_atoms | {atom}
            return not state.pending or any(b not in taken for b in refs)
        if kind == "always":
            return atom not in state.kept | state.avoided
        if kind in ("go", "any", "settle", "hold"):
            return atom not in state.avoided
        if kind == "shun":  # the step it waits for needs a place that is not avoided
            return any(b not in state.avoided for b in refs)
        return True

    @staticmethod
    def _cost(state: SketchState, required: frozenset[str]) -> int:
        """The fewest tokens (the end included) that complete a prefix in ``state``."""
        if state.done:
            return 0
        missing = len(required - state.used)
        atom = 0
        if state.expect == "atom":
            atom, missing = 1, max(missing - 1, 0)
        # each missing place costs an item or an "or" and the place; with none missing, a
        # pending until (or a sketch that asks nothing yet) still needs "go <place>"
        extra = 2 if missing == 0 and (state.pending or not state.asks) else 0
        return atom + 2 * missing + extra + 1


def _replace(state: SketchState, **changes: object) -> SketchState:
    values = {f: getattr(state, f) for f in SketchState.__slots__}
    values.update(changes)
    return SketchState(**values)  # type: ignore[arg-type]


# -- reading formulas back --------------------------------------------------------------
def _alt_atoms(f: object) -> tuple[str, ...] | None:
    """The atoms of ``a`` or ``a | b | ...``, else None."""
    op = getattr(f, "op", None)
    if op == "ap":
        return (f.name,)  # type: ignore[attr-defined]
    if op == "|" and all(a.op == "ap" for a in f.args):  # type: ignore[attr-defined]
        return tuple(a.name for a in f.args)  # type: ignore[attr-defined]
    return None


def _neg_atoms(f: object) -> tuple[str, ...] | None:
    """The atoms of ``!a``, ``!(a | b)`` or ``!a & !b``, else None."""
    op = getattr(f, "op", None)
    if op == "!":
        return _alt_atoms(f.args[0])  # type: ignore[attr-defined]
    if op == "&":
        out: list[str] = []
        for a in f.args:  # type: ignore[attr-defined]
            got = _neg_atoms(a)
            if got is None:
                return None
            out += got
        return tuple(out)
    return None


_Steps = list[tuple[str, tuple[str, ...]]]


def _chain(f: object) -> _Steps | None:
    """The step items of a sequence formula made by composition, else None."""
    op = getattr(f, "op", None)
    args = getattr(f, "args", ())
    if op == "F":
        inner = args[0]
        alts = _alt_atoms(inner)
        if alts is not None:
            return [("go", alts)]
        if inner.op == "G" and (alts := _alt_atoms(inner.args[0])) is not None:
            return [("settle", alts)]
        if inner.op == "&":
            return _at_chain(inner, "go")
        return None
    if op == "U":
        left, right = args
        if (alts := _alt_atoms(left)) is not None:
            kind = "hold"
        elif left.op == "!" and (alts := _alt_atoms(left.args[0])) is not None:
            kind = "shun"
        else:
            return None
        if right.op == "G" and (target := _alt_atoms(right.args[0])) is not None:
            return [(kind, alts), ("settle", target)]
        if (target := _alt_atoms(right)) is not None:
            return [(kind, alts), ("go", target)]
        rest = _at_chain(right, "go") if right.op == "&" else None
        return None if rest is None else [(kind, alts), *rest]
    if op == "|":
        return _any_group(f)
    return None


def _at_chain(f: object, kind: str) -> _Steps | None:
    """``alts & rest`` as the steps "reach alts, then rest".

    The rest is a sequence, or the visits ``F b & F c`` of a final any-order group.
    """
    boolean = [a for a in f.args if a.is_boolean]  # type: ignore[attr-defined]
    temporal = [a for a in f.args if not a.is_boolean]  # type: ignore[attr-defined]
    if len(boolean) != 1 or not temporal:
        return None
    alts = _alt_atoms(boolean[0])
    if alts is None:
        return None
    if len(temporal) == 1:
        rest = _chain(temporal[0])
        return None if rest is None else [(kind, alts), *rest]
    group = [_alt_atoms(t.args[0]) if t.op == "F" else None for t in temporal]
    if any(g is None for g in group) or len(group) > MAX_ANY_GROUP:
        return None
    return [(kind, alts), *[("any", g) for g in group if g is not None]]


def _any_group(f: object) -> _Steps | None:
    """An or of every order of an any-order group followed by the same rest."""
    chains = [_chain(d) for d in f.args]  # type: ignore[attr-defined]
    if any(c is None for c in chains):
        return None
    full = [c for c in chains if c is not None]
    for k in range(2, MAX_ANY_GROUP + 1):
        if math.factorial(k) != len(full):
            continue
        heads = [c[:k] for c in full]
        tails = {tuple(c[k:]) for c in full}
        if len(tails) != 1 or any(kind != "go" for h in heads for kind, _ in h):
            continue
        members = [frozenset(alts) for _, alts in heads[0]]
        orders = {tuple(frozenset(alts) for _, alts in h) for h in heads}
        if len(set(members)) == k and orders == set(itertools.permutations(members)):
            tail = list(next(iter(tails)))
            if not tail:
                return None
            return [("any", tuple(sorted(m))) for m in members] + tail
    return None


def from_formula(formula: object) -> Sketch | None:
    """Recognise a formula of the composed fragment.

    Args:
        formula: an :class:`apmdp.ltl.Formula`.

    Returns:
        A sketch that composes to an equivalent formula, or None when the formula is not
        in the fragment.
    """
    conjuncts = list(formula.args) if getattr(formula, "op", None) == "&" else [formula]  # type: ignore[attr-defined]
    items: list[Item] = []
    visits: list[tuple[str, ...]] = []
    chains: list[_Steps] = []
    for c in conjuncts:
        if c.op == "G":
            if (neg := _neg_atoms(c.args[0])) is not None:
                items.append(Item("never", neg))
                continue
            if (alts := _alt_atoms(c.args[0])) is not None:
                items.append(Item("always", alts))
                continue
            return None
        if c.op == "F" and (alts := _alt_atoms(c.args[0])) is not None:
            visits.append(alts)
            continue
        chain = _chain(c)
        if chain is None:
            return None
        chains.append(chain)
    if len(chains) > 1 or (chains and visits):
        return None
    steps: list[Item] = []
    if chains:
        steps = [Item(k, a) for k, a in chains[0]]
    elif len(visits) == 1:
        steps = [Item("go", visits[0])]
    elif len(visits) > MAX_ANY_GROUP:
        return None
    elif visits:
        steps = [Item("any", v) for v in visits]
    merged = tuple(steps + items)
    if not merged:
        return None
    try:
        _check(merged, "")
    except TranslationError:
        return None
    return Sketch(merged)


# -- plain English ----------------------------------------------------------------------
def _list(names: Sequence[str], word: str) -> str:
    if len(names) == 1:
        return names[0]
    return ", ".join(names[:-1]) + f" {word} " + names[-1]


def verbalise(sketch: Sketch, *, name: object = None) -> str:
    """Write a sketch in plain English.

    Args:
        sketch: the sketch (grounded or lifted).
        name: a function from a place to its words (default: the proposition name as it
            is, e.g. ``red_room``).

    Returns:
        One line, e.g. ``"go to red_room, then go to landmark_3; never enter green_room"``.
    """
    show = name if callable(name) else (lambda a: a)

    def alts(atoms: Iterable[str], word: str = "or") -> str:
        return _list([str(show(a)) for a in atoms], word)

    steps = sketch.steps()
    parts: list[str] = []
    i = 0
    while i < len(steps):
        kind, members = steps[i]
        if kind == "go":
            parts.append(f"go to {alts(members[0])}")
        elif kind == "settle":
            parts.append(f"go to {alts(members[0])} and stay there")
        elif kind == "any":
            group = [alts(m) for m in members]
            parts.append(f"visit {_list(group, 'and')} in any order")
        else:
            nxt_kind, nxt = steps[i + 1]
            verb = "stay in" if kind == "hold" else "avoid"
            tail = " and stay there" if nxt_kind == "settle" else ""
            parts.append(f"{verb} {alts(members[0])} until you reach {alts(nxt[0])}{tail}")
            i += 1
        i += 1
    text = ", then ".join(parts)
    constraints = []
    for item in sketch.items:
        if item.kind == "never":
            constraints.append(f"never enter {alts(item.atoms)}")
        elif item.kind == "always":
            constraints.append(f"stay in {alts(item.atoms)} the whole time")
    if constraints:
        text = "; ".join([text, *constraints]) if text else "; ".join(constraints)
    origins = [a for item in sketch.items if item.kind == "from" for a in item.atoms]
    if origins:
        text = f"starting from {alts(origins, 'and')}, {text}"
    return text


def read_back(formula: str) -> str | None:
    """A formula in plain English, when it is in the fragment that sketches compose.

    Args:
        formula: a formula as text (corpus or Spot syntax).

    Returns:
        The read-back (see :func:`apmdp.lang.sketch.verbalise`), or None when the formula
        does not parse or is outside the fragment.
    """
    from apmdp import ltl
    from apmdp.errors import ParseError

    try:
        parsed = ltl.parse(formula)
    except ParseError:
        return None
    sketch = from_formula(parsed)
    return None if sketch is None else verbalise(sketch)
