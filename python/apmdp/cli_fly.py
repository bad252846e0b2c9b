"""``apmdp fly``: fly a command on the simulated drone.

With slip the slippery plan's policy is followed, wherever a slip carries the drone (no
re-plan; ``--replan``: slip-free plans, re-planned after each slip). Prints the policy's
exact success probability and expected moves, the trajectory step by step (slips and
re-plans marked) and the outcome; writes an animation with ``--gif`` or ``--html``. Exit
status: 0 when the task was done (and the flown trajectory passed the check), 1 when it
was not (violated by a slip, no plan, no action of the policy, step budget), 2 on bad
input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from apmdp.cli_plan import (
    Output,
    _policy_line,
    add_command,
    add_planner_arguments,
    add_task_arguments,
    parse_cell,
    planner_options,
    refused,
    resolve_task,
    resolve_world,
    slip_probability,
    write_outputs,
)
from apmdp.errors import CoverageError

__all__ = ["register_fly"]

Subparsers = Any


def _cmd_fly(args: argparse.Namespace) -> int:
    from apmdp.sim import fly, save_flight_html, save_gif
    from apmdp.sim.animate import step_text

    world = resolve_world(args.world)
    start = parse_cell(args.start)
    try:
        source = resolve_task(args.command, args.ltl, world, args.model)
    except CoverageError as exc:
        return refused(exc)
    flight = fly(
        world,
        source.formula,
        slip=args.slip,
        seed=args.seed,
        start=start,
        max_steps=args.max_steps,
        replan=args.replan,
        **planner_options(args),
    )
    outputs: list[Output] = []
    title = f"{world.name}: {source.command or source.formula}"
    if args.gif:
        outputs.append(
            (
                args.gif,
                lambda: save_gif(
                    world,
                    flight,
                    args.gif,
                    title=f"{title}  ({flight.outcome})",
                    progress=not args.quiet and sys.stderr.isatty(),
                ),
            )
        )
    if args.html:
        outputs.append(
            (args.html, lambda: save_flight_html(world, flight, args.html, command=source.command))
        )
    if args.json:
        doc = {
            "command": source.command,
            "translation": source.translation_dict(),
            "understood_as": source.understood_as,
            "world": world.name,
            "slip": world.slip if args.slip is None else args.slip,
            "seed": args.seed,
            "max_steps": args.max_steps,
            **flight.to_dict(),
        }
        print(json.dumps(doc, indent=1))
    else:
        if source.command is not None:
            print(f"command   {source.command}")
        print(f"formula   {source.formula}")
        if source.understood_as is not None:
            print(f"understood {source.understood_as}")
        slip = world.slip if args.slip is None else args.slip
        print(f"arena     {world.name}, slip {slip}, seed {args.seed}")
        if flight.mode == "policy" and flight.success_probability is not None:
            line = _policy_line(flight.success_probability, flight.expected_steps)
            print(f"policy    {line}; followed without re-planning")
        floors = {n for n in world.places if world.places[n].floors}
        for k, cell in enumerate(flight.cells):
            names = sorted(n for n in world.label(cell) if n in world.places and n not in floors)
            where = f"   [{', '.join(names)}]" if names else ""
            print(f"  {k:>3}  {step_text(flight, k)}{where}")
        n = len(flight.steps)
        summary = ", ".join(
            f"{k} {what}{'s' if k != 1 else ''}"
            for k, what in ((n, "move"), (flight.slips, "slip"), (flight.replans, "re-plan"))
        )
        checked = "; trajectory checked" if flight.checked else ""
        print(f"outcome   {flight.outcome}: {flight.reason} ({summary}){checked}")
    # the animations after the flight is printed: one that cannot be written loses nothing
    files = write_outputs(outputs, notes_to_stderr=args.json)
    if flight.outcome != "done":
        print(f"apmdp: flight {flight.outcome}: {flight.reason}", file=sys.stderr)
        return files or 1
    return files


def register_fly(sub: Subparsers) -> None:
    """Register ``apmdp fly`` on ``sub``, the subparsers of the ``apmdp`` parser."""
    p = add_command(
        sub,
        "fly",
        "fly a command on the simulated drone (slips, the slippery plan's policy)",
        "Plan, then execute step by step on a simulated drone. With slip the plan's policy "
        "over (cell, automaton state) is followed wherever a slip carries the drone, with no "
        "re-plan (--replan: slip-free plans, re-planned after each slip). Exit status: 0 "
        "done, 1 not done, 2 bad input.",
    )
    add_task_arguments(p, default_world="drone")
    add_planner_arguments(p)
    p.add_argument(
        "--slip",
        type=slip_probability,
        default=None,
        help="slip probability per move, in [0, 2/3) (default: the world's)",
    )
    p.add_argument("--seed", type=int, default=None, help="seed of the slips")
    p.add_argument("--max-steps", type=int, default=1000, help="step budget of the flight")
    p.add_argument(
        "--replan",
        action="store_true",
        help="with slip: fly slip-free plans and re-plan after each slip, instead of "
        "following the slippery plan's policy",
    )
    p.add_argument("--json", action="store_true", help="print the flight as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--gif", type=Path, metavar="FILE", help="write an animated GIF")
    p.add_argument("--html", type=Path, metavar="FILE", help="write an animated 3D view")
    p.set_defaults(func=_cmd_fly)
