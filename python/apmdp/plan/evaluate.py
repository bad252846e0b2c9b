"""Exact evaluation of a policy over (cell, automaton state) on a slippery world.

The policy a planner returns on a slippery world (``result.policy``: ``{automaton state:
[action id per cell]}``, -1 where it has none) is executed on the flat product of the
world's slip model with the task's automaton, as a Markov chain: at product state
``(c, q)`` the action is ``policy[q][c]``. A product state where the policy has no action
(``q`` not in the policy, or -1 there) is a failure: absorbing, not accepting (the policy
has nothing to do there, so it is not counted as completing the task).

The work is one call into the Rust core (``apmdp_core::evaluate_policy``): it explores
only the product states the policy's chain reaches from the start (taking each one's
chosen action), builds the chain and solves it: ``steps`` (finite exactly when the
accepting states are reached with probability 1, by the core's graph analysis) and, when
it is not finite, ``reach`` for the probability. Nothing is sampled. Here the arguments
are checked and the policy becomes an ``int8[n_q, n_cells]`` table (vectorised).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from apmdp import _core
from apmdp.env.actions import ACTIONS
from apmdp.env.world import World
from apmdp.errors import InvalidArgumentError
from apmdp.plan.task import Task

__all__ = [
    "PolicyValue",
    "evaluate_from_index",
    "evaluate_policy",
    "format_probability",
    "policy_table",
]

#: A policy as planners return it: per automaton state, one action id per cell (-1: none).
Policy = Mapping[int, Sequence[int] | NDArray[np.integer]]


@dataclass(frozen=True)
class PolicyValue:
    """What a policy achieves from its start, computed exactly.

    Attributes:
        success_probability: the probability of completing the task (reaching the
            automaton's accepting state); exactly 1.0 when the core's graph analysis
            shows every execution completes it.
        expected_steps: the expected number of moves to complete the task when the
            success probability is 1, else ``None`` (the expectation is infinite).
        chain_states: the number of product states the evaluated chain reaches from the
            start (terminal and failure states included).
    """

    success_probability: float
    expected_steps: float | None
    chain_states: int

    @property
    def safe(self) -> bool:
        """Whether the policy completes the task with probability 1."""
        return self.expected_steps is not None


#: Action ids of the worlds' moves (north, south, west, east, up, down).
_N_ACTIONS = len(ACTIONS)


def policy_table(policy: Policy, n_q: int, n_cells: int) -> NDArray[np.int8]:
    """The policy as an ``int8[n_q, n_cells]`` table, -1 where it has no action.

    Args:
        policy: ``{automaton state: actions per cell}``, each row a sequence or a numpy
            integer array of ``n_cells`` action ids in ``[0, 6)`` or -1.
        n_q: the task's automaton states.
        n_cells: the world's free cells.

    Returns:
        The table (automaton states the policy lacks are all -1).

    Raises:
        InvalidArgumentError: ``policy`` is not a mapping, names an automaton state
            outside ``[0, n_q)``, or has a row of the wrong length or type, or an action id
            outside ``[-1, 6)`` (naming the state, cell and value).
    """
    if not isinstance(policy, Mapping):
        raise InvalidArgumentError(
            f"policy is {type(policy).__name__}, expected a mapping automaton state -> actions"
        )
    table = np.full((n_q, n_cells), -1, dtype=np.int8)
    for q, row in policy.items():
        if isinstance(q, bool) or not isinstance(q, int | np.integer) or not 0 <= int(q) < n_q:
            raise InvalidArgumentError(f"policy has automaton state {q!r}, not in [0, {n_q})")
        actions = np.asarray(row)
        if actions.shape != (n_cells,) or (actions.size and actions.dtype.kind not in "iu"):
            raise InvalidArgumentError(
                f"policy[{int(q)}] has shape {actions.shape} and dtype {actions.dtype}, "
                f"expected {n_cells} integer action ids (one per cell)"
            )
        # Checked before the cast to int8: an unsigned 2**64 - 1 would wrap to -1.
        if actions.size and (actions.min() < -1 or actions.max() >= _N_ACTIONS):
            c = int(np.flatnonzero((actions < -1) | (actions >= _N_ACTIONS))[0])
            raise InvalidArgumentError(
                f"policy[{int(q)}][{c}] is {int(actions[c])}, expected an action id in "
                f"[0, {_N_ACTIONS}) or -1"
            )
        table[int(q)] = actions
    return table


def evaluate_policy(
    world: World,
    task: Task,
    policy: Policy,
    start_cell: Sequence[int],
    *,
    slip: float,
) -> PolicyValue:
    """The exact success probability and expected steps of ``policy`` from ``start_cell``.

    The policy is executed on the flat product of the world's slip model with the task's
    automaton (see the module's docstring): a product state without an action is a
    failure.

    Args:
        world: the world.
        task: the task planned (a :class:`~apmdp.plan.task.Task` for ``world``).
        policy: ``{automaton state: [action id per cell]}`` (``result.policy``), -1 where
            the policy has no action; rows may be sequences or numpy integer arrays.
        start_cell: the start cell ``(x, y, z)``; the product starts there in the state
            the task's automaton reaches after reading its letter from ``task.q0``.
        slip: the slip probability (0: deterministic moves).

    Returns:
        The :class:`PolicyValue`.

    Raises:
        CellError: ``start_cell`` is not a free cell.
        InvalidArgumentError: see :func:`evaluate_from_index`.
    """
    cell = world._check_cell(start_cell, "start_cell")
    return evaluate_from_index(world, task, policy, world.index_of(cell), slip)


def evaluate_from_index(
    world: World, task: Task, policy: Policy, start: int, slip: float
) -> PolicyValue:
    """:func:`evaluate_policy` from the start cell's free-cell index ``start``.

    Raises:
        InvalidArgumentError: ``world`` is not a World, ``task`` not a Task or one built
            for a world with other letters, ``start`` is not a free-cell index, ``slip``
            is outside ``[0, 1]``, or the policy is malformed (see :func:`policy_table`).
        KeyboardInterrupt: on Ctrl-C during the core's call (polled every few
            milliseconds).
    """
    if not isinstance(world, World):
        raise InvalidArgumentError(f"world is {type(world).__name__}, expected an apmdp World")
    if not isinstance(task, Task):
        raise InvalidArgumentError(
            f"task is {type(task).__name__}, expected an apmdp Task (apmdp.task(world, ...))"
        )
    # The letters must be this world's: a task built for another world is bound to this
    # one (same letter layout) or refused, never evaluated on the other world's letters.
    task = task.for_world(world)
    mdp = world.to_mdp(slip)
    if (
        isinstance(start, bool | np.bool_)
        or not isinstance(start, int | np.integer)
        or not 0 <= start < world.n_cells
    ):
        raise InvalidArgumentError(f"start is {start!r}, out of range [0, {world.n_cells})")
    n_q = int(task.delta.shape[0])
    table = policy_table(policy, n_q, world.n_cells)
    states = np.arange(n_q)
    rejecting = -1 if task.rejecting is None else task.rejecting
    value = _core.evaluate_policy(
        mdp._core,
        np.ascontiguousarray(task.letter_of_cell, dtype=np.int64),
        np.ascontiguousarray(task.delta, dtype=np.int64),
        int(task.q0),
        states == task.accepting,
        states == rejecting,
        table,
        int(start),
    )
    return PolicyValue(value.success_probability, value.expected_steps, value.chain_states)


def format_probability(p: float) -> str:
    """``p`` in at most 6 significant digits, never rounded up to ``1`` when below 1.

    A probability that 6 digits would show as 1 is shown in full (its shortest exact
    decimal form, ``repr``).
    """
    text = f"{p:.6g}"
    return repr(float(p)) if p < 1.0 and float(text) >= 1.0 else text
