"""LTL front end: syntax, formulas, progression, planning automata, HOA, equivalence.

Typical use::

    from apmdp import ltl
    f = ltl.parse("F (red_room & F landmark_1)")
    aut = ltl.to_automaton(f, alphabet)   # alphabet: a world's distinct label sets
    aut.delta                             # int32[n_states, n_letters]
"""

from __future__ import annotations

from apmdp.ltl.automaton import (
    DEFAULT_MAX_STATES,
    DEFAULT_TIME_LIMIT,
    Guard,
    PlanningAutomaton,
    to_automaton,
)
from apmdp.ltl.dot import to_dot
from apmdp.ltl.equivalence import equivalent
from apmdp.ltl.formula import (
    FALSE,
    TRUE,
    And,
    Equiv,
    F,
    Formula,
    G,
    Implies,
    M,
    Not,
    Or,
    R,
    U,
    W,
    X,
    Xor,
    prop,
)
from apmdp.ltl.generate import random_formula
from apmdp.ltl.hoa import from_hoa, to_hoa
from apmdp.ltl.lasso import holds
from apmdp.ltl.nnf import nnf
from apmdp.ltl.parser import parse
from apmdp.ltl.progression import progress
from apmdp.ltl.recurrence import recurrence_reason

__all__ = [
    "DEFAULT_MAX_STATES",
    "DEFAULT_TIME_LIMIT",
    "FALSE",
    "TRUE",
    "And",
    "Equiv",
    "F",
    "Formula",
    "G",
    "Guard",
    "Implies",
    "M",
    "Not",
    "Or",
    "PlanningAutomaton",
    "R",
    "U",
    "W",
    "X",
    "Xor",
    "equivalent",
    "from_hoa",
    "holds",
    "nnf",
    "parse",
    "progress",
    "prop",
    "random_formula",
    "recurrence_reason",
    "to_automaton",
    "to_dot",
    "to_hoa",
]
