"""P-MDP: the product of the level-0 world MDP with the planning automaton, solved flat.

The product is built in Rust over the reachable part only, from ``(s0, delta(q0, L(s0)))``
with ``q' = delta(q, L(s'))``; accepting and rejecting product states are terminal. It is
solved with the shared :class:`~apmdp.plan.solver.Solver` and the plan extracted from the
start. The same routine is AP-MDP's completeness fallback.

With ``steps`` the solve is lexicographic: in a slippery world where no policy completes the
task with probability 1 from the start, but some completes it with positive probability,
the plan and policy are those maximising that probability, then minimising the expected
steps (``ProductPlan.probability`` says how likely; ``expected`` is ``inf`` then).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from apmdp.mdp import MDP
from apmdp.plan.result import PlanStats
from apmdp.plan.solver import Solver
from apmdp.plan.task import Task

if TYPE_CHECKING:
    from apmdp.product import Product

__all__ = ["ProductPlan", "plan_pmdp", "task_product"]


@dataclass(frozen=True)
class ProductPlan:
    """P-MDP's plan: cell indices, action ids and automaton states (one per cell).

    Attributes:
        cells: the visited cell indices, the start first.
        actions: the action id of every move.
        states: the automaton state after each cell.
        expected: the expected number of actions from the start (``steps``; ``inf`` when
            the task is completed with probability below 1), or the start's discounted
            value (``paper``).
        policy: the product policy, one action id per product state (-1 at terminals and
            where the task can no longer be completed).
        product_cell: the cell of every product state.
        product_q: the automaton state of every product state.
        probability: the start's maximal probability of completing the task (``steps``;
            1.0 with ``paper``, which does not compute it).
    """

    cells: tuple[int, ...]
    actions: tuple[int, ...]
    states: tuple[int, ...]
    expected: float
    policy: np.ndarray
    product_cell: np.ndarray
    product_q: np.ndarray
    probability: float = 1.0


def task_product(world_mdp: MDP, task: Task, start: int) -> Product:
    """The reachable product of ``world_mdp`` with the task's automaton, from ``start``.

    Args:
        world_mdp: the level-0 world MDP (:class:`apmdp.MDP`, deterministic or not).
        task: the task over the world's letters.
        start: the start cell index.

    Returns:
        The :class:`~apmdp.product.Product` (its accepting and rejecting product states
        the automaton's).
    """
    from apmdp.product import build_product

    n_q = task.delta.shape[0]
    accepting = np.zeros(n_q, dtype=bool)
    accepting[task.accepting] = True
    rejecting = np.zeros(n_q, dtype=bool)
    if task.rejecting is not None:
        rejecting[task.rejecting] = True
    return build_product(
        world_mdp,
        task.letter_of_cell.astype(np.int64),
        task.delta.astype(np.int64),
        q0=task.q0,
        accepting=accepting,
        rejecting=rejecting,
        start=start,
    )


def plan_pmdp(
    world_mdp: MDP, task: Task, start: int, solver: Solver, stats: PlanStats
) -> ProductPlan | None:
    """Plan on the product of ``world_mdp`` and the task's automaton.

    Args:
        world_mdp: the level-0 world MDP (:class:`apmdp.MDP`, deterministic or not).
        task: the task over the world's letters.
        start: the start cell index.
        solver: the shared solver.
        stats: where the product's size and the counts are recorded.

    Returns:
        The plan, or ``None`` if the product has none from the start (with ``steps``: the
        task cannot be completed from it, or the solver's budget stopped first).
    """
    t0 = time.perf_counter()
    product = task_product(world_mdp, task, start)
    stats.add_time("build", time.perf_counter() - t0)
    stats.sizes["product_states"] = stats.sizes.get("product_states", 0) + int(product.mdp.n_states)
    reach = solver.reach(
        product.mdp, product.accepting, product.rejecting, product.start, policy=True
    )
    if reach is None:
        return None
    t1 = time.perf_counter()
    cell_of = np.asarray(product.state)
    q_of = np.asarray(product.q)
    cells = tuple(int(cell_of[p]) for p in reach.states)
    states = tuple(int(q_of[p]) for p in reach.states)
    actions = tuple(int(a) for a in reach.actions)
    stats.add_time("extract", time.perf_counter() - t1)
    return ProductPlan(
        cells,
        actions,
        states,
        reach.expected,
        np.asarray(solver.last_policy),
        cell_of,
        q_of,
        reach.probability,
    )
