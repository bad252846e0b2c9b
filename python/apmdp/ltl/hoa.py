"""HOA v1 (Hanoi Omega-Automata) export of planning automata and import of deterministic ones.

Import reads any deterministic, non-alternating automaton: explicit or implicit transition
labels, state labels, aliases, state- and transition-based acceptance marks, and any
acceptance condition written with ``Fin``/``Inf`` (negated sets included). It becomes a
:class:`~apmdp.ltl.automaton.PlanningAutomaton` under the stutter semantics: the trace
``a_0 .. a_n`` is accepted iff the automaton accepts ``a_0 .. a_n a_n a_n ...``, decided by
the acceptance marks of the cycle the run ends in while it reads ``a_n`` forever.

Determinism is checked on the letters of the alphabet only (a world's letters); a missing
transition goes to an implicit rejecting sink. Files are data: sizes are limited and every
malformed input raises :class:`~apmdp.errors.HOAError` with its line and column.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from itertools import combinations
from typing import TYPE_CHECKING, Any

import numpy as np

from apmdp.errors import HOAError
from apmdp.ltl.alphabet import Alphabet, full_alphabet, normalise_alphabet
from apmdp.ltl.formula import Formula
from apmdp.ltl.translate import Monitor

if TYPE_CHECKING:
    from apmdp.ltl.automaton import PlanningAutomaton

__all__ = ["MAX_HOA_CHARS", "MAX_HOA_NESTING", "MAX_HOA_STATES", "from_hoa", "to_hoa"]

#: Largest accepted HOA text, in characters.
MAX_HOA_CHARS = 20_000_000
#: Most states accepted in a HOA automaton.
MAX_HOA_STATES = 1_000_000
#: Most atomic propositions for implicit labels (2^AP edges per state).
MAX_IMPLICIT_AP = 16
#: Most acceptance sets (plus their complements) the recurrence test enumerates.
_MAX_LOOP_MARKS = 12
#: Deepest nesting of parentheses in a label or acceptance condition (negations and
#: ``&``/``|`` chains of any length are read without nesting).
MAX_HOA_NESTING = 64
#: Longest integer literal, in digits (every HOA integer is below 2^31: 10 digits).
_MAX_INT_DIGITS = 10

# ------------------------------------------------------------------------------ export


def _label(f: Formula, index: dict[str, int]) -> str:
    op = f.op
    if op == "true":
        return "t"
    if op == "false":
        return "f"
    if op == "ap":
        assert f.name is not None
        return str(index[f.name])
    if op == "!":
        inner = _label(f.args[0], index)
        return f"!{inner}" if f.args[0].op == "ap" else f"!({inner})"
    if op in ("&", "|"):
        parts = []
        for a in f.args:
            s = _label(a, index)
            parts.append(f"({s})" if a.op in ("&", "|") else s)
        return f" {op} ".join(parts)
    raise AssertionError(f"guards are boolean, got {op!r}")


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_hoa(aut: PlanningAutomaton, *, name: str | None = None) -> str:
    """HOA v1 text of a planning automaton.

    The automaton is written as a deterministic state-based Büchi automaton whose only
    accepting state is the accepting sink: its language is "reach the accepting state",
    i.e. the planning semantics. Guards are the minimal formulas over the alphabet's
    letters; when the alphabet is not every subset of the propositions, the header item
    ``apmdp-letters:`` lists its letters (as AP numbers) so that :func:`from_hoa` reads
    the automaton back over the same letters.

    Args:
        aut: the automaton.
        name: the ``name:`` header (default: the formula, if any).
    """
    props = aut.propositions
    index = {p: i for i, p in enumerate(props)}
    alphabet = aut._alphabet
    projections = alphabet.projections
    full = set(full_alphabet(props)) == set(projections) if len(props) <= 12 else False
    lines = ["HOA: v1"]
    title = name if name is not None else (str(aut.formula) if aut.formula is not None else None)
    if title is not None:
        lines.append(f"name: {_quote(title)}")
    lines.append(f"States: {aut.n_states}")
    lines.append(f"Start: {aut.initial}")
    lines.append(" ".join([f"AP: {len(props)}", *(_quote(p) for p in props)]).rstrip())
    if not full:
        letters = [" ".join(str(index[p]) for p in sorted(x)) for x in projections]
        lines.append(" ".join([f"apmdp-letters: {len(letters)}", *(_quote(x) for x in letters)]))
    lines.append("acc-name: Buchi")
    lines.append("Acceptance: 1 Inf(0)")
    props_line = "properties: trans-labels explicit-labels state-acc"
    lines.append(props_line + (" deterministic complete" if full else ""))
    lines.append('tool: "apmdp"')
    lines.append("--BODY--")
    for q in range(aut.n_states):
        head = f"State: {q}"
        if q == aut.accepting:
            head += ' "accepting" {0}'
        elif q == aut.rejecting:
            head += ' "rejecting"'
        lines.append(head)
        for q2 in np.unique(aut.delta[q]).tolist():
            g = aut.guard(q, int(q2))
            lines.append(f"  [{_label(g.formula, index)}] {q2}")
    lines.append("--END--")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ tokens

_PUNCT = frozenset("[]{}()!&|")


class _Tok:
    __slots__ = ("col", "kind", "line", "value")

    def __init__(self, kind: str, value: Any, line: int, col: int) -> None:
        self.kind = kind  # header, ident, int, string, alias, punct, body, end, abort, eof
        self.value = value
        self.line = line
        self.col = col

    def where(self) -> str:
        return f"line {self.line} col {self.col}"

    def show(self) -> str:
        return "end of input" if self.kind == "eof" else repr(self.value)


def _err(tok: _Tok, what: str) -> HOAError:
    return HOAError(f"HOA {tok.where()}: {what}", column=tok.col)


def _tokenize(text: str) -> list[_Tok]:
    toks: list[_Tok] = []
    i, n = 0, len(text)
    line, line_start = 1, 0

    def here(pos: int) -> tuple[int, int]:
        return line, pos - line_start + 1

    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            line_start = i + 1
            i += 1
            continue
        if c in " \t\r":
            i += 1
            continue
        ln, col = here(i)
        if text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth += 1
                    j += 2
                elif text.startswith("*/", j):
                    depth -= 1
                    j += 2
                else:
                    if text[j] == "\n":
                        line += 1
                        line_start = j + 1
                    j += 1
            if depth:
                raise HOAError(f"HOA line {ln} col {col}: unterminated comment", column=col)
            i = j
            continue
        for word, kind in (("--BODY--", "body"), ("--END--", "end"), ("--ABORT--", "abort")):
            if text.startswith(word, i):
                toks.append(_Tok(kind, word, ln, col))
                i += len(word)
                break
        else:
            if c in _PUNCT:
                toks.append(_Tok("punct", c, ln, col))
                i += 1
            elif c == '"':
                j = i + 1
                out = []
                while j < n and text[j] != '"':
                    if text[j] == "\\" and j + 1 < n:
                        out.append(text[j + 1])
                        j += 2
                        continue
                    if text[j] == "\n":
                        line += 1
                        line_start = j + 1
                    out.append(text[j])
                    j += 1
                if j >= n:
                    raise HOAError(f"HOA line {ln} col {col}: unterminated string", column=col)
                toks.append(_Tok("string", "".join(out), ln, col))
                i = j + 1
            elif "0" <= c <= "9":
                j = i
                while j < n and "0" <= text[j] <= "9":
                    j += 1
                word = text[i:j]
                if len(word) > _MAX_INT_DIGITS:
                    raise HOAError(
                        f"HOA line {ln} col {col}: integer of {len(word)} digits too large "
                        "(HOA integers are below 2^31)",
                        column=col,
                    )
                if len(word) > 1 and word[0] == "0":
                    raise HOAError(f"HOA line {ln} col {col}: bad integer {word!r}", column=col)
                value = int(word)
                if value >= 2**31:
                    raise HOAError(f"HOA line {ln} col {col}: integer {word} too large", column=col)
                toks.append(_Tok("int", value, ln, col))
                i = j
            elif c == "@":
                j = i + 1
                while j < n and text[j].isascii() and (text[j].isalnum() or text[j] in "_-"):
                    j += 1
                if j == i + 1:
                    raise HOAError(f"HOA line {ln} col {col}: empty alias name", column=col)
                toks.append(_Tok("alias", text[i:j], ln, col))
                i = j
            elif c.isascii() and (c.isalpha() or c == "_"):
                j = i
                while j < n and (text[j].isascii() and (text[j].isalnum() or text[j] in "_-")):
                    j += 1
                word = text[i:j]
                if j < n and text[j] == ":":
                    toks.append(_Tok("header", word + ":", ln, col))
                    j += 1
                else:
                    toks.append(_Tok("ident", word, ln, col))
                i = j
            else:
                raise HOAError(f"HOA line {ln} col {col}: unexpected character {c!r}", column=col)
    ln, col = here(n)
    toks.append(_Tok("eof", None, ln, col))
    return toks


# ------------------------------------------------------------------------------ parser

# Labels: ("t",), ("f",), ("ap", i), ("!", x), ("&", x, y, ...), ("|", x, y, ...); aliases
# share subtrees, so a label is a DAG (evaluated once per node, see _label_columns).
_Label = tuple[Any, ...]
# Acceptance: ("t",), ("f",), ("Inf"|"Fin", set, negated), ("&"|"|", x, y, ...).
_Acc = tuple[Any, ...]


class _Parser:
    def __init__(self, text: str) -> None:
        self.toks = _tokenize(text)
        self.pos = 0
        self.aliases: dict[str, _Label] = {}
        self.n_ap = 0
        self.depth = 0

    def peek(self) -> _Tok:
        return self.toks[self.pos]

    def next(self) -> _Tok:
        tok = self.toks[self.pos]
        if tok.kind == "abort":
            raise _err(tok, "the producer aborted this automaton (--ABORT--)")
        self.pos += 1
        return tok

    def expect(self, kind: str, value: Any = None, what: str = "") -> _Tok:
        tok = self.next()
        if tok.kind != kind or (value is not None and tok.value != value):
            raise _err(tok, f"expected {what or value or kind}, found {tok.show()}")
        return tok

    def integer(self, what: str) -> int:
        return int(self.expect("int", what=what).value)

    def at_punct(self, value: str) -> bool:
        tok = self.peek()
        return tok.kind == "punct" and tok.value == value

    def open_paren(self, tok: _Tok, what: str) -> None:
        """Enter one level of parentheses (``tok`` is the '('), refusing deep nesting."""
        self.depth += 1
        if self.depth > MAX_HOA_NESTING:
            raise _err(tok, f"{what} nested deeper than {MAX_HOA_NESTING} parentheses")

    # label-expr ::= or;  or ::= and ('|' and)*;  and ::= unary ('&' unary)*
    def label_expr(self) -> _Label:
        parts = [self.label_and()]
        while self.at_punct("|"):
            self.next()
            parts.append(self.label_and())
        return parts[0] if len(parts) == 1 else ("|", *parts)

    def label_and(self) -> _Label:
        parts = [self.label_unary()]
        while self.at_punct("&"):
            self.next()
            parts.append(self.label_unary())
        return parts[0] if len(parts) == 1 else ("&", *parts)

    def label_unary(self) -> _Label:
        negations = 0
        while self.at_punct("!"):
            self.next()
            negations += 1
        atom = self.label_atom()
        return ("!", atom) if negations % 2 else atom

    def label_atom(self) -> _Label:
        tok = self.next()
        if tok.kind == "punct" and tok.value == "(":
            self.open_paren(tok, "a label")
            inner = self.label_expr()
            self.expect("punct", ")", "')'")
            self.depth -= 1
            return inner
        if tok.kind == "ident" and tok.value in ("t", "f"):
            return (tok.value,)
        if tok.kind == "int":
            if tok.value >= self.n_ap:
                raise _err(tok, f"atomic proposition {tok.value} not declared (AP: {self.n_ap})")
            return ("ap", tok.value)
        if tok.kind == "alias":
            if tok.value not in self.aliases:
                raise _err(tok, f"alias {tok.value} used before its definition")
            return self.aliases[tok.value]
        raise _err(tok, f"expected a label expression, found {tok.show()}")

    def acc_or(self, m: int) -> _Acc:
        parts = [self.acc_and(m)]
        while self.at_punct("|"):
            self.next()
            parts.append(self.acc_and(m))
        return parts[0] if len(parts) == 1 else ("|", *parts)

    def acc_and(self, m: int) -> _Acc:
        parts = [self.acc_atom(m)]
        while self.at_punct("&"):
            self.next()
            parts.append(self.acc_atom(m))
        return parts[0] if len(parts) == 1 else ("&", *parts)

    def acc_atom(self, m: int) -> _Acc:
        tok = self.next()
        if tok.kind == "punct" and tok.value == "(":
            self.open_paren(tok, "the acceptance condition")
            inner = self.acc_or(m)
            self.expect("punct", ")", "')'")
            self.depth -= 1
            return inner
        if tok.kind == "ident" and tok.value in ("t", "f"):
            return (tok.value,)
        if tok.kind == "ident" and tok.value in ("Inf", "Fin"):
            self.expect("punct", "(", "'('")
            neg = False
            if self.at_punct("!"):
                self.next()
                neg = True
            set_tok = self.expect("int", what="an acceptance set number")
            if set_tok.value >= m:
                raise _err(set_tok, f"acceptance set {set_tok.value} not declared ({m} sets)")
            self.expect("punct", ")", "')'")
            return (tok.value, set_tok.value, neg)
        raise _err(tok, f"expected Inf(..), Fin(..), t, f or '(', found {tok.show()}")

    def acc_sig(self, m: int | None) -> frozenset[int]:
        if not (self.peek().kind == "punct" and self.peek().value == "{"):
            return frozenset()
        self.next()
        marks = set()
        while self.peek().kind == "int":
            tok = self.next()
            if m is not None and tok.value >= m:
                raise _err(tok, f"acceptance set {tok.value} not declared ({m} sets)")
            marks.add(tok.value)
        self.expect("punct", "}", "'}' or an acceptance set number")
        return frozenset(marks)

    def state_conj(self) -> tuple[_Tok, int]:
        tok = self.expect("int", what="a state number")
        if self.peek().kind == "punct" and self.peek().value == "&":
            raise _err(self.peek(), "universal branching (alternating automata) is not supported")
        return tok, int(tok.value)

    def skip_item(self) -> None:
        while self.peek().kind in ("ident", "int", "string", "alias", "punct"):
            self.next()


class _Hoa:
    """A parsed HOA automaton (transition-based view)."""

    def __init__(self) -> None:
        self.name: str | None = None
        self.n_states: int | None = None
        self.starts: list[int] = []
        self.aps: list[str] = []
        self.n_sets = 0
        self.acceptance: _Acc = ("t",)
        self.letters: list[frozenset[int]] | None = None
        # per state: (label or None, marks, [(label or None, dst, marks)])
        self.states: dict[int, tuple[_Label | None, frozenset[int], list[Any]]] = {}


def _parse(text: str) -> _Hoa:
    p = _Parser(text)
    hoa = _Hoa()
    tok = p.expect("header", "HOA:", "'HOA: v1' at the start")
    version = p.expect("ident", what="a format version")
    if version.value != "v1":
        raise _err(version, f"unsupported HOA version {version.value!r} (only v1)")
    del tok
    seen: set[str] = set()
    have_acceptance = False
    while p.peek().kind == "header":
        tok = p.next()
        head = tok.value
        if head in seen and head not in ("Start:", "Alias:", "properties:"):
            raise _err(tok, f"header {head} given twice")
        seen.add(head)
        if head == "States:":
            hoa.n_states = p.integer("the number of states")
            if hoa.n_states > MAX_HOA_STATES:
                raise _err(tok, f"{hoa.n_states} states exceed the limit of {MAX_HOA_STATES}")
        elif head == "Start:":
            hoa.starts.append(p.state_conj()[1])
        elif head == "AP:":
            count_tok = p.expect("int", what="the number of atomic propositions")
            names = []
            while p.peek().kind == "string":
                names.append(p.next().value)
            if len(names) != count_tok.value:
                raise _err(
                    count_tok, f"AP: declares {count_tok.value} names but lists {len(names)}"
                )
            if len(set(names)) != len(names):
                raise _err(count_tok, f"AP: names are not distinct: {names}")
            bad = [x for x in names if not x or '"' in x or "\n" in x]
            if bad:
                raise _err(count_tok, f"AP: name {bad[0]!r} cannot be a proposition")
            hoa.aps = names
            p.n_ap = len(names)
        elif head == "Alias:":
            alias = p.expect("alias", what="an alias name (@...)")
            if alias.value in p.aliases:
                raise _err(alias, f"alias {alias.value} defined twice")
            p.aliases[alias.value] = p.label_expr()
        elif head == "Acceptance:":
            hoa.n_sets = p.integer("the number of acceptance sets")
            hoa.acceptance = p.acc_or(hoa.n_sets)
            have_acceptance = True
        elif head == "name:":
            hoa.name = p.expect("string", what="a name string").value
        elif head == "apmdp-letters:":
            count_tok = p.expect("int", what="the number of letters")
            letters = []
            while p.peek().kind == "string":
                s = p.next()
                words = s.value.split()
                if not all(
                    w.isascii() and w.isdigit() and len(w) <= _MAX_INT_DIGITS for w in words
                ):
                    raise _err(s, f"bad apmdp letter {s.value[:40]!r}: AP numbers expected")
                letters.append(frozenset(int(w) for w in words))
            if len(letters) != count_tok.value:
                raise _err(count_tok, f"apmdp-letters: declares {count_tok.value} letters")
            hoa.letters = letters
        elif head[0].isupper():
            raise _err(tok, f"unknown header {head} (upper-case headers change the semantics)")
        else:
            p.skip_item()
    if not have_acceptance:
        raise _err(p.peek(), "missing the mandatory Acceptance: header")
    p.expect("body", what="--BODY--")
    while p.peek().kind == "header" and p.peek().value == "State:":
        st_tok = p.next()
        label = None
        if p.peek().kind == "punct" and p.peek().value == "[":
            p.next()
            label = p.label_expr()
            p.expect("punct", "]", "']'")
        q_tok = p.expect("int", what="a state number")
        q = int(q_tok.value)
        if q in hoa.states:
            raise _err(q_tok, f"state {q} defined twice")
        if p.peek().kind == "string":
            p.next()
        marks = p.acc_sig(hoa.n_sets)
        edges: list[Any] = []
        while True:
            nxt = p.peek()
            if nxt.kind == "punct" and nxt.value == "[":
                p.next()
                elabel = p.label_expr()
                p.expect("punct", "]", "']'")
                dst_tok, dst = p.state_conj()
                edges.append((elabel, dst, p.acc_sig(hoa.n_sets), dst_tok))
            elif nxt.kind == "int":
                dst_tok, dst = p.state_conj()
                edges.append((None, dst, p.acc_sig(hoa.n_sets), dst_tok))
            else:
                break
        labelled = [e[0] is not None for e in edges]
        if label is not None and any(labelled):
            raise _err(st_tok, f"state {q} has a state label and labelled edges")
        if any(labelled) and not all(labelled):
            raise _err(st_tok, f"state {q} mixes labelled and unlabelled edges")
        if label is None and edges and not any(labelled):
            if p.n_ap > MAX_IMPLICIT_AP:
                raise _err(st_tok, f"implicit labels with {p.n_ap} propositions are too many")
            if len(edges) != 1 << p.n_ap:
                raise _err(
                    st_tok,
                    f"state {q} has {len(edges)} implicit edges; expected 2^{p.n_ap} = "
                    f"{1 << p.n_ap}",
                )
        hoa.states[q] = (label, marks, edges)
        if len(hoa.states) > MAX_HOA_STATES:
            raise _err(st_tok, f"more than {MAX_HOA_STATES} states")
    p.expect("end", what="'State:' or --END--")
    if p.peek().kind != "eof":
        raise _err(p.peek(), "text after --END-- (one automaton per input)")
    n = hoa.n_states
    if n is None:
        ids = set(hoa.states) | set(hoa.starts)
        ids |= {e[1] for st in hoa.states.values() for e in st[2]}
        n = max(ids) + 1 if ids else 0
        hoa.n_states = n
    for q in hoa.states:
        if q >= n:
            raise HOAError(f"HOA: state {q} is outside States: {n}")
    for q in hoa.starts:
        if q >= n:
            raise HOAError(f"HOA: Start: {q} is outside States: {n}")
    for q, (_, _, edges) in hoa.states.items():
        for e in edges:
            if e[1] >= n:
                raise _err(e[3], f"edge of state {q} goes to {e[1]}, outside States: {n}")
    if len(hoa.starts) > 1:
        raise HOAError(
            f"HOA: {len(hoa.starts)} initial states (Start: {hoa.starts}); only deterministic "
            "automata can be imported"
        )
    if hoa.letters is not None:
        for letter in hoa.letters:
            if any(i >= len(hoa.aps) for i in letter):
                raise HOAError(f"HOA: apmdp-letters names AP {max(letter)} of {len(hoa.aps)}")
    return hoa


def _label_columns(label: _Label, ap_cols: list[int], full: int, memo: dict[int, int]) -> int:
    """The columns (a bit mask over the alphabet's letters) on which ``label`` holds.

    Iterative, and once per node of the label's DAG (``memo`` is keyed by node identity;
    aliases share nodes, so a chain of aliases each using the previous one twice is not
    expanded into an exponential tree).
    """
    stack: list[tuple[_Label, bool]] = [(label, False)]
    while stack:
        node, ready = stack.pop()
        key = id(node)
        if key in memo:
            continue
        op = node[0]
        if op == "t":
            memo[key] = full
        elif op == "f":
            memo[key] = 0
        elif op == "ap":
            memo[key] = ap_cols[node[1]]
        elif not ready:
            stack.append((node, True))
            stack.extend((child, False) for child in node[1:] if id(child) not in memo)
        elif op == "!":
            memo[key] = full & ~memo[id(node[1])]
        elif op == "&":
            value = full
            for child in node[1:]:
                value &= memo[id(child)]
            memo[key] = value
        else:
            value = 0
            for child in node[1:]:
                value |= memo[id(child)]
            memo[key] = value
    return memo[id(label)]


def _accepts_cycle(acc: _Acc, cycle: Sequence[frozenset[int]]) -> bool:
    """Whether a cycle with these marks satisfies the acceptance condition.

    Recursive on the condition's nesting, which the parser bounds (MAX_HOA_NESTING).
    """
    op = acc[0]
    if op == "t":
        return True
    if op == "f":
        return False
    if op in ("Inf", "Fin"):
        _, s, neg = acc
        seen = any((s not in m) if neg else (s in m) for m in cycle)
        return seen if op == "Inf" else not seen
    if op == "&":
        return all(_accepts_cycle(x, cycle) for x in acc[1:])
    return any(_accepts_cycle(x, cycle) for x in acc[1:])


class _Table:
    """Deterministic successor and mark tables over the alphabet's projected letters."""

    def __init__(self, hoa: _Hoa, codes: list[int]) -> None:
        n = hoa.n_states
        assert n is not None
        cols = len(codes)
        self.sink = n
        self.succ = np.full((n + 1, cols), n, dtype=np.int64)
        self.marks: list[list[frozenset[int]]] = [[frozenset()] * cols for _ in range(n + 1)]
        names = hoa.aps
        full = (1 << cols) - 1
        ap_cols = [
            sum(1 << j for j, bits in enumerate(codes) if bits >> i & 1) for i in range(len(names))
        ]
        memo: dict[int, int] = {}
        for q, (slabel, smarks, edges) in hoa.states.items():
            masks = []
            for elabel, _, _, _ in edges:
                label = elabel if elabel is not None else slabel
                masks.append(None if label is None else _label_columns(label, ap_cols, full, memo))
            for j, bits in enumerate(codes):
                hit = None
                for k, (_, dst, emarks, tok) in enumerate(edges):
                    mask = masks[k]
                    ok = k == bits if mask is None else bool(mask >> j & 1)
                    if not ok:
                        continue
                    cand = (dst, smarks | emarks)
                    if hit is not None and hit != cand:
                        letter = "{" + ", ".join(
                            names[i] for i in range(len(names)) if bits >> i & 1
                        )
                        raise _err(
                            tok,
                            f"not deterministic: state {q} has two transitions on letter "
                            f"{letter}}} (to {hit[0]} and {dst}); import deterministic "
                            "automata (e.g. ltl2tgba -D)",
                        )
                    hit = cand
                if hit is not None:
                    self.succ[q, j] = hit[0]
                    self.marks[q][j] = hit[1]


def _stay_bits(table: _Table, acc: _Acc) -> np.ndarray:
    """stay[q, j]: the run from q on letter j forever is accepting."""
    n1, cols = table.succ.shape
    stay = np.zeros((n1, cols), dtype=bool)
    for j in range(cols):
        succ = table.succ[:, j]
        value = np.full(n1, -1, dtype=np.int8)
        value[table.sink] = 0
        for q0 in range(n1):
            if value[q0] >= 0:
                continue
            path: list[int] = []
            where: dict[int, int] = {}
            q = q0
            while value[q] < 0 and q not in where:
                where[q] = len(path)
                path.append(q)
                q = int(succ[q])
            if value[q] >= 0:
                v = int(value[q])
            else:
                cycle = [table.marks[s][j] for s in path[where[q] :]]
                v = int(_accepts_cycle(acc, cycle))
            for s in path:
                value[s] = v
        stay[:, j] = value == 1
    return stay


def _recurrence_reason(table: _Table, acc: _Acc, n_sets: int, start: int) -> str | None:
    """Why the automaton's task is a recurrence (a rejecting loop inside an accepting one)."""
    cols = table.succ.shape[1]
    # Reachable transitions (q, j), excluding the sink.
    reach = {start}
    stack = [start]
    while stack:
        q = stack.pop()
        for q2 in table.succ[q].tolist():
            if q2 not in reach:
                reach.add(q2)
                stack.append(q2)
    reach.discard(table.sink)
    # Virtual marks: i (in set i) and n_sets + i (not in set i), so that every acceptance
    # condition depends only on the union of a loop's virtual marks.
    used = sorted({i for q in reach for m in table.marks[q] for i in m})
    trans: list[tuple[int, int, frozenset[int]]] = []
    for q in sorted(reach):
        for j in range(cols):
            q2 = int(table.succ[q, j])
            if q2 != table.sink:
                m = table.marks[q][j]
                virt = frozenset(m) | frozenset(n_sets + i for i in used if i not in m)
                trans.append((q, q2, virt))
    all_marks = sorted(set().union(*(t[2] for t in trans))) if trans else []
    if len(all_marks) > _MAX_LOOP_MARKS:
        subsets: Iterable[frozenset[int]] = [frozenset(all_marks)]
    else:
        subsets = (
            frozenset(c) for r in range(len(all_marks) + 1) for c in combinations(all_marks, r)
        )
    loops: dict[frozenset[int], bool] = {}
    for k in subsets:
        ids = [i for i, t in enumerate(trans) if t[2] <= k]
        for comp in _sccs(ids, trans):
            if comp not in loops:
                marks = [frozenset(x for x in trans[i][2] if x < n_sets) for i in comp]
                loops[comp] = _accepts_cycle(acc, marks)
    accepting = [c for c, ok in loops.items() if ok]
    for c, ok in loops.items():
        if not ok and any(c < d for d in accepting):
            states = sorted({trans[i][0] for i in c})
            return (
                "the automaton's task is a recurrence: a run that loops through states "
                f"{states} is rejected, but looping a wider cycle around them is accepted, "
                "so acceptance needs something to happen again and again forever; a plan "
                "is finite and the robot then stays, so the planners refuse it"
            )
    return None


def _sccs(ids: list[int], trans: list[tuple[int, int, frozenset[int]]]) -> list[frozenset[int]]:
    """Strongly connected subgraphs (as transition-id sets with at least one transition)."""
    adj: dict[int, list[int]] = {}
    for i in ids:
        adj.setdefault(trans[i][0], []).append(trans[i][1])
    index: dict[int, int] = {}
    low: dict[int, int] = {}
    comp_of: dict[int, int] = {}
    stack: list[int] = []
    on_stack: set[int] = set()
    counter = 0
    n_comp = 0
    for root in list(adj):
        if root in index:
            continue
        work = [(root, 0)]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, k = work[-1]
            succs = adj.get(v, [])
            if k < len(succs):
                work[-1] = (v, k + 1)
                w = succs[k]
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, 0))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                u = work[-1][0]
                low[u] = min(low[u], low[v])
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp_of[w] = n_comp
                    if w == v:
                        break
                n_comp += 1
    groups: dict[int, set[int]] = {}
    for i in ids:
        q, q2, _ = trans[i]
        if comp_of.get(q) is not None and comp_of.get(q) == comp_of.get(q2):
            groups.setdefault(comp_of[q], set()).add(i)
    return [frozenset(g) for g in groups.values()]


def from_hoa(
    text: str,
    alphabet: Sequence[Iterable[str]] | None = None,
    *,
    formula: Formula | None = None,
) -> PlanningAutomaton:
    """Read a deterministic HOA v1 automaton as a planning automaton (stutter semantics).

    Args:
        text: the HOA text (one automaton).
        alphabet: the letters (sets of true names; names outside the AP list ignored).
            Default: the ``apmdp-letters:`` header if present, else every subset of the APs.
        formula: the task the automaton stands for, if known (kept on the result, and
            used for the recurrence test instead of the automaton's loops).

    Returns:
        The minimal planning automaton; ``require_supported`` refuses recurrence tasks,
        detected from the automaton's loops when no formula is given.

    Raises:
        HOAError: on malformed or non-deterministic input (with line and column).
        AlphabetError: on a malformed alphabet.
    """
    from apmdp.ltl.automaton import PlanningAutomaton

    if not isinstance(text, str):
        raise HOAError(f"expected HOA text (str), got {type(text).__name__}")
    if len(text) > MAX_HOA_CHARS:
        raise HOAError(f"HOA text of {len(text)} characters exceeds {MAX_HOA_CHARS}")
    hoa = _parse(text)
    if alphabet is None and hoa.letters is not None:
        letters = [frozenset(hoa.aps[i] for i in x) for x in hoa.letters]
        alpha: Alphabet = normalise_alphabet(letters, hoa.aps)
    else:
        alpha = normalise_alphabet(alphabet, hoa.aps)
    index = {p: i for i, p in enumerate(hoa.aps)}
    codes = [sum(1 << index[p] for p in x) for x in alpha.projections]
    table = _Table(hoa, codes)
    assert hoa.n_states is not None
    stay = _stay_bits(table, hoa.acceptance)
    start = hoa.starts[0] if hoa.starts else table.sink
    monitor = Monitor(table.succ, stay, start)
    reason = None
    if formula is None:
        reason = _recurrence_reason(table, hoa.acceptance, hoa.n_sets, start)
    return PlanningAutomaton(monitor, alpha, formula=formula, unsupported=reason)
