"""``apmdp world`` and ``apmdp automaton``: look at worlds and planning automata.

- ``apmdp world list``: the built-in worlds.
- ``apmdp world show NAME|FILE [--png FILE] [--html FILE] [--json]``: sizes, rooms, floors,
  named places; pictures.
- ``apmdp automaton "LTL" [--world NAME|FILE] [--png FILE] [--dot FILE|-] [--json]``: the
  planning automaton with its guards, over the world's letters (default: every set of the
  formula's propositions).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from apmdp._messages import one_line
from apmdp.cli_plan import (
    Output,
    add_budget_arguments,
    automaton_summary,
    resolve_world,
    task_automaton,
    world_summary,
    write_outputs,
)
from apmdp.errors import AutomatonTooLargeError

__all__ = ["register_automaton", "register_world"]

Subparsers = Any


# -- apmdp world -----------------------------------------------------------------------------
def _world_document(world: Any) -> dict[str, Any]:
    places = {}
    for name in sorted(world.places):
        p = world.places[name]
        places[name] = {
            "rooms": list(p.rooms),
            "floors": list(p.floors),
            "cells": [list(c) for c in p.cells],
            "level": world.level(name),
        }
    return {
        **world_summary(world),
        "rooms_by_floor": {str(f): list(world.rooms_on_floor(f)) for f in world.floors},
        "places": places,
    }


def _cmd_world_show(args: argparse.Namespace) -> int:
    world = resolve_world(args.world)
    doc = _world_document(world)
    outputs: list[Output] = []
    if args.png:

        def png() -> None:
            from apmdp.viz.png import save_png

            save_png(world, args.png, title=f"world {world.name}")

        outputs.append((args.png, png))
    if args.html:

        def html() -> None:
            from apmdp.viz.html import save_html

            save_html(world, args.html, title=f"apmdp: world {world.name}")

        outputs.append((args.html, html))
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        print(
            f"world {doc['name']}: {'x'.join(map(str, doc['shape']))} grid, {doc['cells']} free "
            f"cells, {doc['rooms']} rooms, {doc['floors']} floors, start {tuple(doc['start'])}, "
            f"slip {doc['slip']}"
        )
        for f, rooms in doc["rooms_by_floor"].items():
            print(f"  floor {f}: rooms {', '.join(map(str, rooms))}")
        for name, p in doc["places"].items():
            what = []
            if p["rooms"]:
                what.append("rooms " + ", ".join(map(str, p["rooms"])))
            if p["floors"]:
                what.append("floors " + ", ".join(map(str, p["floors"])))
            if p["cells"]:
                what.append("cells " + ", ".join(str(tuple(c)) for c in p["cells"]))
            print(f"  {name}: {'; '.join(what)} (level {p['level']})")
    return write_outputs(outputs, notes_to_stderr=args.json)


def _cmd_world_list(args: argparse.Namespace) -> int:
    from apmdp import worlds

    for name in worlds.names():
        w = worlds.get(name)
        print(
            f"{name:<6} {'x'.join(map(str, w.shape))} grid, {w.n_cells} cells, "
            f"{len(w.rooms)} rooms, {len(w.floors)} floors"
        )
    return 0


def register_world(sub: Subparsers) -> None:
    """Register ``apmdp world list|show``.

    Args:
        sub: The subparsers of the ``apmdp`` parser.
    """
    p = sub.add_parser("world", help="list, describe and draw worlds")
    wsub = p.add_subparsers(dest="world_command", required=True, metavar="COMMAND")
    lst = wsub.add_parser("list", help="the built-in worlds")
    lst.set_defaults(func=_cmd_world_list)
    show = wsub.add_parser("show", help="describe a world; draw it with --png / --html")
    show.add_argument("world", help="e1, e2, drone, grid:RXxRYxF:S or a world file")
    show.add_argument("--png", type=Path, metavar="FILE", help="draw the world in 3D")
    show.add_argument("--html", type=Path, metavar="FILE", help="interactive 3D view")
    show.add_argument("--json", action="store_true", help="print the description as JSON")
    show.set_defaults(func=_cmd_world_show)


# -- apmdp automaton -------------------------------------------------------------------------
def _cmd_automaton(args: argparse.Namespace) -> int:
    from apmdp import ltl
    from apmdp._fileio import atomic_write_text

    formula = ltl.parse(args.formula)
    budget = {"max_states": args.max_states, "time_limit": args.time_limit}
    try:
        if args.world is not None:
            aut = task_automaton(resolve_world(args.world), formula, **budget)
        else:
            aut = task_automaton(None, formula, **budget)
    except AutomatonTooLargeError as exc:  # a budget, not bad input: exit 1
        if args.json:
            doc = {"formula": str(formula), "world": args.world, "status": "budget"}
            print(json.dumps({**doc, "note": str(exc)}, indent=1))
        print(f"apmdp: budget: {one_line(str(exc))}", file=sys.stderr)
        return 1
    doc = {"formula": str(formula), "world": args.world, "status": "built"}
    doc.update(automaton_summary(aut))
    doc["unsupported"] = aut.unsupported_reason
    outputs: list[Output] = []
    if args.png:

        def png() -> None:
            from apmdp.viz.automaton import save_automaton_png

            save_automaton_png(aut, args.png)

        outputs.append((args.png, png))
    dot_to_stdout = args.dot is not None and str(args.dot) == "-"
    if args.dot is not None and not dot_to_stdout:
        outputs.append((args.dot, lambda: atomic_write_text(args.dot, aut.to_dot())))
    if dot_to_stdout:
        print(aut.to_dot(), end="")
    elif args.json:
        print(json.dumps(doc, indent=1))
    else:
        rej = "none" if doc["rejecting"] is None else doc["rejecting"]
        over = f"world {args.world}" if args.world else "every set of its propositions"
        print(f"formula   {doc['formula']}")
        print(
            f"automaton {doc['states']} states over {doc['letters']} letters ({over}); "
            f"initial {doc['initial']}, accepting {doc['accepting']}, rejecting {rej}"
        )
        for q in range(doc["states"]):
            loop = doc["self_loops"].get(str(q))
            if loop is not None:
                print(f"          {q} -> {q}  {loop}")
            for e in doc["edges"]:
                if e["from"] == q:
                    print(f"          {q} -> {e['to']}  {e['guard']}")
        if doc["unsupported"]:
            print(f"note      the planners refuse this task: {doc['unsupported']}")
    return write_outputs(outputs, notes_to_stderr=args.json or dot_to_stdout)


def register_automaton(sub: Subparsers) -> None:
    """Register ``apmdp automaton``.

    Args:
        sub: The subparsers of the ``apmdp`` parser.
    """
    p = sub.add_parser("automaton", help="the planning automaton of an LTL formula")
    p.add_argument("formula", help='an LTL formula in Spot syntax, e.g. "!blue_room U landmark_1"')
    p.add_argument(
        "--world", help="build it over this world's letters (e1, e2, drone, grid:... or a file)"
    )
    p.add_argument("--png", type=Path, metavar="FILE", help="draw it with its guards")
    p.add_argument("--dot", type=Path, metavar="FILE", help="write Graphviz DOT ('-': stdout)")
    p.add_argument("--json", action="store_true", help="print states, edges and guards as JSON")
    add_budget_arguments(p)
    p.set_defaults(func=_cmd_automaton)
