r"""The LTL parser: Spot's grammar and precedence, plus the corpus' tokens.

Precedence, lowest to highest: ``->`` ``<->`` (right-associative); ``|``; ``xor``; ``&``;
``U R W M`` (right-associative); then the prefix operators ``F G X !``. Accepted spellings:
``! ~`` (negation, ``~blue_room`` glued), ``& && /\``, ``| || \/``, ``-> => -->``,
``<-> <=> <-->``, ``xor ^``, ``[]`` (G), ``<>`` (F), ``true 1``, ``false 0``; propositions
``[a-z_][a-z0-9_]*`` or double-quoted; uppercase operator letters may be glued (``GFa``).
"""

from __future__ import annotations

import re

from apmdp.errors import ParseError
from apmdp.ltl.formula import BINARY, FALSE, KEYWORDS, TRUE, UNARY, Formula, prop

__all__ = ["MAX_DEPTH", "MAX_LENGTH", "parse"]

#: Longest accepted input, in characters.
MAX_LENGTH = 100_000
#: Deepest accepted nesting of operators and parentheses.
MAX_DEPTH = 100

# Token kinds.
_ATOM, _LPAR, _RPAR, _PREFIX, _BINARY, _END = "atom", "(", ")", "prefix", "binary", "end"

_SYMBOLS = [  # longest first
    ("<-->", _BINARY, "<->"),
    ("-->", _BINARY, "->"),
    ("<->", _BINARY, "<->"),
    ("<=>", _BINARY, "<->"),
    ("->", _BINARY, "->"),
    ("=>", _BINARY, "->"),
    ("&&", _BINARY, "&"),
    ("||", _BINARY, "|"),
    ("/\\", _BINARY, "&"),
    ("\\/", _BINARY, "|"),
    ("[]", _PREFIX, "G"),
    ("<>", _PREFIX, "F"),
    ("&", _BINARY, "&"),
    ("|", _BINARY, "|"),
    ("^", _BINARY, "xor"),
    ("!", _PREFIX, "!"),
    ("~", _PREFIX, "!"),
    ("(", _LPAR, "("),
    (")", _RPAR, ")"),
]
_UPPER_OPS = {"X": _PREFIX, "F": _PREFIX, "G": _PREFIX, "U": _BINARY, "R": _BINARY}
_UPPER_OPS |= {"W": _BINARY, "M": _BINARY}

# Binary operators: (precedence, right-associative).
_BIN = {
    "->": (1, True),
    "<->": (1, True),
    "|": (2, False),
    "xor": (3, False),
    "&": (4, False),
    "U": (5, True),
    "R": (5, True),
    "W": (5, True),
    "M": (5, True),
}

_Token = tuple[str, object, int]  # kind, value, 0-based start offset


_SYMBOL_OF = {sym: (kind, value) for sym, kind, value in _SYMBOLS}
#: One token at a position: blanks, a symbol (longest first), an uppercase operator, a
#: word (ASCII lowercase, digits, ``_``) or the opening quote of a quoted proposition.
_TOKEN = re.compile(
    r"(?P<blank>\s+)|(?P<symbol>"
    + "|".join(re.escape(sym) for sym, _, _ in _SYMBOLS)
    + r")|(?P<upper>[XFGURWM])|(?P<word>[a-z0-9_]+)|(?P<quote>\")"
)


def _tokenize(text: str) -> list[_Token]:
    tokens: list[_Token] = []
    i, n = 0, len(text)
    match = _TOKEN.match
    while i < n:
        m = match(text, i)
        if m is None:
            raise _error(text, i, f"unexpected character {text[i]!r}")
        kind = m.lastgroup
        j = m.end()
        if kind == "symbol":
            tokens.append((*_SYMBOL_OF[m.group()], i))
        elif kind == "upper":
            c = m.group()
            tokens.append((_UPPER_OPS[c], c, i))
        elif kind == "word":
            word = m.group()
            if word in ("true", "1"):
                tokens.append((_ATOM, TRUE, i))
            elif word in ("false", "0"):
                tokens.append((_ATOM, FALSE, i))
            elif word == "xor":
                tokens.append((_BINARY, "xor", i))
            elif word[0].isdigit():
                raise _error(text, i, f"invalid token {word!r} (a name starts with a-z or _)")
            else:
                assert word not in KEYWORDS
                tokens.append((_ATOM, prop(word), i))
        elif kind == "quote":
            j = text.find('"', i + 1)
            if j < 0:
                raise _error(text, i, "unterminated quoted proposition")
            name = text[i + 1 : j]
            if not name or "\n" in name:
                raise _error(text, i, f"invalid quoted proposition {text[i : j + 1]!r}")
            tokens.append((_ATOM, prop(name), i))
            j += 1
        i = j
    tokens.append((_END, None, n))
    return tokens


def _error(text: str, offset: int, what: str) -> ParseError:
    before = text[:offset].strip()
    where = f" after {before[-40:]!r}" if before else " at the start"
    return ParseError(f"col {offset + 1}: {what}{where}", column=offset + 1)


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.pos = 0
        self.depth = 0

    def peek(self) -> _Token:
        return self.tokens[self.pos]

    def fail(self, what: str) -> ParseError:
        return _error(self.text, self.peek()[2], what)

    def enter(self) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self.fail(f"formula nested deeper than {MAX_DEPTH} levels")

    def expression(self, min_prec: int) -> Formula:
        self.enter()
        entered = 1
        left = self.unary()
        while True:
            kind, value, _ = self.peek()
            if kind != _BINARY:
                break
            assert isinstance(value, str)
            prec, right_assoc = _BIN[value]
            if prec < min_prec:
                break
            if value == "xor":
                # ``a xor b xor c`` is left-associative and does not flatten: the tree
                # nests one level deeper at each operator. It counts as the three levels
                # its printed form ``!(.. <-> ..)`` nests (``!``, the parenthesis, the
                # right operand), so that every formula the parser accepts prints as
                # text it accepts.
                for _ in range(3):
                    self.enter()
                entered += 3
            self.pos += 1
            right = self.expression(prec if right_assoc else prec + 1)
            left = BINARY[value](left, right)
        self.depth -= entered
        return left

    def unary(self) -> Formula:
        kind, value, _ = self.peek()
        if kind == _PREFIX:
            self.pos += 1
            self.enter()
            assert isinstance(value, str)
            operand = self.unary()
            self.depth -= 1
            return UNARY[value](operand)
        if kind == _ATOM:
            self.pos += 1
            assert isinstance(value, Formula)
            return value
        if kind == _LPAR:
            self.pos += 1
            inner = self.expression(0)
            if self.peek()[0] != _RPAR:
                raise self.fail("expected ')'")
            self.pos += 1
            return inner
        found = "end of input" if kind == _END else repr(self.text[self.peek()[2]])
        if kind in (_BINARY, _RPAR):
            found = repr(value)
        raise self.fail(f"expected a proposition, constant, '(' or unary operator, found {found}")


def parse(text: str) -> Formula:
    """Parse an LTL formula.

    Args:
        text: the formula, in Spot syntax or the corpus' spelling
            (e.g. ``"F ( green_room & ~landmark_1 )"``).

    Returns:
        The simplified, interned formula.

    Raises:
        ParseError: on any malformed input; ``column`` is the 1-based column of the
            offending token and the message says what was expected.
    """
    if not isinstance(text, str):
        raise ParseError(f"expected formula text (str), got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ParseError(f"formula text of {len(text)} characters exceeds {MAX_LENGTH}")
    parser = _Parser(text)
    if parser.peek()[0] == _END:
        raise ParseError("col 1: empty formula", column=1)
    result = parser.expression(0)
    kind, value, offset = parser.peek()
    if kind != _END:
        found = repr(value) if kind in (_BINARY, _PREFIX, _RPAR) else repr(text[offset:][:20])
        raise parser.fail(f"expected an operator or end of input, found {found}")
    return result
