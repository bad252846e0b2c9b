"""Level 0 over the whole world: reach goal cells through stay cells, one solve each.

Two solvers answer a level-0 :class:`~apmdp.plan.subproblem.SubProblem` on the world's
own MDP, with the same memo, counts and start-copy rule:

- :class:`CellSolver`: the deterministic world (the world's successor table);
- :class:`SlipperySolver`: a slippery world's MDP (every AP-MDP sub-problem of a slippery
  world is solved here, at level 0: the abstract levels assume deterministic abstract
  actions); it also keeps each sub-problem's policy, from which the plan's policy is read.

The start of a sub-problem has already been read by the automaton, so it must not count
as a goal or a failure itself: when it is one, the solve starts from a copy of it (state
``n_cells``) that only leads on. This is the one place a planning call builds a
world-sized array per sub-problem (the masks, and the MDP with the start copy), unless
the sub-problem is given a local model of some blocks that holds every state it reaches
(:class:`~apmdp.plan.context.LocalRegion`): the same solve on fewer states.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from apmdp.mdp import MDP
from apmdp.plan.context import LocalRegion
from apmdp.plan.guards import Guard
from apmdp.plan.result import PlanStats
from apmdp.plan.solver import Solver
from apmdp.plan.subproblem import Memo, Segment, SubProblem

__all__ = ["CellSolver", "SlipperySolver"]


class CellSolver:
    """Level-0 sub-problems on the deterministic world MDP.

    Args:
        cell_mdp: returns the world's level-0 MDP (called only by a level-0 solve).
        n_cells: the number of free cells.
        table: returns the world's successor table (for the start copies).
        solver: the planning call's solver.
        stats: the planning call's stats.
        memo: the planning call's memo.
    """

    #: Whether the solves keep their policies.
    keeps_policy = False

    def __init__(
        self,
        cell_mdp: Callable[[], MDP],
        n_cells: int,
        table: Callable[[], np.ndarray] | None,
        solver: Solver,
        stats: PlanStats,
        memo: Memo,
    ) -> None:
        self._cell_mdp = cell_mdp
        self.n_cells = n_cells
        self._table = table
        self.solver = solver
        self.stats = stats
        self.memo = memo
        #: The latest start copy, ``(start, mdp)``: a whole-world MDP, so one at most.
        self._copy_of: tuple[int, MDP] | None = None

    @property
    def cell_mdp(self) -> MDP:
        """The world's level-0 MDP (fetched when a level-0 solve first needs it)."""
        return self._cell_mdp()

    def with_start_copy(self, start: int) -> MDP:
        """The MDP with one extra state (``n_cells``) moving like ``start``.

        Kept for the next sub-problem from the same start; only the latest is kept (each
        is as large as the world's MDP).
        """
        got = self._copy_of
        if got is not None and got[0] == start:
            return got[1]
        self._copy_of = None  # the previous copy is freed before the next is built
        t0 = time.perf_counter()
        mdp = self._copy(start)
        self._copy_of = (start, mdp)
        self.stats.add_time("build", time.perf_counter() - t0)
        return mdp

    def _copy(self, start: int) -> MDP:
        assert self._table is not None
        succ = self._table()
        table = np.vstack([succ, succ[start][None, :]])
        return MDP.from_successors(np.ascontiguousarray(table, dtype=np.int32))

    def solve(
        self,
        start: int,
        goal: Guard,
        stay: Guard,
        sub: SubProblem | None = None,
        *,
        region: LocalRegion | None = None,
    ) -> Segment | None:
        """Reach a ``goal`` cell from ``start``, every cell before it in ``stay``.

        Args:
            start: the start cell.
            goal: the goal cells.
            stay: the stay cells.
            sub: the memo key (default: the level-0 sub-problem of the two guards).
            region: a local model holding ``start`` and every stay cell (deterministic
                worlds only): solved on it, with the same plan and counts.
        """
        if sub is None:
            sub = SubProblem(0, start, goal.key, stay.key)
        memo = self.memo
        if sub in memo:
            self.stats.memo_hits += 1
            return memo[sub]
        self.stats.add_level(0)
        if region is not None:
            seg = memo[sub] = self._in_region(start, goal, stay, region)
            return seg
        goal_m = goal.mask
        avoid = ~(goal_m | stay.mask)
        copy = bool(goal_m[start] or avoid[start])
        n = self.n_cells
        keep = self.keeps_policy
        if copy:
            reach = self.solver.reach(
                self.with_start_copy(start),
                np.append(goal_m, False),
                np.append(avoid, False),
                n,
                policy=keep,
            )
        else:
            reach = self.solver.reach(self.cell_mdp, goal_m, avoid, start, policy=keep)
        seg = None
        if reach is not None:
            cells = [start if c == n else c for c in reach.states]
            seg = Segment(tuple(cells), tuple(reach.actions))
            self._solved(sub, copy)
        memo[sub] = seg
        return seg

    def _in_region(
        self, start: int, goal: Guard, stay: Guard, region: LocalRegion
    ) -> Segment | None:
        """The solve on a local model holding every state it reaches (see :meth:`solve`).

        Its states are in world order, the start copy is the last, and a goal whose cells
        all lie outside the model gets an unreachable goal state (the whole world's solve
        runs, and counts, though it cannot reach them): the same solve, state for state.
        """
        cells = region.cells
        i = int(np.searchsorted(cells, start))
        goal_l = goal.at(cells)
        avoid_l = ~(goal_l | stay.at(cells))
        k = cells.shape[0]
        s0 = i
        extra: list[np.ndarray] = []
        if goal_l[i] or avoid_l[i]:
            extra.append(region.table[i])
            goal_l, avoid_l, s0 = np.append(goal_l, False), np.append(avoid_l, False), k
        if not goal_l.any() and goal.nonempty():
            extra.append(np.full(region.table.shape[1], k + len(extra), dtype=np.int32))
            goal_l, avoid_l = np.append(goal_l, True), np.append(avoid_l, False)
        mdp = region.mdp
        if extra:
            table = np.vstack([region.table, *[row[None, :] for row in extra]])
            mdp = MDP.from_successors(np.ascontiguousarray(table, dtype=np.int32))
        reach = self.solver.reach(mdp, goal_l, avoid_l, s0)
        if reach is None:
            return None
        states = np.asarray(reach.states, dtype=np.int64)
        cells_of = np.where(states == k, start, cells[np.minimum(states, k - 1)])
        return Segment(tuple(cells_of.tolist()), tuple(reach.actions))

    def _solved(self, sub: SubProblem, copy: bool) -> None:
        """Called after each successful solve (the slippery solver keeps its policy)."""


class SlipperySolver(CellSolver):
    """Level-0 sub-problems on a slippery world's MDP, keeping every policy.

    Args:
        world_mdp: the slippery level-0 MDP.
        solver: the planning call's solver.
        stats: the planning call's stats.
        memo: the planning call's memo.
    """

    keeps_policy = True

    def __init__(self, world_mdp: MDP, solver: Solver, stats: PlanStats, memo: Memo) -> None:
        super().__init__(lambda: world_mdp, int(world_mdp.n_states), None, solver, stats, memo)
        #: Level-0 policies by sub-problem.
        self.policies: dict[SubProblem, np.ndarray] = {}

    def _copy(self, start: int) -> MDP:
        sp, rp, col, prob = (np.asarray(a) for a in self.cell_mdp.to_csr())
        r0, r1 = int(sp[start]), int(sp[start + 1])
        e0, e1 = int(rp[r0]), int(rp[r1])
        new_rp = rp[r0 + 1 : r1 + 1] - e0 + rp[-1]
        return MDP(
            np.append(sp, sp[-1] + (r1 - r0)),
            np.concatenate([rp, new_rp]),
            np.concatenate([col, col[e0:e1]]),
            np.concatenate([prob, prob[e0:e1]]),
        )

    def _solved(self, sub: SubProblem, copy: bool) -> None:
        last = self.solver.last_policy
        policy = np.array(last[: self.n_cells], dtype=np.int64)
        if copy:
            policy[sub.start] = int(last[self.n_cells])
        self.policies[sub] = policy

    def reach(self, level: int, start: int, goal: Guard, stay: Guard) -> Segment | None:
        """A sub-problem of a slippery world: always level 0 (``level`` must be 0)."""
        if level != 0:
            raise ValueError(f"a slippery world's sub-problems are solved at level 0, not {level}")
        return self.solve(start, goal, stay)

    def policy_of(self, start: int, goal: Guard, stay: Guard) -> np.ndarray | None:
        """The level-0 policy solved for this sub-problem, if any."""
        return self.policies.get(SubProblem(0, start, goal.key, stay.key))
