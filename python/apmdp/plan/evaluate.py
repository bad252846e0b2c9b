"""Exact evaluation of a policy over (cell, automaton state) on a slippery world.

The policy a planner returns on a slippery world (``result.policy``: ``{automaton state:
[action id per cell]}``, -1 where it has none) is executed on the flat product of the
world's slip model with the task's automaton, as a Markov chain: at product state
``(c, q)`` the action is ``policy[q][c]``. A product state where the policy has no action
(``q`` not in the policy, or -1 there) is a failure: absorbing, not accepting (the policy
has nothing to do there, so it is not counted as completing the task). The chain is
built from the core's reachable product by selecting each product state's chosen row
(numpy, no per-state loop) and solved by the core: ``steps`` (finite exactly when the
accepting states are reached with probability 1, by the core's graph analysis) and, when
it is not finite, ``reach`` for the probability. Nothing is sampled.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from apmdp.env.world import World
from apmdp.errors import InvalidArgumentError
from apmdp.mdp import MDP
from apmdp.plan.pmdp import task_product
from apmdp.plan.task import Task
from apmdp.product import Product
from apmdp.solve import solve

__all__ = [
    "PolicyChain",
    "PolicyValue",
    "evaluate_from_index",
    "evaluate_policy",
    "format_probability",
    "policy_chain",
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


@dataclass(frozen=True)
class PolicyChain:
    """The Markov chain of a policy on the product (one row per product state).

    Attributes:
        chain: the chain as an :class:`~apmdp.MDP` with one action per state; terminal
            and failure states have a self-loop.
        product: the product it was built from (its states' cells and automaton states).
        accepting: product states that completed the task.
        failed: product states that failed: rejecting, or without an action of the policy.
    """

    chain: MDP
    product: Product
    accepting: NDArray[np.bool_]
    failed: NDArray[np.bool_]


#: Action ids of the worlds' moves (north, south, west, east, up, down).
_N_ACTIONS = 6


def _policy_table(policy: Policy, n_q: int, n_cells: int) -> NDArray[np.int64]:
    """The policy as an ``int64[n_q, n_cells]`` table, -1 where it has no action."""
    if not isinstance(policy, Mapping):
        raise InvalidArgumentError(
            f"policy is {type(policy).__name__}, expected a mapping automaton state -> actions"
        )
    table = np.full((n_q, n_cells), -1, dtype=np.int64)
    for q, row in policy.items():
        if isinstance(q, bool) or not isinstance(q, int | np.integer) or not 0 <= int(q) < n_q:
            raise InvalidArgumentError(f"policy has automaton state {q!r}, not in [0, {n_q})")
        actions = np.asarray(row)
        if actions.shape != (n_cells,) or (actions.size and actions.dtype.kind not in "iu"):
            raise InvalidArgumentError(
                f"policy[{int(q)}] has shape {actions.shape} and dtype {actions.dtype}, "
                f"expected {n_cells} integer action ids (one per cell)"
            )
        # Checked before the cast to int64: an unsigned 2**64 - 1 would wrap to -1.
        bad = np.flatnonzero((actions < -1) | (actions >= _N_ACTIONS))
        if bad.size:
            c = int(bad[0])
            raise InvalidArgumentError(
                f"policy[{int(q)}][{c}] is {int(actions[c])}, expected an action id in "
                f"[0, {_N_ACTIONS}) or -1"
            )
        table[int(q)] = actions
    return table


def _select_rows(
    row_ptr: NDArray[np.int64],
    col: NDArray[np.int64],
    prob: NDArray[np.float64],
    rows: NDArray[np.int64],
    loop_to: NDArray[np.int64],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """CSR rows ``rows`` of ``(row_ptr, col, prob)``, in order; -1: a self-loop row.

    Output row ``i`` is source row ``rows[i]``'s entries, or, where ``rows[i]`` is -1, one
    entry to ``loop_to[i]`` with probability 1. Returns ``(row_ptr, col, prob)``.
    """
    moving = rows >= 0
    r = np.where(moving, rows, 0)
    lo = row_ptr[r]
    length = np.where(moving, row_ptr[r + 1] - lo, 1)
    ptr = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum(length, out=ptr[1:])
    owner = np.repeat(np.arange(len(rows), dtype=np.int64), length)
    offset = np.arange(int(ptr[-1]), dtype=np.int64) - ptr[owner]
    mv = moving[owner]
    src = np.where(mv, lo[owner] + offset, 0)
    return ptr, np.where(mv, col[src], loop_to[owner]), np.where(mv, prob[src], 1.0)


def _used_world(mdp: MDP, table: NDArray[np.int64]) -> tuple[MDP, NDArray[np.int64]]:
    """The world MDP cut down to the actions the policy uses, and each one's new index.

    Each cell keeps the rows of the actions some automaton state's policy takes there
    (in action order); a cell where none does keeps one self-loop (the policy fails
    there whatever the automaton state). The product over it holds every product state
    the policy's chain reaches, with far fewer rows than the world's six per cell.
    ``rank[c, a]`` is action ``a``'s row index among cell ``c``'s kept rows (where kept).
    """
    state_ptr, row_ptr, col, prob = mdp.to_csr()
    n_cells, n_actions = table.shape[1], int(state_ptr[1] - state_ptr[0])
    used = np.zeros((n_cells, n_actions), dtype=bool)
    qs, cs = np.nonzero(table >= 0)
    used[cs, table[qs, cs]] = True
    rank = np.cumsum(used, axis=1, dtype=np.int64) - 1
    none: NDArray[np.bool_] = ~np.any(used, axis=1)
    used[none, 0] = True
    cells, acts = np.nonzero(used)
    rows = np.where(none[cells], -1, state_ptr[cells] + acts)
    ptr, c, p = _select_rows(row_ptr, col, prob, rows, cells)
    world_ptr = np.zeros(n_cells + 1, dtype=np.int64)
    np.cumsum(used.sum(axis=1), out=world_ptr[1:])
    return MDP(world_ptr, ptr, c, p), rank


def policy_chain(
    world: World, task: Task, policy: Policy, start: int, *, slip: float
) -> PolicyChain:
    """The Markov chain of ``policy`` on the product of the slippery world and the task.

    Args:
        world: the world.
        task: the task built for ``world`` (its automaton and the letters of its cells).
        policy: ``{automaton state: [action id per cell]}``, -1 where there is none.
        start: the start cell's free-cell index.
        slip: the slip probability of the world's moves (0: deterministic).

    Returns:
        The chain over the product's reachable states, product state 0 the start.

    Raises:
        InvalidArgumentError: ``world`` is not a World, ``task`` not a Task or one built
            for a world with other letters, or the policy names an automaton state the
            task lacks, has a row of the wrong length, or an action id outside ``[-1, 6)``.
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
    n_q = int(task.delta.shape[0])
    table = _policy_table(policy, n_q, world.n_cells)
    used_world, rank = _used_world(mdp, table)
    product = task_product(used_world, task, start)
    state_ptr, row_ptr, col, prob = product.mdp.to_csr()
    n = product.n_states
    cell = np.asarray(product.state, dtype=np.int64)
    act = table[np.asarray(product.q, dtype=np.int64), cell]
    terminal = product.accepting | product.rejecting
    acts = ~terminal & (act >= 0)
    row = np.where(acts, state_ptr[:-1] + rank[cell, np.maximum(act, 0)], -1)
    chain_ptr, chain_col, chain_prob = _select_rows(row_ptr, col, prob, row, np.arange(n))
    chain = MDP(np.arange(n + 1, dtype=np.int64), chain_ptr, chain_col, chain_prob)
    failed = product.rejecting | (~terminal & ~acts)
    return PolicyChain(chain, product, np.asarray(product.accepting), failed)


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
            the policy has no action.
        start_cell: the start cell ``(x, y, z)``; the product starts there in the state
            the task's automaton reaches after reading its letter from ``task.q0``.
        slip: the slip probability (0: deterministic moves).

    Returns:
        The :class:`PolicyValue`.

    Raises:
        CellError: ``start_cell`` is not a free cell.
        InvalidArgumentError: a malformed policy (see :func:`policy_chain`) or a slip
            outside ``[0, 1]``.
    """
    cell = world._check_cell(start_cell, "start_cell")
    return evaluate_from_index(world, task, policy, world.index_of(cell), slip)


def evaluate_from_index(
    world: World, task: Task, policy: Policy, start: int, slip: float
) -> PolicyValue:
    """:func:`evaluate_policy` from the start cell's free-cell index ``start``."""
    pc = policy_chain(world, task, policy, start, slip=slip)
    if not pc.accepting.any():  # the product never completes the task: nothing to solve
        reached = pc.chain.forward_reachable(0, pc.accepting | pc.failed)
        return PolicyValue(0.0, None, int(reached.sum()))
    steps = solve(pc.chain, objective="steps", target=pc.accepting, avoid=pc.failed, start=0)
    considered = int(steps.n_considered)
    expected = float(steps.values[0])
    if math.isfinite(expected):
        return PolicyValue(1.0, expected, considered)
    reach = solve(pc.chain, objective="reach", target=pc.accepting, avoid=pc.failed, start=0)
    # Not every execution completes the task (the graph analysis says so): never 1.0.
    p = min(float(np.nextafter(1.0, 0.0)), max(0.0, float(reach.values[0])))
    return PolicyValue(p, None, considered)


def format_probability(p: float) -> str:
    """``p`` in at most 6 significant digits, never rounded up to ``1`` when below 1.

    A probability that 6 digits would show as 1 is shown in full (its shortest exact
    decimal form, ``repr``).
    """
    text = f"{p:.6g}"
    return repr(float(p)) if p < 1.0 and float(text) >= 1.0 else text
