"""Language grounding benchmark: accuracy under the evaluation protocols, and a report.

Jobs (model preset x training gold x protocol) train one model per fold on the corpus,
translate the fold's test commands and score them against both golds. Each finished job
is saved under ``OUT/jobs/NAME.json``; the report (``OUT/report.json``, ``OUT/report.md``)
is rebuilt from every saved job, so jobs can run separately::

    python3 benches/lang.py --jobs lifted-cv,lifted-heldout-formulas --out benches/results/lang
    python3 benches/lang.py --jobs baseline-random --out benches/results/lang
    python3 benches/lang.py --list

The corpus is read from ``--corpus`` (default ``../shared/corpus``, or ``$APMDP_SHARED``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from apmdp._fileio import atomic_write_text
from apmdp.lang import DEFAULT_MODEL, load_model
from apmdp.lang.corpus import Pair, read_corpus, read_tagged_pairs
from apmdp.lang.evaluate import (
    EvalResult,
    SemanticJudge,
    combine,
    corpus_alphabet,
    folds_by_group,
    kfold,
    random_split,
    score,
    template,
)
from apmdp.lang.report import PROBES, order_class, write_report
from apmdp.lang.train import PRESETS, synthetic_pairs, train, with_epochs

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("APMDP_SHARED", ROOT.parent / "shared"))


@dataclass(frozen=True)
class Job:
    name: str
    model: str  # preset name, or "default" for the shipped model (no training)
    train_gold: str
    protocol: str  # cv | random | heldout-formulas | heldout-templates | grouped-paraphrase | none
    augmented: bool = True
    folds: int = 5
    max_folds: int | None = None  # run only the first folds (stated in the report)
    note: str = ""
    data: str = "corpus"  # corpus | dev (sets a and b) | dev-a | dev-b | dev-c


JOBS = {
    j.name: j
    for j in (
        Job("lifted-cv", "lifted", "intent", "cv"),
        Job("lifted-cv-written", "lifted", "written", "cv"),
        Job("lifted-heldout-formulas", "lifted", "intent", "heldout-formulas"),
        Job("lifted-heldout-templates", "lifted", "intent", "heldout-templates"),
        Job(
            "lifted-grouped-paraphrase",
            "lifted",
            "intent",
            "grouped-paraphrase",
            note="lifted-grouped-paraphrase: 5 folds over lifted commands, so no test command's "
            "lifted form (referents swapped) is seen in training: the augmentation cannot leak.",
        ),
        Job("lifted-cv-original", "lifted", "intent", "cv", augmented=False),
        Job(
            "baseline-random",
            "baseline",
            "written",
            "random",
            folds=1,
            note="baseline-random: the reference's own protocol (random 80/20 split).",
        ),
        Job("baseline-cv", "baseline", "written", "cv"),
        Job("baseline-heldout-formulas", "baseline", "intent", "heldout-formulas"),
        Job(
            "default-human",
            "default",
            "intent",
            "none",
            note="default-human: the shipped model (synthetic grammar only) on the whole corpus.",
        ),
        Job("default-human-original", "default", "intent", "none", augmented=False),
        Job(
            "oracle-ceiling",
            "oracle",
            "intent",
            "none",
            note="oracle-ceiling: every command mapped to its most frequent gold formula in the "
            "whole file (a lookup table fitted on the test set): no function of the command "
            "scores higher, because identical commands carry different gold formulas.",
        ),
        Job("oracle-ceiling-original", "oracle", "intent", "none", augmented=False),
        Job(
            "default-dev",
            "default",
            "intent",
            "none",
            data="dev",
            note="default-dev: the shipped model on both hand-written compositional sets "
            "(benches/data, 360 commands written apart from the grammar).",
        ),
        Job("default-dev-a", "default", "intent", "none", data="dev-a"),
        Job("default-dev-b", "default", "intent", "none", data="dev-b"),
        Job(
            "default-dev-c",
            "default",
            "intent",
            "none",
            data="dev-c",
            note="default-dev-c: the shipped model on a third hand-written set (46 commands) for "
            "the kinds found in the error analysis of the corpus (keeping within a place said "
            "as a negated leaving, 'anywhere on X', 'the landmark' referring back, indices typed "
            "without a space, 'B, but A first', permissions after a goal); not part of 'dev'.",
        ),
        Job(
            "approach-sketch-dev",
            "synthetic:sketch",
            "intent",
            "none",
            data="dev",
            note="approach-*: the two approaches compared, each trained on the same 20,000 "
            "synthetic pairs (2 epochs) with the same seed: sketch (lifted command -> task "
            "sketch, composed into LTL by rule; the shipped recipe) and ltl-coverage (lifted "
            "command -> LTL tokens, decoding that must use every placeholder).",
        ),
        Job("approach-ltl-dev", "synthetic:ltl-coverage", "intent", "none", data="dev"),
        Job(
            "approach-sketch-human-original",
            "synthetic:sketch",
            "intent",
            "none",
            augmented=False,
        ),
        Job(
            "approach-ltl-human-original",
            "synthetic:ltl-coverage",
            "intent",
            "none",
            augmented=False,
        ),
        Job("sketch-cv", "sketch", "intent", "cv"),
        Job("sketch-heldout-formulas", "sketch", "intent", "heldout-formulas"),
        Job(
            "sketch-heldout-templates",
            "sketch",
            "intent",
            "heldout-templates",
            note="sketch-*: the sketch model trained on the corpus (gold formulas read back "
            "as sketches; pairs outside the fragment or naming unlifted places are left out "
            "of training): a held-out template is composed from the kinds of the others.",
        ),
    )
}

#: The hand-written development sets.
DEV_FILES = {
    "dev-a": ROOT / "benches" / "data" / "lang_dev_a.tsv",
    "dev-b": ROOT / "benches" / "data" / "lang_dev_b.tsv",
    "dev-c": ROOT / "benches" / "data" / "lang_dev_c.tsv",
}
#: The approach comparison's training budget: the same synthetic pairs for each approach.
COMPARE_PAIRS = 20000
COMPARE_EPOCHS = 2.0
_TRAINED: dict[tuple[str, int], Any] = {}


def synthetic_model(preset: str, seed: int, quiet: bool) -> Any:
    """A preset trained on the synthetic grammar (once per run and seed)."""
    key = (preset, seed)
    if key not in _TRAINED:
        # the same pairs and budget for each approach compared (smaller than the shipped
        # recipe, so that the slower LTL decoder trains in comparable time)
        chosen = with_epochs(PRESETS[preset], COMPARE_EPOCHS)
        pairs = synthetic_pairs(chosen, COMPARE_PAIRS, seed=seed)
        _TRAINED[key] = train(pairs, preset=chosen, seed=seed, progress=not quiet)
    return _TRAINED[key]


def dev_pairs(data: str) -> list[tuple[Pair, tuple[str, ...]]]:
    """The tagged pairs of a development data set name."""
    names = ["dev-a", "dev-b"] if data == "dev" else [data]
    return [item for name in names for item in read_tagged_pairs(DEV_FILES[name])]


def tag_accuracy(result: EvalResult, tags: list[tuple[str, ...]]) -> dict[str, dict[str, float]]:
    """Semantic accuracy per tag and per number of places (dev sets)."""
    hits: dict[str, list[bool]] = defaultdict(list)
    for e, ts in zip(result.examples, tags, strict=True):
        for t in ts:
            hits[t].append(e.semantic)
    return {
        t: {"n": len(v), "semantic": sum(v) / len(v)}
        for t, v in sorted(hits.items(), key=lambda kv: (kv[0].startswith("n="), kv[0]))
    }


class Oracle:
    """The lookup table of each command's most frequent gold formula (an accuracy ceiling)."""

    def __init__(self, pairs: list[Pair]) -> None:
        counts: dict[str, Counter[str]] = defaultdict(Counter)
        for p in pairs:
            counts[p.sentence][p.formula] += 1
        self.table = {s: c.most_common(1)[0][0] for s, c in counts.items()}

    def translate_many(self, sentences: list[str], strict: bool = True) -> list[Any]:
        return [_Prediction(self.table.get(s, "false")) for s in sentences]


@dataclass(frozen=True)
class _Prediction:
    formula: str
    lifted_sentence: str | None = None
    lifted_formula: str | None = None


def splits(job: Job, intent: list[Pair], seed: int) -> list[tuple[list[int], list[int]]]:
    n = len(intent)
    if job.protocol == "cv":
        out = kfold(n, job.folds, seed=seed)
    elif job.protocol == "random":
        out = [random_split(n, test_fraction=0.2, seed=seed)]
    elif job.protocol == "heldout-formulas":
        out = folds_by_group([p.formula for p in intent], job.folds, seed=seed)
    elif job.protocol == "heldout-templates":
        groups = [template(p.formula) for p in intent]
        out = folds_by_group(groups, min(job.folds, len(set(groups))), seed=seed)
    elif job.protocol == "grouped-paraphrase":
        from apmdp.lang.lifting import Lexicon

        lex = Lexicon()
        out = folds_by_group([lex.lift(p.sentence).text for p in intent], job.folds, seed=seed)
    elif job.protocol == "none":
        out = [([], list(range(n)))]
    else:
        raise ValueError(f"unknown protocol {job.protocol!r}")
    return out[: job.max_folds] if job.max_folds else out


def order_accuracy(result: EvalResult) -> dict[str, float]:
    hits: dict[str, list[bool]] = defaultdict(list)
    for e in result.examples:
        hits[order_class(e.sentence, e.gold)].append(e.semantic)
    return {k: sum(v) / len(v) for k, v in hits.items()}


def run_job(
    job: Job, corpus: Path, seed: int, quiet: bool
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Run a job: its record (no corpus text in it) and its commonest errors (with text)."""
    tags: list[tuple[str, ...]] = []
    if job.data == "corpus":
        intent = read_corpus(corpus, augmented=job.augmented, gold="intent")
        written = read_corpus(corpus, augmented=job.augmented, gold="written")
    else:
        tagged = dev_pairs(job.data)
        intent = written = [p for p, _ in tagged]
        tags = [t for _, t in tagged]
    train_pairs = intent if job.train_gold == "intent" else written
    world, full = SemanticJudge(corpus_alphabet()), SemanticJudge(None)
    res_i, res_w, seconds, probes = [], [], [], []
    folds = splits(job, intent, seed)
    for k, (tr, te) in enumerate(folds):
        t0 = time.perf_counter()
        if job.model == "oracle":
            model = Oracle([intent[i] for i in te])
        elif job.model == "default":
            model = load_model(DEFAULT_MODEL)
        elif job.model.startswith("synthetic:"):
            model = synthetic_model(job.model.split(":", 1)[1], seed, quiet)
            seconds.append(time.perf_counter() - t0)
        else:
            model = train(
                [train_pairs[i] for i in tr],
                preset=PRESETS[job.model],
                seed=seed + k,
                progress=not quiet,
            )
            seconds.append(time.perf_counter() - t0)
        preds = model.translate_many([intent[i].sentence for i in te], strict=False)
        res_i.append(score(preds, [intent[i] for i in te], world=world, full=full))
        res_w.append(score(preds, [written[i] for i in te], world=world, full=full))
        probe_preds = model.translate_many([s for s, _ in PROBES])
        probes.append(score(probe_preds, [Pair(s, f) for s, f in PROBES], world=world, full=full))
        if not quiet:
            print(
                f"{job.name} fold {k + 1}/{len(folds)}: semantic {res_i[-1].semantic:.4f} "
                f"exact(written) {res_w[-1].exact:.4f} ({seconds[-1] if seconds else 0:.0f} s)",
                file=sys.stderr,
            )
    ri, rw, rp = combine(res_i), combine(res_w), combine(probes)
    # commands that carry more than one gold formula in the file: no model can be right on all
    golds: dict[str, set[str]] = defaultdict(set)
    for p in intent:
        golds[p.sentence].add(p.formula)
    clear = [e for e in ri.examples if len(golds[e.sentence]) == 1]
    unambiguous = {
        "n": len(clear),
        "semantic": sum(e.semantic for e in clear) / len(clear) if clear else None,
    }
    errors = Counter((e.sentence, e.gold, e.predicted) for e in ri.examples if not e.semantic)
    return {
        "name": job.name,
        "model": job.model,
        "train_gold": job.train_gold,
        "protocol": job.protocol,
        "augmented": job.augmented,
        "folds_run": len(folds),
        "folds_total": job.folds if job.protocol not in ("random", "none") else 1,
        "seed": seed,
        "intent": ri.summary(),
        "unambiguous": unambiguous,
        "written": rw.summary(),
        "per_fold_semantic": [r.semantic for r in res_i],
        "per_fold_exact_written": [r.exact for r in res_w],
        "train_seconds_mean": sum(seconds) / len(seconds) if seconds else 0.0,
        "train_seconds": seconds,
        "order": order_accuracy(ri),
        "probes": {
            **rp.summary(),
            "wrong": [
                {"sentence": e.sentence, "gold": e.gold, "predicted": e.predicted}
                for e in rp.examples
                if not e.semantic
            ],
        },
        "confusion": [{"gold": g, "predicted": p, "count": c} for g, p, c in ri.confusion(10)],
        "note": job.note,
        "data": job.data,
        "by_tag": tag_accuracy(ri, tags) if tags else {},
        "translate_ms_median": _translate_ms(model, [p.sentence for p in intent[:200]]),
    }, [
        {"sentence": s, "gold": g, "predicted": p, "count": c}
        for (s, g, p), c in errors.most_common()
    ]


def _translate_ms(model: Any, sentences: list[str]) -> float | None:
    """Median milliseconds to translate one command on a warm model (one at a time)."""
    if not hasattr(model, "translate") or not sentences:
        return None
    model.translate_many(sentences[:5], strict=False)  # warm up
    times = []
    for s in sentences:
        t0 = time.perf_counter()
        model.translate_many([s], strict=False)
        times.append((time.perf_counter() - t0) * 1000)
    times.sort()
    return round(times[len(times) // 2], 3)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--jobs", default="lifted-cv", help="comma-separated job names (see --list)")
    ap.add_argument("--corpus", type=Path, default=SHARED / "corpus")
    ap.add_argument("--out", type=Path, default=ROOT / "benches" / "results" / "lang")
    ap.add_argument(
        "--errors-dir",
        type=Path,
        default=Path(tempfile.gettempdir()) / "apmdp-lang-errors",
        help="per-job commonest errors, with corpus commands (keep it out of the repository)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-folds", type=int, help="run only the first folds of each job")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--list", action="store_true", help="list the jobs and exit")
    ap.add_argument(
        "--report-only",
        action="store_true",
        help="run no job: rebuild report.md/json from the jobs saved under --out",
    )
    args = ap.parse_args(argv)
    if args.list:
        for j in JOBS.values():
            print(f"{j.name:28s} model={j.model} gold={j.train_gold} protocol={j.protocol}")
        return 0
    if not (args.corpus / "lang.tsv").is_file():
        print(f"corpus not found at {args.corpus} (set APMDP_SHARED or --corpus)", file=sys.stderr)
        return 2
    jobs_dir = args.out / "jobs"
    jobs_dir.mkdir(parents=True, exist_ok=True)
    args.errors_dir.mkdir(parents=True, exist_ok=True)
    for name in [] if args.report_only else args.jobs.split(","):
        job = JOBS[name.strip()]
        if args.max_folds:
            job = Job(**{**job.__dict__, "max_folds": args.max_folds})
        record, errors = run_job(job, args.corpus, args.seed, args.quiet)
        atomic_write_text(jobs_dir / f"{job.name}.json", json.dumps(record, indent=1) + "\n")
        # corpus commands: kept out of the repository
        errors_file = args.errors_dir / f"{job.name}.json"
        atomic_write_text(errors_file, json.dumps(errors, indent=1) + "\n")
        print(
            json.dumps(
                {"job": job.name, **record["intent"], "exact_written": record["written"]["exact"]}
            )
        )
    records = [json.loads(p.read_text()) for p in sorted(jobs_dir.glob("*.json"))]
    order = list(JOBS)
    records.sort(key=lambda r: order.index(r["name"]) if r["name"] in order else len(order))
    md = write_report(records, args.out)
    print(f"report: {md}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
