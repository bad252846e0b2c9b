"""``apmdp plan``: from an English command (or LTL) to a checked plan, as text or JSON.

The JSON document (``--json``) is the interface for other planners and tools; its schema
is :data:`SCHEMA` (``"apmdp.plan/2"``) and is documented in the README. Fields are only
ever added under the same schema name, never renamed or removed; a change of meaning gets a
new name (``/2``: ``stats.seconds.translate`` is the translation, the automaton's time is
``stats.seconds.automaton``).

Exit status: 0 when solved, 1 when the task is infeasible, unsupported or over budget (one
line on stderr says why; ``--json`` still prints the document), 2 on bad input (unknown
world or name, a formula that does not parse, a picture that cannot be written, ...; one
line on stderr). Pictures are written after the plan is printed, so a picture that fails
loses nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from apmdp._messages import one_line, quote
from apmdp.errors import (
    ApmdpError,
    CoverageError,
    InvalidArgumentError,
    TranslationError,
)

if TYPE_CHECKING:
    from apmdp.env.world import World
    from apmdp.ltl import Formula, PlanningAutomaton
    from apmdp.plan import PlanResult

__all__ = [
    "SCHEMA",
    "TaskSource",
    "add_command",
    "add_planner_arguments",
    "format_moves",
    "plan_document",
    "planner_options",
    "refused",
    "register_plan",
    "resolve_task",
    "resolve_world",
    "write_outputs",
    "writing",
]

Subparsers = Any

#: The name and version of the ``--json`` schema.
SCHEMA = "apmdp.plan/2"


# -- shared by plan, fly, world and automaton ------------------------------------------------
def resolve_world(spec: str) -> World:
    """A world named on the command line (the same specs as ``apmdp bench``).

    Args:
        spec: ``e1``, ``e2``, ``drone``, a generated grid ``grid:RXxRYxF:S[:CONNECTION]``
            or the path of a ``.toml`` / ``.json`` world file.

    Returns:
        The world.

    Raises:
        InvalidArgumentError: If it is none of these.
        WorldError: If the grid parameters or the world file are bad.
    """
    from apmdp.bench.worldspec import load_world

    return load_world(spec)


def slip_probability(text: str) -> float:
    """The value of ``--slip`` (plan, fly, bench): a number.

    Its range, [0, 2/3), is checked where it is used, and the error names the value.

    Raises:
        argparse.ArgumentTypeError: If ``text`` is not a number.
    """
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{quote(text)} is not a number (a slip probability in [0, 2/3))"
        ) from None


@contextlib.contextmanager
def writing(path: Path | str) -> Iterator[None]:
    """Turn an OS error while writing ``path`` into an :class:`InvalidArgumentError`.

    Raises:
        InvalidArgumentError: Naming the file and the reason (a missing permission, ...).
    """
    try:
        yield
    except OSError as exc:
        raise InvalidArgumentError(f"cannot write {quote(path)}: {exc.strerror or exc}") from None


#: An output file of a command: its path and the function that writes it.
Output = tuple[Path, Callable[[], None]]


def write_outputs(outputs: Sequence[Output], *, notes_to_stderr: bool) -> int:
    """Write a command's files after its result was printed, so a failed file loses nothing.

    Each file is tried; a success prints ``wrote PATH``, a failure one line
    ``apmdp: error: cannot write ...`` on stderr.

    Args:
        outputs: The files, in order.
        notes_to_stderr: Print the ``wrote`` lines on stderr (stdout holds JSON or DOT).

    Returns:
        0 when every file was written, 2 when one was not.
    """
    status = 0
    for path, write in outputs:
        try:
            with writing(path):
                write()
        except ApmdpError as exc:
            with contextlib.suppress(OSError, ValueError):
                sys.stdout.flush()  # the result first, then the error, on a terminal too
            print(f"apmdp: error: {one_line(exc)}", file=sys.stderr)
            status = 2
            continue
        print(f"wrote {path}", file=sys.stderr if notes_to_stderr else sys.stdout)
    return status


def parse_cell(text: str | None, what: str = "--start") -> tuple[int, int, int] | None:
    """Parse ``"x,y,z"`` into a cell.

    Raises:
        InvalidArgumentError: If it is not three integers.
    """
    if text is None:
        return None
    parts = [p.strip() for p in text.replace(" ", ",").split(",") if p.strip()]
    try:
        values = [int(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3:
        raise InvalidArgumentError(f"{what} {quote(text)} is not a cell x,y,z (three integers)")
    return values[0], values[1], values[2]


@dataclass(frozen=True)
class TaskSource:
    """Where a task came from: the command and its translation, or the user's LTL.

    Attributes:
        command: The English command, or None for ``--ltl``.
        formula: The formula (parsed once; ``str`` prints it in Spot syntax).
        lifted_sentence: The lifted command (placeholders ``#k``), or None.
        lifted_formula: The model's lifted output, or None.
        referents: ``referents[k]`` is the proposition of placeholder ``#k``.
        model_formula: The translation as the model wrote it (corpus token syntax).
        seconds: Seconds the translation of the command took (``seconds.translate``;
            model loading excluded), 0 for ``--ltl``.
        understood_as: The task read back in plain English (None outside the fragment
            that reads back), shown before anything is planned.
        sketch: The task sketch the formula was composed from (sketch models), or None.
        load_seconds: Seconds loading the language model took (``seconds.load_model``;
            about 0 when it was already loaded in this process), 0 for ``--ltl``.
    """

    command: str | None
    formula: Formula
    lifted_sentence: str | None = None
    lifted_formula: str | None = None
    referents: tuple[str, ...] = ()
    model_formula: str | None = None
    seconds: float = 0.0
    understood_as: str | None = None
    sketch: str | None = None
    load_seconds: float = 0.0

    def phase_seconds(self) -> dict[str, float]:
        """The translation's phases, as ``stats.seconds`` reports them (none for ``--ltl``).

        Returns:
            ``{"load_model": ..., "translate": ...}`` for a command, else ``{}``.
        """
        if self.command is None:
            return {}
        return {"load_model": self.load_seconds, "translate": self.seconds}

    def translation_dict(self) -> dict[str, Any] | None:
        """The translation part of the JSON document (None for ``--ltl``)."""
        if self.command is None:
            return None
        return {
            "model_formula": self.model_formula,
            "lifted_sentence": self.lifted_sentence,
            "lifted_formula": self.lifted_formula,
            "grounding": {f"#{k}": name for k, name in enumerate(self.referents)},
            "sketch": self.sketch,
            # the sum of stats.seconds.load_model and stats.seconds.translate
            "seconds": self.load_seconds + self.seconds,
        }


def refused(exc: CoverageError) -> int:
    """Report a command that cannot be represented exactly: one line, status 1.

    Args:
        exc: The refusal, naming the words that could not be placed.

    Returns:
        The exit status (1: no plan, nothing was planned).
    """
    print(f"apmdp: refused: {one_line(exc)}", file=sys.stderr)
    return 1


def resolve_task(
    command: str | None, ltl_text: str | None, world: World, model: str | None
) -> TaskSource:
    """Turn the command or ``--ltl`` into a formula over the world's names (parsed once).

    Args:
        command: The English command (translated by the language model), or None.
        ltl_text: LTL text, or None.
        world: The world, whose place names are the only referents the translation may use.
        model: A model checkpoint, or None for the shipped default.

    Returns:
        The :class:`TaskSource`.

    Raises:
        InvalidArgumentError: If neither or both of command and LTL are given.
        ParseError: If the LTL text does not parse.
        TranslationError: If the command cannot be translated.
    """
    from apmdp import ltl

    if (command is None) == (ltl_text is None):
        raise InvalidArgumentError("give either a command or --ltl FORMULA (exactly one)")
    if ltl_text is not None:
        from apmdp.lang.sketch import read_back

        formula = ltl.parse(ltl_text)
        return TaskSource(None, formula, understood_as=read_back(str(formula)))
    from apmdp.lang import load_model

    assert command is not None
    names = sorted(world.places)
    if not names:
        raise TranslationError(
            f"world {quote(world.name)} has no named places to ground {quote(command)}; give --ltl"
        )
    t0 = time.perf_counter()
    translator = load_model(model)
    t1 = time.perf_counter()
    t = translator.translate(command, propositions=names)
    seconds = time.perf_counter() - t1
    return TaskSource(
        command,
        t.ltl,
        t.lifted_sentence,
        t.lifted_formula,
        tuple(t.referents),
        t.formula,
        seconds,
        t.understood_as,
        t.sketch,
        t1 - t0,
    )


def world_summary(world: World) -> dict[str, Any]:
    """The world part of the JSON document."""
    return {
        "name": world.name,
        "shape": list(world.shape),
        "cells": int(world.n_cells),
        "rooms": len(world.rooms),
        "floors": len(world.floors),
        "start": list(world.start),
        "slip": float(world.slip),
    }


def format_moves(cells: list[tuple[int, int, int]], actions: list[str]) -> list[str]:
    """The moves of a plan as runs: ``"east x4 -> (5, 1, 1)"``.

    Args:
        cells: The plan's cells from the start.
        actions: Its actions.

    Returns:
        One line per run of equal actions.
    """
    out = []
    i = 0
    while i < len(actions):
        j = i
        while j + 1 < len(actions) and actions[j + 1] == actions[i]:
            j += 1
        n = j - i + 1
        out.append(f"{actions[i]}{f' x{n}' if n > 1 else ''} -> {tuple(cells[j + 1])}")
        i = j + 1
    return out


def automaton_summary(automaton: PlanningAutomaton) -> dict[str, Any]:
    """The automaton part of the JSON document: states, edges and self-loops with guards."""
    return {
        "states": int(automaton.n_states),
        "letters": int(automaton.n_letters),
        "initial": int(automaton.initial),
        "accepting": int(automaton.accepting),
        "rejecting": None if automaton.rejecting is None else int(automaton.rejecting),
        "edges": [
            {"from": int(q), "to": int(q2), "guard": str(g)} for q, q2, g in automaton.edges()
        ],
        "self_loops": {
            str(q): str(g)
            for q in range(automaton.n_states)
            if (g := automaton.self_loop(q)) is not None
        },
    }


def task_automaton(
    world: World | None,
    formula: Formula | str,
    *,
    max_states: int | None = None,
    time_limit: float | None = None,
) -> PlanningAutomaton:
    """The planning automaton of a formula over the world's letters.

    With a world, the automaton of the task :func:`apmdp.task` builds (its letters read
    from the world's letter layout, no world-sized array).

    Args:
        world: The world, or None for every set of the formula's propositions.
        formula: The task (a formula, or LTL text).
        max_states: The translation's state budget (default: ``DEFAULT_MAX_STATES``).
        time_limit: Its time budget in seconds (default: ``DEFAULT_TIME_LIMIT``).

    Raises:
        UnknownPropositionError: The formula names a proposition the world lacks.
        AutomatonTooLargeError: Past a budget (``--max-states``, ``--time-limit``).
    """
    from apmdp import ltl
    from apmdp.plan.task import build_task

    f = ltl.parse(formula) if isinstance(formula, str) else formula
    states = ltl.DEFAULT_MAX_STATES if max_states is None else max_states
    seconds = ltl.DEFAULT_TIME_LIMIT if time_limit is None else time_limit
    if world is not None:
        return build_task(world, f, max_states=states, time_limit=seconds).automaton
    return ltl.to_automaton(f, None, max_states=states, time_limit=seconds)


def _positive_int(text: str) -> int:
    """An argparse type: a positive integer (at most 18 digits)."""
    digits = text.strip()
    if not (digits.isascii() and digits.isdigit() and len(digits) <= 18 and int(digits) >= 1):
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {quote(text)}")
    return int(digits)


def _seconds(text: str) -> float:
    """An argparse type: a finite number of seconds >= 0."""
    import math

    try:
        value = float(text) if len(text) <= 40 else math.nan
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected seconds (a number >= 0), got {quote(text)}")
    return value


def budget_options(args: argparse.Namespace) -> dict[str, Any]:
    """The budget options given (``--max-states``, ``--time-limit``) as keyword arguments."""
    given = {"max_states": args.max_states, "time_limit": args.time_limit}
    return {k: v for k, v in given.items() if v is not None}


def add_budget_arguments(p: argparse.ArgumentParser) -> None:
    """``--max-states`` and ``--time-limit``: the automaton translation's budget."""
    from apmdp.ltl import DEFAULT_MAX_STATES, DEFAULT_TIME_LIMIT

    p.add_argument(
        "--max-states",
        type=_positive_int,
        metavar="N",
        help=f"most automaton states the translation may build (default {DEFAULT_MAX_STATES})",
    )
    p.add_argument(
        "--time-limit",
        type=_seconds,
        metavar="SECONDS",
        help=f"most seconds the automaton may take to build (default {DEFAULT_TIME_LIMIT:g})",
    )


# -- apmdp plan ------------------------------------------------------------------------------
def plan_document(source: TaskSource, world: World, result: PlanResult) -> dict[str, Any]:
    """The ``--json`` document of one ``apmdp plan`` run (schema :data:`SCHEMA`).

    It only renders: the automaton is ``result.task``'s, the check ``result.check`` (run
    once, by :func:`apmdp.plan`), the method, objective and start the result's.

    Args:
        source: The task's source.
        world: The world.
        result: The :class:`apmdp.PlanResult`.

    Returns:
        The document (JSON-compatible).
    """
    automaton = None if result.task is None else result.task.automaton
    report = result.check
    data = result.to_dict()
    return {
        "schema": SCHEMA,
        "command": source.command,
        "translation": source.translation_dict(),
        "formula": str(source.formula),
        "understood_as": source.understood_as,
        "world": world_summary(world),
        "method": result.stats.method,
        "objective": result.stats.objective,
        "start": list(result.cells[0]),
        "automaton": None if automaton is None else automaton_summary(automaton),
        "status": data["status"],
        "length": data["length"],
        "actions": data["actions"],
        "cells": data["cells"],
        "automaton_states": data["automaton_states"],
        "expected_steps": data["expected_steps"],
        "success_probability": data["success_probability"],
        "check": bool(report is not None and report.ok),
        "check_reason": (
            "no plan to check"
            if report is None
            else (
                report.reason or "the moves replay in the world and the formula holds on the trace"
            )
        ),
        "note": result.stats.note,
        "stats": data["stats"],
    }


def _policy_line(probability: float, expected: float | None) -> str:
    """The ``policy`` line of a slippery plan: what its exact evaluation found."""
    if expected is not None:
        return f"completes the task with probability 1 (exact), expected {expected:.4f} moves"
    from apmdp.plan.evaluate import format_probability

    p = format_probability(probability)
    return f"RISKY: completes the task with probability {p} < 1 (exact)"


def _optimum_line(opt: dict[str, Any]) -> str:
    """The ``optimum`` line: P-MDP's answer (``stats.optimum``) and the gap to it."""
    if opt["status"] != "solved":
        return f"P-MDP: {opt['status']}"
    parts = []
    if opt["expected_steps"] is not None:
        parts.append(f"expected {opt['expected_steps']:.4f} moves")
    if opt["success_probability"] is not None:
        from apmdp.plan.evaluate import format_probability

        parts.append(f"success probability {format_probability(opt['success_probability'])}")
    if opt["gap"] is not None:
        parts.append(f"this plan's gap to it {100 * opt['gap']:.2f} %")
    return "P-MDP: " + ", ".join(parts)


def _print_text(doc: dict[str, Any], out: Any) -> None:
    def line(key: str, value: str) -> None:
        print(f"{key:<11} {value}", file=out)

    tr = doc["translation"]
    if tr is not None:
        line("command", doc["command"])
        line("lifted", f"{tr['lifted_sentence']}  ->  {tr['lifted_formula']}")
        grounding = ", ".join(f"{k} = {v}" for k, v in tr["grounding"].items())
        line("grounding", grounding or "(none)")
    line("formula", doc["formula"])
    if doc["understood_as"] is not None:
        line("understood", doc["understood_as"])
    w = doc["world"]
    line(
        "world",
        f"{w['name']}: {'x'.join(map(str, w['shape']))} grid, {w['cells']} cells, "
        f"{w['rooms']} rooms, {w['floors']} floors; start {tuple(doc['start'])}",
    )
    a = doc["automaton"]
    if a is None:
        line("automaton", "not built: it passed its budget (see plan)")
    else:
        rej = "none" if a["rejecting"] is None else a["rejecting"]
        line(
            "automaton",
            f"{a['states']} states over {a['letters']} letters; initial {a['initial']}, "
            f"accepting {a['accepting']}, rejecting {rej}",
        )
        for e in a["edges"]:
            print(f"{'':<13}{e['from']} -> {e['to']}  {e['guard']}", file=out)
    st = doc["stats"]
    if doc["status"] == "solved":
        n = doc["length"]
        line("plan", f"{n} move{'s' if n != 1 else ''} ({doc['method']}, {doc['objective']})")
        cells = [tuple(c) for c in doc["cells"]]
        print(f"{'':<13}start {cells[0]}", file=out)
        for m in format_moves(cells, doc["actions"]):
            print(f"{'':<13}{m}", file=out)
        if not doc["actions"]:
            print(f"{'':<13}(the start already satisfies the task)", file=out)
        line("check", "passed: " + doc["check_reason"] if doc["check"] else doc["check_reason"])
        if doc["success_probability"] is not None:
            line("policy", _policy_line(doc["success_probability"], doc["expected_steps"]))
    else:
        line("plan", f"{doc['status']}: {doc['note']}")
    if st["optimum"] is not None:
        line("optimum", _optimum_line(st["optimum"]))
    secs = st["seconds"]
    phases = ", ".join(f"{k} {v * 1000:.1f} ms" for k, v in secs.items() if k != "total")
    line("stats", f"{secs.get('total', 0.0) * 1000:.1f} ms ({phases})")
    print(
        f"{'':<13}backups {st['backups']} (paper count {st['backups_paper']}), "
        f"{st['solves']} solves, {st['sweeps']} sweeps",
        file=out,
    )
    if st["levels_used"]:
        levels = ", ".join(f"level {k}: {v}" for k, v in sorted(st["levels_used"].items()))
        paths = f"; automaton paths {len(st['paths'])} tried of {st['paths_total']}"
        print(f"{'':<13}sub-problems {levels}{paths}", file=out)
    for fb in st["fallbacks"]:
        print(f"{'':<13}fallback: {fb}", file=out)


def _pictures(args: argparse.Namespace, world: World, doc: dict[str, Any]) -> list[Output]:
    cells = [tuple(c) for c in doc["cells"]] if doc["status"] == "solved" else None
    title = f"{world.name}: {doc['formula']}"
    outputs: list[Output] = []
    if args.png:

        def png() -> None:
            from apmdp.viz.png import save_png

            save_png(world, args.png, cells=cells, title=title)

        outputs.append((args.png, png))
    if args.html:

        def html() -> None:
            from apmdp.viz.html import save_html

            save_html(
                world,
                args.html,
                cells=cells,
                actions=doc["actions"],
                title=title,
                formula=doc["formula"],
                command=doc["command"],
            )

        outputs.append((args.html, html))
    return outputs


def _cmd_plan(args: argparse.Namespace) -> int:
    import json

    from apmdp.plan import plan

    world = resolve_world(args.world)
    start = parse_cell(args.start) or tuple(world.start)
    if not world.is_free(start):
        world.index_of(start)  # raises CellError naming the cell
    try:
        source = resolve_task(args.command, args.ltl, world, args.model)
    except CoverageError as exc:
        # part of the command cannot be represented: plan nothing rather than a lesser task
        return refused(exc)
    # one call builds the task (a budget is a result: exit 1 with the document), plans
    # and checks; what follows only renders
    result = plan(
        world,
        source.formula,
        start=start,
        slip=args.slip,
        optimum=args.optimum,
        **planner_options(args),
        **budget_options(args),
    )
    # the translation's phases first, in the one place both outputs read them from
    phases = source.phase_seconds()
    secs = result.stats.seconds
    result.stats.seconds = {
        **phases,
        **{k: v for k, v in secs.items() if k != "total"},
        "total": secs.get("total", 0.0) + sum(phases.values()),
    }
    doc = plan_document(source, world, result)
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        _print_text(doc, sys.stdout)
    # the pictures after the plan: a picture that cannot be written loses nothing printed
    pictures = write_outputs(_pictures(args, world, doc), notes_to_stderr=args.json)
    if not result.solved:
        print(f"apmdp: {doc['status']}: {one_line(doc['note'] or 'no plan')}", file=sys.stderr)
        return pictures or 1
    return pictures


def add_task_arguments(p: argparse.ArgumentParser, *, default_world: str) -> None:
    """The task options shared by ``plan`` and ``fly``."""
    p.add_argument("command", nargs="?", help='the English command, e.g. "go to the red room"')
    p.add_argument("--ltl", metavar="FORMULA", help="an LTL formula instead of a command")
    p.add_argument(
        "--world",
        default=default_world,
        help=f"e1, e2, drone, grid:RXxRYxF:S or a world file (.toml/.json); "
        f"default {default_world}",
    )
    p.add_argument("--model", help="language model checkpoint (default: the shipped model)")
    p.add_argument("--start", metavar="X,Y,Z", help="start cell (default: the world's)")


def add_command(
    sub: Subparsers, name: str, summary: str, description: str
) -> argparse.ArgumentParser:
    """A subcommand's parser: ``summary`` in ``apmdp --help``, ``description`` in its own."""
    parser: argparse.ArgumentParser = sub.add_parser(name, help=summary, description=description)
    return parser


def add_planner_arguments(p: argparse.ArgumentParser) -> None:
    """``--method`` and ``--objective``: the choices of :mod:`apmdp.plan.options`."""
    from apmdp.plan.options import Method, Objective

    p.add_argument("--method", choices=[m.value for m in Method], default=Method.APMDP.value)
    p.add_argument(
        "--objective", choices=[o.value for o in Objective], default=Objective.STEPS.value
    )


def planner_options(args: argparse.Namespace) -> dict[str, Any]:
    """The planner options given (``--method``, ``--objective``) as keyword arguments."""
    return {"method": args.method, "objective": args.objective}


def register_plan(sub: Subparsers) -> None:
    """Register ``apmdp plan`` on ``sub``, the subparsers of the ``apmdp`` parser."""
    p = add_command(
        sub,
        "plan",
        "plan for an English command or an LTL task",
        "Translate a command (or take --ltl), build the planning automaton, plan, check the "
        "plan independently and report. Exit status: 0 solved, 1 no plan, 2 bad input.",
    )
    add_task_arguments(p, default_world="e1")
    add_planner_arguments(p)
    p.add_argument(
        "--slip",
        type=slip_probability,
        default=None,
        help="slip probability per move, in [0, 2/3) (default: the world's): the plan is a "
        "policy, evaluated exactly",
    )
    p.add_argument(
        "--optimum",
        action="store_true",
        help="also plan with P-MDP and show its answer (the optimum) and the gap beside this one",
    )
    p.add_argument("--json", action="store_true", help=f"print the {SCHEMA} JSON document")
    p.add_argument("--png", type=Path, metavar="FILE", help="draw the world and the plan (3D)")
    p.add_argument("--html", type=Path, metavar="FILE", help="write an interactive 3D view")
    add_budget_arguments(p)
    p.set_defaults(func=_cmd_plan)
