"""The options of :func:`apmdp.plan`: named choices as ``str`` enums, validated once.

:func:`apmdp.plan` builds one frozen :class:`PlanOptions` from its keyword arguments; every
choice is a :class:`~enum.StrEnum`, so ``Method.APMDP == "apmdp"`` and the plain strings
keep working everywhere (the CLI's ``choices=``, the benchmark's CSV). A bad value is an
:class:`~apmdp.errors.InvalidArgumentError` naming it and the accepted values.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TypeVar

import numpy as np

from apmdp.errors import InvalidArgumentError
from apmdp.limits import format_value

__all__ = [
    "MAX_SLIP",
    "LevelRule",
    "Method",
    "Objective",
    "PlanOptions",
    "Refine",
    "choice",
]

_E = TypeVar("_E", bound=StrEnum)

#: Largest slip for which the intended move stays the most likely outcome (north/south
#: slip to west/east with slip/2 each: 1 - slip > slip / 2).
MAX_SLIP = 2.0 / 3.0
#: The largest count option (the core takes 64-bit counts; no plan comes near it).
_MAX_COUNT = 2**63 - 1


class Method(StrEnum):
    """The planner: AP-MDP (abstractions), P-MDP (the flat product) or AP-MDP at level 0."""

    APMDP = "apmdp"
    PMDP = "pmdp"
    APMDP_LEVEL0 = "apmdp-level0"


class Objective(StrEnum):
    """What the planners' solves optimise.

    ``steps``: the minimum expected number of actions; ``paper``: the reference's
    discounted reward and value-iteration settings.
    """

    STEPS = "steps"
    PAPER = "paper"


class LevelRule(StrEnum):
    """AP-MDP's level of a sub-problem.

    ``semantic``: the highest level whose blocks determine both guards; ``syntactic``: the
    paper's, the lowest level of the propositions the guards mention; ``level0``: every
    sub-problem at level 0 (internal: ``method="apmdp-level0"`` and slippery worlds; not
    accepted as ``level_rule=``).
    """

    SEMANTIC = "semantic"
    SYNTACTIC = "syntactic"
    LEVEL0 = "level0"


#: The level rules a caller may choose (``level0`` follows from the method and the slip).
PUBLIC_LEVEL_RULES = (LevelRule.SEMANTIC, LevelRule.SYNTACTIC)


class Refine(StrEnum):
    """How AP-MDP refines an abstract plan one level down.

    ``hop``: one sub-problem per abstract action ("reach the next block, stay in this
    one"); ``corridor``: one sub-problem "reach the goal through the plan's blocks".
    """

    HOP = "hop"
    CORRIDOR = "corridor"


def choice(name: str, value: object, enum: type[_E], allowed: tuple[_E, ...] = ()) -> _E:
    """``value`` as a member of ``enum``, or an error naming the value and the choices.

    Args:
        name: the option's name, for the message.
        value: the value given (a member or its string).
        enum: the enum.
        allowed: the members accepted (default: all of them).

    Returns:
        The member.

    Raises:
        InvalidArgumentError: ``value`` is not one of the accepted strings.
    """
    members = allowed or tuple(enum)
    if isinstance(value, str):
        for member in members:
            if value == member.value:
                return member
    raise InvalidArgumentError(
        f"{name} is {format_value(value)}, expected one of {', '.join(m.value for m in members)}"
    )


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value: object) -> bool:
    return _is_int(value) or isinstance(value, (float, np.floating))


def _flag(name: str, value: object) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"{name} is {format_value(value)}, expected True or False")
    return bool(value)


def _count(name: str, value: object) -> int | None:
    if value is None:
        return None
    if not _is_int(value) or not 1 <= value <= _MAX_COUNT:  # type: ignore[operator]
        raise InvalidArgumentError(
            f"{name} is {format_value(value)}, expected a positive int (at most 2**63 - 1) or None"
        )
    return int(value)  # type: ignore[call-overload]


def _slip(value: object) -> float:
    if not (_is_real(value) and 0.0 <= float(value) < MAX_SLIP):  # type: ignore[arg-type]
        raise InvalidArgumentError(
            f"slip is {format_value(value)}, expected a probability in [0, {MAX_SLIP:.4f}): "
            "beyond it a slip is likelier than the intended move and the most likely "
            "execution of a policy is no plan"
        )
    return float(value)  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class PlanOptions:
    """The validated options of one :func:`apmdp.plan` call.

    Build it with :meth:`of` (which validates and converts); see :func:`apmdp.plan` for the
    meaning of each option.

    Attributes:
        method: the planner.
        objective: what the solves optimise.
        slip: the slip probability, in ``[0, MAX_SLIP)``.
        level_rule: AP-MDP's level rule as asked for (``semantic`` or ``syntactic``).
        landmarks: AP-MDP's landmark abstraction.
        refine: AP-MDP's refinement.
        max_paths: AP-MDP's bound on the automaton paths tried (``None``: all).
        max_plan_steps: the step cap of extracted plans, the default resolved (100 with
            ``paper``; ``None``, the number of states, otherwise).
        check_plan: run the independent check on a solved plan.
        optimum: also plan with P-MDP and report its answer in ``stats.optimum``.
    """

    method: Method = Method.APMDP
    objective: Objective = Objective.STEPS
    slip: float = 0.0
    level_rule: LevelRule = LevelRule.SEMANTIC
    landmarks: bool = True
    refine: Refine = Refine.HOP
    max_paths: int | None = 1000
    max_plan_steps: int | None = None
    check_plan: bool = True
    optimum: bool = False

    @classmethod
    def of(
        cls,
        *,
        method: object = Method.APMDP,
        objective: object = Objective.STEPS,
        slip: object = 0.0,
        level_rule: object = LevelRule.SEMANTIC,
        landmarks: object = True,
        refine: object = Refine.HOP,
        max_paths: object = 1000,
        max_plan_steps: object = None,
        check_plan: object = True,
        optimum: object = False,
    ) -> PlanOptions:
        """Validate the keyword arguments of :func:`apmdp.plan` (in its order of checks).

        Raises:
            InvalidArgumentError: naming the first bad option and its value.
        """
        method_ = choice("method", method, Method)
        objective_ = choice("objective", objective, Objective)
        level_rule_ = choice("level_rule", level_rule, LevelRule, PUBLIC_LEVEL_RULES)
        slip_ = _slip(slip)
        max_paths_ = _count("max_paths", max_paths)
        max_plan_steps_ = _count("max_plan_steps", max_plan_steps)
        refine_ = choice("refine", refine, Refine)
        landmarks_ = _flag("landmarks", landmarks)
        check_plan_ = _flag("check_plan", check_plan)
        optimum_ = _flag("optimum", optimum)
        if max_plan_steps_ is None and objective_ is Objective.PAPER:
            max_plan_steps_ = 100
        return cls(
            method_,
            objective_,
            slip_,
            level_rule_,
            landmarks_,
            refine_,
            max_paths_,
            max_plan_steps_,
            check_plan_,
            optimum_,
        )

    @property
    def effective_level_rule(self) -> LevelRule:
        """The rule of AP-MDP's level-0 route.

        ``level0`` for ``apmdp-level0`` and on slippery worlds (where ``apmdp`` with the
        semantic rule and ``steps`` plans with room options instead:
        :mod:`apmdp.plan.slippery`).
        """
        if self.method is Method.APMDP_LEVEL0 or self.slip > 0:
            return LevelRule.LEVEL0
        return self.level_rule
