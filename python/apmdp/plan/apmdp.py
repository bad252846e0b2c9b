"""AP-MDP: the paper's Algorithm 1 over the planning automaton, with a complete fallback.

For every simple path of the automaton from the initial state to the accepting state, the
edges' sub-problems are solved one after the other from the cell where the previous one
ended (greedy concatenation, as the paper), each at its level: the highest level whose
blocks determine both guards over the world's letters (``level_rule="semantic"``), or the
lowest level of the propositions the guards' formulas mention (``"syntactic"``, the
paper's rule), or always 0 (the paper's ``apmdp-level0`` ablation). Sub-problems are
memoised by (q, q', start cell). The successful path with the fewest actions wins.

The greedy concatenation can miss a plan that exists (a sub-goal reached where the next
one is unreachable). When no path succeeds, AP-MDP falls back to the product of the world
and the automaton (P-MDP), which is complete; the fallback is recorded in the stats.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

from apmdp.env.world import World
from apmdp.errors import PlanCheckError
from apmdp.mdp import MDP
from apmdp.plan.context import EdgeCache, PlanningContext, context_of
from apmdp.plan.decompose import simple_paths
from apmdp.plan.guards import Guard, MaskGuard
from apmdp.plan.letters import CellLetters
from apmdp.plan.level0 import SlipperySolver
from apmdp.plan.levels import LevelSolver
from apmdp.plan.options import LevelRule, Refine
from apmdp.plan.refine import refinement
from apmdp.plan.result import PathOutcome, PathStatus, PlanStats
from apmdp.plan.solver import Solver
from apmdp.plan.subproblem import Segment
from apmdp.plan.task import Task

__all__ = ["ApmdpPlan", "plan_apmdp"]


@dataclass(frozen=True)
class ApmdpPlan:
    """AP-MDP's plan: cell indices, action ids and automaton states (one per cell)."""

    cells: tuple[int, ...]
    actions: tuple[int, ...]
    states: tuple[int, ...]
    policy: dict[int, NDArray[np.int8]] | None = None


def edge_guards_of(
    ctx: PlanningContext, edges: EdgeCache, task: Task, letter: CellLetters
) -> Callable[[int, int], tuple[Guard, Guard]]:
    """``(q, q2) -> (goal, stay)``: an edge's guards, kept in the labelling's edge cache."""
    edge_sets = edges.sets

    def masks(q: int, q2: int) -> tuple[Guard, Guard]:
        got = edge_sets.get((q, q2))
        if got is None:
            row = task.delta[q]  # the letters of edge_guards(task.delta, q, q2)
            got = edge_sets[(q, q2)] = (ctx.guard(row == q2, letter), ctx.guard(row == q, letter))
        return got

    return masks


def _syntactic_level(world: World, top: int, task: Task, src: int, dst: int) -> int:
    """The paper's rule: lowest level among the propositions the two guards mention."""
    automaton = task.automaton
    props: set[str] = set(automaton.guard(src, dst).formula.propositions)
    loop = automaton.self_loop(src)
    if loop is not None:
        props |= set(loop.formula.propositions)
    return min((world.level(name) for name in props), default=top)


def _policy(
    levels: SlipperySolver,
    path: tuple[int, ...],
    seg: Segment,
    solved: list[tuple[Guard, Guard]],
) -> dict[int, NDArray[np.int8]]:
    """Per automaton state of the path, the level-0 sub-policy it follows (slip > 0).

    ``solved[i]`` are the guards edge i was solved with (after a hand-off repair, its goal
    restricted to the cells from which the rest of the path can be completed), so each
    lookup finds the very solve whose plan the segment holds.

    Raises:
        PlanCheckError: a solved edge has no policy (a bug in apmdp: a solved plan is
            never returned without the policy it was extracted from).
    """
    out: dict[int, NDArray[np.int8]] = {}
    at = 0
    for (q, q2), (goal, stay) in zip(pairwise(path), solved, strict=True):
        pol = levels.policy_of(seg.cells[at], goal, stay)
        if pol is None:
            raise PlanCheckError(
                f"AP-MDP's plan on path {list(path)} has no policy for edge {q} -> {q2} "
                f"from cell index {seg.cells[at]}"
            )
        out[q] = pol.astype(np.int8)
        at += 1
        while not goal.has(seg.cells[at]):
            at += 1
    return out


def _rooms_may_complete(ctx: PlanningContext, sets: list[tuple[Guard, Guard]], start: int) -> bool:
    """Whether the rooms allow the path's edges to be taken in turn from ``start``.

    :func:`_completable` on the room graph, every room that holds a goal (stay) cell
    taken as a goal (stay) room: a superset of the cells' answer (a cell from which the
    rest can be completed lies in a room this finds), from the guards' blocks and the
    room adjacency only. ``False`` means ``_completable(...)[0][start]`` is ``False``:
    the world-sized repair can be skipped with the same outcome.
    """
    g = ctx.hierarchy.graph(1)
    a, b = g.edges[:, 0], g.edges[:, 1]  # both ways
    onward = np.ones(g.n_blocks, dtype=bool)
    for goal, stay in reversed(sets):
        reach = ctx.closure(1, goal.any_blocks(1) & onward, stay.any_blocks(1))
        onward = reach.copy()
        onward[a[reach[b]]] = True  # and the rooms next to them
    return bool(onward[int(g.block_of_cell[start])])


def _completable(
    ctx: PlanningContext, edges: list[tuple[np.ndarray, np.ndarray]]
) -> list[np.ndarray]:
    """Backward along a path: the cells from which the rest of the path can be completed.

    ``out[i]`` holds the cells from which edges ``i, i + 1, ...`` can all be taken in turn
    (graph reachability, no value iteration); ``out[len(edges)]`` is every cell. Edge i's
    goal restricted to ``out[i + 1]`` makes the greedy concatenation complete for the path.
    One call into the core (:meth:`apmdp.MDP.completable`) on the level-0 MDP.
    """
    return ctx.cell_mdp().completable(edges)


def plan_apmdp(
    world: World,
    task: Task,
    start: int,
    solver: Solver,
    stats: PlanStats,
    *,
    level_rule: LevelRule | str = LevelRule.SEMANTIC,
    landmarks: bool = True,
    max_paths: int | None = 1000,
    world_mdp: MDP | None = None,
    refine: Refine | str = Refine.HOP,
) -> ApmdpPlan | None:
    """Plan with AP-MDP (no fallback: ``None`` when no automaton path succeeds).

    Args:
        world: the world.
        task: the task over the world's letters.
        start: the start cell index.
        solver: the shared solver.
        stats: where sizes, paths and counts are recorded.
        level_rule: ``"semantic"``, ``"syntactic"`` or ``"level0"``.
        landmarks: use the landmark abstraction (never with ``"level0"``).
        max_paths: the path bound (``None``: all paths).
        world_mdp: a slippery level-0 MDP (only with ``level_rule="level0"``), or ``None``.
        refine: ``"hop"`` or ``"corridor"`` (see :mod:`apmdp.plan.refine`).

    Returns:
        The best plan found, or ``None``.

    Raises:
        ValueError: a slippery MDP with a level rule other than ``"level0"``.
    """
    rule = level_rule if isinstance(level_rule, LevelRule) else LevelRule(level_rule)
    ctx = context_of(world)
    top = ctx.hierarchy.top
    q_init = task.q_after(start)
    found = simple_paths(task.delta, q_init, task.accepting, task.rejecting, max_paths=max_paths)
    stats.paths_total = found.total
    stats.paths_truncated = found.truncated
    slippery: SlipperySolver | None = None
    levels: LevelSolver | SlipperySolver
    if world_mdp is not None:
        if rule is not LevelRule.LEVEL0:
            raise ValueError(f"a slippery world is planned at level 0, not with rule {rule}")
        levels = slippery = SlipperySolver(world_mdp, solver, stats, {})
    else:
        levels = LevelSolver(
            ctx,
            solver,
            stats,
            landmarks=landmarks and rule is not LevelRule.LEVEL0,
            refinement=refinement(refine),
        )
    built_before = ctx.build_seconds
    # The task's labelling as the world's over its propositions: the blocks' letters come
    # from the world's letter layout, and no world-sized array is read or kept unless a
    # level-0 solve over the whole world asks for a mask.
    letter = ctx.cell_letters(task.propositions)
    memo: dict[tuple[int, int, int], Segment | None] = {}
    highest = ctx.hierarchy.highest

    # The edges' guards and levels are functions of the table and the labelling: shared
    # by every call on them (the syntactic rule reads the guards' formulas: per call).
    edges = ctx.edges(letter, task.delta)
    edge_level: dict[tuple[int, int], int] = (
        {} if rule is LevelRule.SYNTACTIC else edges.levels.setdefault((rule, landmarks), {})
    )
    masks = edge_guards_of(ctx, edges, task, letter)

    def level_of(q: int, q2: int, goal: Guard, stay: Guard) -> int:
        if rule is LevelRule.LEVEL0:
            return 0
        if rule is LevelRule.SYNTACTIC:
            return _syntactic_level(world, top, task, q, q2)
        if landmarks:
            # Holes in the stay guard are refined around (LevelSolver.reach), so only the
            # goal has to be determined by the level's blocks.
            return highest(goal.determines)
        return highest(lambda level: goal.determines(level) and stay.determines(level))

    def follow(
        path: tuple[int, ...], allowed: list[np.ndarray] | None
    ) -> tuple[Segment, list[int], list[int], int | None, list[tuple[Guard, Guard]]]:
        """Greedy concatenation along ``path``; ``allowed[i]`` restricts edge i's goal.

        Returns the plan so far, its automaton states, the levels used, the index of
        the edge that failed (``None``: the path was followed to its end) and the guards
        each edge was solved with.
        """
        seg = Segment((start,), ())
        states = [q_init]
        used: list[int] = []
        solved: list[tuple[Guard, Guard]] = []
        for i, (q, q2) in enumerate(pairwise(path)):
            goal, stay = masks(q, q2)
            if allowed is None:
                if (q, q2) not in edge_level:
                    edge_level[(q, q2)] = level_of(q, q2, goal, stay)
                lvl = edge_level[(q, q2)]
                key = (q, q2, seg.end)
                if key in memo:
                    stats.memo_hits += 1
                    part = memo[key]
                else:
                    part = levels.reach(lvl, seg.end, goal, stay)
                    memo[key] = part
            else:
                goal = MaskGuard(ctx.hierarchy, goal.mask & allowed[i])
                lvl = level_of(q, q2, goal, stay) if rule is not LevelRule.SYNTACTIC else 0
                part = levels.reach(lvl, seg.end, goal, stay)
            used.append(lvl)
            if part is None:
                return seg, states, used, i, solved
            solved.append((goal, stay))
            seg = seg + part
            states.extend([q] * (len(part.cells) - 2) + [q2])
        return seg, states, used, None, solved

    best: ApmdpPlan | None = None
    for path in found.paths:
        seg, states, used, failed, solved = follow(path, None)
        status = PathStatus.SOLVED if failed is None else PathStatus.FAILED
        if failed is not None and failed > 0:
            # A sub-goal was reached where the next one is unreachable: repair the
            # hand-offs with the cells from which the rest of the path can be completed.
            # The rooms rule most futile repairs out first, without a world-sized array.
            sets = [masks(q, q2) for q, q2 in pairwise(path)]
            may = _rooms_may_complete(ctx, sets, start)
            allowed = _completable(ctx, [(g.mask, s.mask) for g, s in sets]) if may else None
            if allowed is not None and allowed[0][start]:
                stats.fallbacks.append(
                    f"hand-off repair on path {list(path)} (failed at edge {failed})"
                )
                seg, states, used, failed, solved = follow(path, allowed[1:])
                if failed is None:
                    status = PathStatus.REPAIRED
        length = None if failed is not None else len(seg.actions)
        stats.paths.append(PathOutcome(list(path), used, status, length, failed))
        if length is not None and (best is None or length < len(best.actions)):
            policy = None if slippery is None else _policy(slippery, path, seg, solved)
            best = ApmdpPlan(seg.cells, seg.actions, tuple(states), policy)
    stats.sizes["subproblems"] = len(memo)
    built = ctx.build_seconds - built_before
    if built > 0:
        stats.add_time("build", built)
    return best
