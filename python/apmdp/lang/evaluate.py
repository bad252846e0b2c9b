"""Scoring translations: exact match, semantic equivalence, and the evaluation protocols.

*Exact* accuracy compares token strings (the gold as the file holds it; normalised spelling
only when asked). *Semantic* accuracy asks :func:`apmdp.ltl.equivalent` whether the predicted
and gold formulas hold on the same infinite words. Two alphabets of letters are used: the
*world* alphabet (the letters a world of the corpus can produce: one floor, at most one room
colour, at most one landmark), which is the product's truth and the headline figure, and all
subsets of the propositions, which is stricter (it also compares behaviour on letters no
world has, such as two rooms at once).

Protocols: a random split, k-fold cross-validation (the paper's), k folds over whole gold
formulas (no test formula is seen in training), and folds over whole lifted templates (no
test formula *shape* is seen in training).
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from apmdp.errors import ApmdpError, CorpusError
from apmdp.lang.corpus import Pair, formula_tokens, normalize_formula
from apmdp.lang.grammar import atom_name
from apmdp.lang.lifting import CORPUS_PROPOSITIONS, placeholder

__all__ = [
    "SAME_SHAPE",
    "EvalResult",
    "Scored",
    "SemanticJudge",
    "corpus_alphabet",
    "folds_by_group",
    "kfold",
    "random_split",
    "score",
    "template",
]


#: The predicted "template" of an error that has the gold's shape but other propositions.
SAME_SHAPE = "(same shape, other propositions)"


def corpus_alphabet(propositions: Iterable[str] = CORPUS_PROPOSITIONS) -> list[frozenset[str]]:
    """The letters a world of the corpus can produce.

    Exactly one floor, at most one room (colour) and at most one landmark hold at a time.
    Propositions of no such kind may hold in any combination with them.

    Args:
        propositions: the propositions (default: the corpus' twelve).

    Returns:
        The letters, each a frozenset of the propositions true in it.
    """
    props = list(dict.fromkeys(propositions))
    floors = [p for p in props if p.endswith("_floor")]
    rooms = [p for p in props if p.endswith("_room")]
    marks = [p for p in props if p.startswith("landmark_")]
    others = [p for p in props if p not in floors and p not in rooms and p not in marks]
    floor_choices: list[list[str]] = [[f] for f in floors] or [[]]
    room_choices: list[list[str]] = [[], *([r] for r in rooms)]
    mark_choices: list[list[str]] = [[], *([m] for m in marks)]
    other_choices = [
        list(c) for n in range(len(others) + 1) for c in itertools.combinations(others, n)
    ]
    letters = []
    for f, r, m, o in itertools.product(floor_choices, room_choices, mark_choices, other_choices):
        letters.append(frozenset([*f, *r, *m, *o]))
    return letters


def template(formula: str) -> str:
    """The lifted template of a formula: propositions renamed ``#0, #1, ...`` in order.

    Args:
        formula: a formula token string.

    Returns:
        The template, e.g. ``F ( #0 & F ( #1 ) )`` for ``F ( red_room & F ( landmark_1 ) )``.
    """
    names: dict[str, str] = {}
    out = []
    for tok in formula_tokens(formula):
        name = atom_name(tok)
        if name:
            ph = names.setdefault(name, placeholder(len(names)))
            tok = tok[: len(tok) - len(name)] + ph
        out.append(tok)
    return " ".join(out)


class SemanticJudge:
    """Formula equivalence with :func:`apmdp.ltl.equivalent`, cached per pair.

    Args:
        alphabet: the letters to compare on (None: every subset of the propositions).
    """

    def __init__(self, alphabet: Sequence[frozenset[str]] | None) -> None:
        from apmdp import ltl

        self._ltl = ltl
        self.alphabet = alphabet
        self._parsed: dict[str, Any] = {}
        self._cache: dict[tuple[str, str], bool] = {}

    def parse(self, formula: str) -> Any:
        """Parse (cached) a formula.

        Args:
            formula: the token string.

        Returns:
            The parsed formula.

        Raises:
            ParseError: it does not parse.
        """
        if formula not in self._parsed:
            self._parsed[formula] = self._ltl.parse(formula)
        return self._parsed[formula]

    def __call__(self, predicted: str, gold: str) -> bool:
        """Whether two formulas are equivalent on the alphabet.

        Args:
            predicted: the predicted formula (may fail to parse: then False).
            gold: the gold formula (must parse).

        Returns:
            True when they hold on the same words.

        Raises:
            CorpusError: the gold formula does not parse.
        """
        key = (predicted, gold)
        if key not in self._cache:
            try:
                g = self.parse(gold)
            except ApmdpError as exc:
                raise CorpusError(f"gold formula {gold!r} does not parse: {exc}") from exc
            try:
                p = self.parse(predicted)
            except ApmdpError:
                self._cache[key] = False
            else:
                self._cache[key] = bool(self._ltl.equivalent(p, g, alphabet=self.alphabet))
        return self._cache[key]


@dataclass(frozen=True, slots=True)
class Scored:
    """One scored example.

    Attributes:
        sentence: the command.
        gold: the gold formula.
        predicted: the model's formula.
        exact: token strings equal.
        semantic: equivalent over the world alphabet.
        semantic_all: equivalent over all subsets of the propositions.
        parses: the prediction parses.
        lifted_sentence: the lifted command (lifted models).
        lifted_formula: the model's lifted output (lifted models).
        refusal: why the model refused the command (scored as wrong), else None.
        dropped: places the command names that the formula leaves out with no role that
            explains it (a coverage violation when non-empty).
    """

    sentence: str
    gold: str
    predicted: str
    exact: bool
    semantic: bool
    semantic_all: bool
    parses: bool
    lifted_sentence: str | None = None
    lifted_formula: str | None = None
    refusal: str | None = None
    dropped: tuple[str, ...] = ()


@dataclass
class EvalResult:
    """Accuracies over a set of examples, with the examples.

    Attributes:
        n: number of examples.
        exact: exact-match accuracy.
        semantic: semantic accuracy over the world alphabet (headline).
        semantic_all: semantic accuracy over all subsets of the propositions.
        parse_rate: fraction of predictions that parse.
        examples: the scored examples.
    """

    n: int
    exact: float
    semantic: float
    semantic_all: float
    parse_rate: float
    examples: list[Scored] = field(default_factory=list, repr=False)

    @property
    def refusals(self) -> int:
        """Commands the model refused (each scored as wrong)."""
        return sum(1 for e in self.examples if e.refusal is not None)

    @property
    def coverage_violations(self) -> int:
        """Translations that leave out a named place with no role that explains it."""
        return sum(1 for e in self.examples if e.dropped)

    def summary(self) -> dict[str, float | int]:
        """The accuracies as a dict (no examples)."""
        return {
            "n": self.n,
            "exact": self.exact,
            "semantic": self.semantic,
            "semantic_all": self.semantic_all,
            "parse_rate": self.parse_rate,
            "refusals": self.refusals,
            "coverage_violations": self.coverage_violations,
        }

    def errors(self) -> list[dict[str, Any]]:
        """The examples that are not semantically correct (world alphabet), as dicts."""
        return [asdict(e) for e in self.examples if not e.semantic]

    def confusion(self, top: int = 10) -> list[tuple[str, str, int]]:
        """The most frequent errors, as (gold template, predicted template, count).

        Args:
            top: how many to return.

        Returns:
            The commonest (gold, predicted) template pairs among semantic errors; a prediction
            of the gold's shape over other propositions is counted as :data:`SAME_SHAPE`.
        """
        counts: Counter[tuple[str, str]] = Counter()
        for e in self.examples:
            if not e.semantic:
                gold, pred = template(e.gold), template(e.predicted)
                counts[gold, pred if pred != gold else SAME_SHAPE] += 1
        return [(g, p, n) for (g, p), n in counts.most_common(top)]


def combine(results: Sequence[EvalResult]) -> EvalResult:
    """Pool the examples of several results (e.g. the folds of a cross-validation).

    Args:
        results: the results.

    Returns:
        Accuracies over all their examples together.
    """
    return _aggregate([e for r in results for e in r.examples])


def _aggregate(examples: list[Scored]) -> EvalResult:
    n = len(examples)
    if n == 0:
        return EvalResult(0, 0.0, 0.0, 0.0, 0.0, [])

    def rate(key: Callable[[Scored], bool]) -> float:
        return sum(1 for e in examples if key(e)) / n

    return EvalResult(
        n,
        rate(lambda e: e.exact),
        rate(lambda e: e.semantic),
        rate(lambda e: e.semantic_all),
        rate(lambda e: e.parses),
        examples,
    )


def score(
    predictions: Sequence[Any],
    pairs: Sequence[Pair],
    *,
    world: SemanticJudge,
    full: SemanticJudge,
    normalize: bool = False,
) -> EvalResult:
    """Score predictions against the gold of ``pairs``.

    Args:
        predictions: per pair, a :class:`~apmdp.lang.translator.Translation` (or anything with
            ``formula``, ``lifted_sentence`` and ``lifted_formula`` attributes).
        pairs: the gold pairs, aligned with ``predictions``.
        world: the judge over the world alphabet.
        full: the judge over all subsets.
        normalize: compare normalised token strings for exact match (glued negations split).

    Returns:
        The accuracies and scored examples.

    Raises:
        CorpusError: the lengths differ, or a gold formula does not parse.
    """
    if len(predictions) != len(pairs):
        raise CorpusError(f"{len(predictions)} predictions for {len(pairs)} pairs")
    out = []
    for pred, pair in zip(predictions, pairs, strict=True):
        p, g = pred.formula, pair.formula
        exact = (
            (normalize_formula(p) == normalize_formula(g))
            if normalize
            else (p.split() == g.split())
        )
        try:
            world.parse(p)
            parses = True
        except ApmdpError:
            parses = False
        refusal = getattr(pred, "refusal", None)
        out.append(
            Scored(
                pair.sentence,
                g,
                p,
                exact,
                refusal is None and world(p, g),
                refusal is None and full(p, g),
                parses,
                getattr(pred, "lifted_sentence", None),
                getattr(pred, "lifted_formula", None),
                refusal,
                () if refusal is not None or not parses else dropped_places(pred, world.parse(p)),
            )
        )
    return _aggregate(out)


def dropped_places(translation: Any, formula: Any) -> tuple[str, ...]:
    """The places a translation's command names that its formula leaves out unexplained.

    A place may stay out of the formula only with a role that explains it (the origin of
    "from A to B": a ``from`` item of the sketch).

    Args:
        translation: a :class:`~apmdp.lang.translator.Translation` (``referents``, and
            ``sketch`` for sketch models).
        formula: its formula, parsed.

    Returns:
        The dropped places, in order of mention.
    """
    explained = set(formula.propositions)
    sketch = getattr(translation, "sketch", None)
    if sketch:
        from apmdp.lang.sketch import parse_sketch

        explained |= {
            a for item in parse_sketch(sketch).items if item.kind == "from" for a in item.atoms
        }
    return tuple(r for r in getattr(translation, "referents", ()) if r not in explained)


def _rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def random_split(
    n: int, *, test_fraction: float = 0.2, seed: int | np.random.Generator | None = 0
) -> tuple[list[int], list[int]]:
    """A random train/test split of ``range(n)``.

    Args:
        n: number of examples.
        test_fraction: fraction for the test part.
        seed: the shuffle's seed.

    Returns:
        (train indices, test indices).
    """
    if not 0.0 < test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
    perm = _rng(seed).permutation(n).tolist()
    cut = n - max(1, round(n * test_fraction))
    return sorted(perm[:cut]), sorted(perm[cut:])


def kfold(
    n: int, k: int = 5, *, seed: int | np.random.Generator | None = 0
) -> list[tuple[list[int], list[int]]]:
    """K-fold cross-validation splits of ``range(n)`` (random, sizes differing by at most 1).

    Args:
        n: number of examples.
        k: number of folds.
        seed: the shuffle's seed.

    Returns:
        Per fold, (train indices, test indices).
    """
    if not 2 <= k <= n:
        raise ValueError(f"k must be between 2 and the number of examples {n}, got {k}")
    perm = _rng(seed).permutation(n)
    parts = np.array_split(perm, k)
    return [
        (
            sorted(np.concatenate([p for j, p in enumerate(parts) if j != i]).tolist()),
            sorted(t.tolist()),
        )
        for i, t in enumerate(parts)
    ]


def folds_by_group(
    groups: Sequence[str], k: int = 5, *, seed: int | np.random.Generator | None = 0
) -> list[tuple[list[int], list[int]]]:
    """K folds over whole groups: every example of a group falls in the same test fold.

    Groups are shuffled and dealt to the folds, largest first, to the fold with the fewest
    examples so far, so folds have similar sizes.

    Args:
        groups: per example, its group (its gold formula, or its lifted template).
        k: number of folds (at most the number of groups).
        seed: the shuffle's seed.

    Returns:
        Per fold, (train indices, test indices).
    """
    distinct = sorted(set(groups))
    if not 2 <= k <= len(distinct):
        raise ValueError(f"k must be between 2 and the number of groups {len(distinct)}, got {k}")
    sizes = Counter(groups)
    order = [distinct[i] for i in _rng(seed).permutation(len(distinct))]
    order.sort(key=lambda g: -sizes[g])
    load = [0] * k
    fold_of: dict[str, int] = {}
    for g in order:
        j = min(range(k), key=lambda i: (load[i], i))
        fold_of[g] = j
        load[j] += sizes[g]
    out = []
    for j in range(k):
        test = [i for i, g in enumerate(groups) if fold_of[g] == j]
        train = [i for i, g in enumerate(groups) if fold_of[g] != j]
        out.append((train, test))
    return out
