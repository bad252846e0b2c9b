"""Lifting: referring expressions in a command replaced by placeholders, and back.

A world's proposition names (``landmark_1``, ``red_room``, ``second_floor``, ``kitchen``)
yield referring expressions by rule: ``landmark 1``, ``landmark one``, ``the first
landmark``; ``the red room``, ``red``; ``the 2nd floor``, ``floor two``, ``level 2``. A
command is *lifted* by replacing each expression with a placeholder ``#k`` numbered in order
of first mention, so the model learns the shape of the task ("go to #0 then #1") and never
has to learn names; its output is *grounded* by substituting the referents back. The
world's propositions are thus the only possible referents.
"""

from __future__ import annotations

import re
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass

from apmdp.lang.corpus import formula_tokens
from apmdp.lang.tokens import words

__all__ = [
    "CORPUS_PROPOSITIONS",
    "Lexicon",
    "Lifted",
    "ground",
    "is_placeholder",
    "lift_formula",
    "placeholder",
    "unplaced_words",
]

#: The twelve propositions of the human corpus.
CORPUS_PROPOSITIONS: tuple[str, ...] = (
    "landmark_1",
    "landmark_2",
    "landmark_3",
    "red_room",
    "blue_room",
    "green_room",
    "yellow_room",
    "purple_room",
    "orange_room",
    "first_floor",
    "second_floor",
    "third_floor",
)

NUMBER_WORDS = [
    "zero",
    "one",
    "two",
    "three",
    "four",
    "five",
    "six",
    "seven",
    "eight",
    "nine",
    "ten",
    "eleven",
    "twelve",
]
_ORDINAL_WORDS = [
    "zeroth",
    "first",
    "second",
    "third",
    "fourth",
    "fifth",
    "sixth",
    "seventh",
    "eighth",
    "ninth",
    "tenth",
    "eleventh",
    "twelfth",
]
_SUFFIX = {1: "st", 2: "nd", 3: "rd"}
_ROOM_NOUNS = ("room", "rooms", "area", "zone", "region")
_FLOOR_NOUNS = ("floor", "floors", "level", "storey", "story")
_DETERMINERS = frozenset({"the", "a", "an"})
# Nouns heading a name, whose paraphrases are listed: the name's head noun -> the nouns
# that may replace it in a command.
_HEAD_SYNONYMS = {"room": _ROOM_NOUNS, "floor": _FLOOR_NOUNS, "level": _FLOOR_NOUNS}


def placeholder(k: int) -> str:
    """The placeholder token of the ``k``-th referent (``#0``, ``#1``, ...).

    Args:
        k: the referent's index.

    Returns:
        The token.
    """
    return f"#{k}"


def is_placeholder(token: str) -> bool:
    """Whether ``token`` is a placeholder ``#k``.

    Args:
        token: a token.

    Returns:
        True for ``#0``, ``#1``, ...
    """
    return len(token) > 1 and token[0] == "#" and token[1:].isdigit()


def _number_forms(n: int) -> tuple[list[str], list[str]]:
    """Cardinal and ordinal spellings of ``n`` (digits, words, and glued forms)."""
    cardinals = [str(n)]
    ordinals = [f"{n}{_SUFFIX.get(n % 10 if n % 100 not in (11, 12, 13) else 0, 'th')}"]
    if n < len(NUMBER_WORDS):
        cardinals.append(NUMBER_WORDS[n])
        ordinals.append(_ORDINAL_WORDS[n])
        # A number word glued to an ordinal suffix ("twond", "onest"): what a find-and-replace
        # of "2" by "two" makes of "2nd".
        ordinals.append(NUMBER_WORDS[n] + ordinals[0][len(str(n)) :])
    return cardinals, ordinals


def _parse_index(part: str) -> int | None:
    if part.isdigit():
        return int(part)
    for table in (NUMBER_WORDS, _ORDINAL_WORDS):
        if part in table:
            return table.index(part)
    return None


def expressions(name: str) -> list[tuple[str, ...]]:
    """The referring expressions (token tuples) that denote proposition ``name``.

    Args:
        name: a proposition name such as ``landmark_2``, ``red_room``, ``first_floor``.

    Returns:
        The expressions, without determiners (a determiner before one is absorbed when
        lifting).
    """
    parts = [p for p in re.split(r"[_\s]+", name.lower()) if p]
    if not parts:
        return []
    out: list[tuple[str, ...]] = [tuple(parts)]
    if len(parts) > 1 and re.fullmatch(r"[a-z0-9_]+", name):
        out.append((name,))  # the proposition's own name, as a user may type it
    if len(parts) == 2:
        a, b = parts
        # index + head ("first_floor", "2_floor") or head + index ("landmark_1", "room_3")
        for head, idx in ((b, a), (a, b)):
            n = _parse_index(idx)
            if n is None or _parse_index(head) is not None:
                continue
            cardinals, ordinals = _number_forms(n)
            heads = _HEAD_SYNONYMS.get(head, (head,))
            for h in heads:
                for c in cardinals:
                    out += [(h, c), (h, "number", c), (h, "#", c), (h, "no", ".", c)]
                    if c.isdigit() and not h.endswith("s"):
                        out.append((h + c,))  # typed without the space: "landmark2"
                for o in ordinals:
                    out.append((o, h))
            break
        else:
            # modifier + head ("red_room"): the modifier alone also names it
            mod, head = a, b
            for h in _HEAD_SYNONYMS.get(head, (head,)):
                out.append((mod, h))
            out.append((mod,))
    return list(dict.fromkeys(out))


def _edit1(a: str, b: str) -> bool:
    """Whether two words differ by at most one insertion, deletion or substitution."""
    if a == b:
        return True
    if abs(len(a) - len(b)) > 1:
        return False
    if len(a) > len(b):
        a, b = b, a
    i = 0
    while i < len(a) and a[i] == b[i]:
        i += 1
    return a[i:] == b[i + 1 :] if len(a) < len(b) else a[i + 1 :] == b[i + 1 :]


@dataclass(frozen=True, slots=True)
class Lifted:
    """A lifted command.

    Attributes:
        tokens: the command's tokens with referring expressions replaced by ``#k``.
        referents: ``referents[k]`` is the proposition that ``#k`` stands for.
        spans: for each replaced expression, ``(start, end, k)`` in the original tokens.
        words: the original tokens.
    """

    tokens: tuple[str, ...]
    referents: tuple[str, ...]
    spans: tuple[tuple[int, int, int], ...]
    words: tuple[str, ...]

    @property
    def text(self) -> str:
        """The lifted command as one string."""
        return " ".join(self.tokens)


class Lexicon:
    """The referring expressions of a set of propositions, and the lifter built on them.

    Args:
        propositions: the world's proposition names (default: the corpus' twelve).
    """

    def __init__(self, propositions: Iterable[str] | None = None) -> None:
        props = tuple(dict.fromkeys(CORPUS_PROPOSITIONS if propositions is None else propositions))
        self.propositions = props
        table: dict[tuple[str, ...], str | None] = {}
        for name in props:
            for expr in expressions(name):
                # an expression shared by two propositions names neither
                table[expr] = name if table.get(expr, name) == name else None
        self._table = {e: n for e, n in table.items() if n is not None}
        self._max_len = max((len(e) for e in self._table), default=1)
        # words worth correcting typos to: the long words of multi-word expressions
        self._keywords = sorted(
            {w for e in self._table if len(e) > 1 for w in e if len(w) >= 5 and w.isalpha()}
        )
        # one-word expressions (bare modifiers such as "red") that may stand in a coordination
        self._bare = {e[0]: n for e, n in self._table.items() if len(e) == 1}
        # the head nouns that name each proposition ("landmark", "room", "floor", "level"):
        # a definite "the landmark" refers back to the one landmark named before it
        self._heads: dict[str, frozenset[str]] = {}
        for e, n in self._table.items():
            if len(e) == 2 and e[1] in PLACE_NOUNS:
                self._heads[n] = self._heads.get(n, frozenset()) | {e[1]}
            elif len(e) == 2 and e[0] in PLACE_NOUNS:
                self._heads[n] = self._heads.get(n, frozenset()) | {e[0]}

    def _correct(self, token: str) -> str:
        if len(token) < 5 or not token.isalpha() or token in self._keywords:
            return token
        for kw in self._keywords:
            if _edit1(token, kw) and not (kw.startswith(token) or token.startswith(kw)):
                return kw
        return token

    def _match(self, toks: Sequence[str], i: int) -> tuple[int, str] | None:
        for n in range(min(self._max_len, len(toks) - i), 0, -1):
            name = self._table.get(tuple(toks[i : i + n]))
            if name is not None:
                return n, name
        return None

    def _coordinated(self, toks: Sequence[str], i: int) -> tuple[int, str] | None:
        """``second`` in "the second and third floor": a bare index before a coordination."""
        if i + 1 >= len(toks) or toks[i + 1] not in ("and", "or", ",", "/"):
            return None
        nxt = self._match(toks, i + 2) or (
            self._match(toks, i + 3) if i + 3 < len(toks) and toks[i + 2] == "the" else None
        )
        if nxt is None:
            return None
        j = i + 2 if toks[i + 2] != "the" else i + 3
        head = toks[j + nxt[0] - 1]
        name = self._table.get((toks[i], head))
        return (1, name) if name is not None else None

    def _anaphor(self, toks: Sequence[str], i: int, referents: Sequence[str]) -> str | None:
        """The referent of a definite "the landmark" at ``i``: the one named before, if one.

        Only a bare head noun after "the" that ends its phrase refers back, and only when
        exactly one earlier referent is named with that noun ("go to landmark 1, avoid the
        blue room until you reach the landmark"); otherwise it stays a phrase that names no
        place (and is refused as such).
        """
        if i == 0 or toks[i - 1] != "the" or (i + 1 < len(toks) and toks[i + 1] not in _AFTER_NAME):
            return None
        named = [r for r in referents if toks[i] in self._heads.get(r, ())]
        return named[0] if len(named) == 1 else None

    def lift(self, sentence: str | Sequence[str]) -> Lifted:
        """Replace the referring expressions of a command with placeholders.

        Args:
            sentence: the command, as text or as tokens from :func:`apmdp.lang.tokens.words`.

        Returns:
            The lifted command; referents are numbered in order of first mention. A token
            typed as a placeholder ("#2") is read as "#" and "2" ("landmark #2"), so that
            no command can name a placeholder itself.
        """
        typed = words(sentence) if isinstance(sentence, str) else sentence
        original = tuple(
            part for t in typed for part in (("#", t[1:]) if is_placeholder(t) else (t,))
        )
        toks = [self._correct(t) for t in original]
        out: list[str] = []
        referents: list[str] = []
        spans: list[tuple[int, int, int]] = []
        i = 0
        while i < len(toks):
            m = self._match(toks, i) or self._coordinated(toks, i)
            if m is None and toks[i] in PLACE_NOUNS:
                back = self._anaphor(toks, i, referents)
                m = (1, back) if back is not None else None
            if m is None:
                out.append(toks[i])
                i += 1
                continue
            n, name = m
            if name not in referents:
                referents.append(name)
            k = referents.index(name)
            start = i
            if out and out[-1] in _DETERMINERS:
                out.pop()
                start -= 1
            out.append(placeholder(k))
            spans.append((start, i + n, k))
            i += n
        return Lifted(tuple(out), tuple(referents), tuple(spans), original)


def lift_formula(formula: str | Sequence[str], referents: Sequence[str]) -> list[str] | None:
    """Replace the propositions of a formula by the placeholders of ``referents``.

    Args:
        formula: the formula (token string as written, or its tokens).
        referents: ``referents[k]`` is the proposition of ``#k``.

    Returns:
        The lifted tokens (``~blue_room`` lifts to ``~#k``), or None if the formula names a
        proposition that is not among the referents.
    """
    index = {name: k for k, name in enumerate(referents)}
    toks = formula_tokens(formula) if isinstance(formula, str) else list(formula)
    out = []
    for tok in toks:
        neg = tok[:1] in ("~", "!") and len(tok) > 1
        core = tok[1:] if neg else tok
        if re.fullmatch(r"[a-z_][a-z0-9_]*", core) and core not in _KEYWORDS:
            if core not in index:
                return None
            core = placeholder(index[core])
        out.append((tok[0] + core) if neg else core)
    return out


def ground(tokens: Sequence[str], referents: Sequence[str]) -> str:
    """Substitute referents back into lifted formula tokens.

    Args:
        tokens: lifted formula tokens (``#k``, ``~#k`` or operators).
        referents: ``referents[k]`` is the proposition of ``#k``.

    Returns:
        The formula as a token string.

    Raises:
        IndexError: a placeholder has no referent (the decoder never emits one).
    """
    out = []
    for tok in tokens:
        neg = tok[:1] in ("~", "!") and len(tok) > 1
        core = tok[1:] if neg else tok
        if is_placeholder(core):
            core = referents[int(core[1:])]
        out.append((tok[0] + core) if neg else core)
    return " ".join(out)


_KEYWORDS = frozenset({"true", "false", "xor"})

#: Nouns that head a place expression: one left in a lifted command names a place that
#: the world does not have ("the black room", "landmark 7", "the fourth floor").
PLACE_NOUNS = frozenset(
    {"room", "rooms", "floor", "floors", "level", "levels", "landmark", "landmarks"}
    | {"storey", "story", "area", "zone", "region", "hall", "hallway", "corridor", "kitchen"}
)
# Words before a place noun that refer back to a place already named ("that room").
_ANAPHORA = frozenset({"that", "this", "same", "those", "these", "it", "its"})
# Words that may stand before a place name, and words that may end its phrase: an unknown
# word between them is taken as the name of a place the world does not have.
_BEFORE_NAME = frozenset({"the", "to", "into", "through", "via", "past", "at", "toward", "towards"})
_AFTER_NAME = frozenset(
    {",", ".", "!", ";", "and", "or", "then", "before", "after", "but", "while", "until"}
    | {"without", "first", "next", "last", "finally"}
)
_FUNCTION_WORDS = frozenset({"the", "a", "an", "to", "of", "and", "or", "then", ","})


def unplaced_words(tokens: Sequence[str], *, known: Collection[str] = ()) -> list[str]:
    """Phrases of a lifted command that look like places but name none of the world's.

    Two kinds are found: a place noun that lifting left in place ("the black room",
    "landmark 7", "the fourth floor", "a room") unless it refers back ("that room", "the
    same room"), and an unknown word (not in ``known``) standing where a place name
    stands ("go to the kitchen, then ...").

    Args:
        tokens: the lifted command's tokens.
        known: the words the model knows (an unknown word is a candidate name).

    Returns:
        The phrases, in order (empty when every place-like phrase was lifted).
    """
    out: list[str] = []
    n = len(tokens)
    for i, tok in enumerate(tokens):
        prev = tokens[i - 1] if i else ""
        nxt = tokens[i + 1] if i + 1 < n else ""
        if tok in PLACE_NOUNS:
            if prev in _ANAPHORA or (i >= 2 and tokens[i - 2] in _ANAPHORA and prev == "same"):
                continue
            start, end = i, i + 1
            # the modifier of the noun: after a determiner ("the black room"), or a word
            # the model does not know ("go to black room")
            if (
                prev
                and prev not in _FUNCTION_WORDS
                and not is_placeholder(prev)
                and ((i >= 2 and tokens[i - 2] in _DETERMINERS) or (known and prev not in known))
            ):
                start = i - 1
            if nxt and (nxt.isdigit() or nxt in NUMBER_WORDS):
                end = i + 2
            out.append(" ".join(tokens[start:end]))
        elif tok == "#" and nxt.isdigit():
            out.append(f"# {nxt}")
        elif (
            known
            and tok.isalpha()
            and len(tok) >= 3
            and tok not in known
            and prev in _BEFORE_NAME
            and (nxt == "" or nxt in _AFTER_NAME)
        ):
            out.append(tok)
    return list(dict.fromkeys(out))
