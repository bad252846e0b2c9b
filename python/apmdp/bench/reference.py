"""Replaying the reference's results file: our plan lengths and backups beside theirs.

The file (``shared/reference/ltl_amdp_results.csv``) has 105 rows: row 0 an E2 task, rows
1-104 E1 tasks; each gives a template and its propositions (``{letter: {level, value}}``:
level 0 a cell ``[x, y, z]``, 1 a room, 2 a floor), the three methods' plan lengths,
backups (sweeps x reachable states) and times. With ``objective="paper"`` (the default
here) our paper-compatible backup count is the one to hold against theirs.
"""

from __future__ import annotations

import csv
import io
import json
import os
import statistics
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from apmdp.bench.files import output_folder, write_json_atomic, write_text_atomic
from apmdp.errors import InvalidArgumentError

__all__ = ["REFERENCE_METHODS", "read_reference", "replay_reference"]

#: Our method name -> the reference file's column suffix.
REFERENCE_METHODS = {"apmdp": "apmdp", "apmdp-level0": "apmdp_level0", "pmdp": "pmdp"}
_COLUMNS = ("row", "env", "formula", "propositions")


def _name(letter: str, spec: Any, where: str) -> str:
    try:
        level, value = spec["level"], spec["value"]
        if level == 0:
            x, y, z = (int(v) for v in value)
            return f"cell_{x}_{y}_{z}"
        if level in (1, 2):
            return f"{'room' if level == 1 else 'floor'}_{int(value)}"
    except (KeyError, TypeError, ValueError):
        pass
    raise InvalidArgumentError(f"{where}: proposition {letter!r} has a bad spec {spec!r}")


def read_reference(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Read the reference's results file.

    Returns:
        One dict per row: ``row``, ``env`` (``"e1"``/``"e2"``), ``template``, ``formula``
        (LTL text over our proposition names), ``propositions`` (``{letter: name}``),
        ``all_high`` (every proposition a room or a floor) and per method ``len_<m>``,
        ``backups_<m>``, ``time_<m>`` (their numbers).

    Raises:
        InvalidArgumentError: a missing file or column, or a malformed value (named).
    """
    from apmdp.ltl import parse, prop

    p = Path(path)
    if not p.is_file():
        raise InvalidArgumentError(f"reference file {str(p)!r} does not exist")
    out = []
    with p.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        need = list(_COLUMNS) + [
            f"{k}_{v}" for v in REFERENCE_METHODS.values() for k in ("len", "backups", "time_s")
        ]
        missing = [c for c in need if c not in (reader.fieldnames or [])]
        if missing:
            raise InvalidArgumentError(f"{p}: missing columns {missing}")
        for i, r in enumerate(reader):
            where = f"{p}: line {i + 2}"
            try:
                specs = json.loads(r["propositions"])
                names = {k: _name(k, v, where) for k, v in specs.items()}
                formula = parse(r["formula"]).substitute({k: prop(n) for k, n in names.items()})
                row: dict[str, Any] = {
                    "row": int(r["row"]),
                    "env": r["env"].strip().lower(),
                    "template": r["formula"],
                    "formula": str(formula),
                    "propositions": names,
                    "all_high": all(v["level"] > 0 for v in specs.values()),
                }
                for ours, theirs in REFERENCE_METHODS.items():
                    row[f"len_{ours}"] = int(r[f"len_{theirs}"])
                    row[f"backups_{ours}"] = int(r[f"backups_{theirs}"])
                    row[f"time_{ours}"] = float(r[f"time_s_{theirs}"])
            except (ValueError, json.JSONDecodeError, AttributeError) as exc:
                raise InvalidArgumentError(f"{where}: malformed row ({exc})") from None
            out.append(row)
    return out


def _median(xs: list[float]) -> float | None:
    return statistics.median(xs) if xs else None


def replay_reference(
    path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    objective: str = "paper",
    rows: Sequence[int] | None = None,
    plan_options: Mapping[str, Any] | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Plan the reference's tasks with our three methods and compare.

    Args:
        path: the reference's results file.
        out_dir: where to write ``reference.csv``, ``reference.json`` and ``reference.md``
            (nothing is written when ``None``).
        objective: our planners' objective (``"paper"``: the reference's settings).
        rows: the row numbers to replay (default all).
        plan_options: further :func:`apmdp.plan` options for every method, e.g. the
            paper's level rule ``{"level_rule": "syntactic", "landmarks": False}``.
        progress: show a progress bar (only on a terminal).

    Returns:
        ``{"rows": [...], "summary": {...}}``: per row and method our length, backups
        (both counts) and seconds beside theirs; the summary counts equal lengths and, on
        the reference's first 100 E1 tasks, AP-MDP's wins and median AP/P backup ratios
        (ours with the paper count, and theirs).
    """
    from tqdm import tqdm  # type: ignore[import-untyped]

    import apmdp

    options = dict(plan_options or {})
    ref = read_reference(path)
    if rows is not None:
        wanted = set(rows)
        unknown = sorted(wanted - {r["row"] for r in ref})
        if unknown:
            raise InvalidArgumentError(f"rows {unknown} are not in {path}")
        ref = [r for r in ref if r["row"] in wanted]
    table = []
    bar = tqdm(ref, desc="reference", unit="task", disable=not progress or not sys.stderr.isatty())
    for r in bar:
        world = apmdp.worlds.get(r["env"])
        entry: dict[str, Any] = {k: r[k] for k in ("row", "env", "template", "formula")}
        entry["all_high"] = r["all_high"]
        for m in REFERENCE_METHODS:
            res = apmdp.plan.plan(world, r["formula"], method=m, objective=objective, **options)
            entry[m] = {
                "status": str(res.status),
                "length": res.length,
                "length_ref": r[f"len_{m}"],
                "backups": int(res.stats.backups),
                "backups_paper": int(res.stats.backups_paper),
                "backups_ref": r[f"backups_{m}"],
                "seconds": float(res.stats.seconds.get("total", 0.0)),
                "seconds_ref": r[f"time_{m}"],
            }
        table.append(entry)
    summary = _summary(table, objective, options)
    result = {"rows": table, "summary": summary}
    if out_dir is not None:
        out = output_folder(out_dir)
        write_json_atomic(out / "reference.json", result)
        write_text_atomic(out / "reference.csv", _csv(table))
        write_text_atomic(out / "reference.md", reference_markdown(result))
    return result


def _summary(table: list[dict[str, Any]], objective: str, options: Mapping[str, Any]) -> Any:
    out: dict[str, Any] = {"n_rows": len(table), "objective": objective, "plan_options": options}
    for m in REFERENCE_METHODS:
        out[f"equal_length_{m}"] = sum(e[m]["length"] == e[m]["length_ref"] for e in table)
        out[f"solved_{m}"] = sum(e[m]["status"] == "solved" for e in table)
    first = [e for e in table if 1 <= e["row"] <= 100]

    def ratios(key: str, high: bool = False) -> list[float]:
        return [
            e["apmdp"][key] / e["pmdp"][key]
            for e in first
            if e["pmdp"][key] > 0 and (e["all_high"] or not high)
        ]

    out["first_100_e1"] = {
        "n": len(first),
        "fewer_backups_paper_ours": sum(
            e["apmdp"]["backups_paper"] < e["pmdp"]["backups_paper"] for e in first
        ),
        "fewer_backups_ref": sum(
            e["apmdp"]["backups_ref"] < e["pmdp"]["backups_ref"] for e in first
        ),
        "median_ratio_paper_ours": _median(ratios("backups_paper")),
        "median_ratio_ref": _median(ratios("backups_ref")),
        "median_ratio_high_ours": _median(ratios("backups_paper", high=True)),
        "median_ratio_high_ref": _median(ratios("backups_ref", high=True)),
        "note": (
            "ratios over the tasks whose P-MDP count is > 0 (the reference's rows 31 and 56 "
            "are satisfied at the start: 0 vs 1 backups)"
        ),
    }
    return out


def _csv(table: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    cols = ["row", "env", "formula", "method", "status", "length", "length_ref"]
    cols += ["backups", "backups_paper", "backups_ref", "seconds", "seconds_ref"]
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for e in table:
        for m in REFERENCE_METHODS:
            d = e[m]
            w.writerow([e["row"], e["env"], e["formula"], m] + [d[c] for c in cols[4:]])
    return buf.getvalue()


def reference_markdown(result: Mapping[str, Any]) -> str:
    """The replay as Markdown: the summary, then one line per row."""
    s = result["summary"]
    f = s["first_100_e1"]
    lines = [
        f"# Reference replay: {s['n_rows']} tasks, objective `{s['objective']}`, "
        f"options {s['plan_options']}",
        "",
        "| method | solved | length equal to the reference's |",
        "|---|---:|---:|",
    ]
    for m in REFERENCE_METHODS:
        lines.append(f"| {m} | {s[f'solved_{m}']} | {s[f'equal_length_{m}']} |")

    def r3(v: float | None) -> str:
        return "-" if v is None else f"{v:.3f}"

    lines += [
        "",
        f"First {f['n']} E1 tasks: AP-MDP fewer backups (paper count) in "
        f"{f['fewer_backups_paper_ours']} (reference: {f['fewer_backups_ref']}); "
        f"median AP/P backup ratio {r3(f['median_ratio_paper_ours'])} (reference: "
        f"{r3(f['median_ratio_ref'])}); rooms/floors only {r3(f['median_ratio_high_ours'])} "
        f"(reference: {r3(f['median_ratio_high_ref'])}).",
        "",
        "| row | task | len AP / ref | len P / ref | backups AP / ref | backups AP-L0 / ref "
        "| backups P / ref |",
        "|---:|---|---:|---:|---:|---:|---:|",
    ]
    for e in result["rows"]:
        a, l0, p = e["apmdp"], e["apmdp-level0"], e["pmdp"]
        lines.append(
            f"| {e['row']} | `{e['formula']}` | {a['length']} / {a['length_ref']} "
            f"| {p['length']} / {p['length_ref']} | {a['backups_paper']} / {a['backups_ref']} "
            f"| {l0['backups_paper']} / {l0['backups_ref']} "
            f"| {p['backups_paper']} / {p['backups_ref']} |"
        )
    return "\n".join(lines) + "\n"
