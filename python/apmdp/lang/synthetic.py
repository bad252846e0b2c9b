"""Synthetic training commands: the five-template grammar and the recursive sketch grammar.

Two grammars live here, both written from general English usage for instructing robots,
drones and assistants (nothing is derived from corpus lines or evaluation sets):

* :func:`generate`, the first grammar: five two-place formula templates (``F a``;
  ``F (a & F b)``; ``!a U b``; ``F a & G !b``; ``F a & G b``), each with hand-written
  phrasings (:data:`apmdp.lang.phrases.PHRASES`), yielding command/formula pairs.
* :func:`generate_sketches`, the recursive grammar: it samples a random task structure
  (a *sketch*: steps in sequence, any-order groups, choices, stay-until and avoid-until
  steps, a final stay, places never entered, an invariant, an origin; see
  :mod:`apmdp.lang.sketch`) over 1-6 places and realises it as English with varied verbs,
  connectives, word orders (goal before constraint, "B, but first A", "after A, B",
  "through A to B"), lists, subordinate constraint clauses, fillers, terse styles and
  typos. The pair's formula is the grounded sketch text, e.g. ``go red_room go
  blue_room never green_room``: steps in execution order, constraints where they are
  mentioned relative to the steps.

Places are rendered from :func:`apmdp.lang.lifting.expressions`, so every place phrase
lifts to its proposition, and lifting finds no place that the sketch does not name.
"""

from __future__ import annotations

import itertools
import re
from bisect import bisect_right
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from apmdp.lang import phrases as ph
from apmdp.lang.corpus import Pair
from apmdp.lang.lifting import CORPUS_PROPOSITIONS, NUMBER_WORDS, Lexicon, expressions
from apmdp.lang.phrases import PHRASES, SLOTS
from apmdp.lang.sketch import parse_sketch

__all__ = ["PHRASES", "SLOTS", "TEMPLATES", "generate", "generate_sketches", "surface"]

#: The formula of each template, in the corpus' token syntax, over ``{a}`` and ``{b}``.
TEMPLATES: dict[str, str] = {
    "reach": "F ( {a} )",
    "sequence": "F ( {a} & F ( {b} ) )",
    "until": "~ ( {a} ) U ( {b} )",
    "avoid": "F ( {a} ) & G ( ~ ( {b} ) )",
    "stay": "F ( {a} ) & G ( {b} )",
}

_SLOT = re.compile(r"\{(\w+)\}")


def surface(name: str, rng: np.random.Generator) -> str:
    """A random referring expression for a proposition, with a determiner when natural.

    Args:
        name: the proposition.
        rng: the random source.

    Returns:
        e.g. ``the 2nd floor``, ``landmark one``, ``the red room``, ``floor 3``.
    """
    options = [
        e for e in expressions(name) if not _GLUED & set(e) and "#" not in e and "no" not in e
    ]
    expr = options[int(rng.integers(len(options)))]
    text = " ".join(expr)
    # "the" before "<modifier> <noun>" and ordinal forms; none before "landmark 1"
    article = len(expr) > 1 and not expr[-1].isdigit() and expr[-1] not in _NUMBER_ENDINGS
    if (article and rng.random() < 0.85) or (len(expr) == 1 and rng.random() < 0.5):
        text = "the " + text
    return text


# Numbers written as words with an ordinal suffix ("twond"): not used as generated names.
_GLUED = frozenset(w + suffix for w in NUMBER_WORDS[1:] for suffix in ("st", "nd", "rd", "th"))
# A name ending in a number word takes no article ("landmark two", not "the landmark two").
_NUMBER_ENDINGS = frozenset(NUMBER_WORDS)


def _expand(phrase: str, refs: dict[str, str], rng: np.random.Generator) -> str:
    def fill(m: re.Match[str]) -> str:
        key = m.group(1)
        if key in refs:
            return refs[key]
        options = SLOTS[key]
        return options[int(rng.integers(len(options)))]

    text = _SLOT.sub(fill, phrase)
    lead = SLOTS["lead"][int(rng.integers(len(SLOTS["lead"])))]
    end = SLOTS["end"][int(rng.integers(len(SLOTS["end"])))]
    text = f"{lead} {text}{end}"
    return " ".join(text.split())


def generate(
    n: int,
    *,
    propositions: Iterable[str] | None = None,
    seed: int | np.random.Generator | None = 0,
    weights: Sequence[float] | None = None,
) -> list[Pair]:
    """Sample command/formula pairs from the grammar.

    Args:
        n: number of pairs.
        propositions: the names to refer to (default: the corpus' twelve).
        seed: the random source.
        weights: probability of each template in :data:`TEMPLATES` order (default: uniform
            over the four two-referent templates, half as often the one-referent ``reach``).

    Returns:
        The pairs; formulas in intent form (``F ( a ) & G ( ~ ( b ) )`` for "avoid").
    """
    props = list(dict.fromkeys(CORPUS_PROPOSITIONS if propositions is None else propositions))
    if len(props) < 2:
        raise ValueError(f"the grammar needs at least two propositions, got {props}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    names = list(TEMPLATES)
    w = np.asarray(weights if weights is not None else [0.5, 1, 1, 1, 1], dtype=float)
    if w.shape != (len(names),) or (w < 0).any() or w.sum() <= 0:
        raise ValueError(f"weights must be {len(names)} non-negative numbers, got {weights}")
    w = w / w.sum()
    out = []
    for _ in range(n):
        t = names[int(rng.choice(len(names), p=w))]
        a, b = (props[i] for i in rng.choice(len(props), size=2, replace=False))
        phrase = PHRASES[t][int(rng.integers(len(PHRASES[t])))]
        sentence = _expand(phrase, {"a": surface(a, rng), "b": surface(b, rng)}, rng)
        out.append(Pair(sentence, TEMPLATES[t].format(a=a, b=b)))
    return out


# ========================================================================================
# The recursive sketch grammar
# ========================================================================================


class _Rand:
    """Uniform numbers from a numpy Generator, drawn in blocks (a draw per call is slow)."""

    __slots__ = ("_gen", "_pop")

    def __init__(self, gen: np.random.Generator) -> None:
        self._gen = gen
        self._pop: Callable[[], float] = [].pop

    def u(self) -> float:
        try:
            return self._pop()
        except IndexError:
            # reversed, so that pop() returns the block's numbers in their drawn order
            self._pop = self._gen.random(4096)[::-1].tolist().pop
            return self._pop()

    def chance(self, p: float) -> bool:
        return self.u() < p

    def below(self, n: int) -> int:
        return int(self.u() * n)

    def pick(self, seq: Sequence[str]) -> str:
        return seq[int(self.u() * len(seq))]

    def weighted(self, weights: Sequence[float]) -> int:
        x = self.u() * sum(weights)
        for i, w in enumerate(weights):
            x -= w
            if x < 0:
                return i
        return len(weights) - 1


# -- templates --------------------------------------------------------------------------
_COMPILED: dict[str, tuple[str, ...]] = {}


def _parts(template: str) -> tuple[str, ...]:
    """A template split into literals (even positions) and slot names (odd positions)."""
    parts = _COMPILED.get(template)
    if parts is None:
        parts = _COMPILED[template] = tuple(_SLOT.split(template))
    return parts


def _fill(
    r: _Rand,
    template: str,
    args: Mapping[str, str],
    words: Mapping[str, Sequence[str]] = ph.WORDS,
) -> str:
    """Fill a template: argument slots from ``args``, the others from ``words``."""
    parts = _COMPILED.get(template) or _parts(template)
    if len(parts) == 1:
        return template
    out = list(parts)
    for i in range(1, len(parts), 2):
        key = parts[i]
        value = args.get(key)
        if value is None:
            options = words[key]
            value = options[int(r.u() * len(options))]
            if "{" in value:
                value = _fill(r, value, args, words)
        out[i] = value
    return "".join(out)


_NEEDS: dict[str, frozenset[str]] = {}


def _usable(template: str, args: Mapping[str, str]) -> bool:
    """Whether every argument slot of ``template`` is in ``args``."""
    needs = _NEEDS.get(template)
    if needs is None:
        slots = _parts(template)[1::2]
        needs = _NEEDS[template] = frozenset(p for p in slots if p not in ph.WORDS)
    return needs <= args.keys()


def _choose(r: _Rand, table: Sequence[str], args: Mapping[str, str]) -> str:
    """A random template of ``table`` whose argument slots are all in ``args``."""
    for _ in range(6):
        t = r.pick(table)
        if _usable(t, args):
            return t
    usable = [t for t in table if _usable(t, args)]
    return r.pick(usable)


_ENDS_X: dict[int, tuple[str, ...]] = {}


def _ending_in_x(table: tuple[str, ...]) -> tuple[str, ...]:
    """The templates of ``table`` that end in their ``{X}`` (a settle tail may follow)."""
    out = _ENDS_X.get(id(table))
    if out is None:
        out = _ENDS_X[id(table)] = tuple(t for t in table if t.endswith("{X}"))
    return out


# -- the world's places -----------------------------------------------------------------
_PLACE_OPEN, _PLACE_CLOSE = "\x01", "\x02"
# around a phrase that names several places ("the red and blue rooms")
_GROUP_OPEN, _GROUP_CLOSE = "\x03", "\x04"
# the pieces of a text that are place phrases (odd positions after a split)
_PROTECTED = re.compile("(\x03[^\x04]*\x04|\x01[^\x02]*\x02)")
_PLURAL_HEADS = frozenset({"rooms", "floors"})
# Relative weight of a referring expression by its words: people mostly say "floor" and
# "room"; "storey", "region" and "floor number 2" are rarer.
_WORD_WEIGHT = {
    "floor": 6.0,
    "level": 2.0,
    "storey": 0.4,
    "story": 0.4,
    "room": 6.0,
    "area": 1.0,
    "zone": 1.0,
    "region": 0.4,
    "number": 0.25,
}
_FLOOR_WORDS = frozenset({"floor", "level", "storey", "story"})
_ROOM_WORDS = frozenset({"room", "area", "zone", "region"})
_PREP = {
    "floor": ("on", "on", "on", "on", "within", "in"),
    "room": ("in", "in", "inside", "within"),
    "landmark": ("at", "at", "near"),
    "other": ("in", "at"),
}
_FROM_PREP = {"floor": ("on",), "room": ("in",), "landmark": ("at",), "other": ("at", "in")}


@dataclass
class _World:
    """The propositions' referring expressions and kinds, checked against the lifter."""

    names: tuple[str, ...]
    options: dict[str, tuple[tuple[str, bool], ...]]
    cum: dict[str, tuple[float, ...]]
    kind: dict[str, str]
    ellipsis: dict[str, tuple[str, str]]
    ellipsis_pairs: frozenset[tuple[str, str]]
    lexicon: Lexicon
    clean_words: dict[str, bool] = field(default_factory=dict)

    @classmethod
    def build(cls, props: Sequence[str]) -> _World:
        lex = Lexicon(props)
        options: dict[str, tuple[tuple[str, bool], ...]] = {}
        cum: dict[str, tuple[float, ...]] = {}
        kind: dict[str, str] = {}
        ellipsis: dict[str, tuple[str, str]] = {}
        for name in props:
            opts: list[tuple[str, bool]] = []
            weights: list[float] = []
            for e in expressions(name):
                if _GLUED & set(e) or "#" in e or "no" in e or _PLURAL_HEADS & set(e):
                    continue
                text = " ".join(e)
                lifted = lex.lift(text)
                if lifted.referents != (name,) or lifted.tokens != ("#0",):
                    continue
                w = 0.3 if "_" in text else 1.0
                for word in e:
                    w *= _WORD_WEIGHT.get(word, 1.0)
                if len(e) == 1 and "_" not in text:
                    w *= 2.0  # a bare modifier ("red")
                article = len(e) > 1 and not e[-1].isdigit() and e[-1] not in _NUMBER_ENDINGS
                opts.append((text, article))
                weights.append(w)
            if not opts:
                continue
            options[name] = tuple(opts)
            total, acc = 0.0, []
            for w in weights:
                total += w
                acc.append(total)
            cum[name] = tuple(acc)
            parts = name.lower().split("_")
            words = set(parts)
            kind[name] = (
                "floor"
                if words & _FLOOR_WORDS
                else "room"
                if words & _ROOM_WORDS
                else "landmark"
                if "landmark" in words
                else "other"
            )
            if len(parts) == 2 and parts[1] == "room" and parts[0].isalpha():
                ellipsis[name] = ("room", parts[0])
            elif len(parts) == 2 and parts[1] == "floor" and parts[0] in _ORDINALS:
                ellipsis[name] = ("floor", parts[0])
        if not options:
            raise ValueError(f"no proposition of {list(props)} has a referring expression")
        pairs = set()
        el = list(ellipsis)
        if len(el) <= 40:
            for a in el:
                for b in el:
                    if a == b or ellipsis[a][0] != ellipsis[b][0]:
                        continue
                    cls_, head = ellipsis[a][0], ellipsis[a][0] + "s"
                    text = f"the {ellipsis[a][1]} and {ellipsis[b][1]} {head}"
                    text2 = f"the {ellipsis[a][1]} or {ellipsis[b][1]} {cls_}"
                    if lex.lift(text).referents == (a, b) == lex.lift(text2).referents:
                        pairs.add((a, b))
        return cls(tuple(options), options, cum, kind, ellipsis, frozenset(pairs), lex)

    def clean(self, word: str) -> bool:
        """Whether a (misspelt) word lifts to itself and to no place."""
        ok = self.clean_words.get(word)
        if ok is None:
            lifted = self.lexicon.lift(word)
            ok = lifted.tokens == lifted.words and not lifted.referents
            self.clean_words[word] = ok
        return ok


_ORDINALS = frozenset(
    ("first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth")
)


# -- sketch structure -------------------------------------------------------------------
@dataclass(slots=True)
class _Unit:
    """One step of the sequence.

    A ``go``/``settle``/``hold``/``shun`` step has atoms, an ``any`` group members; a hold
    or shun waits for its ``nxt`` (a go or settle unit). ``back`` marks a revisit.
    """

    kind: str
    atoms: list[str] = field(default_factory=list)
    members: list[list[str]] = field(default_factory=list)
    nxt: _Unit | None = None
    back: bool = False

    def items(self) -> list[str]:
        if self.kind == "any":
            return ["any " + " or ".join(m) for m in self.members]
        out = [self.kind + " " + " or ".join(self.atoms)]
        if self.nxt is not None:
            out += self.nxt.items()
        return out


@dataclass(slots=True)
class _Glob:
    """A constraint (never, always) or an origin (from) and where it was mentioned."""

    kind: str
    atoms: list[str]
    pos: int = 0


#: Distribution of the number of distinct places (1..6).
_PLACE_COUNT = (0.12, 0.2, 0.22, 0.19, 0.14, 0.13)
_MAX_UNITS = 5


class _Sampler:
    """Samples sketch structures and assigns the world's places to them."""

    def __init__(self, r: _Rand, world: _World) -> None:
        self.r = r
        self.floors = [n for n in world.names if world.kind[n] == "floor"]
        self.marks = [n for n in world.names if world.kind[n] == "landmark"]
        self.rooms = [n for n in world.names if world.kind[n] in ("room", "other")]
        self.n_props = len(world.names)

    def sample(self) -> tuple[list[_Unit], list[_Glob]]:
        r = self.r
        k = min(1 + r.weighted(_PLACE_COUNT), self.n_props)
        self.prefs: list[str] = []
        globs: list[_Glob] = []
        budget = k
        if budget >= 2 and r.chance(0.4):
            m = min(1 + r.weighted((0.55, 0.3, 0.15)), budget - 1)
            atoms = self._new("other" if r.chance(0.85) else "", m)
            budget -= m
            if m >= 2 and r.chance(0.25):
                cut = 1 + r.below(m - 1)
                globs += [_Glob("never", atoms[:cut]), _Glob("never", atoms[cut:])]
            else:
                globs.append(_Glob("never", atoms))
        if budget >= 2 and r.chance(0.25):
            m = 2 if budget >= 3 and r.chance(0.1) else 1
            globs.append(_Glob("always", self._new("floor" if r.chance(0.85) else "room", m)))
            budget -= m
        if budget >= 2 and r.chance(0.1):
            globs.append(_Glob("from", self._new("other" if r.chance(0.9) else "", 1)))
            budget -= 1
        units = self._units(budget)
        self._assign()
        return units, globs

    def _new(self, pref: str, m: int) -> list[str]:
        """``m`` new place slots (named by :meth:`_assign`) with a kind preference."""
        n = len(self.prefs)
        self.prefs += [pref] * m
        return [str(i) for i in range(n, n + m)]

    def _goal(self, m: int) -> list[str]:
        return self._new("other" if self.r.chance(0.8) else "", m)

    def _assign(self) -> None:
        """Name the place slots: distinct propositions, of the preferred kind if any is left.

        Preferences: ``floor`` (an invariant, a place held), ``room`` (not a landmark),
        ``other`` (not a floor: goals, places avoided) or none.
        """
        floors, rooms, marks = list(self.floors), list(self.rooms), list(self.marks)
        tiers = {
            "floor": ((floors,), (rooms, marks)),
            "room": ((rooms,), (floors, marks)),
            "other": ((rooms, marks), (floors,)),
            "": ((floors, rooms, marks),),
        }
        prefs = self.prefs
        names: list[str] = [""] * len(prefs)
        order = [i for i, p in enumerate(prefs) if p] + [i for i, p in enumerate(prefs) if not p]
        for i in order:
            for pools in tiers[prefs[i]]:
                total = sum(len(pool) for pool in pools)
                if total:
                    break
            j = self.r.below(total)
            for pool in pools:
                if j < len(pool):
                    names[i] = pool[j]
                    pool[j] = pool[-1]
                    pool.pop()
                    break
                j -= len(pool)
        self.names = names

    # -- steps -------------------------------------------------------------------------
    def _units(self, s: int) -> list[_Unit]:
        r = self.r
        units: list[_Unit] = []
        rem = s
        backs = 0
        while rem > 0:
            slots = _MAX_UNITS - len(units)
            prev = units[-1].kind if units else ""
            if slots == 1:
                units.append(self._exact(rem, prev))
                break
            fits = rem - 1 <= 2 * (slots - 1)
            weights = [
                5.0 if fits else 0.0,  # go to one place
                1.0 if rem >= 2 else 0.0,  # go to one of several
                1.4 if rem >= 2 and prev != "any" else 0.0,  # any-order group
                0.7 if rem >= 2 else 0.0,  # hold until
                0.9 if rem >= 2 else 0.0,  # shun until
                0.7 if units and not backs and fits and self._back_candidates(units) else 0.0,
            ]
            choice = r.weighted(weights)
            if choice == 0:
                units.append(_Unit("go", self._goal(1)))
                rem -= 1
            elif choice == 1:
                m = 3 if rem >= 3 and r.chance(0.25) else 2
                units.append(_Unit("go", self._goal(m)))
                rem -= m
            elif choice == 2:
                size = min(rem, 2 + r.weighted((0.55, 0.3, 0.15)))
                units.append(self._any(size, rem))
                rem -= sum(len(m) for m in units[-1].members)
            elif choice in (3, 4):
                h = 2 if rem >= 3 and r.chance(0.1) else 1
                n = 2 if rem - h >= 2 and r.chance(0.1) else 1
                units.append(self._until("hold" if choice == 3 else "shun", h, n))
                rem -= h + n
            else:
                cands = self._back_candidates(units)
                units.append(_Unit("go", [cands[r.below(len(cands))]], back=True))
                backs += 1
        self._settle(units)
        return units

    def _any(self, size: int, budget: int) -> _Unit:
        members = []
        extra = budget - size
        for _ in range(size):
            m = 2 if extra > 0 and self.r.chance(0.06) else 1
            extra -= m - 1
            members.append(self._goal(m))
        return _Unit("any", members=members)

    def _until(self, kind: str, h: int, n: int) -> _Unit:
        x = self.r.u()
        if kind == "hold":
            pref = "floor" if x < 0.6 else "room" if x < 0.9 else ""
        else:
            pref = "other" if x < 0.9 else ""
        held = self._new(pref, h)
        return _Unit(kind, held, nxt=_Unit("go", self._goal(n)))

    def _exact(self, c: int, prev: str) -> _Unit:
        """One unit that names exactly ``c`` new places (the last free step)."""
        r = self.r
        if c == 1:
            return _Unit("go", self._goal(1))
        choice = r.weighted((0.9 if c <= 3 else 0.0, 1.4 if prev != "any" else 0.0, 0.7, 0.9))
        if choice == 0:
            return _Unit("go", self._goal(c))
        if choice == 1:
            return self._any(min(c, 4), c)
        h = max(1, c - 3) if c > 3 else (1 if c == 2 or r.chance(0.6) else 2)
        return self._until("hold" if choice == 2 else "shun", h, c - h)

    def _back_candidates(self, units: list[_Unit]) -> list[str]:
        last = units[-1]
        last_atoms = last.nxt.atoms if last.nxt is not None else last.atoms
        return [
            u.atoms[0]
            for u in units[:-1]
            if u.kind == "go" and len(u.atoms) == 1 and not u.back and u.atoms != last_atoms
        ]

    def _settle(self, units: list[_Unit]) -> None:
        if not self.r.chance(0.15):
            return
        last = units[-1]
        if last.kind == "go":
            last.kind = "settle"
        elif last.nxt is not None:
            last.nxt.kind = "settle"

    def ground(self, units: list[_Unit], globs: list[_Glob]) -> None:
        """Replace the place slots by the assigned propositions."""
        names = self.names

        def sub(atoms: list[str]) -> list[str]:
            return [names[int(a)] for a in atoms]

        for u in units:
            u.atoms = sub(u.atoms)
            u.members = [sub(m) for m in u.members]
            if u.nxt is not None:
                u.nxt.atoms = sub(u.nxt.atoms)
        for g in globs:
            g.atoms = sub(g.atoms)


# -- realisation ------------------------------------------------------------------------
@dataclass(slots=True)
class _Seg:
    """Consecutive steps realised as one phrase.

    Attributes:
        text: the phrase.
        n: how many units it covers.
        closed: it ends on an earlier step than its last ("B, but first A"), so only a
            sentence break may follow.
        verb: it starts with a verb (a "first" may go before it).
        np: it is a noun phrase that continues a connective ("then B").
        go: it is one go step (so "once you're there" may follow).
        bare: it is an any-order group written "A and B" with no order words, so no
            "and then" may follow (it would read as a list in order).
    """

    text: str
    n: int
    closed: bool = False
    verb: bool = True
    np: bool = False
    go: bool = False
    bare: bool = False


# "first" right before a place phrase would merge with it ("first landmark 3", "first,
# the second floor" read as the first landmark, the first floor): such texts are redrawn.
_ORDINAL_BEFORE_PLACE = re.compile("\\bfirst(?: \x03?\x01(?!the )| ?(?:,|/| and| or) \x03?\x01)")
_BARE_ANY = frozenset(
    ("{visit} {L}", "{visit} {L} at some point", "make sure you {visit} {L}", "each of {L}")
)
_BREAKS = (". then", ". after that,", ". next,", "; after that,", ". afterwards,", "; then")
_BREAKS_NP = (". then", "; then", ". after that,", ". next,")
_QUESTION_LEADS = frozenset({"can you", "could you", "could you please", "would you"})
_MISSPELT_RE = re.compile(r"\b(" + "|".join(re.escape(w) for w in ph.MISSPELT) + r")\b")
_WORD_RE = re.compile(r"[a-z]{4,}")
_CASUAL_RE = re.compile(
    r"(?<![\w'])("
    + "|".join(re.escape(w) for w in sorted(ph.CASUAL, key=len, reverse=True))
    + r")(?![\w'])"
)
_TIDY = (
    (" ,", ","),
    (" .", "."),
    (" ;", ";"),
    (" :", ":"),
    (" !", "!"),
    (" ?", "?"),
    (" )", ")"),
    ("( ", "("),
    (",,", ","),
    (",.", "."),
    (".,", "."),
    (";,", ";"),
    (":,", ":"),
    ("..", "."),
    (",;", ";"),
    (";.", "."),
    (",!", "!"),
    (",?", "?"),
    (".!", "!"),
)


class _Realiser:
    """Writes one sketch structure as an English command."""

    def __init__(self, r: _Rand, world: _World) -> None:
        self.r = r
        self.w = world
        self.terse = False
        # whether the last any-order group was written as a bare "A and B" (no order words)
        self.bare = False

    # -- places ------------------------------------------------------------------------
    def place(self, name: str) -> str:
        r, w = self.r, self.w
        opts = w.options[name]
        cum = w.cum[name]
        text, article = opts[min(bisect_right(cum, r.u() * cum[-1]), len(cum) - 1)]
        bare = 0.1 if "_" in text else 0.5  # a raw name ("red_room") mostly without "the"
        if not self.terse and ((article and r.u() < 0.85) or (" " not in text and r.u() < bare)):
            text = "the " + text
        return _PLACE_OPEN + text + _PLACE_CLOSE

    def _ellipsis(self, atoms: Sequence[str], word: str) -> str | None:
        w = self.w
        if len(atoms) < 2 or any(a not in w.ellipsis for a in atoms):
            return None
        cls_ = w.ellipsis[atoms[0]][0]
        if cls_ == "floor" and len(atoms) > 2:
            return None
        for a, b in itertools.pairwise(atoms):
            if (a, b) not in w.ellipsis_pairs:
                return None
        mods = [w.ellipsis[a][1] for a in atoms]
        head = cls_ + "s" if word == "and" else cls_
        last = f"{mods[-1]} {head}"
        body = ", ".join(_PLACE_OPEN + m + _PLACE_CLOSE for m in mods[:-1])
        the = "" if self.terse else "the "
        # the whole ellipsis is one place phrase (casual typing leaves its words alone)
        return f"{_GROUP_OPEN}{the}{body} {word} {_PLACE_OPEN}{last}{_PLACE_CLOSE}{_GROUP_CLOSE}"

    def alts(self, atoms: Sequence[str], *, either: float = 0.2) -> str:
        """The places of a choice: "A or B", "either A, B or C"."""
        r = self.r
        if len(atoms) == 1:
            return self.place(atoms[0])
        if r.chance(0.2):
            e = self._ellipsis(atoms, "or")
            if e is not None:
                return e
        ps = [self.place(a) for a in atoms]
        if len(ps) == 2:
            x = r.u()
            if x < either:
                return f"either {ps[0]} or {ps[1]}"
            if x < either + 0.05:
                return f"{ps[0]} / {ps[1]}"
            if x < either + 0.1:
                return f"{ps[0]} or else {ps[1]}"
            if x < either + 0.14:
                return f"one of {ps[0]} and {ps[1]}"
            return f"{ps[0]} or {ps[1]}"
        head = ", ".join(ps[:-1])
        x = r.u()
        if x < either * 0.55:
            return f"either {head} or {ps[-1]}"
        if x < either:
            return f"{r.pick(('one of', 'any of'))} {head} or {ps[-1]}"
        if x < 0.35:
            return f"{head}, or {ps[-1]}"
        if x < 0.45:
            return " or ".join(ps)
        return f"{head} or {ps[-1]}"

    def conj(self, parts: Sequence[str], *, atoms: Sequence[str] | None = None) -> str:
        """A list joined with "and": "A, B and C", "A as well as B"."""
        r = self.r
        if atoms is not None and r.chance(0.15):
            e = self._ellipsis(atoms, "and")
            if e is not None:
                return e
        if len(parts) == 1:
            return parts[0]
        if len(parts) == 2:
            x = r.u()
            if x < 0.72:
                return f"{parts[0]} and {parts[1]}"
            if x < 0.8:
                return f"{parts[0]} as well as {parts[1]}"
            if x < 0.86:
                return f"{parts[0]} and also {parts[1]}"
            if x < 0.91:
                return f"{parts[0]} plus {parts[1]}"
            if x < 0.95:
                return f"{parts[0]} & {parts[1]}"
            return f"{parts[0]} along with {parts[1]}"
        head = ", ".join(parts[:-1])
        x = r.u()
        if x < 0.55:
            return f"{head} and {parts[-1]}"
        if x < 0.85:
            return f"{head}, and {parts[-1]}"
        if x < 0.93:
            return " and ".join(parts)
        return f"{head}, as well as {parts[-1]}"

    def prep(self, name: str, table: Mapping[str, tuple[str, ...]] = _PREP) -> str:
        return self.r.pick(table[self.w.kind[name]])

    # -- one step ----------------------------------------------------------------------
    def _x(self, u: _Unit) -> str:
        """The places of a go/settle step, with "whichever is closer" now and then."""
        r = self.r
        if len(u.atoms) == 2 and r.chance(0.05):
            a, b = (self.place(x) for x in u.atoms)
            return f"whichever of {a} and {b} is {r.pick(('closer', 'nearest', 'easier'))}"
        if len(u.atoms) == 1 and self.w.kind[u.atoms[0]] in ("floor", "room") and r.chance(0.02):
            # "anywhere on the second floor": a place of the step, not an invariant
            where = r.pick(("anywhere", "somewhere", "any spot", "any part of"))
            prep = "" if where == "any part of" else " " + self.prep(u.atoms[0], _FROM_PREP)
            return f"{where}{prep} {self.place(u.atoms[0])}"
        text = self.alts(u.atoms)
        if len(u.atoms) > 1 and self.r.chance(0.15):
            text += _fill(self.r, "{choice_tail}", {})
        return text

    def _go_verb(self, first: bool, more: bool, last: bool = False) -> str:
        r = self.r
        if self.terse and r.chance(0.5):
            return r.pick(ph.WORDS["go_terse"])
        if last and r.chance(0.12):
            return r.pick(ph.WORDS["go_last"])
        if first and r.chance(0.12):
            return r.pick(ph.WORDS["go_start" if more and r.chance(0.4) else "go_first"])
        return _fill(r, "{go}", {})

    def imp(self, u: _Unit, *, first: bool = False, more: bool = False, last: bool = False) -> str:
        """A step as an imperative clause."""
        r = self.r
        if u.kind == "go":
            if u.back:
                x = self.place(u.atoms[0])
                t = r.pick(ph.WORDS["back"])
                return _fill(r, t, {"Xb": x}) if "{Xb}" in t else f"{t} {x}"
            return f"{self._go_verb(first, more, last and not first)} {self._x(u)}"
        if u.kind == "settle":
            return _fill(r, r.pick(ph.SETTLE_IMP), {"X": self._x(u)})
        if u.kind == "any":
            args = self._any_args(u)
            t = _choose(r, ph.ANY_IMP, args)
            self.bare = t in _BARE_ANY
            return _fill(r, t, args)
        return self._until(u)

    def np(self, u: _Unit) -> str:
        """A go/settle/any step after a connective ("then B")."""
        r = self.r
        if u.kind == "go":
            if u.back:
                x = self.place(u.atoms[0])
                return r.pick((f"back to {x}", f"{x} again", f"back to {x} again"))
            return self._x(u)
        if u.kind == "settle":
            return _fill(r, r.pick(ph.SETTLE_NP), {"X": self._x(u)})
        args = self._any_args(u)
        t = _choose(r, ph.ANY_NP, args)
        self.bare = t in _BARE_ANY
        return _fill(r, t, args)

    def ger(self, u: _Unit) -> str:
        r = self.r
        if u.kind == "any":
            args = self._any_args(u)
            return _fill(r, _choose(r, ph.ANY_GER, args), args)
        if u.back:
            return r.pick(("going back to ", "returning to ")) + self.place(u.atoms[0])
        return _fill(r, "{going}", {}) + " " + self._x(u)

    def perf(self, u: _Unit) -> str:
        r = self.r
        if u.kind == "any":
            args = self._any_args(u)
            return _fill(r, _choose(r, ph.ANY_PERF, args), args)
        if u.back:
            return r.pick(("gone back to ", "returned to ")) + self.place(u.atoms[0])
        return _fill(r, "{reached}", {}) + " " + self._x(u)

    def base(self, u: _Unit) -> str:
        """The step after "before you": "reach B", "visit A and B"."""
        if u.kind == "any":
            return _fill(self.r, "{visit} ", {}) + self._any_args(u)["L"]
        return _fill(self.r, "{reach}", {}) + " " + self._x(u)

    def _any_args(self, u: _Unit) -> dict[str, str]:
        parts = [self.alts(m, either=0.65) for m in u.members]
        flat = all(len(m) == 1 for m in u.members)
        args = {"L": self.conj(parts, atoms=[m[0] for m in u.members] if flat else None)}
        if flat and len(parts) == 2:
            args["L2"] = f"{parts[0]} and {parts[1]}"
        return args

    def _until(self, u: _Unit) -> str:
        """A hold or shun step with the step it waits for."""
        r = self.r
        assert u.nxt is not None
        nxt = u.nxt
        settle = nxt.kind == "settle"
        x = self._x(nxt)
        if u.kind == "hold":
            h = self.alts(u.atoms)
            args = {"X": x, "H": h, "P": self.prep(u.atoms[0])}
            args["hv"] = _fill(r, r.pick(ph.HOLD_VERB), args)
            table = ph.HOLD_END if settle or r.chance(0.7) else ph.HOLD_MID
        else:
            sa = self.conj([self.place(a) for a in u.atoms], atoms=u.atoms)
            so = self.alts(u.atoms) if len(u.atoms) > 1 else sa
            args = {"X": x, "Sa": sa, "So": so, "be": "is" if len(u.atoms) == 1 else "are"}
            if not settle and len(u.atoms) == 1 and len(nxt.atoms) == 1 and r.chance(0.25):
                return _fill(r, r.pick(PHRASES["until"]), {"a": sa, "b": x}, SLOTS)
            args["sv"] = _fill(r, r.pick(ph.SHUN_VERB), args)
            table = ph.SHUN_END if settle or r.chance(0.65) else ph.SHUN_MID
        if settle:
            return _fill(r, r.pick(_ending_in_x(table)) + r.pick(ph.SETTLE_TAIL), args)
        return _fill(r, r.pick(table), args)

    # -- several steps -----------------------------------------------------------------
    def segments(self, units: list[_Unit]) -> list[_Seg]:
        """Cut the steps into phrases: single steps, ordered lists, reordered pairs."""
        r = self.r
        n = len(units)
        segs: list[_Seg] = []
        i = 0
        while i < n:
            u = units[i]
            first = i == 0
            if n - i >= 2 and u.kind == "go":
                run = 1
                while i + run < n and units[i + run].kind == "go":
                    run += 1
                if i + run < n and units[i + run].kind == "settle":
                    run += 1
                if run >= 2 and r.chance(0.25):
                    size = 2 + r.below(run - 1)
                    segs.append(self._list(units[i : i + size], first))
                    i += size
                    continue
            if n - i >= 2 and r.chance(0.3):
                size = 2 if i + 2 < n and units[i + 1].kind == "go" and r.chance(0.2) else 1
                early, late = units[i : i + size], units[i + size]
                if _pairable(early, late):
                    segs.append(self._pair(early, late))
                    i += size + 1
                    continue
            go = u.kind == "go"
            self.bare = False
            if not first and u.kind in ("go", "settle", "any") and r.chance(0.35):
                segs.append(_Seg(self.np(u), 1, verb=False, np=True, go=go))
            else:
                text = self.imp(u, first=first, more=n > 1, last=i == n - 1)
                segs.append(_Seg(text, 1, go=go))
            segs[-1].bare = self.bare
            i += 1
        return segs

    def _list(self, units: list[_Unit], first: bool) -> _Seg:
        """Go steps (the last may be a settle) as one ordered list."""
        r = self.r
        settle = units[-1].kind == "settle"
        choice = any(len(u.atoms) > 1 for u in units)
        items = [
            self.np(u) if u.back else self.alts(u.atoms, either=0.5) if choice else self._x(u)
            for u in units
        ]
        tail = ""
        if not choice and r.chance(0.45):
            q = self.conj(items) + " " + _fill(r, "{in_order}", {})
            if settle:
                tail = r.pick((" and stay at the last one", ", staying in the last one at the end"))
        else:
            x = r.u()
            if x < 0.3:
                q = ", then ".join(items)
            elif x < 0.45:
                q = " then ".join(items)
            elif x < 0.75:
                q = ", ".join(items[:-1]) + r.pick((" and then ", ", and then ", ", then "))
                q += items[-1]
            elif x < 0.85 and len(items) == 2:
                q = f"{items[0]}, followed by {items[1]}"
            elif x < 0.84:
                q = " -> ".join(items)
            elif x < 0.88:
                q = " followed by ".join(items)
            elif x < 0.94:
                q = items[0] + " first, then " + r.pick((", then ", " and then ")).join(items[1:])
            else:
                q = ", ".join(items[:-1]) + r.pick((", and finally ", " and finally "))
                q += items[-1]
            if settle:
                tail = _fill(r, r.pick(ph.SETTLE_TAIL), {})
        # later in a sentence, only the lists that continue it ("... then visit A, B and C")
        template = r.pick(ph.LIST_T if first else ph.LIST_T[:6])
        text = _fill(r, template, {"Q": q + tail})
        bare = template == "{Q}"
        return _Seg(text, len(units), verb=not template.startswith(("{Q}", "the", "your")), np=bare)

    def _pair(self, early: list[_Unit], late: _Unit) -> _Seg:
        """The later step named with the earlier one(s): after, before, but first, via."""
        r = self.r
        go_only = all(u.kind == "go" for u in early)
        args: dict[str, str] = {}
        if len(early) == 1:
            e = early[0]
            args["UI"] = self.imp(e)
            args["UG"] = self.ger(e)
            args["UP"] = self.perf(e)
            if go_only:
                args["UN"] = self.np(e)
        else:
            conn = r.pick((" and then ", " and after that "))
            args["UI"] = self.imp(early[0]) + conn + self.np(early[1])
            args["UG"] = self.ger(early[0]) + conn + self.np(early[1])
            args["UP"] = self.perf(early[0]) + conn + self.np(early[1])
            args["UN"] = self.np(early[0]) + conn.replace(" then ", " then to ") + self.np(early[1])
        settle = late.kind == "settle"
        args["VI"] = self.imp(late)
        if not settle:
            args["VG"] = self.ger(late)
            args["VB"] = self.base(late)
        if late.kind != "any":
            args["VN"] = self._x(late)
        weights = [
            0.3,  # after
            0.1 if go_only else 0.0,  # after + noun phrase
            0.0 if settle else 0.2,  # before
            0.2,  # but first
            0.25 if go_only and late.kind != "any" else 0.0,  # via
        ]
        kind = r.weighted(weights)
        if kind == 4:
            if not settle and r.chance(0.3):
                t = r.pick(ph.PAIR_VIA)
            elif settle:
                t = r.pick(_VIA_TO_END) + r.pick(ph.SETTLE_TAIL)
            else:
                t = r.pick(ph.PAIR_VIA_END)
            text = _fill(r, t, args)
            return _Seg(text, len(early) + 1, verb=not t.startswith("through"))
        table = (ph.PAIR_AFTER, ph.PAIR_AFTER_NP, ph.PAIR_BEFORE, ph.PAIR_FIRST)[kind]
        t = _choose(r, table, args)
        if kind in (0, 1) and (settle or len(early) > 1) and t.startswith(("{VI}", "{VN}")):
            # "go to C and stay there after A" reads as staying after A, and "go to C
            # after A, then B" as C before B: the earlier steps go first
            t = r.pick(_AFTER_U_FIRST)
        last_slot = _parts(t)[-2] if len(_parts(t)) > 1 else ""
        closed = last_slot.startswith("U") and not _parts(t)[-1].strip(" ,.")
        verb = t.startswith(("{UI}", "{VI}"))
        return _Seg(_fill(r, t, args), len(early) + 1, closed=closed or kind == 3, verb=verb)

    # -- constraints -------------------------------------------------------------------
    def _glob_args(self, g: _Glob) -> dict[str, str]:
        if g.kind == "never":
            na = self.conj([self.place(a) for a in g.atoms], atoms=g.atoms)
            no = self.alts(g.atoms) if len(g.atoms) > 1 else na
            if len(g.atoms) > 2 and self.r.chance(0.1):
                no = "any of " + no
            args = {"Na": na, "No": no, "be": "is" if len(g.atoms) == 1 else "are"}
            args["Nn"] = self.negations(g.atoms)
            args["P"] = self.prep(g.atoms[0])
            if len(g.atoms) == 2:
                args["N1"], args["N2"] = (self.place(a) for a in g.atoms)
                args["Nb"] = f"{args['N1']} and {args['N2']}"
            return args
        if g.kind == "always":
            kind = self.w.kind[g.atoms[0]]
            other = "floor" if kind == "floor" else "room" if kind == "room" else "place"
            if len(g.atoms) > 1:
                other = "place"
            return {"V": self.alts(g.atoms, either=0.3), "P": self.prep(g.atoms[0]), "other": other}
        return {"F": self.place(g.atoms[0]), "P": self.prep(g.atoms[0], _FROM_PREP)}

    def glob(self, g: _Glob, where: str) -> str:
        """A constraint or origin as a phrase before ("pre"), between or after the steps.

        ``"pre:sentence"`` is a phrase before the steps that is a sentence of its own, for
        a constraint followed by another one ("avoid A. while staying on B, go to C").
        """
        table = _PRE_SENTENCES[g.kind] if where == "pre:sentence" else _GLOBAL_T[g.kind, where]
        args = self._glob_args(g)
        return _fill(self.r, _choose(self.r, table, args), args)

    def negations(self, atoms: Sequence[str]) -> str:
        """Places negated one by one: "no A, no B", "never A or B", "not A"."""
        r = self.r
        word = r.pick(("no", "no", "never", "not"))
        ps = [self.place(a) for a in atoms]
        if len(ps) > 1 and r.chance(0.4):
            return f"{word} " + r.pick((" or ", ", ", " or ")).join(ps)
        return ", ".join(f"{word} {p}" for p in ps)

    # -- the whole command -------------------------------------------------------------
    def command(self, units: list[_Unit], globs: list[_Glob]) -> tuple[str, str]:
        """The command and its sketch text."""
        for _ in range(8):
            text, sketch = self._command(units, globs)
            if not _ORDINAL_BEFORE_PLACE.search(text):
                break
        return self.finish(text), sketch

    def _command(self, units: list[_Unit], globs: list[_Glob]) -> tuple[str, str]:
        r = self.r
        self.terse = r.chance(0.1)
        segs = self.segments(units)
        bounds = [0]
        for s in segs:
            bounds.append(bounds[-1] + s.n)
        pre: list[_Glob] = []
        post: list[_Glob] = []
        mid: dict[int, list[_Glob]] = {}
        fused: _Glob | None = None
        for g in globs:
            x = r.u()
            if g.kind == "from":
                u0 = units[0]
                if x < 0.45 and segs[0].n == 1 and u0.kind in ("go", "settle") and not u0.back:
                    fused = g
                elif x < 0.8:
                    pre.append(g)
                else:
                    post.append(g)
            elif x < (0.4 if g.kind == "always" else 0.3):
                pre.append(g)
            elif len(segs) > 1 and x > 0.9:
                mid.setdefault(1 + r.below(len(segs) - 1), []).append(g)
            else:
                post.append(g)
        if len(pre) > 1 and r.chance(0.5):
            pre.reverse()
        # the text
        pieces = [
            self.glob(g, "pre" if k == len(pre) - 1 else "pre:sentence") for k, g in enumerate(pre)
        ]
        for g in pre:
            g.pos = 0
        if fused is not None:
            u0 = units[0]
            t = r.pick(ph.FROM_FUSED)
            if u0.kind == "settle":
                t += r.pick(ph.SETTLE_TAIL)
            args = self._glob_args(fused)
            args["X"] = self._x(u0)
            segs[0] = _Seg(_fill(r, t, args), 1, verb=t.startswith(("{go}", "go", "get")))
            fused.pos = 0
            pre.append(fused)
        body = segs[0].text
        if len(segs) > 1 and not pre and r.chance(0.2 if segs[0].verb else 0.1):
            body = _fill(r, "{first}", {}) + " " + body
        for si in range(1, len(segs)):
            prev, seg = segs[si - 1], segs[si]
            gap = ""
            for g in mid.get(si, []):
                g.pos = bounds[si]
                gap += self.glob(g, "mid")
            last = si == len(segs) - 1 and len(segs) > 1
            if prev.closed or prev.bare:
                conn = r.pick(_BREAKS_NP if seg.np else _BREAKS)
            elif seg.np:
                conn = _fill(r, "{finally_np}" if last and r.chance(0.3) else "{then_np}", {})
            elif last and r.chance(0.35 if len(segs) > 2 else 0.15):
                conn = _fill(r, "{finally}", {})
            elif prev.go and r.chance(0.06):
                conn = _fill(r, "{then_there}", {})
            else:
                conn = _fill(r, "{then}", {})
            if gap:
                conn = " " + conn.lstrip(",;. ")
            body += gap + conn + " " + seg.text
        for g in post:
            g.pos = bounds[-1]
            if g.kind == "from" and len(units) == 1 and units[0].kind == "go" and r.chance(0.4):
                body += " from " + self.place(g.atoms[0])
            else:
                body += self.glob(g, "post")
        text = " ".join([*pieces, body])
        # sketch text: globals where they are mentioned, steps in execution order
        order = [g for g in pre] + [g for t in sorted(mid) for g in mid[t]] + post
        items: list[str] = []
        k = 0
        for b, u in enumerate(units):
            while k < len(order) and order[k].pos <= b:
                items.append(order[k].kind + " " + " or ".join(order[k].atoms))
                k += 1
            items += u.items()
        items += [g.kind + " " + " or ".join(g.atoms) for g in order[k:]]
        return text, " ".join(items)

    def finish(self, text: str, lead: Sequence[str] = ph.WORDS["lead"]) -> str:
        """Lead, ending, typos; place markers removed and punctuation tidied."""
        r = self.r
        first = text.split(" ", 1)[0].rstrip(",.:")
        question = False
        if r.chance(0.1 if self.terse else 0.3):
            if first in ph.CLAUSE_FIRST or first.startswith((_PLACE_OPEN, _GROUP_OPEN)):
                text = r.pick(ph.WORDS["lead_clause"]) + " " + text
            else:
                start = r.pick(lead)
                question = start in _QUESTION_LEADS
                text = start + " " + text
        if question and r.chance(0.6):
            text += "?"
        elif r.chance(0.45):
            text += _fill(r, "{end}", {})
        if r.chance(0.1):
            text = self._typo(text)
        text = self._casual(text, r.u() * 0.45 + 0.25 if r.chance(0.25) else 0.03)
        for mark in (_PLACE_OPEN, _PLACE_CLOSE, _GROUP_OPEN, _GROUP_CLOSE):
            text = text.replace(mark, "")
        text = " ".join(text.split())
        for old, new in _TIDY:
            if old in text:
                text = text.replace(old, new)
        return text.strip(" ,;")

    def _typo(self, text: str) -> str:
        """One misspelt word, outside the place phrases."""
        r = self.r
        pieces = _PROTECTED.split(text)
        k = 2 * r.below((len(pieces) + 1) // 2)
        piece = pieces[k]
        known = list(_MISSPELT_RE.finditer(piece))
        if known and r.chance(0.6):
            m = known[r.below(len(known))]
            new = r.pick(ph.MISSPELT[m.group(1)])
        else:
            words = list(_WORD_RE.finditer(piece))
            if not words:
                return text
            m = words[r.below(len(words))]
            w = m.group(0)
            j = 1 + r.below(len(w) - 2)
            op = r.below(3)
            new = (
                w[:j] + w[j + 1 :]
                if op == 0
                else w[: j - 1] + w[j] + w[j - 1] + w[j + 1 :]
                if op == 1
                else w[:j] + w[j] + w[j:]
            )
        if not all(self.w.clean(t) for t in new.split()):
            return text
        pieces[k] = piece[: m.start()] + new + piece[m.end() :]
        return "".join(pieces)

    def _casual(self, text: str, rate: float) -> str:
        """Casual typing of function words outside the place phrases.

        Each word of :data:`apmdp.lang.phrases.CASUAL` is respelt with probability
        ``rate``; a heavy rate also doubles a letter now and then.
        """
        r = self.r
        clean = self.w.clean

        def swap(m: re.Match[str]) -> str:
            if r.u() >= rate:
                return m.group(0)
            new = r.pick(ph.CASUAL[m.group(1)])
            return new if all(clean(t) for t in new.split()) else m.group(0)

        pieces = _PROTECTED.split(text)
        for k in range(0, len(pieces), 2):
            piece = _CASUAL_RE.sub(swap, pieces[k])
            if rate > 0.1 and r.chance(0.07):
                words = list(_WORD_RE.finditer(piece))
                if words:
                    m = words[r.below(len(words))]
                    w = m.group(0)
                    j = 2 + r.below(len(w) - 2)
                    new = w[:j] + w[j - 1] + w[j:]
                    if clean(new):
                        piece = piece[: m.start()] + new + piece[m.end() :]
            pieces[k] = piece
        return "".join(pieces)


_GLOBAL_T = {
    ("never", "pre"): ph.NEVER_PRE,
    ("never", "post"): ph.NEVER_GER,
    ("never", "mid"): ph.NEVER_MID,
    ("always", "pre"): ph.ALWAYS_PRE,
    ("always", "post"): ph.ALWAYS_GER,
    ("always", "mid"): ph.ALWAYS_MID,
    ("from", "pre"): ph.FROM_PRE,
    ("from", "post"): ph.FROM_POST,
}
_PRE_SENTENCES = {
    kind: tuple(t for t in _GLOBAL_T[kind, "pre"] if t.endswith((".", ";")))
    for kind in ("never", "always", "from")
}
_AFTER_U_FIRST = tuple(t for t in ph.PAIR_AFTER if not t.startswith("{VI}"))
_VIA_TO_END = tuple(t for t in ph.PAIR_VIA_END if t.endswith("{VN}"))


#: The share of pairs drawn from :class:`_Extra`.
_EXTRA_SHARE = 0.12


def _pairable(early: list[_Unit], late: _Unit) -> bool:
    return all(u.kind in ("go", "any") for u in early) and late.kind in ("go", "any", "settle")


def _old_shape(r: _Rand, world: _World, real: _Realiser) -> tuple[str, str]:
    """A command of the five-template grammar, with its sketch."""
    t = ("reach", "sequence", "until", "avoid", "stay")[r.weighted((0.5, 1, 1, 1, 1))]
    names = world.names
    a = names[r.below(len(names))]
    floors = [n for n in names if world.kind[n] == "floor" and n != a]
    if t == "stay" and floors and r.chance(0.8):
        b = floors[r.below(len(floors))]  # an invariant is usually a floor
    else:
        b = a
        while b == a:
            b = names[r.below(len(names))]
    phrase = r.pick(PHRASES[t])
    text = _fill(r, phrase, {"a": real.place(a), "b": real.place(b)}, SLOTS)
    b_first = "{b}" in phrase and phrase.index("{b}") < phrase.index("{a}")
    if t == "reach":
        sketch = f"settle {a}" if phrase.endswith("stay there") else f"go {a}"
    elif t == "sequence":
        sketch = (
            f"from {a} go {b}" if phrase.startswith(("go from", "start at")) else f"go {a} go {b}"
        )
    elif t == "until":
        sketch = f"shun {a} go {b}"
    else:
        g = ("never " if t == "avoid" else "always ") + b
        sketch = f"{g} go {a}" if b_first else f"go {a} {g}"
    return real.finish(text, SLOTS["lead"]), sketch


class _Extra:
    """Shapes that the recursive grammar makes rarely or not at all.

    Found by error analysis of a first model (described as kinds of phrasing, written
    here from general usage): avoid A until B, then go to A; stay on A until B, then move
    on; three steps reordered in words; a subordinate clause first with no comma; a
    constraint first as an imperative; an origin with a via and a stay; an avoidance that
    ends at the goal ("..., then you may enter B"); a goal and two places avoided. Each
    command is checked to lift to exactly the sketch's places (else it is redrawn).
    """

    #: shun-return, hold-return, nested three, once-no-comma, constraint first, from-via,
    #: shun release, go-and-avoid-both
    WEIGHTS = (1.0, 0.6, 1.0, 0.6, 1.0, 0.9, 1.1, 1.0)

    def __init__(self, r: _Rand, world: _World, real: _Realiser) -> None:
        self.r, self.w, self.real = r, world, real
        self.floors = tuple(n for n in world.names if world.kind[n] == "floor")
        self.others = tuple(n for n in world.names if world.kind[n] != "floor")

    def _draw(self, m: int, taken: list[str], floor: bool = False) -> list[str] | None:
        """``m`` new distinct places, floors (or else the others) first if ``floor``."""
        r = self.r
        pools = (self.floors, self.others) if floor else (self.others, self.floors)
        out: list[str] = []
        for _ in range(m):
            for pool in pools:
                free = [p for p in pool if p not in taken and p not in out]
                if free:
                    out.append(free[r.below(len(free))])
                    break
            else:
                return None
        taken += out
        return out

    def make(self) -> tuple[str, str] | None:
        """A command and its sketch, or None when the world is too small for the shape."""
        real = self.real
        real.terse = False
        for _ in range(4):
            kind = self.r.weighted(self.WEIGHTS)
            got = (
                self._shun_return,
                self._hold_return,
                self._nested,
                self._once,
                self._never_first,
                self._from_via,
                self._release,
                self._avoid_both,
            )[kind]()
            if got is None:
                continue
            text, sketch = got
            if _ORDINAL_BEFORE_PLACE.search(text):
                continue
            text = real.finish(text)
            places = set(parse_sketch(sketch).places)
            if set(self.w.lexicon.lift(text).referents) == places:
                return text, sketch
        return None

    def _fill(self, table: Sequence[str], args: Mapping[str, str]) -> str:
        return _fill(self.r, _choose(self.r, table, args), args)

    def _shun_return(self) -> tuple[str, str] | None:
        r, real = self.r, self.real
        taken: list[str] = []
        a, b = self._draw(1, taken), self._draw(1, taken)
        if a is None or b is None:
            return None
        pa = real.place(a[0])
        args = {"A": pa, "B": real.place(b[0]), "A2": real.place(a[0]), "Sa": pa, "So": pa}
        args["sv"] = _fill(r, r.pick(ph.SHUN_VERB), args)
        text = self._fill(ph.SHUN_RETURN, args)
        last = "go"
        if r.chance(0.3):
            text += _fill(r, r.pick(ph.SETTLE_TAIL), {})
            last = "settle"
        return text, f"shun {a[0]} go {b[0]} {last} {a[0]}"

    def _hold_return(self) -> tuple[str, str] | None:
        r, real = self.r, self.real
        taken: list[str] = []
        h, b = self._draw(1, taken, floor=True), self._draw(1, taken)
        if h is None or b is None:
            return None
        same = r.chance(0.4)
        a = h if same else self._draw(1, taken, floor=self.w.kind[h[0]] == "floor")
        if a is None:
            return None
        ph_ = real.place(h[0])
        args = {"H": ph_, "P": real.prep(h[0]), "B": real.place(b[0]), "A2": real.place(a[0])}
        args["hv"] = _fill(r, r.pick(ph.HOLD_VERB), args)
        args["BK"] = r.pick(ph.BACK_SAME if same else ph.BACK_OTHER)
        text = self._fill(ph.HOLD_RETURN, args)
        last = "go"
        if r.chance(0.2):
            text += _fill(r, r.pick(ph.SETTLE_TAIL), {})
            last = "settle"
        return text, f"hold {h[0]} go {b[0]} {last} {a[0]}"

    def _nested(self) -> tuple[str, str] | None:
        real = self.real
        p = self._draw(3, [])
        if p is None:
            return None
        args = {f"P{k + 1}": real.place(x) for k, x in enumerate(p)}
        args["P2b"] = real.place(p[1])
        return self._fill(ph.NESTED3, args), " ".join(f"go {x}" for x in p)

    def _once(self) -> tuple[str, str] | None:
        r, real = self.r, self.real
        p = self._draw(3 if r.chance(0.3) else 2, [])
        if p is None:
            return None
        text = self._fill(ph.ONCE_NO_COMMA, {"P1": real.place(p[0]), "P2": real.place(p[1])})
        if len(p) == 3:
            text += _fill(r, "{then}", {}) + " " + r.pick(("", "", "go to ")) + real.place(p[2])
        return text, " ".join(f"go {x}" for x in p)

    def _never_first(self) -> tuple[str, str] | None:
        r, real = self.r, self.real
        taken: list[str] = []
        nv = self._draw(2 if r.chance(0.25) else 1, taken)
        steps = self._draw(2 if r.chance(0.45) else 1, taken)
        if nv is None or steps is None:
            return None
        args = real._glob_args(_Glob("never", nv))
        xs = [real.place(x) for x in steps]
        verb = _fill(r, "{go}", {})
        s_imp = f"{verb} {xs[0]}"
        if len(xs) == 2:
            s_imp += _fill(r, "{then}", {}) + " " + r.pick(("", "", "go to ")) + xs[1]
            args["SN"] = f"{xs[0]} {r.pick(('next', 'first'))}, then {xs[1]}"
        args["S"] = args["SW"] = s_imp
        return self._fill(ph.NEVER_THEN_STEPS, args), f"never {' or '.join(nv)} " + " ".join(
            f"go {x}" for x in steps
        )

    def _from_via(self) -> tuple[str, str] | None:
        r, real = self.r, self.real
        taken: list[str] = []
        f = self._draw(1, taken, floor=r.chance(0.5))
        b = self._draw(1, taken)
        c = self._draw(2 if r.chance(0.15) else 1, taken)
        if f is None or b is None or c is None:
            return None
        cs = [real.place(x) for x in c]
        args = {
            "F": real.place(f[0]),
            "P": real.prep(f[0], _FROM_PREP),
            "B": real.place(b[0]),
            "C": cs[0] if len(cs) == 1 else f"{cs[0]} {r.pick(('and then', 'and'))} {cs[1]}",
        }
        settle = r.chance(0.35)
        last = "settle" if settle else "go"
        vias = " ".join(f"go {x}" for x in c)
        if r.chance(0.25):
            args["T"] = r.pick((" and stay there", " and stay at the end")) if settle else ""
            return self._fill(ph.VIA_FROM, args), f"{vias} {last} {b[0]} from {f[0]}"
        text = self._fill(ph.FROM_VIA, args)
        if settle:
            text += _fill(r, r.pick((" and stay there", *ph.SETTLE_TAIL)), {})
        return text, f"from {f[0]} {vias} {last} {b[0]}"

    def _release(self) -> tuple[str, str] | None:
        real = self.real
        taken: list[str] = []
        a, b = self._draw(1, taken), self._draw(1, taken)
        if a is None or b is None:
            return None
        args = {
            "A": real.place(a[0]),
            "A2": real.place(a[0]),
            "P2": real.prep(a[0]),
            "B": real.place(b[0]),
            "B2": real.place(b[0]),
        }
        return self._fill(ph.SHUN_RELEASE, args), f"shun {b[0]} go {a[0]}"

    def _avoid_both(self) -> tuple[str, str] | None:
        r, real = self.r, self.real
        taken: list[str] = []
        x = self._draw(1, taken)
        nv = self._draw(3 if r.chance(0.2) else 2, taken)
        if x is None or nv is None:
            return None
        args = real._glob_args(_Glob("never", nv))
        args["X"] = real.place(x[0])
        t = _choose(r, ph.GO_AVOID_BOTH, args)
        never = "never " + " or ".join(nv)
        sketch = f"{never} go {x[0]}" if t.startswith("{avoid}") else f"go {x[0]} {never}"
        return _fill(r, t, args), sketch


def generate_sketches(
    n: int,
    *,
    seed: int | np.random.Generator | None = 0,
    propositions: Iterable[str] | None = None,
) -> list[Pair]:
    """Sample commands of the recursive grammar with their sketches.

    Args:
        n: number of pairs.
        seed: the random source (the same seed gives the same pairs).
        propositions: the names to refer to (default: the corpus' twelve).

    Returns:
        The pairs; ``formula`` is the grounded sketch text (see :mod:`apmdp.lang.sketch`),
        e.g. ``go red_room go blue_room never green_room``.

    The sampling distribution: one pair in ten is one of the five shapes of
    :func:`generate` (with all its phrasings, mapped to sketches: ``go a``; ``go a go b``;
    ``shun a go b``; ``go a never b``; ``go a always b``, constraints where mentioned).
    The others name 1-6 distinct places (weights .12 .20 .22 .19 .14 .13, capped by the
    number of propositions): with probability .4 one to three of them are never entered
    (one item, or two items mentioned apart), .25 one invariant (a floor mostly, two
    places rarely), .1 an origin; the rest make up to five steps, each a go (one place,
    or a choice of 2-3), an any-order group of 2-4 (never two groups in a row), or a
    hold/shun waiting for a go step, with now and then a revisit of an earlier place and
    in .15 a settle as the last step. Goals and places avoided are rooms and landmarks
    mostly; invariants and places held, floors mostly.

    Another .12 of the pairs are the extra shapes of :class:`_Extra` (weights 1 / .6 /
    1 / .6 / 1 / .9 / 1.1 / 1): ``shun a go b go a`` (or ``settle a``); ``hold f go b go
    f2``; three go steps reordered in words ("C, but first B, and before that A"; "A,
    then B, and C before both"); "once you've hit A go to B" with no comma; a never
    constraint first as an imperative spliced to the steps ("avoid X while you go to
    Y"); an origin with a via and maybe a stay (``from a go c settle b``); an avoidance
    that ends at the goal (``shun b go a``); one goal and two or three places never
    entered. Place constraints may also be bare negations ("never A", "no A, no B",
    "skip A", "A is a no-go"). Every sentence then gets casual typing of function words
    (:data:`apmdp.lang.phrases.CASUAL`: "dont", "thru", "u", "b4", ...): in a quarter of
    them at a rate of .25-.7 per eligible word (with a doubled letter now and then), in
    the rest at .03; place phrases are never touched.

    Raises:
        ValueError: no proposition given has a referring expression.
    """
    props = list(dict.fromkeys(CORPUS_PROPOSITIONS if propositions is None else propositions))
    if not props:
        raise ValueError("the grammar needs at least one proposition")
    gen = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    r = _Rand(gen)
    world = _World.build(props)
    sampler = _Sampler(r, world)
    real = _Realiser(r, world)
    extra = _Extra(r, world, real)
    out = []
    for _ in range(n):
        x = r.u()
        if len(world.names) >= 2 and x < 0.1:
            real.terse = False
            out.append(Pair(*_old_shape(r, world, real)))
            continue
        if len(world.names) >= 2 and x < 0.1 + _EXTRA_SHARE:
            got = extra.make()
            if got is not None:
                out.append(Pair(*got))
                continue
        units, globs = sampler.sample()
        sampler.ground(units, globs)
        out.append(Pair(*real.command(units, globs)))
    return out
