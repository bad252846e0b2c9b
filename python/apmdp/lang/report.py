"""Evaluation reports: per-protocol accuracies, frequent errors, word-order cases.

A report is built from *job* records (one per model, training gold and protocol, as
written by ``benches/lang.py``) and written as JSON and Markdown, atomically.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from apmdp._fileio import atomic_write_text
from apmdp.lang.lifting import Lexicon
from apmdp.lang.translator import Example, make_target

__all__ = ["PROBES", "order_class", "render_markdown", "write_report"]

#: Word-order probes written for this project: each meaning phrased with its referents in
#: both orders of mention ("go to b after a" mentions b first). Not corpus lines.
PROBES: tuple[tuple[str, str], ...] = (
    ("go to the red room and then to landmark 1", "F ( red_room & F ( landmark_1 ) )"),
    ("go to landmark 1 after the red room", "F ( red_room & F ( landmark_1 ) )"),
    ("after visiting the red room , go to landmark 1", "F ( red_room & F ( landmark_1 ) )"),
    ("before you go to landmark 1 , go to the red room", "F ( red_room & F ( landmark_1 ) )"),
    ("go to landmark 1 through the red room", "F ( red_room & F ( landmark_1 ) )"),
    ("visit the blue room first , then the third floor", "F ( blue_room & F ( third_floor ) )"),
    (
        "go to the third floor , but visit the blue room first",
        "F ( blue_room & F ( third_floor ) )",
    ),
    ("avoid the green room until you reach landmark 2", "~ ( green_room ) U ( landmark_2 )"),
    ("until you reach landmark 2 , avoid the green room", "~ ( green_room ) U ( landmark_2 )"),
    ("go to landmark 2 without entering the green room first", "~ ( green_room ) U ( landmark_2 )"),
    ("go to the yellow room and avoid landmark 3", "F ( yellow_room ) & G ( ~ ( landmark_3 ) )"),
    ("avoid landmark 3 and go to the yellow room", "F ( yellow_room ) & G ( ~ ( landmark_3 ) )"),
    (
        "while avoiding landmark 3 , go to the yellow room",
        "F ( yellow_room ) & G ( ~ ( landmark_3 ) )",
    ),
    (
        "head to landmark 1 , staying on the second floor the whole time",
        "F ( landmark_1 ) & G ( second_floor )",
    ),
    ("keep to the second floor and head to landmark 1", "F ( landmark_1 ) & G ( second_floor )"),
    ("go to the orange room then the purple room", "F ( orange_room & F ( purple_room ) )"),
    ("go to the purple room after the orange room", "F ( orange_room & F ( purple_room ) )"),
    ("go to landmark 3 then go to the yellow room", "F ( landmark_3 & F ( yellow_room ) )"),
    (
        "go to the yellow room once you have been to landmark 3",
        "F ( landmark_3 & F ( yellow_room ) )",
    ),
)

_LEXICON = Lexicon()


def order_class(sentence: str, formula: str) -> str:
    """Whether a command mentions its referents in the order the formula uses them.

    Args:
        sentence: the command.
        formula: its gold formula.

    Returns:
        ``"reversed"`` when the formula's first proposition is not the first one mentioned
        (as in "go to b after a"), ``"in-order"`` otherwise, ``"unlifted"`` when the command
        does not name every proposition of the formula.
    """
    lifted = _LEXICON.lift(sentence)
    target = make_target(formula, Example(lifted.tokens, lifted.referents), lifted=True)
    atoms = [t.lstrip("~!") for t in target if t.lstrip("~!")[:1] == "#"]
    names = [t for t in target if t[:1].islower() and t not in ("true", "false")]
    if names:
        return "unlifted"
    return "reversed" if atoms and atoms[0] != "#0" else "in-order"


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def render_markdown(jobs: Sequence[dict[str, Any]]) -> str:
    """Render job records as a Markdown report.

    Args:
        jobs: the job records.

    Returns:
        The Markdown text.
    """
    lines = [
        "# Language grounding: evaluation report",
        "",
        "Semantic accuracy is `apmdp.ltl.equivalent` over the *world* alphabet (one floor, at "
        "most one room and one landmark at a time: the product's truth, the headline); "
        "`sem. all` compares over every subset of the propositions. Exact match compares "
        "token strings with the gold as written in the file.",
        "",
        "| job | model | trained on | protocol | folds | n | exact (intent) | semantic (intent) "
        "| sem. all (intent) | semantic, unambiguous commands | exact (written) "
        "| semantic (written) | train s/fold |",
        "| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for j in jobs:
        i, w = j["intent"], j["written"]
        lines.append(
            f"| {j['name']} | {j['model']} | {j['train_gold']} | {j['protocol']} "
            f"| {j.get('folds_run', 1)}/{j.get('folds_total', 1)} | {i['n']} "
            f"| {_pct(i['exact'])} | {_pct(i['semantic'])} | {_pct(i['semantic_all'])} "
            f"| {_pct(j.get('unambiguous', {}).get('semantic'))} "
            f"| {_pct(w['exact'])} | {_pct(w['semantic'])} | {j.get('train_seconds_mean', 0):.0f} |"
        )
    lines += [
        "",
        "## Coverage, refusals and speed",
        "",
        "A *coverage violation* is a formula that leaves out a place the command names, with "
        'no role that explains it (only the origin of "from A to B" may stay out). A '
        "*refusal* is a command the model will not translate because part of it cannot be "
        "represented (a place the world lacks, too many places, too long): it is scored as "
        "wrong, and `apmdp plan` plans nothing for it. Translation time is the median over "
        "the job's first 200 commands, one command per call, on a warm model.",
        "",
        "| job | data | n | semantic (intent) | refusals | coverage violations | ms / command |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for j in jobs:
        i = j["intent"]
        ms = j.get("translate_ms_median")
        lines.append(
            f"| {j['name']} | {j.get('data', 'corpus')} | {i['n']} | {_pct(i['semantic'])} "
            f"| {i.get('refusals', '-')} | {i.get('coverage_violations', '-')} "
            f"| {'-' if ms is None else f'{ms:.1f}'} |"
        )
    tagged = [j for j in jobs if j.get("by_tag")]
    if tagged:
        tags = sorted(
            {t for j in tagged for t in j["by_tag"]}, key=lambda t: (t.startswith("n="), t)
        )
        lines += [
            "",
            "## Hand-written compositional sets, by kind (semantic accuracy; n in brackets)",
            "",
            "| job | " + " | ".join(tags) + " |",
            "| --- |" + " ---: |" * len(tags),
        ]
        for j in tagged:
            cells = []
            for t in tags:
                got = j["by_tag"].get(t)
                cells.append("-" if got is None else f"{_pct(got['semantic'])} ({got['n']})")
            lines.append(f"| {j['name']} | " + " | ".join(cells) + " |")
    lines += ["", "## Word order (semantic accuracy, intent gold)", ""]
    lines += [
        "| job | in-order | reversed | unlifted | probes |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for j in jobs:
        o = j.get("order", {})
        lines.append(
            f"| {j['name']} | {_pct(o.get('in-order'))} | {_pct(o.get('reversed'))} "
            f"| {_pct(o.get('unlifted'))} | {_pct(j.get('probes', {}).get('semantic'))} |"
        )
    lines += ["", "## Most frequent errors (gold template -> predicted template)", ""]
    for j in jobs:
        lines.append(f"**{j['name']}**")
        lines.append("")
        for row in j.get("confusion", [])[:8]:
            lines.append(f"- {row['count']} x `{row['gold']}` -> `{row['predicted']}`")
        lines.append("")
    lines += [
        "## Protocols",
        "",
        "- `cv`: k-fold cross-validation over commands (the paper's protocol); the augmented "
        "file repeats each command with its referents swapped, so near-copies fall on both sides.",
        "- `random`: one random 80/20 split (the reference code's protocol).",
        "- `heldout-formulas`: folds over whole gold formulas (`F ( red_room & F ( landmark_1 ) )` "
        "is one formula): no test formula occurs in training.",
        "- `heldout-templates`: folds over lifted templates (`F ( #0 & F ( #1 ) )`): no test "
        "formula *shape* occurs in training. A model that writes only shapes it was trained on "
        "scores 0 here by construction.",
        "- `grouped-paraphrase`: folds over lifted commands: no test command, under any "
        "referents, occurs in training (unseen paraphrases).",
        "- `none`: the whole file as test set (the shipped model never saw the corpus; the "
        "oracle is a lookup table fitted on the test set itself, an upper bound).",
        "- `folds` shows how many of the protocol's folds were run (pooled over those).",
        "",
    ]
    notes = [j["note"] for j in jobs if j.get("note")]
    if notes:
        lines += ["## Notes", "", *[f"- {n}" for n in notes], ""]
    return "\n".join(lines) + "\n"


def write_report(jobs: Sequence[dict[str, Any]], out_dir: str | os.PathLike[str]) -> Path:
    """Write ``report.json`` and ``report.md`` (atomically) into ``out_dir``.

    Args:
        jobs: the job records.
        out_dir: the folder.

    Returns:
        The path of the Markdown report.
    """
    folder = Path(out_dir)
    atomic_write_text(folder / "report.json", json.dumps(list(jobs), indent=1) + "\n")
    md = folder / "report.md"
    atomic_write_text(md, render_markdown(jobs))
    return md
