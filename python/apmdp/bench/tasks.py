"""The paper's random tasks: templates, propositions drawn over levels 0/1/2, a seed.

The protocol follows the reference's experiment script: a template is drawn uniformly;
each of its letters gets a level drawn uniformly from the allowed levels (0 cells, 1 rooms,
2 floors) and then a uniform value of that level (a free cell, a room, a floor), redrawn
until the propositions are distinct. On top of the reference, a task is kept only when it
is feasible from the start and not already satisfied there; the rejected draws are
counted. Feasibility is decided exactly, by one of two rules (``feasibility=``):

- ``"exact"``: a breadth-first search over (cell, automaton state)
  (:func:`apmdp.bench.feasibility.feasibility`), which also gives the fewest moves of any
  plan (``optimal_length``). It visits up to every cell once per automaton state: on a
  10^8-cell world tens of seconds and gigabytes per draw.
- ``"blocks"`` (generated grids only, :func:`apmdp.worlds.grid`): an exact argument over
  rooms, with no pass over the cells. A generated grid is connected (every free cell
  reaches every other: the grid generator's guarantee) and so is every room (a room is a
  rectangle of cells, less its wall strips with their doors, plus the shaft or stair cells
  stacked right above it). The task's automaton over the world's letters
  (:meth:`World.letter_layout <apmdp.env.world.World.letter_layout>`) first reads the start
  cell: an accepting state is "satisfied", a rejecting one "infeasible". Then:

  - a formula of propositions, ``&``, ``|`` and ``F`` only (the templates ``F a``,
    ``F (a & F b)``, ``F (a & F (b & F c))``, ``F a & F b``): reading more letters never
    undoes it, and a connected world visits any sequence of its letters in order, so it
    is feasible exactly when the automaton reaches its accepting state over the world's
    letters;
  - ``!a U b`` with ``a`` a room or a floor: the cells outside ``a`` are whole rooms, so
    the cells reachable from the start without entering ``a`` are those of the rooms
    reachable on the room graph without entering ``a``'s rooms; it is feasible exactly
    when one of those rooms holds a ``b`` cell or is one move from one (the room graph
    for a room or floor ``b``, the ``b`` cell's six moves for a cell);
  - ``!a U b`` with ``a`` a cell: when ``a``'s free neighbours are connected to each other
    within the 5 x 5 x 5 box around it without ``a``, taking ``a`` out disconnects nothing
    (a path through ``a`` detours inside the box), and ``b`` (another place, so a cell
    other than ``a``) is reached; otherwise the draw is decided by the exact search.

  The fewest moves are not computed (``optimal_length`` is ``None``).
- ``"auto"`` (default): ``"blocks"`` on generated grids of more than
  :data:`EXACT_SEARCH_CELLS` free cells, ``"exact"`` otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from apmdp.errors import InvalidArgumentError

__all__ = [
    "EXACT_SEARCH_CELLS",
    "FEASIBILITY_RULES",
    "HIGH_LEVELS",
    "LEVELS",
    "PAPER_TEMPLATES",
    "REFERENCE_TEMPLATES",
    "TEMPLATE_SETS",
    "BenchTask",
    "Proposition",
    "TaskSet",
    "generate_tasks",
    "taskset_from_json",
]

#: The paper's five templates.
PAPER_TEMPLATES: tuple[str, ...] = (
    "F a",
    "F (a & F b)",
    "F (a & F (b & F c))",
    "F a & F b",
    "!a U b",
)
#: The three templates the reference's experiment script actually draws from.
REFERENCE_TEMPLATES: tuple[str, ...] = PAPER_TEMPLATES[:3]
#: Template sets by name.
TEMPLATE_SETS: dict[str, tuple[str, ...]] = {
    "paper": PAPER_TEMPLATES,
    "reference": REFERENCE_TEMPLATES,
}
#: Proposition levels of the paper's protocol, and of its "high-level" variant.
LEVELS: tuple[int, ...] = (0, 1, 2)
HIGH_LEVELS: tuple[int, ...] = (1, 2)
_KIND = {0: "cell", 1: "room", 2: "floor"}
#: Above this many free cells, ``feasibility="auto"`` uses the ``"blocks"`` rule on
#: generated grids (the exact search then costs seconds to minutes per draw).
EXACT_SEARCH_CELLS = 20_000_000
#: The feasibility rules of :func:`generate_tasks` (see the module docstring).
FEASIBILITY_RULES = ("auto", "exact", "blocks")
_MONOTONE_OPS = frozenset({"ap", "&", "|", "F", "true"})


@dataclass(frozen=True)
class Proposition:
    """One template letter and the world proposition it stands for.

    Attributes:
        letter: the template's letter (``a``, ``b``, ``c``).
        name: the world's proposition (``cell_3_4_1``, ``room_7``, ``floor_2``).
        level: the level it was drawn at (0 cell, 1 room, 2 floor).
    """

    letter: str
    name: str
    level: int


@dataclass(frozen=True)
class BenchTask:
    """A benchmark task.

    Attributes:
        index: position in the task set (0-based); rows of a run are keyed by it.
        template: the template, over letters ``a``, ``b``, ``c``.
        formula: the task as LTL text over the world's propositions.
        propositions: the letters' propositions, in letter order.
        optimal_length: the fewest moves of any plan (from the exact search); ``None``
            when the task was drawn with the ``"blocks"`` feasibility rule.
    """

    index: int
    template: str
    formula: str
    propositions: tuple[Proposition, ...]
    optimal_length: int | None

    @property
    def min_level(self) -> int:
        """The lowest level among the task's propositions."""
        return min(p.level for p in self.propositions)

    def propositions_json(self) -> dict[str, dict[str, Any]]:
        """The propositions as ``{letter: {"name": ..., "level": ...}}``."""
        return {p.letter: {"name": p.name, "level": p.level} for p in self.propositions}


@dataclass
class TaskSet:
    """Generated tasks and how many draws were rejected on the way.

    Attributes:
        tasks: the tasks, in generation order.
        rejected_satisfied: draws dropped because the start cell already satisfies them.
        rejected_infeasible: draws dropped because no plan exists from the start.
        templates: the templates drawn from.
        levels: the proposition levels drawn from.
        feasibility: the rule that decided the draws, ``"exact"`` or ``"blocks"``.
    """

    tasks: list[BenchTask]
    rejected_satisfied: int = 0
    rejected_infeasible: int = 0
    templates: tuple[str, ...] = field(default_factory=tuple)
    levels: tuple[int, ...] = field(default_factory=tuple)
    feasibility: str = "exact"

    def to_json(self) -> dict[str, Any]:
        """The task set as JSON-compatible data (read back by :func:`taskset_from_json`)."""
        return {
            "templates": list(self.templates),
            "levels": list(self.levels),
            "rejected_satisfied": self.rejected_satisfied,
            "rejected_infeasible": self.rejected_infeasible,
            "feasibility": self.feasibility,
            "tasks": [
                {
                    "index": t.index,
                    "template": t.template,
                    "formula": t.formula,
                    "propositions": [[p.letter, p.name, p.level] for p in t.propositions],
                    "optimal_length": t.optimal_length,
                }
                for t in self.tasks
            ],
        }


def taskset_from_json(data: Any) -> TaskSet:
    """Read a task set written by :meth:`TaskSet.to_json`.

    Raises:
        InvalidArgumentError: the data is malformed (the message names the field).
    """
    try:
        tasks = [
            BenchTask(
                int(t["index"]),
                str(t["template"]),
                str(t["formula"]),
                tuple(Proposition(str(a), str(n), int(lv)) for a, n, lv in t["propositions"]),
                None if t["optimal_length"] is None else int(t["optimal_length"]),
            )
            for t in data["tasks"]
        ]
        return TaskSet(
            tasks=tasks,
            rejected_satisfied=int(data["rejected_satisfied"]),
            rejected_infeasible=int(data["rejected_infeasible"]),
            templates=tuple(str(t) for t in data["templates"]),
            levels=tuple(int(v) for v in data["levels"]),
            feasibility=str(data.get("feasibility", "exact")),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"malformed task set: {exc!r}") from None


def _templates(templates: str | Sequence[str]) -> tuple[str, ...]:
    from apmdp.ltl import parse

    if isinstance(templates, str):
        if templates not in TEMPLATE_SETS:
            raise InvalidArgumentError(
                f"templates is {templates!r}, expected one of {', '.join(TEMPLATE_SETS)} "
                "or a sequence of templates"
            )
        return TEMPLATE_SETS[templates]
    out = tuple(templates)
    if not out:
        raise InvalidArgumentError("templates is empty")
    for t in out:
        if not isinstance(t, str):
            raise InvalidArgumentError(f"template {t!r} is not LTL text")
        letters = parse(t).propositions
        if not letters:
            raise InvalidArgumentError(f"template {t!r} has no letters")
    return out


def _levels(levels: Sequence[int]) -> tuple[int, ...]:
    out = tuple(levels)
    if not out or any(isinstance(v, bool) or v not in _KIND for v in out):
        raise InvalidArgumentError(f"levels is {levels!r}, expected a non-empty subset of 0, 1, 2")
    return tuple(sorted(set(out)))


def _pool_size(world: Any, level: int) -> int:
    if level == 0:
        return int(world.n_cells)
    return len(world.rooms) if level == 1 else len(world.floors)


def _name(world: Any, level: int, k: int) -> str:
    if level == 0:
        x, y, z = world.cell_at(k)
        return f"cell_{x}_{y}_{z}"
    if level == 1:
        return f"room_{world.rooms[k]}"
    return f"floor_{world.floors[k]}"


def draw_propositions(
    world: Any, letters: Sequence[str], levels: tuple[int, ...], rng: np.random.Generator
) -> tuple[Proposition, ...]:
    """Distinct random propositions of ``world`` for ``letters``, as the paper draws them.

    Each letter's level is uniform over those of ``levels`` with names left, then the name
    is uniform among that level's cells, rooms or floors.

    Raises:
        InvalidArgumentError: the levels hold fewer names than there are letters.
    """
    used: dict[int, set[int]] = {lv: set() for lv in levels}
    out: list[Proposition] = []
    for letter in letters:
        open_levels = [lv for lv in levels if len(used[lv]) < _pool_size(world, lv)]
        if not open_levels:
            raise InvalidArgumentError(
                f"world {world.name!r} has too few propositions at levels {levels} "
                f"for {len(letters)} distinct letters"
            )
        level = open_levels[int(rng.integers(len(open_levels)))]
        size = _pool_size(world, level)
        while True:
            k = int(rng.integers(size))
            if k not in used[level]:
                break
        used[level].add(k)
        out.append(Proposition(letter, _name(world, level, k), level))
    return tuple(out)


def generate_tasks(
    world: Any,
    n: int,
    *,
    seed: int | np.random.Generator | None = None,
    templates: str | Sequence[str] = "paper",
    levels: Sequence[int] = LEVELS,
    max_draws: int | None = None,
    feasibility: str = "auto",
) -> TaskSet:
    """Draw ``n`` random tasks with the paper's protocol.

    Args:
        world: the world the tasks are for (propositions and the start cell).
        n: the number of tasks.
        seed: an int, a numpy Generator or ``None`` (fresh entropy).
        templates: ``"paper"`` (the five templates), ``"reference"`` (the three the
            reference's script uses) or a sequence of templates over letters.
        levels: the levels to draw propositions from: :data:`LEVELS`, or
            :data:`HIGH_LEVELS` for the paper's high-level variant (rooms and floors only).
        max_draws: give up after this many draws (default ``100 * n + 100``).
        feasibility: how draws are decided: ``"exact"``, ``"blocks"`` (generated grids
            only) or ``"auto"`` (see the module docstring).

    Returns:
        The :class:`TaskSet`.

    Raises:
        InvalidArgumentError: a bad ``n``, template set, level set, seed or feasibility
            rule (``"blocks"`` on a world that is not a generated grid), or no ``n``
            acceptable tasks within ``max_draws`` draws.
    """
    from apmdp.bench.feasibility import feasibility as exact_feasibility
    from apmdp.ltl import parse, prop

    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InvalidArgumentError(f"n is {n!r}, expected a positive int")
    if not (seed is None or isinstance(seed, np.random.Generator)) and (
        isinstance(seed, bool) or not isinstance(seed, int | np.integer)
    ):
        raise InvalidArgumentError(f"seed is {seed!r}, expected an int, a Generator or None")
    temps = _templates(templates)
    levs = _levels(levels)
    rule = _rule(world, feasibility)
    rng = np.random.default_rng(seed)
    limit = 100 * n + 100 if max_draws is None else int(max_draws)
    parsed = [parse(t) for t in temps]
    out = TaskSet(tasks=[], templates=temps, levels=levs, feasibility=rule)
    draws = 0
    while len(out.tasks) < n:
        if draws >= limit:
            raise InvalidArgumentError(
                f"only {len(out.tasks)} of {n} acceptable tasks in {limit} draws on world "
                f"{world.name!r} ({out.rejected_satisfied} satisfied at the start, "
                f"{out.rejected_infeasible} infeasible)"
            )
        draws += 1
        i = int(rng.integers(len(temps)))
        letters = sorted(parsed[i].propositions)
        props = draw_propositions(world, letters, levs, rng)
        formula = parsed[i].substitute({p.letter: prop(p.name) for p in props})
        status = None if rule == "exact" else blocks_feasibility(world, formula)
        length = None
        if status is None:
            feas = exact_feasibility(world, formula)
            status = "feasible" if feas.status == "feasible" and feas.length else feas.status
            length = feas.length if rule == "exact" else None
        if status == "satisfied":
            out.rejected_satisfied += 1
            continue
        if status != "feasible":
            out.rejected_infeasible += 1
            continue
        out.tasks.append(BenchTask(len(out.tasks), temps[i], str(formula), props, length))
    return out


def _rule(world: Any, feasibility: str) -> str:
    if not isinstance(feasibility, str) or feasibility not in FEASIBILITY_RULES:
        raise InvalidArgumentError(
            f"feasibility is {feasibility!r}, expected one of {', '.join(FEASIBILITY_RULES)}"
        )
    generated = getattr(world, "_recipe", None) is not None
    if feasibility == "blocks" and not generated:
        raise InvalidArgumentError(
            f"feasibility 'blocks' needs a generated grid (apmdp.worlds.grid); world "
            f"{world.name!r} is not one"
        )
    if feasibility == "auto":
        return "blocks" if generated and int(world.n_cells) > EXACT_SEARCH_CELLS else "exact"
    return feasibility


def blocks_feasibility(world: Any, formula: Any) -> str | None:
    """The ``"blocks"`` rule on a generated grid (see the module docstring).

    Args:
        world: a generated grid (connected, every room connected).
        formula: a :class:`~apmdp.ltl.Formula` over the world's propositions.

    Returns:
        ``"satisfied"``, ``"feasible"`` or ``"infeasible"``; ``None`` when the rule does
        not decide the formula (the caller then runs the exact search).
    """
    from apmdp.ltl import to_automaton

    props = sorted(formula.propositions)
    layout = world.letter_layout(props)
    automaton = to_automaton(formula, list(layout.letters))
    delta = np.asarray(automaton.delta)
    start = world.start_index
    q = int(delta[automaton.initial, int(layout.letter_of([start], world.room_index)[0])])
    if q == automaton.accepting:
        return "satisfied"
    if automaton.rejecting is not None and q == automaton.rejecting:
        return "infeasible"
    if all(f.op in _MONOTONE_OPS for f in formula.subformulas()):
        seen, todo = {q}, [q]
        while todo:
            for nxt in set(delta[todo.pop()].tolist()) - seen:
                seen.add(nxt)
                todo.append(nxt)
        return "feasible" if automaton.accepting in seen else "infeasible"
    a, b = formula.args if formula.op == "U" else (None, None)
    if a is None or b is None or a.op != "!" or a.args[0].op != "ap" or b.op != "ap":
        return None
    avoid, goal = str(a.args[0].name), str(b.name)
    kind = world._resolve(avoid)[0]
    if kind == "cell":
        gkind, k = world._resolve(goal)
        sizes = {"room": world.room_sizes, "floor": world.floor_sizes}.get(gkind)
        other = gkind == "cell" or (sizes is not None and int(sizes[k]) >= 2)
        cut = not _bypassable(world, world.index_of(_cell_of(avoid)))
        return None if cut or not other else "feasible"
    if kind not in ("room", "floor"):
        return None
    return "feasible" if _reaches_avoiding(world, avoid, goal) else "infeasible"


def _cell_of(name: str) -> tuple[int, int, int]:
    x, y, z = (int(v) for v in name.split("_")[1:4])
    return x, y, z


def _rooms_of(world: Any, name: str) -> np.ndarray:
    """The rooms of a room or floor proposition, as a bool mask over the rooms."""
    kind, k = world._resolve(name)
    if kind == "room":
        out = np.zeros(len(world.rooms), dtype=bool)
        out[k] = True
        return out
    return np.asarray(world.room_floor_index) == k


def _reaches_avoiding(world: Any, avoid: str, goal: str) -> bool:
    """Whether a ``goal`` cell is reached from the start through cells outside ``avoid``.

    ``avoid`` is a room or floor, the start lies outside it; rooms are connected.
    """
    graph = world.room_graph()
    blocked = _rooms_of(world, avoid)
    edges = np.asarray(graph.edges)
    open_edge = ~blocked[edges[:, 0]] & ~blocked[edges[:, 1]]
    src, dst = edges[open_edge, 0], edges[open_edge, 1]
    order = np.argsort(src, kind="stable")
    src, dst = src[order], dst[order]
    ptr = np.searchsorted(src, np.arange(len(world.rooms) + 1))
    room0 = int(world.room_index[world.start_index])
    reach = np.zeros(len(world.rooms), dtype=bool)
    reach[room0] = True
    frontier = np.array([room0])
    while frontier.size:
        nxt = np.concatenate([dst[ptr[r] : ptr[r + 1]] for r in frontier.tolist()])
        nxt = np.unique(nxt[~reach[nxt]])
        reach[nxt] = True
        frontier = nxt
    kind, _ = world._resolve(goal)
    if kind == "cell":
        cell = _cell_of(goal)
        near = [world.index_of(world.step(cell, a)) for a in range(6)]
        return bool(reach[world.room_index[np.array(near)]].any())
    goal_rooms = _rooms_of(world, goal)
    if (goal_rooms & reach).any():
        return True
    touch = reach[edges[:, 0]] & goal_rooms[edges[:, 1]]
    return bool(touch.any())


def _bypassable(world: Any, cell: int) -> bool:
    """Whether the free neighbours of ``cell`` connect within its 5x5x5 box without it."""
    x, y, z = world.cell_at(cell)
    box = [
        (i, j, k)
        for k in range(z - 2, z + 3)
        for j in range(y - 2, y + 3)
        for i in range(x - 2, x + 3)
        if (i, j, k) != (x, y, z) and world.is_free((i, j, k))
    ]
    inside = set(box)
    nbrs = {world.step((x, y, z), a) for a in range(6)} - {(x, y, z)}
    if not nbrs:
        return True
    first = next(iter(nbrs))
    seen, todo = {first}, [first]
    while todo:
        c = todo.pop()
        for a in range(6):
            d = world.step(c, a)
            if d in inside and d not in seen:
                seen.add(d)
                todo.append(d)
    return nbrs <= seen
