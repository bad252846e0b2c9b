"""The LTL grammar as a token automaton, for decoding that can only produce formulas.

Formulas in the corpus' token syntax are ``expr := unary (binop unary)*`` with ``unary :=
(~ | ! | F | G | X) unary | atom | '(' expr ')'``. A prefix of tokens is described by two
numbers: whether an operand is expected next and the depth of open parentheses. From that
state the grammar says which next tokens keep the prefix completable within the remaining
length, so a decoder masked by it always ends with a formula that parses.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

from apmdp.lang.lifting import is_placeholder
from apmdp.lang.tokens import EOS, SPECIALS

__all__ = ["BINARY", "UNARY", "FormulaGrammar", "GrammarState", "atom_name"]

UNARY = frozenset({"~", "!", "F", "G", "X"})
BINARY = frozenset({"&", "|", "U", "R", "W", "M", "->", "<->", "xor"})
_CONSTANTS = frozenset({"true", "false"})


def atom_name(token: str) -> str | None:
    """The proposition (or placeholder) an atom token stands for, or None for a non-atom.

    Args:
        token: a formula token: ``red_room``, ``~red_room`` (glued negation), ``#0``.

    Returns:
        ``red_room`` for both ``red_room`` and ``~red_room``; ``""`` for ``true``/``false``;
        None for operators, parentheses and special tokens.
    """
    if token in _CONSTANTS:
        return ""
    core = token[1:] if token[:1] in ("~", "!") and len(token) > 1 else token
    if is_placeholder(core):
        return core
    if core and (core[0].islower() or core[0] == "_") and core.replace("_", "a").isalnum():
        return core if core not in BINARY else None
    return None


@dataclass(frozen=True, slots=True)
class GrammarState:
    """Where a token prefix stands in the grammar.

    Attributes:
        expect_operand: the next token must start an operand.
        depth: open parentheses.
        done: the end token was emitted.
        used: the placeholders written so far (for coverage).
    """

    expect_operand: bool = True
    depth: int = 0
    done: bool = False
    used: frozenset[str] = frozenset()


class FormulaGrammar:
    """Valid next tokens of a formula over a fixed target vocabulary.

    Args:
        itos: the target vocabulary (id -> token), specials included.
        coverage: the end token is allowed only once every placeholder among the
            referents has been written (a translation never drops a named place).
    """

    def __init__(self, itos: Sequence[str], *, coverage: bool = False) -> None:
        self.coverage = coverage
        self.itos = list(itos)
        self.eos = self.itos.index(EOS)
        self.unary = [i for i, t in enumerate(self.itos) if t in UNARY]
        self.binary = [i for i, t in enumerate(self.itos) if t in BINARY]
        self.lpar = [i for i, t in enumerate(self.itos) if t == "("]
        self.rpar = [i for i, t in enumerate(self.itos) if t == ")"]
        self.atoms = {
            i: name
            for i, t in enumerate(self.itos)
            if t not in SPECIALS and (name := atom_name(t)) is not None
        }

    def start(self) -> GrammarState:
        """The state of the empty prefix."""
        return GrammarState()

    def step(self, state: GrammarState, token_id: int) -> GrammarState:
        """The state after appending a token.

        Args:
            state: the current state.
            token_id: the token appended (must be allowed).

        Returns:
            The new state.
        """
        used = state.used
        if token_id == self.eos:
            return GrammarState(False, state.depth, True, used)
        if token_id in self.atoms:
            name = self.atoms[token_id]
            if is_placeholder(name):
                used = used | {name}
            return GrammarState(False, state.depth, False, used)
        if token_id in self.lpar:
            return GrammarState(True, state.depth + 1, False, used)
        if token_id in self.rpar:
            return GrammarState(False, state.depth - 1, False, used)
        # unary and binary operators both leave an operand to come
        return GrammarState(True, state.depth, False, used)

    def allowed(
        self,
        state: GrammarState,
        remaining: int,
        referents: Collection[str] | None = None,
    ) -> list[int]:
        """The token ids that keep the prefix completable.

        Args:
            state: the current state.
            remaining: tokens that may still be emitted, the end token included.
            referents: the atoms (proposition names or placeholders, without negation) that
                may occur; None allows every atom of the vocabulary.

        Returns:
            The allowed ids (empty only when nothing can complete the formula in time).
        """
        if state.done:
            return [self.eos]
        d = state.depth
        out: list[int] = []
        # with coverage, each placeholder still to write costs at least two tokens
        missing = 0
        if self.coverage and referents is not None:
            missing = sum(1 for r in referents if is_placeholder(r) and r not in state.used)
        if state.expect_operand:
            # the shortest completion after an atom: d closing parentheses, then the end,
            # plus two tokens (an operator and the atom) per placeholder still missing
            for i, name in self.atoms.items():
                if referents is not None and name != "" and name not in referents:
                    continue
                left = missing - (
                    1 if self.coverage and name not in state.used and is_placeholder(name) else 0
                )
                if remaining >= d + 2 + 2 * left:
                    out.append(i)
            if remaining >= d + 3 + 2 * max(missing - 1, 0):
                out += self.unary
            if remaining >= d + 4 + 2 * max(missing - 1, 0):
                out += self.lpar
        else:
            if d == 0 and not missing:
                out.append(self.eos)
            if d > 0 and remaining >= d + 1 + 2 * missing:
                out += self.rpar
            if remaining >= d + 3 + 2 * max(missing - 1, 0):
                out += self.binary
        return out
