"""Reaching a set of cells while staying in another, solved at a level of the hierarchy.

This is AP-MDP's workhorse (the paper's Algorithm 1 below the automaton): a sub-problem
"reach a goal cell, every cell on the way a stay cell" whose goal is determined by the
blocks of level ``L`` is solved on the level-``L`` block graph, with one abstract action
"to block b" per adjacent block; the abstract plan is then refined one level down by the
call's :class:`~apmdp.plan.refine.Refinement`, down to primitive moves on the cells
(level 0), as the reference does. Every sub-problem is a
:class:`~apmdp.plan.subproblem.SubProblem`, memoised once per planning call.

Beyond the paper, a level-0 sub-problem whose goal cells (landmarks) lie in rooms that are
otherwise stay cells can first reach those rooms on the room graph and then plan inside
the room (``landmarks=True``); it falls back to the plain level-0 solve when that fails.

Cost: what depends only on the world (block MDPs, rooms as local models) comes from the
world's :class:`~apmdp.plan.context.PlanningContext`; what depends on a guard (whether a
level determines it, its blocks) is answered by the :class:`~apmdp.plan.guards.Guard`
itself, from the blocks' letters. A refinement through rooms and floors touches only
block-level arrays and the room's own cells, never a mask over the whole world; only
level-0 solves on the whole world (:mod:`apmdp.plan.level0`) and guards that are explicit
masks build one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import numpy as np

from apmdp.plan.context import LocalRegion, LocalRoom, PlanningContext
from apmdp.plan.guards import Guard, LetterGuard, MaskGuard
from apmdp.plan.level0 import CellSolver
from apmdp.plan.refine import AbstractPlan, Holes, HopRefinement, Refinement
from apmdp.plan.result import PlanStats
from apmdp.plan.solver import Solver
from apmdp.plan.subproblem import Memo, Segment, SubProblem, block_key, blocks_key

__all__ = ["LevelSolver"]

#: A memo miss (``None`` is a memoised "no plan").
_MISSING = object()
#: A level-0 sub-problem is solved on its stay blocks' local model when they hold at most
#: this fraction (1 / REGION_SHARE) of the world's cells.
REGION_SHARE = 4
#: Worlds of more cells solve a level-0 sub-problem on the rooms it can move in (found on
#: the room graph) rather than on the whole world, when they are few enough.
REACHED_REGION_CELLS = 1 << 20


@dataclass(frozen=True)
class _Landmark:
    """A landmark sub-problem's room-level view (see :meth:`LevelSolver._landmark`)."""

    goal_rooms: np.ndarray
    in_goal_room: Guard
    outside_stay: Guard
    level: int


class LevelSolver:
    """Solves reach-while-staying sub-problems at any level, counting into ``stats``.

    Args:
        ctx: the world's planning context (hierarchy, block and room models).
        solver: the shared :class:`Solver` (same settings for every solve).
        stats: the planning call's stats (levels used, fallbacks, sizes).
        landmarks: use the landmark abstraction for level-0 sub-problems.
        refinement: how an abstract plan is refined one level down (default: hops).
    """

    def __init__(
        self,
        ctx: PlanningContext,
        solver: Solver,
        stats: PlanStats,
        *,
        landmarks: bool = True,
        refinement: Refinement | None = None,
    ) -> None:
        self.ctx = ctx
        self.h = ctx.hierarchy
        self.solver = solver
        self.stats = stats
        self.landmarks = landmarks
        self.refinement: Refinement = refinement or HopRefinement()
        #: Every sub-problem answered in this planning call.
        self.memo: Memo = {}
        self.cells = CellSolver(
            ctx.cell_mdp, ctx.n_cells, lambda: ctx.succ, solver, stats, self.memo
        )
        self._landmarks: dict[tuple[int, int], tuple[Guard, Guard, _Landmark | None]] = {}
        #: Per (room, room2), the starts of the memoised hops between them.
        self._room_starts: dict[tuple[int, int], list[int]] = {}
        #: The latest block set's local model asked for (the context keeps none above
        #: :data:`~apmdp.plan.context.REGION_STATES` states; this call keeps the latest).
        self._region: tuple[int, bytes, LocalRegion] | None = None

    # ------------------------------------------------------------------ levels >= 1

    def solve_blocks(
        self,
        level: int,
        start_block: int,
        goal: np.ndarray,
        stay: np.ndarray,
        avoid: np.ndarray | None = None,
    ) -> list[int] | None:
        """Level >= 1: the block sequence from ``start_block`` to a goal block.

        ``avoid`` (the blocks neither goal nor stay) is computed when not given.
        """
        if avoid is None:
            avoid = ~(goal | stay)
        reach = self.solver.reach(self.ctx.block_mdp(level), goal, avoid, start_block)
        return None if reach is None else reach.states

    def reach(self, level: int, start: int, goal: Guard, stay: Guard) -> Segment | None:
        """Plan from cell ``start`` to a ``goal`` cell through ``stay`` cells at ``level``.

        The level's blocks must determine ``goal``; ``stay`` may have holes (a block with
        some stay cells counts as a stay block, and its refinements keep to its stay
        cells). If a refinement fails, the sub-problem is solved one level down, so the
        answer is ``None`` only when no plan exists (or the solver's budget ran out).

        Args:
            level: a level whose blocks determine ``goal``.
            start: the start cell index (already read by the automaton).
            goal: the goal cells.
            stay: the cells allowed before the goal.

        Returns:
            The refined plan segment, or ``None`` if this decomposition finds none.
        """
        if level == 0:
            if self.landmarks:
                found = self._landmark(start, goal, stay)
                if found is not None:
                    return found
            return self.level0(start, goal, stay)
        if not goal.determines(level):
            return self.reach(level - 1, start, goal, stay)
        b0 = int(self.h.block_of_cell(level)[start])
        gb = goal.blocks(level)
        exact = stay.determines(level)
        sb = stay.blocks(level) if exact else stay.any_blocks(level)
        if not stay.has(start) or gb[b0]:
            # The start is not a stay cell: the very next cell decides, which the block
            # graph cannot express. Solve one level down.
            self._dropped()
            return self.reach(level - 1, start, goal, stay)
        holes = None if exact else (stay, goal)
        return self.abstract(level, start, b0, gb, sb, holes, lambda: (goal, stay))

    def below(self, level: int, start: int, goal: Guard, stay: Guard) -> Segment | None:
        """A refinement one level down (block-determined sets: no landmark search)."""
        if level == 0:
            return self.level0(start, goal, stay)
        return self.reach(level, start, goal, stay)

    def level0(self, start: int, goal: Guard, stay: Guard) -> Segment | None:
        """A level-0 sub-problem: on its stay blocks' local model when it has one.

        A stay guard restricted to some blocks (a floor hop's) keeps every state the
        solve reaches within those blocks and one move outside: the sub-problem is solved
        on their :class:`~apmdp.plan.context.LocalRegion` (states in world order: the
        same solve as on the whole world, without a world-sized MDP or mask) when they
        hold at most 1 / :data:`REGION_SHARE` of the world's cells. On worlds of more
        than :data:`REACHED_REGION_CELLS` cells, any other sub-problem is solved on the
        local model of the rooms it can move in
        (:meth:`~apmdp.plan.context.PlanningContext.reached_rooms`), when they are at
        most that share too. Otherwise on the whole world
        (:class:`~apmdp.plan.level0.CellSolver`).
        """
        within = stay.within if isinstance(stay, LetterGuard) else None
        if within is not None:
            wl, wm = within
            inside = bool(wm[self.h.block_of_cell(wl)[start]])
            size = int(self.h.graph(wl).sizes[wm].sum())
            if inside and size * REGION_SHARE <= self.ctx.n_cells:
                region = self._local_region(wl, wm)
                return self.cells.solve(start, goal, stay, region=region)
        n = self.ctx.n_cells
        if n > REACHED_REGION_CELLS and SubProblem(0, start, goal.key, stay.key) not in self.memo:
            # A large world: the rooms the solve can move in, when they are few enough.
            rooms = self.ctx.reached_rooms(start, stay)
            if int(self.h.graph(1).sizes[rooms].sum()) * REGION_SHARE <= n:
                region = self._local_region(1, rooms)
                return self.cells.solve(start, goal, stay, region=region)
        return self.cells.solve(start, goal, stay)

    def _local_region(self, level: int, blocks: np.ndarray) -> LocalRegion:
        """The context's local model of ``blocks`` (the latest one kept for this call)."""
        key = np.packbits(blocks).tobytes()
        got = self._region
        if got is not None and got[0] == level and got[1] == key:
            return got[2]
        region = self.ctx.local_region(level, blocks)
        self._region = (level, key, region)
        return region

    def _dropped(self) -> None:
        self.stats.levels_used["dropped"] = self.stats.levels_used.get("dropped", 0) + 1

    def abstract(
        self,
        level: int,
        start: int,
        b0: int,
        gb: np.ndarray,
        sb: np.ndarray,
        holes: Holes,
        cells: Callable[[], tuple[Guard, Guard]],
        avoid: np.ndarray | None = None,
    ) -> Segment | None:
        """Solve on the level's block graph and refine (see :meth:`reach`).

        Args:
            level: the level (>= 1).
            start: the start cell, in block ``b0``, a stay cell.
            b0: the start's block.
            gb: goal blocks (the level determines the goal).
            sb: stay blocks (blocks with at least one stay cell).
            holes: ``(stay, goal)`` when the level does not determine the stay guard, else
                ``None``.
            cells: returns ``(goal, stay)`` as guards (built only when a refinement needs
                them: the corridor, or the fallback one level down).
            avoid: the blocks neither goal nor stay, when known.
        """
        stay_key = None if holes is None else holes[0].key
        sub = SubProblem(level, start, blocks_key(gb), (blocks_key(sb), stay_key))
        memo = self.memo
        hit = memo.get(sub, _MISSING)
        if hit is not _MISSING:
            self.stats.memo_hits += 1
            return hit  # type: ignore[return-value]
        self.stats.add_level(level)
        blocks = self.solve_blocks(level, b0, gb, sb, avoid)
        seg: Segment | None = None
        if blocks is not None:
            self.stats.abstract_plans.append({"level": level, "blocks": list(blocks)})
            plan = AbstractPlan(level, start, blocks, holes, cells)
            seg = self.refinement.refine(self, plan)
            if seg is None:
                self.stats.fallbacks.append(
                    f"level {level} refinement failed from cell {start}: level {level - 1}"
                )
                goal, stay = cells()
                seg = self.reach(level - 1, start, goal, stay)
        memo[sub] = seg
        return seg

    def hop(
        self, level: int, start: int, block: int, block2: int, holes: Holes = None
    ) -> Segment | None:
        """Refine one abstract action: from ``start`` in ``block`` reach ``block2``.

        Solved at ``level - 1`` as "reach ``block2``, stay in ``block``" (both blocks of
        ``level``), memoised by start cell and the two blocks. With ``holes = (stay,
        goal)`` (a stay guard the blocks do not determine) only the stay cells of
        ``block`` may be crossed and only stay or goal cells of ``block2`` entered.
        """
        hs, hg = (None, None) if holes is None else holes
        sub = SubProblem(
            level - 1,
            start,
            block_key(level, block2),
            block_key(level, block, None if hs is None else hs.key),
        )
        memo = self.memo
        if sub in memo:
            self.stats.memo_hits += 1
            return memo[sub]
        seg: Segment | None
        if level == 1:
            # Only the room and its rim matter: masks over the local cells, O(room size).
            local = self.ctx.local_room(block)
            if hs is None or hg is None:
                goal_l, avoid_l = local.hop_masks(block2)
                seg = self.in_room(start, local, goal_l, avoid_l, nonempty=True)
                self._remember_hop(block, block2, start, seg)
                return seg
            else:
                goal_l, avoid_l = self._room_holes(local, block, block2, hs, hg)
                seg = self.in_room(start, local, goal_l, avoid_l)
        elif hs is None or hg is None:
            seg = self._hop_down(level, start, block, block2)
        elif (
            isinstance(hs, LetterGuard)
            and isinstance(hg, LetterGuard)
            and hs.unrestricted
            and hg.unrestricted
        ):
            # Restricted guards: the blocks' letters answer the level below, no cell mask.
            # Kept with the (shared) stay guard: functions of the guards and the blocks.
            key = ("hop", level, block, block2, hg.key)
            cached = hs.derived.get(key)
            if cached is None:
                n = self.h.n_blocks(level)
                only2, only = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
                only2[block2] = only[block] = True
                in2, in1, _ = self.ctx.children_masks(level, block2, block)
                goal_r = hs.restricted(level, only2, hs.letters | hg.letters, in2)
                stay_r = hs.restricted(level, only, hs.letters, in1)
                # Their block masks, and about as much again for their answers per level.
                size = 2 * (only2.nbytes + only.nbytes + in2.nbytes + in1.nbytes)
                hs.derived.put(key, (goal_r, stay_r), size)
            else:
                goal_r, stay_r = cast(tuple[LetterGuard, LetterGuard], cached)
            seg = self.reach(level - 1, start, goal_r, stay_r)
        else:
            boc = self.h.block_of_cell(level)
            goal = (boc == block2) & (hs.mask | hg.mask)
            stay = (boc == block) & hs.mask
            seg = self.reach(level - 1, start, MaskGuard(self.h, goal), MaskGuard(self.h, stay))
        memo[sub] = seg
        return seg

    def _room_holes(
        self, local: LocalRoom, block: int, block2: int, stay: Guard, goal: Guard
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(goal, avoid)`` over a room's local states for a hop with holes.

        Only ``stay`` cells of the room may be crossed and only ``stay`` or ``goal`` cells
        of ``block2`` entered; kept with a shared stay guard.
        """
        key = ("room", block, block2, goal.key)
        shared = isinstance(stay, LetterGuard)
        if shared:
            assert isinstance(stay, LetterGuard)
            cached = stay.derived.get(key)
            if cached is not None:
                return cast(tuple[np.ndarray, np.ndarray], cached)
        stay_here = stay.at(local.cells)
        goal_l = (local.rooms == block2) & (stay_here | goal.at(local.cells))
        avoid_l = ~(goal_l | ((local.rooms == block) & stay_here))
        if shared:
            assert isinstance(stay, LetterGuard)
            stay.derived.put(key, (goal_l, avoid_l), goal_l.nbytes + avoid_l.nbytes)
        return goal_l, avoid_l

    def room_hops(self, start: int, rooms: list[int]) -> Segment | None:
        """The hops of a room plan, each on its room's local model, in one core call.

        The same sub-problems, memo entries and counts as calling :meth:`hop` for each
        abstract action in turn: the hops not in the memo are solved as one chain
        (:meth:`~apmdp.plan.solver.Solver.reach_chain`), which stops before a hop whose
        start is memoised; that hop is taken from the memo and the chain goes on.
        """
        memo = self.memo
        stats = self.stats
        local_room = self.ctx.local_room
        n = len(rooms) - 1
        cells: list[int] = [start]
        actions: list[int] = []
        at = start
        i = 0
        while i < n:
            b, b2 = rooms[i], rooms[i + 1]
            part = memo.get(SubProblem(0, at, block_key(1, b2), block_key(1, b)), _MISSING)
            if part is not _MISSING:
                stats.memo_hits += 1
                if part is None:
                    return None
                assert isinstance(part, Segment)
                cells.extend(part.cells[1:])
                actions.extend(part.actions)
                at = part.cells[-1]
                i += 1
                continue
            rest = rooms[i:]
            chain = self.solver.reach_chain(
                [local_room(rest[j]).hop(rest[j + 1]) for j in range(len(rest) - 1)],
                at,
                stop_at=self._stops(rest),
            )
            ends = chain.ends
            used = stats.levels_used
            used["0"] = used.get("0", 0) + len(ends) + (chain.failed is not None)
            ccells, cactions = chain.cells, chain.actions
            a = 0
            for j, e in enumerate(ends):
                seg = Segment(tuple(ccells[a : e + 1]), tuple(cactions[a:e]))
                self._remember_hop(rest[j], rest[j + 1], ccells[a], seg)
                a = e
            if chain.failed is not None:
                j = chain.failed
                self._remember_hop(rest[j], rest[j + 1], ccells[a], None)
                return None
            cells.extend(ccells[1:])
            actions.extend(cactions)
            at = cells[-1]
            i += len(ends)
        return Segment(tuple(cells), tuple(actions))

    def _stops(self, rooms: list[int]) -> list[np.ndarray | None] | None:
        """Per hop of ``rooms`` after the first, its memoised starts (``None``: none)."""
        starts = self._room_starts
        if not starts:
            return None
        stops: list[np.ndarray | None] = [None]
        found = False
        for j in range(1, len(rooms) - 1):
            got = starts.get((rooms[j], rooms[j + 1]))
            if got:
                stops.append(np.array(got, dtype=np.int64))
                found = True
            else:
                stops.append(None)
        return stops if found else None

    def _remember_hop(self, room: int, room2: int, start: int, seg: Segment | None) -> None:
        """Memoise a room hop (no holes), and its start for the chains' stops."""
        self.memo[SubProblem(0, start, block_key(1, room2), block_key(1, room))] = seg
        self._room_starts.setdefault((room, room2), []).append(start)

    def _hop_down(self, level: int, start: int, block: int, block2: int) -> Segment | None:
        """Reach ``block2`` staying in ``block`` (level >= 2) on the blocks one level down.

        The same sub-problem as :meth:`reach` at ``level - 1`` with the two blocks' cell
        masks, but from block-level masks: both are unions of the lower level's blocks.
        """
        low = level - 1
        h = self.h
        gb, sb, avoid = self.ctx.children_masks(level, block2, block)
        b0 = int(h.block_of_cell(low)[start])

        def cells() -> tuple[Guard, Guard]:
            boc = h.block_of_cell(level)
            return MaskGuard(h, boc == block2), MaskGuard(h, boc == block)

        if not sb[b0] or gb[b0]:
            self._dropped()
            goal, stay = cells()
            return self.reach(low - 1, start, goal, stay)
        return self.abstract(low, start, b0, gb, sb, None, cells, avoid)

    def in_room(
        self,
        start: int,
        local: LocalRoom,
        goal: np.ndarray,
        avoid: np.ndarray,
        *,
        nonempty: bool = False,
    ) -> Segment | None:
        """Level 0 inside one room, on the room's local model (masks over its states).

        The start must be a stay cell (the local model has no start copy).
        """
        i = local.local_of(start)
        assert not avoid[i] and not goal[i]
        used = self.stats.levels_used
        used["0"] = used.get("0", 0) + 1
        reach = self.solver.reach(local.mdp, goal, avoid, i, nonempty=nonempty)
        if reach is None:
            return None
        cells = local.cell_list
        return Segment(tuple([cells[i] for i in reach.states]), tuple(reach.actions))

    # ------------------------------------------------------------------ landmarks

    def _landmark_view(self, goal: Guard, stay: Guard) -> _Landmark | None:
        """The room-level view of a landmark sub-problem, once per (goal, stay) pair.

        ``None`` when the abstraction does not apply: no goal cell, a room-determined
        goal, or a goal room with a cell that is neither goal nor stay.
        """
        shared = isinstance(goal, LetterGuard) and isinstance(stay, LetterGuard)
        if shared:
            # Kept with the (shared) guard: a function of the two guards only.
            assert isinstance(goal, LetterGuard) and isinstance(stay, LetterGuard)
            found = goal.derived.get(("landmark", stay.key))
            if found is not None:
                return cast(tuple[_Landmark | None], found)[0]
        else:
            pair = (id(goal), id(stay))
            hit = self._landmarks.get(pair)
            if hit is not None and hit[0] is goal and hit[1] is stay:
                return hit[2]
        h = self.h
        view = None
        if goal.nonempty() and not goal.determines(1):
            goal_rooms = goal.any_blocks(1)
            igr: Guard | None = None
            outside: Guard | None = None
            if (
                isinstance(goal, LetterGuard)
                and isinstance(stay, LetterGuard)
                and goal.unrestricted
                and stay.unrestricted
            ):
                # From the rooms' letters: every letter of a goal room is goal or stay.
                bits = goal.lb.bits[1]
                assert bits is not None
                if not (bits[goal_rooms] & ~(goal.bits | stay.bits)).any():
                    every = np.ones_like(goal.letters)
                    igr = goal.restricted(1, goal_rooms, every)
                    outside = stay.restricted(1, ~goal_rooms, stay.letters)
            else:
                goal_m, stay_m = goal.mask, stay.mask
                in_goal_room = goal_rooms[h.block_of_cell(1)]
                if np.all((goal_m | stay_m)[in_goal_room]):
                    igr = MaskGuard(h, in_goal_room)
                    outside = MaskGuard(h, stay_m & ~in_goal_room)
            if igr is not None and outside is not None:
                level = 1
                while level < h.top and igr.determines(level + 1):
                    level += 1
                view = _Landmark(goal_rooms, igr, outside, level)
        if isinstance(goal, LetterGuard) and isinstance(stay, LetterGuard):
            # (view,): a view of None is kept too. About four arrays over the rooms (the
            # goal rooms, the two restrictions' and their answers).
            size = 0 if view is None else 4 * view.goal_rooms.nbytes
            goal.derived.put(("landmark", stay.key), (view,), size)
        else:
            self._landmarks[(id(goal), id(stay))] = (goal, stay, view)
        return view

    def _landmark(self, start: int, goal: Guard, stay: Guard) -> Segment | None:
        """Reach the goal cells' rooms on the room graph, then plan inside the room."""
        view = self._landmark_view(goal, stay)
        if view is None:
            return None
        rooms = self.h.block_of_cell(1)
        if view.goal_rooms[rooms[start]]:
            if goal.has(start):
                return None  # the start cell's letter was already read: plain level 0
            seg: Segment | None = Segment((start,), ())
        else:
            if not stay.has(start):
                return None
            seg = self.reach(view.level, start, view.in_goal_room, view.outside_stay)
        if seg is None:
            return None
        self.stats.levels_used["landmark"] = self.stats.levels_used.get("landmark", 0) + 1
        if goal.has(seg.end):
            return seg
        room = int(rooms[seg.end])
        local = self.ctx.local_room(room)
        inside = local.rooms == room
        goal_l = goal.at(local.cells) & inside
        last = self.in_room(seg.end, local, goal_l, ~inside)
        if last is None:
            self.stats.fallbacks.append(
                f"landmark: no plan inside room index {room} from cell {seg.end}: level 0"
            )
            return None
        return seg + last
