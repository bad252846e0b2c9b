"""AP-MDP on slippery worlds: room and floor options, a semi-MDP per automaton edge, the policy.

A slippery world's moves do not always end where they aim, so an abstract action "go to
the next room" is not deterministic. It is an *option* instead (:class:`WorldOptions`):
for a room and a neighbouring block, the room's local slippery model (its cells, and the
cells one move outside as terminals) is solved for a policy that leaves into that block
(maximal probability first, then fewest expected steps), and its *model* is kept: the
expected steps and the distribution of the cell where it leaves, from the uniform
distribution over the room's entry cells (the core's ``option_models``, one call for every
room and neighbour). One level up, every floor has the same options toward each of its
neighbouring floors (the floor's local model: its cells, and its rim as terminals). Option
models are functions of the world and the slip only: the planning context keeps them
(:meth:`PlanningContext.world_options`).

An automaton edge ``q -> q2`` (goal cells G, stay cells S) is then a hybrid semi-MDP
(:func:`solve_edge`):

- a room all of whose cells are in S ("pure stay room") is one abstract state whose
  actions are its options (cost: the option's mean steps, outcome: its exit distribution);
- G cells are the target and cells in neither S nor G the failure (absorbing);
- every other room ("mixed": a landmark's room, a single goal cell's room), a pure room
  one of whose options may end on a failure cell, and the start's room, is expanded into
  its S cells, each with the world's six slippery rows;
- a floor all of whose rooms, and all of whose neighbouring floors' rooms, are pure stay
  rooms is one abstract state instead, whose actions are its floor options
  (:func:`_collapsed_floors`), where that removes at least :data:`FLOOR_GAIN` of the
  semi-MDP's states. A floor's option averages over its entry cells, so a block beside an
  abstract floor could step in and back out "elsewhere on average", an exit the real walk,
  back where it stepped in, never takes: hence no expanded room on a neighbouring floor,
  and no option of an abstract floor that ends in two rooms of a floor kept as rooms.

It is solved over all its states (for the task's first edge: over the rooms a run from the
start can reach), so its policy is defined wherever the robot can be. It is then solved
again around its nominal route: the route's rooms expanded, their pure neighbours
following their chosen option cell by cell (else the expanded cells exploit the rooms'
averaged values: the route slips into a room "cheap on average" whose option leads back);
a floor the route passes, or one beside it, is not abstract then. The edge's policy is, in
a pure stay room (a floor kept abstract), the chosen option's (floor option's) action at
every cell; in an expanded room the semi-MDP's own action; and at a cell the automaton can
enter ``q`` on without it being a stay cell (the start, a goal cell read twice) the action
of a one-step look-ahead on the semi-MDP's values. :func:`plan_slippery` composes these
policies over the automaton's states into the hierarchical policy over (cell, automaton
state) and reports its nominal execution (no slip) as the plan.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from apmdp import _core
from apmdp.env.actions import ACTIONS
from apmdp.env.world import World
from apmdp.mdp import MDP
from apmdp.plan.decompose import simple_paths
from apmdp.plan.guards import Guard, LetterGuard, MaskGuard
from apmdp.plan.letters import CellLetters
from apmdp.plan.result import PathOutcome, PathStatus, PlanStats
from apmdp.plan.solver import add_counts
from apmdp.plan.task import Task
from apmdp.solve import SolveResult, solve

if TYPE_CHECKING:
    from apmdp.plan.context import PlanningContext

__all__ = [
    "EdgeSolution",
    "SlipperyPlan",
    "WorldOptions",
    "build_world_options",
    "plan_slippery",
    "solve_edge",
]

#: Probabilities within this of the best count as the best (the look-ahead's ties).
PROB_TOL = 1e-12
#: An edge's semi-MDP expands every room when the rooms its runs can move through hold at
#: most this many cells (for the task's first edge: the rooms a run from the start can
#: reach; for the others: the rooms with a stay cell): a region this small is solved
#: exactly, at once.
EXACT_CELLS = 1024
#: Value iteration tolerance of the semi-MDPs (expected steps; absolute).
SOLVE_TOL = 1e-5
#: Number of the worlds' moves (the action ids).
N_ACTIONS = len(ACTIONS)
#: The automaton paths whose unrefined estimate is within this fraction of the best one's
#: are refined, and the best refined one wins (the rooms' averaged values can rank two
#: paths wrongly: E2 slip 0.1, "F room_5 & F room_10 & F room_20", 38.91 vs 40.52
#: unrefined, 37.87 vs 32.62 exactly).
REFINE_MARGIN = 0.15
#: At most this many paths are refined (the best estimates first).
REFINE_PATHS = 4
#: Floors are kept abstract only where they remove at least this fraction of an edge's
#: semi-MDP states (their rooms' states, against the pure rooms and the expanded cells):
#: on grid:40x40x16:5 (25,600 rooms of 25 cells) they remove 30-60 % of them and AP-MDP
#: takes 0.64x the time of rooms only; on E2 (six rooms a floor) and on 10^6 cells of
#: 625-cell rooms they would remove under 5 % and cost 1.12x / save 0.07x.
FLOOR_GAIN = 0.1


# ---------------------------------------------------------------------- option models


class Lexicographic(NamedTuple):
    """The lexicographic ``steps`` solution of an MDP over all its states.

    Attributes:
        policy: int64 per state, the chosen row index within the state (-1: none, on
            terminal states and where the target cannot be reached).
        steps: expected steps to the target where it is reached with probability 1,
            +inf elsewhere.
        to_end: expected steps until the run ends (target, avoid, or a state from which
            the target cannot be reached) under ``policy``.
        probability: the maximal probability of reaching the target, per state.
        result: the core's solve.
    """

    policy: NDArray[np.int64]
    steps: NDArray[np.float64]
    to_end: NDArray[np.float64]
    probability: NDArray[np.float64]
    result: SolveResult


def lexicographic(
    mdp: MDP,
    target: NDArray[np.bool_],
    avoid: NDArray[np.bool_],
    v0: NDArray[np.float64] | None = None,
) -> Lexicographic:
    """Maximal probability of ``target`` first, then fewest steps, on every state of ``mdp``.

    The core's ``steps`` objective over all the states (no start): the probability is of
    reaching ``target`` without entering ``avoid``, the steps are those until the run ends.
    """
    res = solve(mdp, objective="steps", target=target, avoid=avoid, tol=SOLVE_TOL, v0=v0)
    assert res.probability is not None and res.steps_to_end is not None
    return Lexicographic(
        np.asarray(res.policy, dtype=np.int64),
        np.asarray(res.values, dtype=np.float64),
        np.asarray(res.steps_to_end, dtype=np.float64),
        np.asarray(res.probability, dtype=np.float64),
        res,
    )


@dataclass(frozen=True)
class WorldOptions:
    """Every block's options toward each of its neighbouring blocks, at one level, side by side.

    The blocks are the rooms (``level`` 1) or the floors (``level`` 2). Option ``o``
    belongs to block ``block[o]`` (options in block order: block ``b``'s are
    ``block_ptr[b]:block_ptr[b + 1]``, in the order of its neighbours in the level's block
    graph).

    Attributes:
        slip: the slip probability they were built for.
        level: the level of the blocks (1: rooms, 2: floors).
        block_ptr: int64[n_blocks + 1], each block's options.
        cells: int64[n_cells], the cells grouped by block (each block's ascending).
        cell_ptr: int64[n_blocks + 1], each block's cells in ``cells``.
        block: int64[k], the block of each option.
        local: int64[k], the option's index among its block's.
        toward: int64[k], the neighbouring block it leaves into.
        mean_steps: f64[k], expected steps until the option ends (leaves the block), from
            the uniform distribution over the block's entry cells.
        p_stuck: f64[k], the probability of reaching a cell where the option has no
            action (from the same distribution).
        action: int8, each option's action at each cell of its block (-1 where it cannot
            leave into its neighbour): option ``o``'s are ``action[action_ptr[o]:
            action_ptr[o + 1]]``, aligned with its block's cells.
        action_ptr: int64[k + 1].
        exit_ptr: int64[k + 1], option ``o``'s exits are ``exit_cells[exit_ptr[o]:
            exit_ptr[o + 1]]``.
        exit_cells: int64, cells outside the block where an option ends; -1 (last, if
            any) for the mass that reaches a cell without action.
        exit_probs: f64, their probabilities (from the same uniform distribution).
        cell_base: int64[n_cells], each cell's entry in ``action`` under its block's first
            option; under the block's option ``j`` it is ``cell_base + j * cell_stride``.
        cell_stride: int64[n_cells], the number of cells of each cell's block.
    """

    slip: float
    level: int
    block_ptr: NDArray[np.int64]
    cells: NDArray[np.int64]
    cell_ptr: NDArray[np.int64]
    block: NDArray[np.int64]
    local: NDArray[np.int64]
    toward: NDArray[np.int64]
    mean_steps: NDArray[np.float64]
    p_stuck: NDArray[np.float64]
    action: NDArray[np.int8]
    action_ptr: NDArray[np.int64]
    exit_ptr: NDArray[np.int64]
    exit_cells: NDArray[np.int64]
    exit_probs: NDArray[np.float64]
    cell_base: NDArray[np.int64]
    cell_stride: NDArray[np.int64]

    @property
    def n_options(self) -> int:
        """Number of options."""
        return int(self.block.shape[0])

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays (the planning context's cache is bounded by them)."""
        return sum(
            int(a.nbytes)
            for a in (
                self.block_ptr,
                self.cells,
                self.cell_ptr,
                self.block,
                self.local,
                self.toward,
                self.mean_steps,
                self.p_stuck,
                self.action,
                self.action_ptr,
                self.exit_ptr,
                self.exit_cells,
                self.exit_probs,
                self.cell_base,
                self.cell_stride,
            )
        )

    def cells_of(self, options: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int8]]:
        """The cells of the options' blocks and each option's action there (concatenated)."""
        owner, entry = _gather(self.action_ptr[options], self.action_ptr[options + 1])
        first = self.cell_ptr[self.block[options]]
        offset = entry - self.action_ptr[options][owner]
        return self.cells[first[owner] + offset], self.action[entry]

    def block_cells(self, blocks: NDArray[np.int64]) -> NDArray[np.int64]:
        """The cells of ``blocks`` (concatenated, each block's ascending)."""
        _, entry = _gather(self.cell_ptr[blocks], self.cell_ptr[blocks + 1])
        return self.cells[entry]

    def actions_at(self, cells: NDArray[np.int64], local: NDArray[np.int64]) -> NDArray[np.int8]:
        """Each of ``cells``' action under its block's option number ``local`` (per cell)."""
        return self.action[self.cell_base[cells] + local * self.cell_stride[cells]]


def build_world_options(world: World, slip: float, level: int = 1) -> WorldOptions:
    """Every block's options toward each of its neighbouring blocks, with their models.

    One call into the core (``option_models``: the blocks' local models solved with the
    lexicographic ``steps`` objective and the exit distributions propagated, in parallel).

    Args:
        world: the world.
        slip: the slip probability (> 0).
        level: the blocks' level (1: rooms, 2: floors; at most the hierarchy's top).

    Returns:
        The :class:`WorldOptions`.
    """
    h = world.hierarchy
    g = h.graph(level)
    boc = np.asarray(h.block_of_cell(level))
    nb = g.n_blocks
    table, degree = g.table, np.asarray(g.degree, dtype=np.int64)
    block = np.repeat(np.arange(nb, dtype=np.int64), degree)
    local = np.arange(block.shape[0]) - np.repeat(np.cumsum(degree) - degree, degree)
    toward = np.asarray(table, dtype=np.int64)[block, local]
    pairs = np.ascontiguousarray(np.stack([block, toward], axis=1), dtype=np.int64)
    models = _core.option_models(
        world.to_mdp(slip)._core, np.ascontiguousarray(boc, dtype=np.int32), pairs
    )

    def ptr(sizes: ArrayLike) -> NDArray[np.int64]:
        out = np.zeros(len(sizes) + 1, dtype=np.int64)
        np.cumsum(sizes, out=out[1:])
        return out

    cells = np.argsort(boc, kind="stable").astype(np.int64)
    cell_ptr = ptr(np.bincount(boc, minlength=nb))
    # the mass that reaches a cell without action ends "at cell -1"; the mass the core's
    # propagation leaves inside (below its cap, 1e-12) is rounding: the exits are scaled
    # to the rest
    p_stuck = np.array([o.p_stuck for o in models], dtype=np.float64)
    ex_cells, ex_probs = [], []
    for o, p in zip(models, p_stuck.tolist(), strict=True):
        probs = np.asarray(o.exit_probs, dtype=np.float64)
        if probs.shape[0] and o.p_unfinished > 0:
            probs = probs * ((1.0 - p) / probs.sum())
        ex_cells.append(np.append(o.exit_cells, -1) if p > 0 else np.asarray(o.exit_cells))
        ex_probs.append(np.append(probs, p) if p > 0 else probs)
    block_ptr = ptr(degree)
    empty = [np.zeros(0)]
    action_ptr = ptr([o.action.shape[0] for o in models])
    sizes = np.diff(cell_ptr)
    rank = np.empty(cells.shape[0], dtype=np.int64)
    rank[cells] = np.arange(cells.shape[0])
    cell_base = action_ptr[block_ptr[boc]] + rank - cell_ptr[boc]
    return WorldOptions(
        float(slip),
        int(level),
        block_ptr,
        cells,
        cell_ptr,
        block,
        local.astype(np.int64),
        toward,
        np.array([o.mean_steps for o in models], dtype=np.float64),
        p_stuck,
        np.concatenate([o.action for o in models] or empty).astype(np.int8),
        action_ptr,
        ptr([c.shape[0] for c in ex_cells]),
        np.concatenate(ex_cells or empty).astype(np.int64),
        np.minimum(np.concatenate(ex_probs or empty), 1.0),
        cell_base,
        sizes[boc].astype(np.int64),
    )


# ---------------------------------------------------------------------- one edge

#: The semi-MDP's target (a goal cell reached) and failure states.
TARGET, FAILURE = 0, 1


def _room_sets(
    guard: Guard, sizes: NDArray[np.int64], boc: NDArray[np.integer]
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Per room: whether some / every one of its cells is in ``guard``.

    Read off the blocks' letters for a plain letter guard (no pass over the cells); else
    counted over the guard's mask.
    """
    some = np.asarray(guard.any_blocks(1), dtype=bool)
    if isinstance(guard, LetterGuard) and guard.unrestricted:
        bits = guard.lb.bits[1]
        if bits is not None:
            return some, (bits & ~np.int64(guard.bits)) == 0
    counts = np.bincount(boc[guard.mask], minlength=sizes.shape[0])
    return some, counts == sizes


@dataclass(frozen=True)
class EdgeLayout:
    """How the cells map to the states of an edge's semi-MDP.

    State :data:`TARGET` is a goal cell reached, :data:`FAILURE` a cell in neither guard,
    then one state per pure stay room, then one per collapsed floor (``floor_state``), then
    one per stay cell of an expanded room (``expanded``, sorted, from state ``base`` on);
    the cells of rooms left out (not reached from the start) count as failures.
    ``room_state`` is the abstract state each room's cells become (its own, its floor's,
    or -1: none); ``dense`` is the state of every cell (int32, as the core's ``semi_mdp``
    reads it).
    """

    goal: Guard
    stay: Guard
    room_state: NDArray[np.int64]
    floor_state: NDArray[np.int64]
    expanded: NDArray[np.int64]
    base: int
    dense: NDArray[np.int32]

    @classmethod
    def of(
        cls,
        goal: Guard,
        stay: Guard,
        boc: NDArray[np.integer],
        room_state: NDArray[np.int64],
        floor_state: NDArray[np.int64],
        expanded: NDArray[np.int64],
    ) -> EdgeLayout:
        """The layout with abstract rooms ``room_state`` (-1: none) and ``expanded`` cells."""
        base = 2 + int(np.unique(room_state[room_state >= 0]).shape[0])
        dense = np.maximum(room_state.astype(np.int32), FAILURE)[boc]
        dense[expanded] = base + np.arange(expanded.shape[0], dtype=np.int32)
        dense[goal.mask] = TARGET
        return cls(goal, stay, room_state, floor_state, expanded, base, dense)

    @property
    def n_states(self) -> int:
        """The semi-MDP's number of states."""
        return self.base + int(self.expanded.shape[0])

    def state_of(self, cells: NDArray[np.int64]) -> NDArray[np.int64]:
        """The state of each of ``cells`` once the automaton has read it (-1: failure)."""
        return np.where(cells >= 0, self.dense[cells], FAILURE).astype(np.int64)


@dataclass(frozen=True)
class EdgeSolution:
    """The semi-MDP of one automaton edge, solved over all its states.

    Attributes:
        layout: the cells' states.
        values: expected steps to a goal cell per state (+inf where it is not reached
            with probability 1).
        prob: the maximal probability of reaching a goal cell, per state.
        cell_policy: int8[n_cells], the edge policy's action at every cell (-1 where it
            has none: outside the stay cells, except the look-ahead cells).
        csr: the world's slippery rows (for the look-ahead).
        choice: per pure stay room, the index of the option its state chose.
        floor_choice: per collapsed floor, the index of the floor option its state chose.
        level: the highest level kept abstract (0: every room expanded, the semi-MDP is
            the cells' own MDP; 1: some room is one state; 2: some floor is).
    """

    layout: EdgeLayout
    values: NDArray[np.float64]
    prob: NDArray[np.float64]
    cell_policy: NDArray[np.int8]
    csr: tuple[NDArray[np.int64], NDArray[np.int32], NDArray[np.float64]]
    choice: dict[int, int]
    floor_choice: dict[int, int]
    level: int

    @property
    def exact(self) -> bool:
        """No room is abstract (every state is a cell, a goal or the failure)."""
        return self.level == 0

    def lookahead(
        self, cells: NDArray[np.int64]
    ) -> tuple[NDArray[np.int8], NDArray[np.float64], NDArray[np.float64]]:
        """The best action at each of ``cells`` by one step on the semi-MDP's values.

        The cells are not states themselves (they were read already and lead on): the
        action maximises the probability of reaching a goal cell, then minimises the
        expected steps (lowest action id on ties).

        Returns:
            ``(action, expected steps, probability)`` per cell (-1 / inf / 0 where none).
        """
        indptr, indices, probs = self.csr
        n = cells.shape[0]
        rows = (cells[:, None] * N_ACTIONS + np.arange(N_ACTIONS)).reshape(-1)
        owner, entry = _gather(indptr[rows], indptr[rows + 1])
        st = self.layout.state_of(indices[entry].astype(np.int64))
        p = probs[entry]
        q_prob = np.bincount(owner, weights=p * self.prob[st], minlength=rows.shape[0])
        q_val = 1.0 + np.bincount(owner, weights=p * self.values[st], minlength=rows.shape[0])
        q_prob, q_val = q_prob.reshape(n, N_ACTIONS), q_val.reshape(n, N_ACTIONS)
        best_p = q_prob.max(axis=1)
        best = q_prob >= best_p[:, None] - PROB_TOL
        key = np.where(best, q_val, np.inf)
        first = best.argmax(axis=1)
        act = np.where(np.isfinite(key).any(axis=1), key.argmin(axis=1), first)
        none = best_p <= 0
        action = np.where(none, -1, act).astype(np.int8)
        val = np.where(none, np.inf, key[np.arange(n), act])
        return action, val, np.where(none, 0.0, best_p)

    def prob_at(self, cells: NDArray[np.int64]) -> NDArray[np.float64]:
        """The maximal probability of completing the edge from each of ``cells`` (read)."""
        p = np.zeros(cells.shape[0], dtype=np.float64)
        stay = self.layout.stay.at(cells)
        if stay.any():
            p[stay] = self.prob[self.layout.state_of(cells[stay])]
        if not stay.all():
            p[~stay] = self.lookahead(cells[~stay])[2]
        return p

    def value_at(self, cell: int) -> tuple[float, float]:
        """``(expected steps, probability)`` of the edge from ``cell`` (already read)."""
        c = np.array([cell], dtype=np.int64)
        if self.layout.stay.has(cell):
            s = int(self.layout.state_of(c)[0])
            return float(self.values[s]), float(self.prob[s])
        _, v, p = self.lookahead(c)
        return float(v[0]), float(p[0])


def _gather(
    lo: NDArray[np.int64], hi: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Entries ``lo[i]:hi[i]`` of every range ``i``: ``(range index, entry index)``."""
    length = hi - lo
    owner = np.repeat(np.arange(lo.shape[0], dtype=np.int64), length)
    first = np.cumsum(length) - length
    entry = lo[owner] + np.arange(int(length.sum()), dtype=np.int64) - first[owner]
    return owner, entry


def solve_edge(
    ctx: PlanningContext,
    world: World,
    slip: float,
    goal: Guard,
    stay: Guard,
    *,
    start_room: int | None,
    extra: NDArray[np.int64],
    stats: PlanStats,
    corridor: NDArray[np.int64] | None = None,
    fixed: dict[int, int] | None = None,
    warm: EdgeSolution | None = None,
    only_reached: bool = False,
) -> EdgeSolution:
    """The semi-MDP of the edge with ``goal`` and ``stay`` cells, solved over all its states.

    Args:
        ctx: the world's planning context (keeps the option models).
        world: the world.
        slip: the slip probability (> 0).
        goal: the goal cells.
        stay: the stay cells.
        start_room: a room expanded into its cells whatever its kind (the start's), or
            ``None``.
        extra: cells (not stay cells) at which the automaton may enter this edge's source
            state: their action is the look-ahead's.
        stats: where the solve's counts, the build time and sizes are added.
        corridor: rooms expanded into their cells (each cell choosing its move).
        fixed: rooms expanded into their cells, each following the given option (an
            index into the room's options): their values are the option's from each cell,
            not the average over the room's entries.
        warm: an earlier solve of the same edge: its values of the same cells and rooms
            start the value iteration.
        only_reached: keep only the rooms a run from ``start_room`` can reach before the
            edge ends (the start of the task: its policy is needed nowhere else); the
            cells of the other rooms count as failures.

    Returns:
        The :class:`EdgeSolution`.
    """
    t0 = time.perf_counter()
    built_before = ctx.build_seconds
    h = ctx.hierarchy
    g = h.graph(1)
    boc = h.block_of_cell(1)
    nb = h.n_blocks(1)
    sizes = np.asarray(g.sizes, dtype=np.int64)
    s_some, s_all = _room_sets(stay, sizes, boc)
    g_some = np.asarray(goal.any_blocks(1), dtype=bool)
    pure = s_all & ~g_some
    avoid_room = ~s_some & ~g_some
    expand = s_some & ~pure
    if start_room is not None and only_reached:
        # the rooms a run from the start room can enter before it ends: connected to it
        # through rooms with a stay cell (the others are left out: no run reaches them)
        seeds = np.zeros(nb, dtype=bool)
        seeds[start_room] = True
        reached = ctx.closure(1, seeds, s_some)
        pure &= reached
        expand &= reached
        region = reached
    else:
        region = s_some  # a run of this edge moves only through rooms with a stay cell
    if int(sizes[region].sum()) <= EXACT_CELLS:
        # a small region: every room expanded (the semi-MDP is the cells' own MDP)
        expand |= pure
        pure[:] = False
    if start_room is not None and pure[start_room]:
        pure[start_room], expand[start_room] = False, True
    wo, n_built = ctx.world_options(slip)
    # the candidates' options
    cand = np.flatnonzero(pure[wo.block])
    # A pure room one of whose options may end on a failure cell is expanded: its cells
    # choose their own moves there (an option does not tell a failure from another room).
    e_own, e_at = _gather(wo.exit_ptr[cand], wo.exit_ptr[cand + 1])
    ex = wo.exit_cells[e_at]
    real = ex >= 0
    fails = np.zeros(ex.shape[0], dtype=bool)
    fails[real] = ~stay.at(ex[real]) & ~goal.at(ex[real])
    if fails.any():
        risky = np.unique(wo.block[cand[e_own[fails]]])
        pure[risky], expand[risky] = False, True
    if corridor is not None:
        more = np.zeros(nb, dtype=bool)
        more[corridor] = True
        more &= pure
        pure[more], expand[more] = False, True
    fixed_rooms = np.zeros(nb, dtype=bool)
    if fixed:
        keys = np.array(sorted(fixed), dtype=np.int64)
        fixed_rooms[keys] = pure[keys]
        pure &= ~fixed_rooms
    # A floor all of whose rooms are pure is one state instead, its floor options as rows.
    cells_expanded = int(sizes[expand].sum() + sizes[fixed_rooms].sum())
    floors = _collapsed_floors(ctx, slip, pure, goal, stay, cells_expanded)
    wf = floors.options
    n_floor = int(floors.floors.shape[0])
    room_state = np.full(nb, -1, dtype=np.int64)
    floor_state = np.full(h.n_blocks(2) if h.top >= 2 else 0, -1, dtype=np.int64)
    if n_floor:
        floor_of = h.ancestors(1, 2)
        in_floor = np.zeros(floor_state.shape[0], dtype=bool)
        in_floor[floors.floors] = True
        pure &= ~in_floor[floor_of]
    pure_rooms = np.flatnonzero(pure)
    n_pure = int(pure_rooms.shape[0])
    room_state[pure_rooms] = 2 + np.arange(n_pure)
    if n_floor:
        floor_state[floors.floors] = 2 + n_pure + np.arange(n_floor)
        inside = in_floor[floor_of]
        room_state[inside] = floor_state[floor_of[inside]]

    # Expanded cells (world order): -1 where the cell chooses its move, else the action it
    # follows (a fixed room's option; a cell where the option has none chooses its move).
    free_cells = wo.block_cells(np.flatnonzero(expand))
    f_rooms = np.flatnonzero(fixed_rooms)
    f_opts = np.zeros(0, dtype=np.int64)
    if fixed is not None and f_rooms.shape[0]:
        f_opts = wo.block_ptr[f_rooms] + np.array([fixed[r] for r in f_rooms.tolist()])
    f_cells, f_act = wo.cells_of(f_opts)
    cells = np.concatenate([free_cells, f_cells])
    act = np.concatenate([np.full(free_cells.shape[0], -1, dtype=np.int8), f_act])
    order = np.argsort(cells, kind="stable")
    cells, act = cells[order], act[order]
    keep = stay.at(cells)
    expanded, follows = cells[keep], act[keep]
    layout = EdgeLayout.of(goal, stay, boc, room_state, floor_state, expanded)
    n_states = layout.n_states

    # The rows (the core's semi_mdp, one call): the target and the failure one self-loop
    # each; a pure room its usable options (toward a room that is not all failure, with a
    # finite mean; none: one row to the failure), a collapsed floor its usable floor
    # options; an expanded cell its six moves, or the one it follows.
    usable = (
        pure[wo.block] & ~avoid_room[wo.toward] & np.isfinite(wo.mean_steps) & (wo.p_stuck < 1.0)
    )
    used = np.flatnonzero(usable)
    rs = room_state[wo.block[used]]
    has = np.bincount(rs - 2, minlength=n_pure) > 0
    tables = (wo.exit_ptr, wo.exit_cells, wo.exit_probs, wo.mean_steps)
    n_room_rows = int(used.shape[0])
    f_used = floors.used
    if wf is not None and n_floor:
        # the floors' options after the rooms' (option k + j is floor option j)
        used = np.concatenate([used, wo.n_options + f_used])
        rs = np.concatenate([rs, floor_state[wf.block[f_used]]])
        tables = (
            np.concatenate([wo.exit_ptr[:-1], wf.exit_ptr + wo.exit_ptr[-1]]),
            np.concatenate([wo.exit_cells, wf.exit_cells]),
            np.concatenate([wo.exit_probs, wf.exit_probs]),
            np.concatenate([wo.mean_steps, wf.mean_steps]),
        )
    csr = world.transition_csr(slip)
    target = np.zeros(n_states, dtype=bool)
    target[TARGET] = True
    avoid = np.zeros(n_states, dtype=bool)
    avoid[FAILURE] = True
    v0 = None
    if warm is not None:
        # the values of the same cells, rooms and floors in an earlier solve of the edge
        # (a room of a floor collapsed there: the floor's)
        v0 = np.zeros(n_states)
        v0[layout.base :] = warm.values[warm.layout.state_of(expanded)]
        if n_pure:
            was = warm.layout.room_state[pure_rooms]
            v0[2 : 2 + n_pure] = np.where(was >= 0, warm.values[np.maximum(was, 0)], 0.0)
        if n_floor:
            was = warm.layout.floor_state[floors.floors]
            v0[2 + n_pure : layout.base] = np.where(was >= 0, warm.values[np.maximum(was, 0)], 0.0)
        v0[~np.isfinite(v0)] = 0.0
        v0[:2] = 0.0
    # unit costs (no abstract state) come as none: the core then starts from the
    # shortest-path lower bound
    unit = n_pure == 0 and n_floor == 0
    model = MDP._wrap(
        _core.semi_mdp(
            world.to_mdp(slip)._core,
            layout.dense,
            layout.base,
            used,
            rs,
            *tables,
            expanded,
            follows,
        )
    )
    t1 = time.perf_counter()
    lex = lexicographic(model, target, avoid, None if unit else v0)
    t2 = time.perf_counter()
    res = lex.result
    add_counts(
        stats,
        t2 - t1,
        1,
        res.sweeps,
        res.backups,
        res.backups_paper,
        res.n_considered,
        converged=res.converged,
    )
    values = lex.steps.copy()
    values[TARGET] = 0.0
    policy = lex.policy

    cell_policy = np.full(world.n_cells, -1, dtype=np.int8)
    # every cell of an abstract room (floor) takes its chosen option's (floor option's) action
    choice = _act_by_options(
        cell_policy, wo, policy[2 : 2 + n_pure], 2, rs[:n_room_rows], used[:n_room_rows], has
    )
    floor_choice: dict[int, int] = {}
    if wf is not None and n_floor:
        first = 2 + n_pure
        floor_choice = _act_by_options(
            cell_policy, wf, policy[first : layout.base], first, rs[n_room_rows:], f_used, None
        )
    if expanded.shape[0]:
        chose = policy[layout.base :]
        cell_policy[expanded] = np.where(follows < 0, chose, follows).astype(np.int8)
    level = 2 if n_floor else 1 if n_pure else 0
    sol = EdgeSolution(
        layout, values, lex.probability, cell_policy, csr, choice, floor_choice, level
    )
    if extra.shape[0]:
        act, _, _ = sol.lookahead(extra)
        cell_policy[extra] = act
    stats.sizes["abstract_states"] = stats.sizes.get("abstract_states", 0) + n_states
    n_built += floors.built
    stats.sizes["options_built"] = stats.sizes.get("options_built", 0) + n_built
    # the options this semi-MDP uses (its abstract rooms' and floors'), when the plan
    # built none
    reused = 0
    if not stats.sizes["options_built"]:
        reused = int(g.degree[pure_rooms].sum())
        if n_floor:
            reused += int(h.graph(2).degree[floors.floors].sum())
    stats.sizes["options_reused"] = stats.sizes.get("options_reused", 0) + reused
    stats.add_level(level)  # level 0: every room expanded (exact)
    # the options' build time is the context's (counted by the planner from build_seconds)
    own = (time.perf_counter() - t0) - (t2 - t1) - (ctx.build_seconds - built_before)
    stats.add_time("build", own)
    return sol


def _act_by_options(
    cell_policy: NDArray[np.int8],
    options: WorldOptions,
    rows: NDArray[np.int64],
    first: int,
    option_state: NDArray[np.int64],
    used: NDArray[np.int64],
    has: NDArray[np.bool_] | None,
) -> dict[int, int]:
    """The options that abstract states ``first, first + 1, ...`` chose, acted out.

    State ``first + i``'s chosen row ``rows[i]`` (-1: none) is its ``rows[i]``-th option
    among ``used`` (whose states are ``option_state``, non-decreasing); ``has[i]`` says
    whether it has an option at all (its one row leads to the failure otherwise). Every
    cell of a chosen option's block takes the option's action in ``cell_policy``.

    Returns:
        ``{block: index of the chosen option among the block's}``.
    """
    ok = rows >= 0
    if has is not None:
        ok &= has
    start_of = np.searchsorted(option_state - first, np.arange(rows.shape[0]))
    chosen = used[start_of[ok] + rows[ok]]
    blocks, local = options.block[chosen], options.local[chosen]
    cells = options.block_cells(blocks)
    cell_policy[cells] = options.actions_at(
        cells, np.repeat(local, np.diff(options.cell_ptr)[blocks])
    )
    return dict(zip(blocks.tolist(), local.tolist(), strict=True))


class _Floors(NamedTuple):
    """The floors an edge's semi-MDP collapses (:func:`_collapsed_floors`).

    Attributes: the floors (ascending), the floors' options (``None``: none collapsed, and
    then not built), the usable floor options of those floors (ascending indices into
    them, every collapsed floor has one), and the number of options this call built.
    """

    floors: NDArray[np.int64]
    options: WorldOptions | None
    used: NDArray[np.int64]
    built: int


def _collapsed_floors(
    ctx: PlanningContext,
    slip: float,
    pure: NDArray[np.bool_],
    goal: Guard,
    stay: Guard,
    cells_expanded: int,
) -> _Floors:
    """The floors one level up that the edge's semi-MDP keeps as one state each.

    A floor all of whose rooms are pure stay rooms of the semi-MDP (so neither the start,
    nor the route's rooms of a refined solve, nor a goal, nor a room expanded for risk),
    and all of whose neighbouring floors' rooms too, is one state whose rows are its usable
    floor options: toward a floor with a stay or goal cell, with a finite mean and not
    always stuck. A floor one of whose usable options may end on a failure cell keeps its
    rooms, as does a floor without a usable option and one with an option that ends in two
    rooms of a floor kept as rooms. Floors are kept abstract only when they
    remove at least :data:`FLOOR_GAIN` of the semi-MDP's states (its pure rooms and about
    ``cells_expanded`` cells); the floors' options are built (and kept by the context) only
    then.
    """
    h = ctx.hierarchy
    none = _Floors(np.zeros(0, dtype=np.int64), None, np.zeros(0, dtype=np.int64), 0)
    if h.top < 2 or not pure.any():
        return none
    floor_of = h.ancestors(1, 2)
    nf = h.n_blocks(2)
    whole = np.bincount(floor_of[pure], minlength=nf) == np.bincount(floor_of, minlength=nf)
    # ... and so are those of its neighbouring floors: a floor's option averages over its
    # entry cells, so a cell that chooses its move (an expanded room's) beside it could
    # step in and back out "somewhere else on average" (an exit that the real walk, back
    # where it stepped in, never takes); a pure room beside it is one state, and could do
    # the same only where the floor's option ends in two rooms (ruled out below)
    edges = np.asarray(h.graph(2).edges, dtype=np.int64).reshape(-1, 2)
    beside = np.zeros(nf, dtype=bool)
    np.logical_or.at(beside, edges[:, 0], ~whole[edges[:, 1]])
    whole &= ~beside
    # the states they would remove (their rooms, less one per floor), against the states
    # of the semi-MDP with rooms only: a floor of a few rooms beside a route of many cells
    # saves less than its options' bookkeeping (and their build, once per world and slip)
    saved = int(np.bincount(floor_of[pure], minlength=nf)[whole].sum()) - int(whole.sum())
    if saved < FLOOR_GAIN * (2 + int(pure.sum()) + cells_expanded):
        return none
    wf, built = ctx.world_options(slip, 2)
    live = np.asarray(stay.any_blocks(2), dtype=bool) | np.asarray(goal.any_blocks(2), dtype=bool)
    usable = whole[wf.block] & live[wf.toward] & np.isfinite(wf.mean_steps) & (wf.p_stuck < 1.0)
    cand = np.flatnonzero(usable)
    own, at = _gather(wf.exit_ptr[cand], wf.exit_ptr[cand + 1])
    ex = wf.exit_cells[at]
    real = ex >= 0
    fails = np.zeros(ex.shape[0], dtype=bool)
    fails[real] = ~stay.at(ex[real]) & ~goal.at(ex[real])
    whole[np.unique(wf.block[cand[own[fails]]])] = False
    whole &= np.bincount(wf.block[usable], minlength=nf) > 0
    # An abstract floor's option that ends in a floor kept as rooms must end in one room
    # of it: its exits average over all its entries, so from a room beside the floor the
    # run could step in and come back out in another room, "elsewhere on average" (where
    # every cell moves up and down, a room's option up and the floor's option straight back
    # down cycled, 6,030 expected steps against P-MDP's 34); floors kept as rooms spread,
    # so this runs until no abstract floor's option ends in two rooms of one.
    boc = ctx.hierarchy.block_of_cell(1)
    foc = ctx.hierarchy.block_of_cell(2)
    opt, cell = cand[own[real]], ex[real]
    while whole.any():
        keep = whole[wf.block[opt]] & ~whole[foc[cell]]
        pairs = np.unique(np.stack([opt[keep], boc[cell[keep]].astype(np.int64)]), axis=1)
        spread = np.bincount(pairs[0], minlength=wf.n_options) > 1
        if not spread.any():
            break
        whole[np.unique(wf.block[spread])] = False
    saved = int(np.bincount(floor_of[pure], minlength=nf)[whole].sum()) - int(whole.sum())
    if saved < FLOOR_GAIN * (2 + int(pure.sum()) + cells_expanded):
        return _Floors(none.floors, None, none.used, built)
    used = np.flatnonzero(usable & whole[wf.block]).astype(np.int64)
    return _Floors(np.flatnonzero(whole).astype(np.int64), wf, used, built)


# ---------------------------------------------------------------------- the policy


def _reachable_states(delta: NDArray[np.integer], q: int) -> list[int]:
    """Automaton states reachable from ``q`` (``q`` included), in increasing order."""
    seen = {q}
    todo = [q]
    while todo:
        p = todo.pop()
        for t in np.unique(delta[p]).tolist():
            if t not in seen:
                seen.add(t)
                todo.append(t)
    return sorted(seen)


def _first_edge(
    delta: NDArray[np.integer], q: int, accepting: int, rejecting: int | None
) -> int | None:
    """The next state on a shortest automaton path from ``q`` to ``accepting``, if any."""
    parent: dict[int, int] = {q: q}
    todo = deque([q])
    while todo:
        p = todo.popleft()
        for t in np.unique(delta[p]).tolist():
            if t in parent or t == rejecting:
                continue
            parent[t] = p
            if t == accepting:
                while parent[t] != q:
                    t = parent[t]
                return t
            todo.append(t)
    return None


class Walk(NamedTuple):
    """An execution of an edge policy: its cells (the start first), actions, and whether done.

    ``reached``: it ended in a stop cell (else at a cell without action, or its nominal
    execution closed a cycle and no execution reaches a stop cell within the search's
    bound). ``waits``: the nominal execution cycles (a policy that waits for a slip), and
    this is the policy's shortest execution instead, each slip step reported as the move
    that happened.
    """

    cells: list[int]
    actions: list[int]
    reached: bool
    waits: bool = False


#: The most cells the search for a waiting policy's shortest execution visits.
SHORTEST_LIMIT = 1 << 18


def _walk(
    succ: NDArray[np.integer],
    policy: NDArray[np.int8],
    start: int,
    stop: Guard,
    csr: tuple[NDArray[np.int64], NDArray[np.int32], NDArray[np.float64]],
) -> Walk:
    """The nominal execution (no slip) of an edge policy from ``start`` to a ``stop`` cell.

    The policy is deterministic and memoryless, so a cell met twice closes a cycle. Then
    the walk is the policy's shortest execution over the slippery rows ``csr`` instead
    (:func:`_shortest_execution`, as the core's plans of a policy that waits for a slip).
    """
    cells, actions = [start], []
    seen = {start}
    c = start
    while True:
        a = int(policy[c])
        if a < 0:
            return Walk(cells, actions, False)
        c = int(succ[c, a])
        cells.append(c)
        actions.append(a)
        if stop.has(c):
            return Walk(cells, actions, True)
        if c in seen:
            return _shortest_execution(csr, succ, policy, start, stop)
        seen.add(c)


def _fewest_moves(
    csr: tuple[NDArray[np.int64], NDArray[np.int32], NDArray[np.float64]],
    first: tuple[int, int],
    action: Callable[[int, int], int],
    after: Callable[[int, int], int | None],
    done: Callable[[int, int], bool],
) -> list[tuple[int, int]] | None:
    """The fewest moves from ``first`` to a ``done`` key along outcomes of a policy.

    Breadth-first over keys ``(cell, automaton state)``: from a key the policy's
    ``action`` (-1: none), each of its outcomes of positive probability in the slippery
    rows ``csr`` a move, whose automaton state is ``after(state, cell)`` (``None``: a state
    not entered). At most :data:`SHORTEST_LIMIT` keys are visited.

    Returns:
        The keys from ``first`` to the first ``done`` one, or ``None`` when none is reached
        within the bound.
    """
    indptr, indices, _ = csr
    parent: dict[tuple[int, int], tuple[int, int] | None] = {first: None}
    frontier = deque([first])
    end: tuple[int, int] | None = None
    while frontier and end is None:
        key = frontier.popleft()
        c, q = key
        a = action(c, q)
        if a < 0:
            continue
        r = c * N_ACTIONS + a
        for nxt in indices[int(indptr[r]) : int(indptr[r + 1])].tolist():
            q2 = after(q, nxt)
            if q2 is None or (nxt, q2) in parent:
                continue
            parent[(nxt, q2)] = key
            if done(nxt, q2):
                end = (nxt, q2)
                break
            if len(parent) > SHORTEST_LIMIT:
                return None
            frontier.append((nxt, q2))
    if end is None:
        return None
    keys = [end]
    while (up := parent[keys[-1]]) is not None:
        keys.append(up)
    keys.reverse()
    return keys


def _shortest_execution(
    csr: tuple[NDArray[np.int64], NDArray[np.int32], NDArray[np.float64]],
    succ: NDArray[np.integer],
    policy: NDArray[np.int8],
    start: int,
    stop: Guard,
) -> Walk:
    """The fewest moves from ``start`` to a ``stop`` cell along outcomes of the policy.

    :func:`_fewest_moves` over the cells (one automaton state). A step whose cell is not
    the action's own move is a slip; it is reported as the move that happened (a slip
    outcome is another action's move), so the walk replays move by move as a plan.
    """
    keys = _fewest_moves(
        csr,
        (start, 0),
        lambda c, _: int(policy[c]),
        lambda q, _: q,
        lambda c, _: stop.has(c),
    )
    if keys is None:
        return Walk([start], [], False, True)
    cells = [c for c, _ in keys]
    actions = _moves_that_happened(succ, cells, [int(policy[c]) for c in cells[:-1]])
    return Walk(cells, actions, True, True)


def _moves_that_happened(
    succ: NDArray[np.integer], cells: list[int], intended: list[int]
) -> list[int]:
    """Per step of ``cells``, the intended action, or (a slip) the action whose move it is.

    A slip outcome is another action's move (the slip model), so the steps replay move by
    move as a plan.
    """
    actions: list[int] = []
    for c, nxt, a in zip(cells[:-1], cells[1:], intended, strict=True):
        if int(succ[c, a]) != nxt:
            a = int(np.flatnonzero(succ[c] == nxt)[0])
        actions.append(a)
    return actions


def _shortest_task_execution(
    csr: tuple[NDArray[np.int64], NDArray[np.int32], NDArray[np.float64]],
    succ: NDArray[np.integer],
    policy: dict[int, NDArray[np.int8]],
    task: Task,
    letters: CellLetters,
    start: int,
    q_init: int,
) -> tuple[list[int], list[int], list[int]] | None:
    """The fewest moves to acceptance along outcomes of the policy over (cell, state).

    The plan of a policy whose nominal execution cycles (it waits for a slip):
    :func:`_fewest_moves` over the product states its actions reach with positive
    probability, rejecting states not entered; slip steps are reported as the moves that
    happened (:func:`_moves_that_happened`). Returns ``(cells, actions, states)``, or
    ``None`` when no execution reaches acceptance within the bound.
    """
    delta = task.delta

    def action(c: int, q: int) -> int:
        row = policy.get(q)
        return -1 if row is None else int(row[c])

    def after(q: int, c: int) -> int | None:
        q2 = int(delta[q, letters.of(c)])
        return None if q2 == task.rejecting else q2

    keys = _fewest_moves(csr, (start, q_init), action, after, lambda _, q: q == task.accepting)
    if keys is None:
        return None
    cells = [c for c, _ in keys]
    intended = [int(policy[q][c]) for c, q in keys[:-1]]
    return cells, _moves_that_happened(succ, cells, intended), [q for _, q in keys]


class Followed(NamedTuple):
    """An automaton path followed edge by edge.

    Attributes: the semi-MDPs' expected steps summed, the edges' solutions, the nominal
    length, the edge that failed (``None``: none), whether it failed only because its
    nominal walk closed a cycle (its semi-MDP completes it with probability 1) and whether
    some edge's goal was narrowed (the hand-off repair).
    """

    total: float
    sols: list[EdgeSolution]
    length: int
    failed: int | None
    cycled: bool = False
    repaired: bool = False


@dataclass(frozen=True)
class SlipperyPlan:
    """The hierarchical policy's nominal execution and the policy (see :func:`plan_slippery`).

    Attributes:
        cells: the plan's cell indices, the start first.
        actions: the action ids between them.
        states: the automaton state after each cell.
        policy: ``{automaton state: int8[n_cells]}``, -1 where there is no action.
        expected: the semi-MDPs' expected steps along the chosen path (an estimate: the
            options' models average over their entry cells).
    """

    cells: tuple[int, ...]
    actions: tuple[int, ...]
    states: tuple[int, ...]
    policy: dict[int, NDArray[np.int8]]
    expected: float


def plan_slippery(
    ctx: PlanningContext,
    world: World,
    task: Task,
    start: int,
    slip: float,
    stats: PlanStats,
    *,
    guards: Callable[[int, int], tuple[Guard, Guard]],
    letters: CellLetters,
    max_paths: int | None = 1000,
    refine: bool = True,
) -> SlipperyPlan | None:
    """AP-MDP on a slippery world: a semi-MDP per automaton edge, composed into a policy.

    Every simple automaton path from the start's state is followed edge by edge, each edge
    a semi-MDP solved from the cell where the previous one nominally ended (its room
    expanded); the paths within ``REFINE_MARGIN`` of the fewest expected steps (at most
    ``REFINE_PATHS``) are refined, and the refined one with the fewest wins. Its edges give
    the policy of their source states; every other automaton state reachable from the
    start (a slip can move the automaton off the path) gets the policy of the first edge
    of its shortest path to acceptance.

    Args:
        ctx: the world's planning context.
        world: the world.
        task: the task over the world's letters.
        start: the start cell index.
        slip: the slip probability (> 0).
        stats: where sizes, paths and counts are recorded.
        guards: ``(q, q2) -> (goal, stay)`` guards of an edge.
        letters: the task's labelling of the cells.
        max_paths: the path bound (``None``: all paths).
        refine: solve each edge again around its nominal route (see ``refined``).

    Returns:
        The plan, or ``None`` when no path's semi-MDPs complete it with probability 1 from
        the start (or only by a nominal walk that cycles), or the policy's nominal
        execution does not reach acceptance (the caller falls back to the level-0 route;
        ``stats.fallbacks`` says which).
    """
    delta = task.delta
    q_init = task.q_after(start)
    found = simple_paths(delta, q_init, task.accepting, task.rejecting, max_paths=max_paths)
    stats.paths_total = found.total
    stats.paths_truncated = found.truncated
    boc = ctx.hierarchy.block_of_cell(1)
    succ = world.successor_table()
    reach = _reachable_states(delta, q_init)
    # (q, q2, start room, only reached, next state if narrowed else -1, narrowing count)
    memo: dict[tuple[int, int, int, bool, int, int], EdgeSolution] = {}
    entries: dict[int, NDArray[np.int64]] = {}

    def entry_cells(q: int) -> NDArray[np.int64]:
        """Cells, not stay cells of ``q``, on which the automaton can enter ``q``."""
        got = entries.get(q)
        if got is None:
            ent = np.zeros(delta.shape[1], dtype=bool)
            for p in reach:
                if p != q:
                    ent |= delta[p] == q
            ent &= delta[q] != q
            got = np.zeros(0, dtype=np.int64)
            if ent.any():
                got = np.flatnonzero(ctx.guard(ent, letters).mask).astype(np.int64)
            if q == q_init and delta[q, letters.of(start)] != q:
                got = np.union1d(got, [start]).astype(np.int64)
            entries[q] = got
        return got

    # From the start, the automaton stays in q_init only on stay cells connected to the
    # start: its edge needs only the rooms reached so, unless the automaton can come back
    # to q_init from another state (anywhere then).
    back = any(bool((delta[p] == q_init).any()) for p in reach if p != q_init)

    # (q, q2, next state) -> edge (q, q2)'s goal without the cells from which the next
    # edge cannot be completed with probability 1 (the hand-off repair of ``follow``)
    narrowed: dict[tuple[int, int, int], Guard] = {}
    # how often each goal was narrowed (a memo key: a goal narrowed again is a new edge)
    narrowings: dict[tuple[int, int, int], int] = {}

    def guards_of(q: int, q2: int, nxt: int) -> tuple[Guard, Guard]:
        goal, stay = guards(q, q2)
        return narrowed.get((q, q2, nxt), goal), stay

    def edge(q: int, q2: int, room: int, first: bool = False, nxt: int = -1) -> EdgeSolution:
        only = first and not back
        cut = nxt if (q, q2, nxt) in narrowed else -1
        key = (q, q2, room, only, cut, narrowings.get((q, q2, cut), 0))
        got = memo.get(key)
        if got is None:
            goal, stay = guards_of(q, q2, cut)
            got = memo[key] = solve_edge(
                ctx,
                world,
                slip,
                goal,
                stay,
                start_room=None if room < 0 else room,
                extra=entry_cells(q),
                stats=stats,
                only_reached=only,
            )
        else:
            stats.memo_hits += 1
        return got

    graph = ctx.hierarchy.graph(1)
    # refined solves by their inputs (q, q2, start room, only reached, cut, narrowing count,
    # expanded rooms, fixed rooms): a path followed again with every edge refined meets
    # the edges refined already, and hand-offs in one room may give the same corridor
    refinements: dict[tuple[object, ...], EdgeSolution] = {}

    def refined(
        q: int, q2: int, h: int, sol: EdgeSolution, route: list[int], first: bool, nxt: int
    ) -> tuple[EdgeSolution, float, Walk] | None:
        """The edge solved again, refined around its nominal route.

        The route's rooms are expanded (each cell choosing its move) and their pure
        neighbours follow the options they chose, cell by cell (their values are then
        the option's from each entry cell, not the room's average); a neighbour inside a
        floor kept abstract (it chose no room option) is expanded too. A floor with a
        route room is not kept abstract (its rooms are not all pure), nor one beside it.
        """
        rooms = np.unique(boc[np.array(route, dtype=np.int64)])
        near = np.unique(graph.table[rooms].reshape(-1))
        fixed = {r: sol.choice[r] for r in near.tolist() if r in sol.choice}
        if sol.floor_choice:
            # a neighbour inside a floor the solve kept abstract chose no room option: it
            # is expanded as well (else the route's cells exploit its averaged value)
            floor_of = ctx.hierarchy.ancestors(1, 2)
            rooms = np.union1d(rooms, near[sol.layout.floor_state[floor_of[near]] >= 0])
        for r in rooms.tolist():
            fixed.pop(r, None)
        goal, stay = guards_of(q, q2, nxt)
        only = first and not back
        cut = nxt if (q, q2, nxt) in narrowed else -1
        key = (q, q2, int(boc[h]), only, cut, narrowings.get((q, q2, cut), 0))
        key += (tuple(rooms.tolist()), tuple(sorted(fixed.items())))
        got = refinements.get(key)
        if got is None:
            got = refinements[key] = solve_edge(
                ctx,
                world,
                slip,
                goal,
                stay,
                start_room=int(boc[h]),
                extra=entry_cells(q),
                stats=stats,
                corridor=rooms,
                fixed=fixed,
                warm=sol,
                only_reached=only,
            )
        else:
            stats.memo_hits += 1
        value, _ = got.value_at(h)
        if not np.isfinite(value):
            return None
        walked = _walk(succ, got.cell_policy, h, goal, got.csr)
        return (got, value, walked) if walked.reached else None

    def forward(path: tuple[int, ...], refine_all: bool) -> Followed:
        """The path's edges in turn from the start, each from where the last one ended.

        An edge whose nominal walk closes a cycle is refined (the cycle's rooms
        expanded); with ``refine_all`` every edge is.
        """
        h, total, sols, length = start, 0.0, [], 0
        for i, (q, q2) in enumerate(pairwise(path)):
            nxt = path[i + 2] if i + 2 < len(path) else -1
            sol = edge(q, q2, int(boc[h]), i == 0, nxt)
            value, _ = sol.value_at(h)
            walked = _walk(succ, sol.cell_policy, h, sol.layout.goal, sol.csr)
            if (
                np.isfinite(value)
                and refine
                and not sol.exact
                and (refine_all or not walked.reached or walked.waits)
            ):
                better = refined(q, q2, h, sol, walked.cells, i == 0, nxt)
                if better is not None:
                    sol, value, walked = better
            if not (np.isfinite(value) and walked.reached):
                return Followed(total, sols, length, i, bool(np.isfinite(value)))
            total += value
            sols.append(sol)
            length += len(walked.actions)
            h = walked.cells[-1]
        return Followed(total, sols, length, None)

    def narrow(path: tuple[int, ...], sols: list[EdgeSolution]) -> bool:
        """Drop from each edge's goal the cells where the next edge's Pmax is below 1.

        A slip can end edge i on any of its goal cells, not only the nominal hand-off; from
        a cell where edge i + 1 cannot be completed with probability 1 the run may fail,
        so edge i must count reaching it as failure (the edges from the last one back).

        Returns:
            Whether some goal was narrowed (the path is then followed again).
        """
        changed = False
        for i in range(len(sols) - 2, -1, -1):
            q, q2, nxt = path[i], path[i + 1], path[i + 2]
            goal = sols[i].layout.goal
            cells = np.flatnonzero(goal.mask).astype(np.int64)
            bad = sols[i + 1].prob_at(cells) < 1.0 - PROB_TOL
            if bad.any() and not bad.all():
                mask = goal.mask.copy()
                mask[cells[bad]] = False
                narrowed[(q, q2, nxt)] = MaskGuard(ctx.hierarchy, mask)
                narrowings[(q, q2, nxt)] = narrowings.get((q, q2, nxt), 0) + 1
                changed = True
        return changed

    def follow(path: tuple[int, ...], refine_all: bool) -> Followed:
        """The path followed (``forward``), with ``refine_all`` hand-off repaired.

        The repair (``narrow``) follows the path again while some goal narrows, at most
        once per edge.
        """
        got = forward(path, refine_all)
        for _ in range(len(path) - 2 if refine_all else 0):
            if got.failed is not None or not narrow(path, got.sols):
                break
            got = forward(path, refine_all)._replace(repaired=True)
        return got

    finite: list[tuple[Followed, tuple[int, ...]]] = []
    cycled = False
    for path in found.paths:
        got = follow(path, False)
        cycled |= got.cycled
        failed = got.failed
        length = got.length
        status = PathStatus.SOLVED if failed is None else PathStatus.FAILED
        stats.paths.append(
            PathOutcome(
                list(path),
                [1] * (len(path) - 1 if failed is None else failed + 1),
                status,
                length if failed is None else None,
                failed,
            )
        )
        if failed is None:
            finite.append((got, path))
    if not finite:
        stats.fallbacks.append(
            "no automaton path's semi-MDPs complete the task with probability 1 from the "
            "start but by a nominal walk that closes a cycle (no hand-off cell): level-0 route"
            if cycled
            else "no automaton path's semi-MDPs complete the task with probability 1 from "
            "the start: level-0 route"
        )
        return None
    finite.sort(key=lambda item: item[0].total)
    chosen, path = finite[0]
    if refine:
        # the best few paths again, every edge refined around its nominal route; the
        # best refined one wins
        bound = chosen.total * (1 + REFINE_MARGIN)
        best: tuple[Followed, tuple[int, ...]] | None = None
        for got, candidate in finite[:REFINE_PATHS]:
            if got.total > bound:
                break
            again = follow(candidate, True)
            if again.failed is not None:
                again = got
            if best is None or again.total < best[0].total:
                best = (again, candidate)
        if best is not None:
            chosen, path = best
        for outcome in stats.paths:
            if tuple(outcome.states) == path and outcome.outcome is PathStatus.SOLVED:
                outcome.length = chosen.length  # the refined walk's, the plan's
                outcome.levels = [sol.level for sol in chosen.sols]
                if chosen.repaired:
                    outcome.outcome = PathStatus.REPAIRED
    total, sols = chosen.total, chosen.sols
    policy: dict[int, NDArray[np.int8]] = {}
    for (q, _), sol in zip(pairwise(path), sols, strict=True):
        policy[q] = sol.cell_policy
    for q in reach:
        if q in policy or q == task.accepting or q == task.rejecting:
            continue
        q2 = _first_edge(delta, q, task.accepting, task.rejecting)
        if q2 is not None:
            # an edge already solved from some hand-off serves (its policy is defined
            # everywhere); else it is solved with no room expanded for a start
            kept = next(
                (
                    s
                    for (a, b, _, only, cut, _), s in memo.items()
                    if (a, b) == (q, q2) and not only and cut < 0
                ),
                None,
            )
            policy[q] = (kept if kept is not None else edge(q, q2, -1)).cell_policy
    for row in policy.values():
        row.setflags(write=False)
    # the plan: the policy's nominal execution from the start until acceptance
    cells, actions, states = [start], [], [q_init]
    c, q = start, q_init
    seen = {(c, q)}
    while True:
        row = policy.get(q)
        a = -1 if row is None else int(row[c])
        if a < 0:
            break
        c = int(succ[c, a])
        q = int(delta[q, letters.of(c)])
        cells.append(c)
        actions.append(a)
        states.append(q)
        if q == task.accepting or q == task.rejecting or (c, q) in seen:
            break
        seen.add((c, q))
    if q != task.accepting and q != task.rejecting:
        # the nominal execution cycles (a policy that waits for a slip) or stops at a state
        # without action: the shortest execution of the policy, if one completes the task
        found = _shortest_task_execution(
            world.transition_csr(slip), succ, policy, task, letters, start, q_init
        )
        if found is not None:
            cells, actions, states = found
            q = states[-1]
    if q != task.accepting:
        stats.fallbacks.append(
            "the slippery policy's nominal execution does not complete the task: level-0 route"
        )
        return None
    return SlipperyPlan(tuple(cells), tuple(actions), tuple(states), policy, total)
